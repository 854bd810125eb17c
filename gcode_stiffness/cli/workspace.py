"""``gcode-stiffness workspace``: Workspace volume (Masory & Wang 1994).

Not built yet (issue 3): the subcommand exists so ``--help`` is complete, and says so plainly when run.
"""

from __future__ import annotations

import argparse

from gcode_stiffness.cli.common import not_yet


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "workspace", help="Workspace volume (Masory & Wang 1994)", description="Workspace volume (Masory & Wang 1994)."
    )
    parser.set_defaults(run=not_yet("workspace", 3))

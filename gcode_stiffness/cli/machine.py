"""``gcode-stiffness machine``: Show or import machine files.

Not built yet (issue 8): the subcommand exists so ``--help`` is complete, and says so plainly when run.
"""

from __future__ import annotations

import argparse

from gcode_stiffness.cli.common import not_yet


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "machine", help="Show or import machine files", description="Show or import machine files."
    )
    parser.set_defaults(run=not_yet("machine", 8))

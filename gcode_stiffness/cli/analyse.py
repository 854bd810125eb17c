"""``gcode-stiffness analyse``: Stiffness and reachability at every step of an NC program.

Not built yet (issue 5): the subcommand exists so ``--help`` is complete, and says so plainly when run.
"""

from __future__ import annotations

import argparse

from gcode_stiffness.cli.common import not_yet


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "analyse",
        help="Stiffness and reachability at every step of an NC program",
        description="Stiffness and reachability at every step of an NC program.",
    )
    parser.set_defaults(run=not_yet("analyse", 5))

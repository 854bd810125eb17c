"""``gcode-stiffness place``: Search work offsets for the stiffest reachable placement.

Not built yet (issue 6): the subcommand exists so ``--help`` is complete, and says so plainly when run.
"""

from __future__ import annotations

import argparse

from gcode_stiffness.cli.common import not_yet


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "place",
        help="Search work offsets for the stiffest reachable placement",
        description="Search work offsets for the stiffest reachable placement.",
    )
    parser.set_defaults(run=not_yet("place", 6))

"""``gcode-stiffness pose``: Strut lengths and stiffness at given poses.

Not built yet (issue 2): the subcommand exists so ``--help`` is complete, and says so plainly when run.
"""

from __future__ import annotations

import argparse

from gcode_stiffness.cli.common import not_yet


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "pose",
        help="Strut lengths and stiffness at given poses",
        description="Strut lengths and stiffness at given poses.",
    )
    parser.set_defaults(run=not_yet("pose", 2))

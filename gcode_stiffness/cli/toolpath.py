"""``gcode-stiffness toolpath``: Interpolate an NC program into tool-tip poses.

Not built yet (issue 4): the subcommand exists so ``--help`` is complete, and says so plainly when run.
"""

from __future__ import annotations

import argparse

from gcode_stiffness.cli.common import not_yet


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "toolpath",
        help="Interpolate an NC program into tool-tip poses",
        description="Interpolate an NC program into tool-tip poses.",
    )
    parser.set_defaults(run=not_yet("toolpath", 4))

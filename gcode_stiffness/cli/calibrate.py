"""``gcode-stiffness calibrate``: Fit the strut-stiffness law to measured stiffness.

Not built yet (issue 9): the subcommand exists so ``--help`` is complete, and says so plainly when run.
"""

from __future__ import annotations

import argparse

from gcode_stiffness.cli.common import not_yet


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "calibrate",
        help="Fit the strut-stiffness law to measured stiffness",
        description="Fit the strut-stiffness law to measured stiffness.",
    )
    parser.set_defaults(run=not_yet("calibrate", 9))

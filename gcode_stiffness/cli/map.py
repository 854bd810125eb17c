"""``gcode-stiffness map``: Stiffness map over a work plane (paper Figs. 8-9).

Not built yet (issue 5): the subcommand exists so ``--help`` is complete, and says so plainly when run.
"""

from __future__ import annotations

import argparse

from gcode_stiffness.cli.common import not_yet


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "map",
        help="Stiffness map over a work plane (paper Figs. 8-9)",
        description="Stiffness map over a work plane (paper Figs. 8-9).",
    )
    parser.set_defaults(run=not_yet("map", 5))

"""``gcode-stiffness check``: Gate NC programs on stiffness and reachability (CI).

Not built yet (issue 8): the subcommand exists so ``--help`` is complete, and says so plainly when run.
"""

from __future__ import annotations

import argparse

from gcode_stiffness.cli.common import not_yet


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "check",
        help="Gate NC programs on stiffness and reachability (CI)",
        description="Gate NC programs on stiffness and reachability (CI).",
    )
    parser.set_defaults(run=not_yet("check", 8))

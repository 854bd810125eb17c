"""pytest plugin: NC programs as test items (``--nc-machine FILE`` or ini ``nc_machine``).

Loaded into every pytest run through the ``pytest11`` entry point, so it does nothing unless configured:
without ``--nc-machine`` / ``nc_machine`` no file is collected and nothing heavy is imported.
"""

from __future__ import annotations

import pytest


def pytest_addoption(parser: pytest.Parser) -> None:
    group = parser.getgroup("gcode-stiffness", "NC programs as test items (gcode-stiffness)")
    group.addoption(
        "--nc-machine",
        dest="nc_machine",
        metavar="FILE",
        default=None,
        help="machine file (TOML): collect NC programs as test items checked on this machine",
    )
    parser.addini("nc_machine", "machine file (TOML) for NC program test items (gcode-stiffness)", default="")
    parser.addini(
        "nc_patterns",
        "glob patterns of NC programs to collect (gcode-stiffness)",
        type="args",
        default=["*.nc", "*.ngc"],
    )

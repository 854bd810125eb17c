"""Shared fixtures: the shipped machine files and the reference data in ../shared."""

from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SAMPLES = REPO / "samples"
MACHINES = SAMPLES / "machines"
SHARED = REPO.parent / "shared"


@pytest.fixture(scope="session")
def ingersoll():
    from gcode_stiffness.machine.spec import load_machine

    return load_machine(MACHINES / "ingersoll-nist.toml")


@pytest.fixture(scope="session")
def masory():
    from gcode_stiffness.machine.spec import load_machine

    return load_machine(MACHINES / "masory-normalized.toml")


@pytest.fixture(scope="session")
def masory_nominal():
    from gcode_stiffness.machine.spec import load_machine

    return load_machine(MACHINES / "masory-normalized-nominal.toml")

"""The README's user-side section, run as written: every ``sh`` example exits 0, and the quoted output is current."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest

from gcode_stiffness.cli import main

REPO = Path(__file__).resolve().parents[1]
README = REPO / "README.md"


def _section() -> str:
    text = README.read_text(encoding="utf-8")
    start = text.index("<!-- section: user-side -->")
    return text[start : text.index("<!-- end section: user-side -->", start)]


def _commands() -> list[str]:
    out = []
    for block in re.findall(r"```sh\n(.*?)```", _section(), flags=re.S):
        for command in block.replace("\\\n", " ").splitlines():
            if command.strip():
                out.append(command.strip())
    return out


@pytest.fixture
def repo_like(tmp_path, monkeypatch) -> Path:
    """A folder that looks like the repository root (its samples), so examples that write files write here."""
    (tmp_path / "samples").symlink_to(REPO / "samples")
    monkeypatch.chdir(tmp_path)
    return tmp_path


def test_examples_exist():
    commands = _commands()
    assert len(commands) >= 3
    assert all(c.startswith(".venv/bin/gcode-stiffness ") for c in commands)


@pytest.mark.parametrize("command", _commands())
def test_example_runs(repo_like, capsys, command):
    """Run in order of dependence: the LinuxCNC import writes the file the next example shows."""
    if "machine show hexapod.toml" in command:
        assert main(shlex.split(_commands()[1])[1:]) == 0
    code = main(shlex.split(command)[1:])
    _, err = capsys.readouterr()
    assert code == 0, err


def _normalise(text: str) -> str:
    return " ".join(text.split())


def test_quoted_output_is_current(repo_like, capsys):
    section = _normalise(_section())
    base = ["check", "samples/case-study/planar-path.nc", "--machine", "samples/machines/ingersoll-nist.toml"]
    assert main([*base, "--offset", "0,0,700", "--min-stiffness", "45000", "--no-config"]) == 0
    first = capsys.readouterr().out.splitlines()[0]
    assert _normalise(first) in section
    assert main([*base, "--offset", "0,0,300", "--min-stiffness", "34500", "--no-config"]) == 1
    lines = capsys.readouterr().out.splitlines()
    assert _normalise(lines[0]) in section and _normalise(lines[1]) in section
    assert main([*base, "--offset", "0,0,300", "--min-stiffness", "34500", "--no-config", "--github"]) == 1
    annotation = capsys.readouterr().out.splitlines()[0]
    assert annotation.startswith("::error file=samples/case-study/planar-path.nc,line=10::cutting stiffness below")
    assert "`::error file=samples/case-study/planar-path.nc,line=10::cutting stiffness below minimum ...`" in section

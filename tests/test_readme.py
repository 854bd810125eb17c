"""Every example in the README runs as written (issue 8: a README example that breaks fails CI).

The two set-up commands (after ``<!-- command: setup -->`` and ``<!-- command: test -->``) are what ``.ci/run`` runs
on the fresh clone; every other ``sh`` block is run here, block by block, in a folder laid out like the repository
(its ``samples`` and ``.venv``), so examples that write files write there. An example exits 0 unless its line says
``# exits N``. Blocks marked ``text`` are synopses and are not run.
"""

from __future__ import annotations

import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from gcode_stiffness.cli import main

REPO = Path(__file__).resolve().parents[1]
README = REPO / "README.md"


def _blocks() -> list[tuple[int, list[tuple[str, int]]]]:
    text = README.read_text(encoding="utf-8")
    out = []
    for match in re.finditer(r"```sh\n(.*?)```", text, flags=re.S):
        before = text[: match.start()].rstrip()
        if re.search(r"<!-- command: \w+ -->$", before):
            continue  # the set-up commands: .ci/run runs them on a fresh clone
        line = text[: match.start()].count("\n") + 2
        commands = []
        for raw in match.group(1).replace("\\\n", " ").splitlines():
            expected = re.search(r"#\s*exits (\d)", raw)
            command = raw.strip()
            if command and not command.startswith("#"):
                commands.append((command, int(expected.group(1)) if expected else 0))
        if commands:
            out.append((line, commands))
    return out


BLOCKS = _blocks()


def test_the_readme_has_examples_and_setup_commands():
    text = README.read_text(encoding="utf-8")
    assert "<!-- command: setup -->" in text and "<!-- command: test -->" in text
    assert sum(len(c) for _, c in BLOCKS) >= 15


@pytest.mark.parametrize("line,commands", BLOCKS, ids=[f"README.md:{line}" for line, _ in BLOCKS])
def test_readme_example_runs_as_written(tmp_path, monkeypatch, capsys, line, commands):
    for name in ("samples", ".venv"):
        (tmp_path / name).symlink_to(REPO / name)
    monkeypatch.chdir(tmp_path)
    for command, expected in commands:
        argv = shlex.split(command, comments=True)
        if Path(argv[0]).name == "gcode-stiffness":
            code = main(argv[1:])
            _, err = capsys.readouterr()
        else:
            proc = subprocess.run([sys.executable if argv[0].endswith("python") else argv[0], *argv[1:]],
                                  capture_output=True, text=True, timeout=600)  # fmt: skip
            code, err = proc.returncode, proc.stderr
        assert code == expected, f"README.md:{line}: {command!r} exited {code}: {err.strip()[-500:]}"
        assert "Traceback" not in err

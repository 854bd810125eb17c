"""The reader lets go of the line texts no jump can return to (``Interpreter._lines_base``, ``_flow_linear``).

A plain program (no o-word, no M98) keeps at most a few batches of texts however long it is; once a line that may
be an o-word line, an M98 or a subroutine file is read, every later line is kept. The results (moves, messages,
errors and their texts) are those of the reader that keeps every line (``_release`` disabled).
"""

from __future__ import annotations

import numpy as np
import pytest

from gcode_stiffness.errors import NCProgramError
from gcode_stiffness.ncprogram import interpreter as interp_mod
from gcode_stiffness.ncprogram import read_program
from gcode_stiffness.ncprogram.modal import _OWORD_RE, BATCH_LINES
from tests.ncprogram.test_rs274_differential import _compare, needs_rs274

PREFIX_LINES = 5 * BATCH_LINES  # long enough for several releases before the late o-words


def _plain(n: int) -> str:
    return "".join(f"G1 X{k % 97 * 0.5:g} Y{k % 13:g} F{500 + k % 3}\n" for k in range(n))


def _read(text: str, monkeypatch, *, keep_all: bool = False, **kwargs):
    """(moves or the NCProgramError, the Interpreter that read them)."""
    seen = []
    run = interp_mod.Interpreter.run

    def spy(self, lines, chunk_moves):
        seen.append(self)
        yield from run(self, lines, chunk_moves)

    with monkeypatch.context() as m:
        m.setattr(interp_mod.Interpreter, "run", spy)
        if keep_all:
            m.setattr(interp_mod.Interpreter, "_release", lambda self, keep_from: None)
        try:
            result = read_program(text, **kwargs)
        except NCProgramError as exc:
            result = exc
    return result, seen[-1]


def _same(a, b) -> None:
    if isinstance(a, NCProgramError) or isinstance(b, NCProgramError):
        assert isinstance(a, NCProgramError) and isinstance(b, NCProgramError), (a, b)
        assert (a.path, a.line, a.column, a.text, a.reason) == (b.path, b.line, b.column, b.text, b.reason)
        return
    assert len(a) == len(b)
    for name in ("line", "motion", "start", "end", "center", "feed", "duration"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert [(m.line, m.code, m.text) for m in a.messages] == [(m.line, m.code, m.text) for m in b.messages]


@pytest.mark.parametrize("tokenizer", ["auto", "strict"])
def test_plain_program_keeps_only_a_few_batches_of_texts(tokenizer, monkeypatch):
    n = 20 * BATCH_LINES
    text = "%\n(a plain CAM program)\nG21 G90 G17 G94\nG0 X0 Y0 Z5\n" + _plain(n) + "M2\n%\n"
    moves, it = _read(text, monkeypatch, tokenizer=tokenizer)
    assert it._flow_linear
    assert len(it.lines) <= 3 * BATCH_LINES  # not the 163,844 lines read
    assert it._lines_base >= n - 2 * BATCH_LINES
    assert it._line_count() == n + 6
    assert all(isinstance(t, str) for t in it.lines)
    full, kept = _read(text, monkeypatch, keep_all=True, tokenizer=tokenizer)
    assert kept._lines_base == 0 and len(kept.lines) == n + 6
    _same(moves, full)


def test_error_text_at_the_end_of_a_long_plain_program(monkeypatch):
    text = "%\nG21 G90\n" + _plain(4 * BATCH_LINES) + "G1 X1 Y1 F100\n"  # no closing %
    err, it = _read(text, monkeypatch)
    assert isinstance(err, NCProgramError) and "no percent sign" in err.reason
    assert err.text == "G1 X1 Y1 F100" and it._lines_base > 0
    _same(err, _read(text, monkeypatch, keep_all=True)[0])


LATE = {
    # a call of a sub defined later: the search starts at line 0, the released lines hold no o-word line
    "late sub": "o<late> call [2]\nG1 X3\no<late> call [4]\nM2\no<late> sub\nG1 X#1 Y#1\no<late> endsub\n",
    "sub met after its call": "o<mid> call [2]\nG1 X3\no<mid> sub\nG1 X#1 Y#1\no<mid> endsub\no<mid> call [4]\nM2\n",
    "while loop": "#1 = 0\no10 while [#1 LT 5]\nG1 X#1 Y[#1 * 2]\n#1 = [#1 + 1]\no10 endwhile\nM2\n",
    "repeat and do": "o11 repeat [3]\nG91 G1 X1\no11 endrepeat\nG90\n#2 = 0\no12 do\n#2 = [#2 + 1]\nG1 Y#2\n"
    "o12 while [#2 LT 3]\nM2\n",
    "if elseif": "#3 = 2\no13 if [#3 EQ 1]\nG1 X1\no13 elseif [#3 EQ 2]\nG1 X2\no13 else\nG1 X9\no13 endif\nM2\n",
    "fanuc M98": "M98 P100 L2\nG1 X7\nM30\nO100\nG91 G1 X1 Y1\nG90\nM99\n",
    "unknown sub": "o<nowhere> call\nM2\n",
    "loop left open": "o20 do\nG1 X1\n",
    "call left open": "o<open> call\nM2\no<open> sub\nG1 X1\n",
    "endless loop": "o21 while [1]\nG1 X1\nG1 X2\no21 endwhile\nM2\n",
}


@pytest.mark.parametrize("name", sorted(LATE))
def test_control_flow_after_released_lines(name, monkeypatch):
    text = "G21 G90 G17 G94\nG0 X0 Y0\n" + _plain(PREFIX_LINES) + LATE[name]
    result, it = _read(text, monkeypatch, max_blocks=10 * PREFIX_LINES)
    assert it._lines_base > 0  # lines were released before the first o-word line
    assert not it._flow_linear
    full, kept = _read(text, monkeypatch, keep_all=True, max_blocks=10 * PREFIX_LINES)
    assert kept._lines_base == 0
    _same(result, full)
    if name in ("unknown sub", "loop left open", "call left open", "endless loop"):
        assert isinstance(result, NCProgramError) and result.text  # the error shows its line
    else:
        assert not isinstance(result, NCProgramError), result


def test_subroutine_file_after_released_lines(tmp_path, monkeypatch):
    (tmp_path / "wiggle.ngc").write_text("o<wiggle> sub\nG91 G1 X#1 Y1\nG90\no<wiggle> endsub\n")
    text = "G21 G90\nG0 X0 Y0\n" + _plain(PREFIX_LINES) + "o<wiggle> call [3]\no<wiggle> call [5]\nG1 X0\nM2\n"
    moves, it = _read(text, monkeypatch, subroutine_path=[tmp_path])
    assert it._lines_base > 0 and it.segments
    full, _ = _read(text, monkeypatch, keep_all=True, subroutine_path=[tmp_path])
    _same(moves, full)
    assert not isinstance(moves, NCProgramError)
    assert moves.end[-3:, 0].tolist() == pytest.approx([moves.end[-4, 0] + 3, moves.end[-4, 0] + 8, 0.0])


def test_o_words_from_the_start_keep_every_line(monkeypatch):
    text = "o1 repeat [2]\nG91 G1 X1 F100\no1 endrepeat\nG90\n" + _plain(PREFIX_LINES) + "M2\n"
    moves, it = _read(text, monkeypatch)
    assert not isinstance(moves, NCProgramError), moves
    assert it._lines_base == 0 and len(it.lines) == PREFIX_LINES + 5


@pytest.mark.parametrize(
    "line",
    ["o100 sub", "  O<a b> call", "/o5 if [1]", "\t/ o7", "o", "N10 o1 call", "(o1 sub)", "Go1", "\u00a0o2 do",
     " \f/ o3 endif"],
)
def test_maybe_oword_is_a_superset_of_the_oword_pattern(line):
    for batch in ([line], ["G1 X1", line, "G1 X2"]):
        if _OWORD_RE.match(line):
            assert interp_mod._MAYBE_OWORD.search("\n" + "\n".join(batch)) is not None
    assert interp_mod._MAYBE_OWORD.search("\nG1 X1\n(o1 sub)\nGo1") is None


@needs_rs274
def test_late_sub_after_a_long_plain_prefix_agrees_with_rs274(tmp_path):
    text = (
        "%\nG20 G90 G17 G94\nG0 X0 Y0 Z0.1\n"
        + _plain(3 * BATCH_LINES).replace("F5", "F1")
        + "o<late> call [0.5]\n#1 = 0\no10 while [#1 LT 3]\nG1 X#1 Y[#1 * 2]\n#1 = [#1 + 1]\no10 endwhile\n"
        "o<late> call [0.25]\nM2\no<late> sub\nG1 X#1 Y#1\no<late> endsub\n%\n"
    )
    diff = _compare(text, tmp_path, "late_sub_long_prefix")
    assert diff is None, diff

"""The reader's fast paths give what the general path gives (issue #20 goal 4).

* compiled expressions (:func:`~gcode_stiffness.ncprogram.expressions.compile_expression`) equal the tree walk
  (:func:`~gcode_stiffness.ncprogram.expressions.evaluate`): the same value or the same error, on generated
  expressions;
* compiled lines (:mod:`gcode_stiffness.ncprogram.compiled`, loops and subroutines) give the same table,
  messages and errors as the interpreted lines (the compiler switched off);
* long runs of plain G0/G1 lines executed at once (``Interpreter._vector_run``) give the same table as the strict
  tokenizer's line-by-line path, on generated programs with G90/G91, G20, feed changes and lines the run must
  stop at (bad values, G1 at zero feed, other codes), and the same error where one is raised.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gcode_stiffness.errors import NCProgramError
from gcode_stiffness.ncprogram import read_program
from gcode_stiffness.ncprogram.expressions import ExprError, compile_expression, evaluate, parse_expression
from gcode_stiffness.ncprogram.interpreter import Interpreter
from gcode_stiffness.ncprogram.modal import VECTOR_RUN

COLUMNS = (
    "line", "motion", "cutting", "start", "end", "in_machine_frame", "center", "plane_axis", "direction", "turns",
    "radius", "feed", "duration", "tool", "tool_length", "spindle_speed", "spindle_rpm", "feed_mode",
)  # fmt: skip


def outcome(text: str, **kw):
    """The table's columns and messages, or the error's (line, reason)."""
    try:
        mt = read_program(text, **kw)
    except NCProgramError as exc:
        return ("error", exc.line, exc.reason)
    return ("ok", {c: np.asarray(getattr(mt, c)) for c in COLUMNS}, list(mt.messages))


def assert_same(a, b):
    assert a[0] == b[0], (a[:3] if a[0] == "error" else "read", b[:3] if b[0] == "error" else "read")
    if a[0] == "error":
        assert a == b
        return
    for c in COLUMNS:
        np.testing.assert_array_equal(a[1][c], b[1][c], err_msg=c)
    assert a[2] == b[2]


# ----------------------------------------------------------------------------------- compiled expressions


class Params:
    """A parameter source: #1-#9 set, #<a> defined, anything else an error (as the interpreter's)."""

    def get_numbered(self, index, column):
        k = round(index)
        if abs(index - k) > 1e-6 or not 1 <= k <= 5602:
            raise ExprError(column, "Parameter number out of range")
        return {1: 2.5, 2: -1.0, 3: 0.0, 4: 90.0, 5: 1e300}.get(k, 0.0)

    def get_named(self, name, column):
        if name == "a":
            return 0.5
        raise ExprError(column, f"Named parameter #<{name}> not defined")

    def has_named(self, name):
        return name == "a"


atoms = st.sampled_from(["1", "2.5", "0", "-3", "#1", "#2", "#3", "#4", "#5", "#<a>", "#<b>", "#[#1+#1]", "1e"])
ops = st.sampled_from(["+", "-", "*", "/", "**", "mod", "eq", "ne", "gt", "ge", "lt", "le", "and", "or", "xor"])
funcs = st.sampled_from(["abs", "acos", "asin", "cos", "exp", "fix", "fup", "ln", "round", "sin", "sqrt", "tan"])


@st.composite
def expressions(draw, depth=0):
    kind = draw(st.integers(0, 4 if depth < 4 else 0))
    if kind == 0:
        return draw(atoms)
    if kind == 1:
        return f"[{draw(expressions(depth + 1))} {draw(ops)} {draw(expressions(depth + 1))}]"
    if kind == 2:
        return f"{draw(funcs)}[{draw(expressions(depth + 1))}]"
    if kind == 3:
        return f"atan[{draw(expressions(depth + 1))}]/[{draw(expressions(depth + 1))}]"
    return draw(st.sampled_from(["exists[#<a>]", "exists[#<b>]", "-[#1]", "[-#2]"]))


def _value_or_error(fn):
    try:
        return ("value", fn())
    except ExprError as exc:
        return ("error", exc.column, exc.reason)


@settings(max_examples=500, deadline=None)
@given(expressions())
def test_compiled_expressions_equal_the_tree_walk(text):
    text = f"[{text}]"
    try:
        node, _ = parse_expression(text, text.lower(), 0)
    except ExprError:
        return
    params = Params()
    a = _value_or_error(lambda: evaluate(node, params))
    b = _value_or_error(compile_expression(node, params))
    if a[0] == "value" and b[0] == "value" and math.isnan(a[1]):
        assert math.isnan(b[1])
    else:
        assert a == b, text


# ----------------------------------------------------------------------------------- compiled lines


LOOPS = [
    # while with expressions in words and assignments, named and numbered parameters
    "G21 F600\n#1=0\n#<n>=3\no100 while [#1 lt 20]\nG1 X[#1 mod 7] Y[#<n>*2]\n#1=[#1+1]\n#<n>=[#<n>+0.5]\n"
    "o100 endwhile\nM2\n",
    # if/elseif/else, break and continue, a sub with arguments and a return value, #<_value>
    "G21 F300\no7 sub\no7 if [#1 gt 5]\no7 return [#1*2]\no7 endif\no7 endsub [#1]\n#2=0\no200 while [#2 lt 12]\n"
    "#2=[#2+1]\no201 if [#2 eq 3]\no200 continue\no201 elseif [#2 eq 11]\no200 break\no201 else\n"
    "o7 call [#2]\nG1 X#<_value> Y[#2]\no201 endif\no200 endwhile\nM2\n",
    # repeat with a computed count, nested in a while, an if inside
    "G21 F300\n#1=0\no1 while [#1 lt 3]\n#1=[#1+1]\no2 repeat [#1*2]\n#3=[#3+1]\no5 if [#3 mod 2]\nG1 X#3\n"
    "o5 else\nG0 Y[#3/2]\no5 endif\no2 endrepeat\no1 endwhile\nM2\n",
    # do-while, nested loops, computed o-word numbers, system parameters written in a loop
    "G21 F100\n#1=0\no10 do\n#2=0\no11 while [#2 lt 3]\nG0 X[#1] Y[#2] Z[#5220]\n#2=[#2+1]\no11 endwhile\n"
    "#5221=[#1]\n#1=[#1+1]\no10 while [#1 lt 4]\n#9=20\nO[#9*5] call\nM2\nO100 sub\nG0 X1\nO100 endsub\n",
    # an error in the fifth pass of a loop: same line, same reason
    "G21 F100\n#1=5\no1 while [#1 gt -5]\nG1 X[1/#1]\n#1=[#1-1]\no1 endwhile\nM2\n",
    # a read-only parameter assigned in a loop, and an undefined one read
    "G21\n#1=0\no1 while [#1 lt 3]\n#1=[#1+1]\n#<_x>=2\no1 endwhile\nM2\n",
    "G21\n#1=0\no1 while [#1 lt 3]\n#1=[#1+#<nope>]\no1 endwhile\nM2\n",
    # DEBUG texts in a loop (not compiled: comments) next to compiled lines
    "G21\n#1=0\no1 while [#1 lt 3]\n(debug, pass #1)\n#1=[#1+1]\nG0 X#1\no1 endwhile\nM2\n",
]


@pytest.mark.parametrize("text", LOOPS)
def test_compiled_lines_equal_interpreted_lines(text, monkeypatch):
    compiled = outcome(text)
    monkeypatch.setattr(Interpreter, "_compile_line", lambda self, i, sc: None)
    interpreted = outcome(text)
    assert_same(compiled, interpreted)


def test_the_loop_programs_compile():
    """The loops above do run compiled lines (so the comparison compares something)."""
    seen = []
    original = Interpreter._compile_line

    def spy(self, i, sc):
        run = original(self, i, sc)
        seen.append(run is not None)
        return run

    import unittest.mock

    with unittest.mock.patch.object(Interpreter, "_compile_line", spy):
        read_program(LOOPS[0])
    assert sum(seen) >= 4


# ----------------------------------------------------------------------------------- long runs of hot lines


def _num(draw, lo, hi):
    return f"{draw(st.floats(lo, hi, allow_nan=False)):.4f}"


@st.composite
def plain_line(draw):
    words = []
    if draw(st.integers(0, 3)) == 0:
        words.append(draw(st.sampled_from(["G0", "G1", "G01", "G00", "G1.0"])))
    for a in draw(st.lists(st.sampled_from("XYZ"), min_size=1, max_size=3, unique=True)):
        words.append(f"{a}{_num(draw, -50, 50)}")
    if draw(st.integers(0, 29)) == 0:
        words.append(f"F{draw(st.sampled_from(['100', '250.5', '1000', '0']))}")
    return " ".join(words)


#: Lines between runs: mode changes, the hot lines a run must stop at (no axis, out of range, another G code,
#: G1 at zero feed, F < 0) and other lines.
BETWEEN = [
    "G91", "G90", "G20", "G21", "F0", "F100", "G1 F0", "G0 X1 F0", "G1", "G0 F200", "F-1", "X2000000000000000",
    "G1 Y-1000000000000000", "G17 X1", "G2 X1 Y1 I1 J0", "M3 S100", "(note)", "G4 P0.1", "G80 G0 X0",
]  # fmt: skip


@st.composite
def hot_programs(draw):
    """Runs of plain G0/G1 lines long enough for the vectorised path, separated by the lines of BETWEEN."""
    lines = [draw(st.sampled_from(["G21", "G20"])), draw(st.sampled_from(["G90", "G91"])), "G0 X0 Y0 Z0", "F500"]
    for _ in range(draw(st.integers(1, 4))):
        lines += draw(st.lists(st.sampled_from(BETWEEN), max_size=2))
        lines += draw(st.lists(plain_line(), min_size=VECTOR_RUN, max_size=VECTOR_RUN + 30))
    lines.append("M2")
    return "\n".join(lines) + "\n"


@settings(max_examples=200, deadline=None)
@given(hot_programs(), st.sampled_from([10**9, 120, 75]))
def test_long_hot_runs_equal_the_strict_path(text, max_blocks):
    assert_same(outcome(text, max_blocks=max_blocks), outcome(text, tokenizer="strict", max_blocks=max_blocks))


def test_a_long_run_is_taken_at_once():
    """The generated runs reach the vectorised path (so the comparison above compares it)."""
    calls = []
    original = Interpreter._vector_run

    def spy(self, *args):
        out = original(self, *args)
        calls.append(out[0])
        return out

    import unittest.mock

    text = "G21 G91 F100\n" + "".join(f"G1 X{k % 7}.5 Y-{k % 3}\n" for k in range(200)) + "M2\n"
    with unittest.mock.patch.object(Interpreter, "_vector_run", spy):
        mt = read_program(text)
    assert calls and max(calls) >= VECTOR_RUN
    np.testing.assert_array_equal(mt.end, read_program(text, tokenizer="strict").end)


#: Arcs valid from wherever the tool is (G90: from a known point; G91: relative), and a cycle and G80, which
#: also leave a motion mode other than G0/G1, before a run.
ARCS = {
    "G90": ["G0 X10 Y10\nG2 X12 Y10 I1 J0", "G0 X10 Y10\nG3 X10 Y14 I0 J2", "G0 X10 Y10\nG2 X10 Y14 R2",
            "G0 X10 Y10\nG3 X12 Y10 Z1 I1 J0", "G81 X1 Y1 Z-1 R1", "G80"],
    "G91": ["G2 X2 Y0 I1 J0", "G3 X0 Y4 I0 J2", "G2 X0 Y4 R2", "G3 X2 Y0 Z1 I1 J0", "G81 X1 Y1 Z-1 R1", "G80"],
}  # fmt: skip


@st.composite
def arc_programs(draw):
    """Arcs followed by runs of plain lines, long and short, whose first line says G0/G1 or nothing (modal arc)."""
    mode = draw(st.sampled_from(["G90", "G91"]))
    lines = [draw(st.sampled_from(["G21", "G20"])), mode, "G0 X0 Y0 Z0", "F500"]
    for _ in range(draw(st.integers(1, 4))):
        lines.append(draw(st.sampled_from(ARCS[mode])))
        first = draw(st.sampled_from(["G1", "G0", "G01", "", "G1 F0", "G0 F300"]))
        lines.append(f"{first} X{_num(draw, -50, 50)} Y{_num(draw, -50, 50)}".strip())
        size = draw(st.sampled_from([0, 2, VECTOR_RUN + 3]))  # the per-line hot path or the vectorised one
        lines += draw(st.lists(plain_line(), min_size=size, max_size=size))
    lines.append("M2")
    return "\n".join(lines) + "\n"


def general_path(text: str):
    """The outcome of the general path alone: per-line tokenizer, no hot path for any line."""
    import unittest.mock

    with unittest.mock.patch.object(Interpreter, "_hot_values", lambda self, *a: False):
        return outcome(text, tokenizer="strict")


@settings(max_examples=150, deadline=None)
@given(arc_programs())
def test_runs_after_an_arc_equal_the_general_path(text):
    """A G0/G1 line after a modal G2/G3 takes the hot paths (vectorised, per line, per-line tokenizer): the same
    table, messages and errors as the general path."""
    reference = general_path(text)
    assert_same(outcome(text), reference)
    assert_same(outcome(text, tokenizer="strict"), reference)


def test_the_line_after_an_arc_is_part_of_the_run():
    calls = []
    original = Interpreter._vector_run

    def spy(self, blk, a, b, *args):
        out = original(self, blk, a, b, *args)
        calls.append((a, out[0]))
        return out

    import unittest.mock

    row = "".join(f"G1 X{k}.5 Y{k % 3}\n" for k in range(60))
    text = "G21 G90 F100\nG0 X0 Y0\n" + row + "G3 X59.5 Y6 I0 J2\n" + row + "M2\n"
    with unittest.mock.patch.object(Interpreter, "_vector_run", spy):
        mt = read_program(text)
    assert (63, 60) in calls  # the run after the arc, from its first line
    assert_same(outcome(text), general_path(text))
    assert len(mt) == 122  # G0, 60 lines, the arc, 60 lines

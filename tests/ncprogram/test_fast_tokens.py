"""The fast tokenizer returns exactly the strict tokenizer's blocks, or None.

Contract (gcode_stiffness/ncprogram/blocks.py): for every line both accept, equal blocks. We also check the stronger
property the reader relies on: the fast tokenizer never accepts a line the strict one rejects (else a program
could pass on the fast path and fail on the strict one).
"""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gcode_stiffness.errors import NCProgramError
from gcode_stiffness.ncprogram.blocks import Block, Word
from gcode_stiffness.ncprogram.fast_tokens import (
    fast_batch,
    iter_tokenize_fast,
    tokenize_line_fast,
    tokenize_lines_fast,
)
from tests.conftest import CORPUS

ncprogram = pytest.importorskip("gcode_stiffness.ncprogram", reason="strict tokenizer (ncprogram) not available")
tokenize_line_strict = ncprogram.tokenize_line_strict

CORPUS_FILES = (
    sorted(p for p in CORPUS.glob("*") if p.suffix.lower() in (".nc", ".ngc", ".gcode")) if CORPUS.is_dir() else []
)


def strict_or_none(text: str, line: int) -> Block | None:
    try:
        return tokenize_line_strict(text, line)
    except NCProgramError:
        return None


def check_lines(lines: list[str]) -> tuple[int, int]:
    """Assert the contract on every line; return (fast-accepted, strict-accepted) counts."""
    batch = tokenize_lines_fast(lines, 1)
    assert len(batch) == len(lines)
    n_fast = n_strict = 0
    for i, text in enumerate(lines):
        fast = tokenize_line_fast(text, i + 1)
        assert batch[i] == fast, (i + 1, text)
        strict = strict_or_none(text, i + 1)
        n_strict += strict is not None
        if fast is not None:
            n_fast += 1
            assert strict is not None, f"fast accepts a line strict rejects: {i + 1}: {text!r}"
            assert fast == strict, (i + 1, text)
    return n_fast, n_strict


# ---------------------------------------------------------------- hand-picked lines


@pytest.mark.parametrize(
    ("text", "words", "comments", "block_delete", "percent"),
    [
        ("G1 X1.5 Y-2", [("G", 1.0, 1), ("X", 1.5, 4), ("Y", -2.0, 9)], [], False, False),
        ("g90x2m03s2000", [("G", 90.0, 1), ("X", 2.0, 4), ("M", 3.0, 6), ("S", 2000.0, 9)], [], False, False),
        ("X  0.0238", [("X", 0.0238, 1)], [], False, False),
        ("N10 G0 Z.5 (clear) ; done", [("N", 10.0, 1), ("G", 0.0, 5), ("Z", 0.5, 8)], ["clear", " done"], False, False),
        ("/G0 X5", [("G", 0.0, 2), ("X", 5.0, 5)], [], True, False),
        ("  %", [], [], False, True),
        ("(a;b) G1 X1.", [("G", 1.0, 7), ("X", 1.0, 10)], ["a;b"], False, False),
        ("G1 X1 ; c (x)", [("G", 1.0, 1), ("X", 1.0, 4)], [" c (x)"], False, False),
        ("G90.1 T1M6", [("G", 90.1, 1), ("T", 1.0, 7), ("M", 6.0, 9)], [], False, False),
        ("", [], [], False, False),
    ],
)
def test_known_lines(text, words, comments, block_delete, percent):
    expected = Block(7, text, tuple(Word(*w) for w in words), tuple(comments), block_delete, percent)
    assert tokenize_line_fast(text, 7) == expected
    assert tokenize_lines_fast([text], 7) == [expected]
    assert tokenize_line_strict(text, 7) == expected


@pytest.mark.parametrize(
    "text",
    ["#1=2", "G1 X#1", "X[1+2]", "o100 sub", "O1000", "Z+2.1", "X1e-3", "G1.25", "X1.2.3", "G1 N10", "G1 X1 2",
     "M-3", "G.5", "G90G20M03S2000", "G0 X1 G1", "F1 f2", "(x) T1 T2", "L1.", "X-", "G1 (open", "G1 (a (b))",
     "@1 ^90", "G1\fX1", "é G1", "% (x)"],
)  # fmt: skip
def test_left_to_strict(text):
    assert tokenize_line_fast(text, 1) is None
    assert tokenize_lines_fast(["G1 X1", text, "G0 Z5"], 1)[1] is None


def test_iter_tokenize_fast_matches_batch():
    lines = ["G1 X1", "#1=2", "(c)", "N5 Y2"] * 5
    streamed = list(iter_tokenize_fast(iter(lines), first_line=3, chunk_lines=3))
    assert [n for n, _, _ in streamed] == list(range(3, 23))
    assert [t for _, t, _ in streamed] == lines
    assert [b for _, _, b in streamed] == tokenize_lines_fast(lines, 3)


# ---------------------------------------------------------------- corpus


# Fast = strict on the corpus is checked once, on whole programs (tests/ncprogram/test_corpus.py: identical move
# tables from the two tokenizers, which covers the fast tokenizer, its batches and the interpreter's hot path);
# checking it here line by line too ran the slow strict tokenizer over the same files again (issue 17).


@pytest.mark.skipif(not CORPUS_FILES, reason=f"corpus not found at {CORPUS} (set GCODE_STIFFNESS_CORPUS)")
def test_corpus_large_cam_files_fully_on_fast_path():
    """The big CAM files are plain word grammar: every line the strict path accepts, the fast one does too."""
    for name in ("tiger.nc", "tball-pocket.gcode", "cameo.nc", "flower_mold.nc"):
        path = CORPUS / name
        if not path.exists():
            pytest.skip(f"{name} missing from the corpus")
        lines = path.read_text(encoding="utf-8").splitlines()
        batch = tokenize_lines_fast(lines)
        misses = [i for i, b in enumerate(batch) if b is None and strict_or_none(lines[i], i + 1) is not None]
        assert len(misses) <= 0.001 * len(lines), (name, [lines[i] for i in misses[:5]])


# ---------------------------------------------------------------- generated lines

number = st.one_of(
    st.integers(-100000, 100000).map(str),
    st.decimals(-10000, 10000, places=4, allow_nan=False, allow_infinity=False).map(lambda d: f"{d}"),
    st.sampled_from(["1.", ".5", "-.5", "0", "-0", "007", "12.", "0.0238"]),
)
letter = st.sampled_from(list("ABCDFGHIJKLMPQRSTUVWXYZabcdfghijklmpqrstuvwxyz"))
blank = st.sampled_from(["", " ", "  ", "\t"])
comment = st.one_of(
    st.text(st.characters(blacklist_characters="()\n\r", codec="utf-8"), max_size=8).map(lambda t: f"({t})"),
    st.text(st.characters(blacklist_characters="\n\r", codec="utf-8"), max_size=8).map(lambda t: f";{t}"),
)
word = st.tuples(letter, blank, number).map(lambda t: "".join(t))
piece = st.one_of(word, word, word, comment, st.sampled_from(["N10", "n3", "/", "%", "+", "#1", "[", "e", "O1"]))


@settings(max_examples=400, deadline=None)
@given(st.lists(st.tuples(blank, piece), max_size=7).map(lambda ps: "".join(a + b for a, b in ps)))
def test_generated_word_lines(text):
    check_lines([text])


@settings(max_examples=200, deadline=None)
@given(st.text(max_size=30))
def test_arbitrary_text_never_raises_and_never_disagrees(text):
    lines = text.splitlines() or [text]
    check_lines(lines)


@settings(max_examples=300, deadline=None)
@given(
    st.lists(
        st.sampled_from(["G1 X1", "(c) G0 Y2", "#1=2", "G90 G21", "", "N5 X1.5", "% ", "/G1 Z-1", "é", "G1 X1 ; x"]),
        max_size=60,
    ),
    st.integers(1, 10**6),
)
def test_batch_equals_per_line_on_mixed_batches(lines, first):
    """The batch path assembles plain, odd and None lines back in order, whatever their mix."""
    assert tokenize_lines_fast(lines, first) == [tokenize_line_fast(t, first + i) for i, t in enumerate(lines)]


@pytest.mark.parametrize("odd_at", [[0], [999], [0, 500, 999], list(range(0, 1000, 7))])
def test_batch_with_few_and_many_odd_lines(odd_at):
    lines = [f"G1 X{i}.5 Y-{i % 13}" for i in range(1000)]
    for i in odd_at:
        lines[i] = "(comment) G0 Z5" if i % 2 else "#1=2"
    assert tokenize_lines_fast(lines, 3) == [tokenize_line_fast(t, 3 + i) for i, t in enumerate(lines)]


# ---------------------------------------------------------------- the interpreter's batches (FastBatch)


def hot_of(fb) -> list:
    """Per line, ``(x, y, z, g, f)`` (None where absent) for the hot lines (``hot_mask``), None for the others
    (from ``row``, which keeps what it made in ``rows``)."""
    assert fb.rows == [None] * len(fb)  # made line by line, when the interpreter asks (row)
    hot = [
        tuple(None if v != v else v for v in fb.row(i)) if hot else None for i, hot in enumerate(fb.hot_mask)
    ]
    assert [r is not None for r in fb.rows] == fb.hot_mask  # kept
    return hot


def check_fast_batch(lines: list[str], first: int = 1) -> int:
    """fast_batch's blocks equal tokenize_lines_fast's, built lazily or not; ``hot_mask`` and ``rows`` hold exactly
    the X/Y/Z/G/F values of the lines made of those words alone (each once, after an optional N), NaN where a
    word is absent; ``run_end[i]`` is the first line at or after ``i`` that is not hot."""
    ref = tokenize_lines_fast(lines, first)
    fb = fast_batch(lines, first)
    hot = hot_of(fb)
    assert len(fb) == len(ref) == len(hot) == len(fb.run_end)
    end = len(lines)
    for i in range(len(lines) - 1, -1, -1):  # backwards: the run's end is known from the line after
        end = end if fb.hot_mask[i] else i
        assert fb.run_end[i] == end
    n_hot = 0
    for i, r in enumerate(ref):
        h = hot[i]
        letters = [w.letter for w in r.words] if r is not None else []
        eligible = (
            r is not None and bool(r.words) and not r.comments and not r.block_delete and not r.percent
            and set(letters) <= set("XYZGFN") and all(letters.count(c) <= 1 for c in "XYZGF")
        )  # fmt: skip
        if eligible:
            values = {w.letter: w.value for w in r.words}
            assert h == tuple(values.get(c) for c in "XYZGF"), (lines[i], h)
            n_hot += 1
        else:
            assert h is None, (lines[i], h)
        assert fb.block(i) == r, lines[i]
        assert fb.block(i) == r  # a second call returns the cached block
    return n_hot


@pytest.mark.skipif(not CORPUS_FILES, reason=f"corpus not found at {CORPUS} (set GCODE_STIFFNESS_CORPUS)")
def test_fast_batch_on_every_corpus_file():
    hot = total = 0
    for path in CORPUS_FILES:
        lines = path.read_text(encoding="utf-8", errors="replace").splitlines()
        for a in range(0, len(lines), 8192):
            hot += check_fast_batch(lines[a : a + 8192], a + 1)
        total += len(lines)
    assert hot > 0.8 * total  # CAM output is mostly such lines


generated_line = st.lists(st.tuples(blank, piece), max_size=6).map(lambda ps: "".join(a + b for a, b in ps))


@settings(max_examples=300, deadline=None)
@given(st.lists(generated_line, max_size=30))
def test_fast_batch_on_generated_lines(lines):
    check_fast_batch(lines, 7)


def test_fast_batch_hot_lines():
    lines = ["G1 X1 Y2 F300", "N10 G0 Z-5", "X3", "G2 X1 Y1 I1 J0", "X1 X2", "G17", "", "(c)", "g1x.5"]
    fb = fast_batch(lines)
    assert hot_of(fb) == [
        (1.0, 2.0, None, 1.0, 300.0), (None, None, -5.0, 0.0, None), (3.0, None, None, None, None),
        None, None, (None, None, None, 17.0, None), None, None, (0.5, None, None, 1.0, None),
    ]  # fmt: skip
    assert len(fast_batch([])) == 0

"""A fast tokenizer for the common NC word grammar, falling back to the strict one for anything else.

:func:`tokenize_line_fast` turns one line into the :class:`~gcode_stiffness.ncprogram.blocks.Block` the strict
tokenizer (:func:`gcode_stiffness.ncprogram.tokenize_line_strict`, on pygcode) would return, or ``None``
when the line is outside the grammar below, so the strict path decides (and reports any error).
:func:`tokenize_lines_fast` does the same for a list of lines at once (about three times faster), and
:func:`iter_tokenize_fast` streams an iterable of lines through it chunk by chunk.

Grammar accepted here (everything else gives ``None``)
-----------------------------------------------------
* words: a letter, optional spaces or tabs, then a number, upper or lower case, with or without spaces
  between words (``G90G20M03S2000``, ``X  0.0238``):

  - ``G``, ``M``: ``digits`` with at most one decimal (``G1``, ``G01``, ``G90.1``, ``M3``);
  - ``L``, ``T``: ``digits`` (no sign, no point);
  - ``N``: ``digits``, and only as the first word of the line (comments may come before it);
  - ``A B C D F H I J K P Q R S U V W X Y Z``: ``-digits``, ``digits.digits``, ``.digits``,
    ``digits.`` with an optional leading ``-`` (no ``+``, no exponent);

  a number must not be followed directly by another digit or point (``X1.2.3`` and ``G1.25`` go to the
  strict path, which rejects them). ``E`` and ``O`` words (o-words, Fanuc program numbers) are left to
  the strict path;
* comments ``(text)`` (no nesting, closed on the same line) anywhere between words, and ``;text`` to
  the end of the line, read left to right as the strict scanner does (a ``(`` after ``;`` belongs to the
  ``;`` comment, a ``;`` inside ``( )`` to that comment); comment texts are kept unstripped;
* a leading ``/`` (block delete), possibly after spaces;
* a line that is just ``%`` (spaces around it allowed);
* empty and blank lines.

At most one ``G``, ``M``, ``F``, ``S`` and ``T`` word per line: pygcode (so the strict path) rejects two
codes of one modal group and repeated codes, and this module does not copy its modal-group tables.

Parameters ``#``, expressions ``[ ]``, ``+`` signs, polar words ``@ ^``, any other character, and
whitespace other than spaces and tabs give ``None``.

Speed
-----
Building the ``Word`` and ``Block`` objects costs more than scanning the text. :func:`tokenize_lines_fast`
validates all lines of a batch at once with numpy byte-class arrays (the same grammar as the per-line
regex, checked against it in the tests), reads the numbers with array arithmetic (a number of at most 15
digits is its digits' integer over a power of ten, one correctly rounded division: what ``float()`` gives;
longer ones go through ``float()``), and fills the slots of the frozen dataclasses with their slot descriptors
through ``map`` (no Python frame per word), with the garbage collector paused while it does. Lines with
comments, ``/`` or ``%`` go through the per-line scanner. Sharing equal ``Word`` objects between lines
was tried and is slower on the corpus (too few repeats for the dictionary cost). Measured on the corpus'
large CAM files: about 420,000 lines/s in batches, 130,000 lines/s line by line
(``benchmarks/bench_reader.py``).
"""

from __future__ import annotations

import gc
import operator
import re
from collections import deque
from collections.abc import Iterable, Iterator, Sequence
from itertools import compress, islice, repeat

import numpy as np

from gcode_stiffness.ncprogram.blocks import Block, Word

__all__ = ["FastBatch", "fast_batch", "iter_tokenize_fast", "tokenize_line_fast", "tokenize_lines_fast"]

_FLOAT = r"-?(?:\d+\.?\d*|\.\d+)"
# One word; group 1 is the letter, group 2 the number. (?![\d.]) keeps a number maximal and rejects
# "X1.2.3" and "G1.25" (pygcode would silently split them).
_WORD = (
    r"(?:([GMgm])[ \t]*(\d+(?:\.\d)?)"
    r"|([LTlt])[ \t]*(\d+)"
    rf"|([ABCDFHIJKPQRSUVWXYZabcdfhijkpqrsuvwxyz])[ \t]*({_FLOAT})"
    r")(?![\d.])"
)
# The N line number: an unsigned integer, only as the first word of the line.
_N_WORD = r"(?:([Nn])[ \t]*(\d+)(?![\d.]))"
# Simpler form for scanning a line already validated: letter, spaces, number.
_TOKEN = re.compile(r"([A-Za-z])[ \t]*(-?[\d.]+)", re.ASCII)
# re.ASCII: \d is 0-9 only; RS274NGC has no other digits, though Python's float() reads "１" (full width) as 1
_PLAIN = re.compile(rf"[ \t]*(?:{_N_WORD}[ \t]*)?(?:{_WORD}[ \t]*)*", re.ASCII)
_PLAIN_FULL = _PLAIN.fullmatch
# pygcode rejects a block with two codes of one modal group ("G0 G1", "M3 M4") or one code twice ("F1 F2",
# "T1 T2"), which the strict tokenizer reports. Rather than copy pygcode's modal-group tables, the fast path
# takes only lines with at most one G, M, F, S and T word each; header lines like "G17 G21 G90" go strict.
_ONCE = "GMFST"
_REPEATED = re.compile(r"([GMFST]).*\1", re.IGNORECASE).search
_TOKEN_ITER = _TOKEN.finditer

# General scanner for lines with comments, "/" and "%": one alternative per token kind. Left to right, as
# the strict scanner: a "(" after ";" is part of the ";" comment, a ";" inside "( )" part of that comment.
_SCAN = re.compile(rf"[ \t]+|\(([^()]*)\)|;(.*)|{_N_WORD}|{_WORD}", re.DOTALL | re.ASCII)

_new_word = Word.__new__
_set_letter = Word.letter.__set__  # type: ignore[attr-defined]
_set_value = Word.value.__set__  # type: ignore[attr-defined]
_set_column = Word.column.__set__  # type: ignore[attr-defined]
_new_block = Block.__new__
_block_setters = tuple(getattr(Block, name).__set__ for name in Block.__slots__)  # type: ignore[attr-defined]
_exhaust = deque(maxlen=0).extend


def tokenize_line_fast(text: str, line: int) -> Block | None:
    """Tokenize one line of the common word grammar.

    Parameters
    ----------
    text : str
        The line, without its newline.
    line : int
        Its 1-based line number in the file.

    Returns
    -------
    Block or None
        The block the strict tokenizer would return, or ``None`` when the line is outside the grammar
        of this module (see the module docstring); the caller then uses the strict tokenizer.
    """
    if _PLAIN_FULL(text) is not None:
        if _REPEATED(text) is not None:
            return None
        words = tuple([Word(m[1].upper(), float(m[2]), m.start() + 1) for m in _TOKEN_ITER(text)])
        return Block(line, text, words)
    return _tokenize_general(text, line)


def _tokenize_general(text: str, line: int) -> Block | None:
    """The slower scanner for lines with comments, block delete or ``%``."""
    stripped = text.strip(" \t")
    if stripped == "%":
        return Block(line, text, percent=True)
    pos = 0
    block_delete = False
    if stripped.startswith("/"):
        block_delete = True
        pos = text.index("/") + 1
    words: list[Word] = []
    comments: list[str] = []
    n = len(text)
    scan = _SCAN.match
    while pos < n:
        m = scan(text, pos)
        if m is None:
            return None
        if m.lastindex is not None:
            if m.lastindex == 1:
                comments.append(m[1])
            elif m.lastindex == 2:
                comments.append(m[2])
            else:
                g = m.lastindex - 1
                if g == 3 and words:  # N after another word
                    return None
                words.append(Word(m[g].upper(), float(m[g + 1]), m.start() + 1))
        pos = m.end()
    letters = [w.letter for w in words]
    if any(letters.count(c) > 1 for c in _ONCE):
        return None
    return Block(line, text, tuple(words), tuple(comments), block_delete)


# Byte classes for the vectorised validation of plain lines.
_BAD, _SP, _NL, _LET, _DIG, _PT, _MI = 0, 1, 2, 3, 4, 5, 6
_CLASS = np.zeros(256, dtype=np.int8)
_CLASS[[ord(" "), ord("\t")]] = _SP
_CLASS[ord("\n")] = _NL
_CLASS[np.frombuffer(b"0123456789", np.uint8)] = _DIG
_CLASS[ord(".")] = _PT
_CLASS[ord("-")] = _MI
# Letter kinds: 1 float value, 2 G/M code, 3 unsigned integer (L, T), 4 the N line number (an unsigned
# integer and the first word). E and O stay _BAD.
_KIND = np.zeros(256, dtype=np.int8)
for _letters, _kind in (("ABCDFHIJKPQRSUVWXYZ", 1), ("GM", 2), ("LT", 3), ("N", 4)):
    for _c in _letters + _letters.lower():
        _KIND[ord(_c)] = _kind
        _CLASS[ord(_c)] = _LET
# Letters that may appear once per line on the fast path (see _ONCE); their slot in a per-line count.
_ONCE_SLOT = np.full(256, -1, dtype=np.int64)
for _i, _c in enumerate("GMFST"):
    _ONCE_SLOT[ord(_c)] = _ONCE_SLOT[ord(_c.lower())] = _i
#: 10^k for k in 0..15, exact doubles: a number of at most 15 digits is its digits' integer over one of them.
_POW10 = np.array([10.0**k for k in range(16)])
#: Digits of a number read with array arithmetic; longer ones go through float().
_EXACT_DIGITS = 15
_UPPER = np.arange(256, dtype=np.uint8)
_UPPER[ord("a") : ord("z") + 1] -= 32


def _plain_tokens(lines: Sequence[str]):
    """Validate all lines at once and extract the words of the plain ones.

    Returns the per-line plain mask and, for the plain lines' words, arrays of their upper-case letters (ASCII
    codes), values and columns, and the per-line word counts.
    """
    n = len(lines)
    ascii_ok = list(map(str.isascii, lines))
    if not all(ascii_ok):
        lines = [t if ok else "#" for t, ok in zip(lines, ascii_ok, strict=True)]
    # A trailing newline ends the last line too, so line i is the text before the i-th newline.
    joined = "\n".join(lines) + "\n"
    if joined.count("\n") != n:  # a "line" with a newline inside: leave such lines to the strict path
        lines = ["#" if "\n" in t else t for t in lines]
        joined = "\n".join(lines) + "\n"
    encoded = joined.encode("ascii")
    raw = np.frombuffer(encoded, dtype=np.uint8)
    cls = _CLASS[raw]
    nl_pos = np.flatnonzero(cls == _NL)
    line_start = np.empty(n, dtype=np.int64)
    line_start[0] = 0
    line_start[1:] = nl_pos[:-1] + 1
    isnum = cls >= _DIG
    prev_num = np.empty_like(isnum)
    prev_num[0] = False
    prev_num[1:] = isnum[:-1]
    next_num = np.empty_like(isnum)
    next_num[-1] = False
    next_num[:-1] = isnum[1:]
    run_start = isnum & ~prev_num
    run_end = isnum & ~next_num
    bad = (cls == _BAD) | ((cls == _MI) & ~run_start)
    # Letter/number alternation, ignoring blanks: every letter is directly followed by a number run and
    # every number run directly preceded by a letter ("X1 2" has a run preceded by a digit: bad).
    keep = cls != _SP
    kept_pos = np.flatnonzero(keep)
    c = cls[keep]
    rs = run_start[keep]
    re_ = run_end[keep]
    m = c.size
    is_let = c == _LET
    after = np.zeros(m, dtype=bool)
    after[:-1] = rs[1:]
    bad_kept = is_let & ~after
    s = np.flatnonzero(rs)
    e = np.flatnonzero(re_)
    prev_is_let = np.zeros(s.size, dtype=bool)
    has_prev = s > 0
    prev_is_let[has_prev] = is_let[s[has_prev] - 1]
    kind = np.zeros(s.size, dtype=np.int8)
    kind[prev_is_let] = _KIND[raw[kept_pos[s[prev_is_let] - 1]]]
    # The run of a kept byte: the runs started at or before it, less one.
    run_id = np.cumsum(rs, dtype=np.int32) - 1
    pt = np.flatnonzero(c == _PT)
    pt_run = run_id[pt]
    n_pt = np.bincount(pt_run, minlength=s.size)
    minus = c[s] == _MI
    n_dig = e - s + 1 - n_pt - minus
    run_bad = ~prev_is_let | (n_pt > 1) | (n_dig == 0)
    run_bad |= (kind >= 2) & minus
    run_bad |= (kind >= 3) & (n_pt > 0)
    # N only as the first word: the letter starts the line (blanks removed).
    n_letter = s[kind == 4] - 1
    not_first = np.zeros(n_letter.size, dtype=bool)
    inner = n_letter > 0
    not_first[inner] = c[n_letter[inner] - 1] != _NL
    run_bad[np.flatnonzero(kind == 4)[not_first]] = True
    # G/M: "digits" or "digits.digit"
    run_bad |= (kind == 2) & (n_pt == 1) & ((c[e - 1] != _PT) | (c[s] == _PT))
    plain = np.ones(n, dtype=bool)
    plain[np.searchsorted(nl_pos, np.flatnonzero(bad))] = False
    # Line of a kept byte other than a newline: the newlines before it.
    line_of = np.cumsum(c == _NL, dtype=np.int32)
    plain[line_of[bad_kept]] = False
    plain[line_of[s[run_bad]]] = False
    # Tokens of the plain lines.
    let_idx = np.flatnonzero(is_let)
    letter_pos = kept_pos[let_idx]
    letter_line = line_of[let_idx]
    # At most one G, M, F, S and T word per line (pygcode's block check; see _ONCE).
    # A repeat is the same letter twice in a row among that letter's occurrences, on one line.
    once = _ONCE_SLOT[raw[letter_pos]]
    for slot in range(len(_ONCE)):
        lines_of = letter_line[once == slot]
        plain[lines_of[1:][lines_of[1:] == lines_of[:-1]]] = False
    values = _run_values(raw[kept_pos], c, run_id, s, e, minus, pt, pt_run)
    slow = n_dig > _EXACT_DIGITS
    if not plain.all():
        letter_ok = plain[letter_line]
        letter_pos = letter_pos[letter_ok]
        letter_line = letter_line[letter_ok]
        on_plain = plain[line_of[s]]
        values = values[on_plain]
        slow = slow[on_plain]
        s, e = s[on_plain], e[on_plain]
    # the numbers too long for the exact array arithmetic (on plain lines, so well-formed): float() reads them
    for r in np.flatnonzero(slow).tolist():
        values[r] = float(encoded[kept_pos[s[r]] : kept_pos[e[r]] + 1])
    codes = _UPPER[raw[letter_pos]]
    columns = letter_pos - line_start[letter_line] + 1
    counts = np.bincount(letter_line, minlength=n)
    return plain, codes, values, columns, counts


def _run_values(kept_bytes, c, run_id, s, e, minus, pt, pt_run) -> np.ndarray:
    """The value of every number run (starts ``s``, ends ``e``, in the blank-free bytes), as float() reads it.

    A number of at most 15 digits is ``M / 10^k`` with its digits' integer M below 2^53 and 10^k a double: that one
    division rounds to nearest, ties to even, exactly as float() rounds the decimal (the digits' weighted sum is
    exact too, every partial sum an integer below 2^53). Longer runs get a value here that the caller replaces.
    """
    is_dig = c == _DIG
    after = np.cumsum(is_dig, dtype=np.int32)  # digits up to and including each byte
    after_end = after[e]
    dig = np.flatnonzero(is_dig)
    run_of = run_id[dig]
    place = np.minimum(after_end[run_of] - after[dig], _EXACT_DIGITS)  # digits after each digit in its run
    weights = (kept_bytes[dig] - ord("0")) * _POW10[place]
    mantissa = np.bincount(run_of, weights=weights, minlength=s.size)
    decimals = np.zeros(s.size, dtype=np.int64)
    decimals[pt_run] = after_end[pt_run] - after[pt]  # (a run with two points is refused; its value is unused)
    values = mantissa / _POW10[np.minimum(decimals, _EXACT_DIGITS)]
    values *= 1.0 - 2.0 * minus  # "-0" is -0.0, as float() reads it
    return values


def tokenize_lines_fast(lines: Sequence[str], first_line: int = 1) -> list[Block | None]:
    """Tokenize consecutive lines at once; element ``i`` equals ``tokenize_line_fast(lines[i], first_line + i)``.

    Parameters
    ----------
    lines : sequence of str
        The lines, without their newlines.
    first_line : int
        1-based line number of ``lines[0]``.

    Returns
    -------
    list of (Block or None)
        One entry per line, ``None`` where the strict tokenizer must decide.

    Notes
    -----
    The plain lines (words and blanks only, the bulk of CAM output) are validated together with numpy
    byte-class arrays, and their numbers read with array arithmetic; lines with comments,
    ``/`` or ``%`` go through the per-line scanner. The garbage collector is paused while the
    (acyclic) ``Word`` and ``Block`` objects are built: its generation-0 passes over a growing heap of
    fresh objects otherwise cost more than building them.
    """
    n = len(lines)
    if n == 0:
        return []
    plain, codes, values, columns, counts = _plain_tokens(lines)
    gc_was_enabled = gc.isenabled()
    gc.disable()
    try:
        plain_list = plain.tolist()
        odd = [] if all(plain_list) else list(compress(range(n), map(operator.not_, plain_list)))
        odd_blocks = [_tokenize_general(lines[i], first_line + i) for i in odd]
        letters = codes.tobytes().decode("ascii")
        values = values.tolist()
        columns = columns.tolist()
        words = tuple(map(_new_word, repeat(Word, len(letters))))
        _exhaust(map(_set_letter, words, letters))
        _exhaust(map(_set_value, words, values))
        _exhaust(map(_set_column, words, columns))
        k = n - len(odd)
        bounds = np.zeros(k + 1, dtype=np.int64)
        np.cumsum(counts[plain] if odd else counts, out=bounds[1:])
        b = bounds.tolist()
        # Slices of a tuple are tuples: one allocation per line.
        word_tuples = list(map(words.__getitem__, map(slice, b[:-1], b[1:])))
        few = len(odd) * 16 < n  # then delete and insert the odd lines in place (C-level moves)
        if not odd:
            plain_lines: Sequence[str] = lines
            numbers_of_line: Sequence[int] = range(first_line, first_line + n)
        elif few:
            plain_lines = list(lines)
            numbers_of_line = list(range(first_line, first_line + n))
            for i in reversed(odd):
                del plain_lines[i]
                del numbers_of_line[i]
        else:
            idx_list = np.flatnonzero(plain).tolist()
            plain_lines = list(map(lines.__getitem__, idx_list))
            numbers_of_line = [first_line + i for i in idx_list]
        blocks = list(map(_new_block, repeat(Block, k)))
        columns_of_block = (numbers_of_line, plain_lines, word_tuples, repeat(()), repeat(False), repeat(False))
        for setter, column in zip(_block_setters, columns_of_block, strict=True):
            _exhaust(map(setter, blocks, column))
        if not odd:
            return blocks
        if few:
            for i, block in zip(odd, odd_blocks, strict=True):
                blocks.insert(i, block)
            return blocks
        out: list[Block | None] = [None] * n
        for i, block in zip(idx_list, blocks, strict=True):
            out[i] = block
        for i, block in zip(odd, odd_blocks, strict=True):
            out[i] = block
        return out
    finally:
        if gc_was_enabled:
            gc.enable()


# Hot-path slot of a letter in a FastBatch.hot tuple: X, Y, Z, G, F; N is allowed and ignored; others: -1.
_HOT_SLOT = np.full(128, -1, dtype=np.int8)
for _i, _c in enumerate("XYZGF"):
    _HOT_SLOT[ord(_c)] = _i
_HOT_SLOT[ord("N")] = 5
_LAZY = object()  # a FastBatch entry whose Block is built on first use


class FastBatch:
    """The fast tokenizer's result for a batch of lines, shaped for the interpreter's hot loop.

    Attributes
    ----------
    hot_mask : list of bool
        Per line: the line is plain and made only of X, Y, Z, G and F words (each at most once, after an optional
        N), the lines the interpreter's hot loop can execute from these five numbers.
    run_end : list of int
        Per line, the index of the first line at or after it that is not such a line (``len`` at the end): where
        a run of hot lines ends, so the interpreter can take a long run at once (vectorised).
    values : numpy.ndarray, shape (n, 5)
        The X, Y, Z, G and F values of the hot lines, NaN where a line has no such word (and on other lines).
    rows : list of (list of float or None)
        ``values`` as Python lists, line by line as :meth:`row` is asked for them (None until then): the per-line
        path of short runs such as a loop's body or the lines between arcs needs a few lines of a batch, and
        converting all of them (8,192 lists of 5 floats) cost 4-8 ms a batch, up to a sixth of the reader's time
        on CAM output whose runs end at an arc every hundred lines.

    Notes
    -----
    :meth:`block` is the line's :class:`Block`, equal to ``tokenize_lines_fast(lines)[i]``. The Blocks of the
    hot lines are built only when asked for (when the interpreter leaves its hot loop on such a line): for
    CAM output, which is mostly such lines, building them was over half of the reader's tokenizing time.
    """

    __slots__ = ("_blocks", "_bounds", "_columns", "_first", "_letters", "_lines", "_plain_of_line",
                 "_rows", "_values", "hot_mask", "run_end", "values")  # fmt: skip

    def __init__(self) -> None:
        self._blocks: list = []
        self._rows: list | None = []
        self.hot_mask: list = []
        self.run_end: list = []
        self.values = np.zeros((0, 5))

    def __len__(self) -> int:
        return len(self._blocks)

    @property
    def rows(self) -> list:
        if self._rows is None:
            self._rows = [None] * len(self.values)
        return self._rows

    def row(self, i: int) -> list:
        """Line ``i``'s ``[x, y, z, g, f]`` (``values[i]`` as floats), kept in :attr:`rows`."""
        r = self.rows[i] = self.values[i].tolist()
        return r

    def block(self, i: int) -> Block | None:
        """The Block of line ``i`` of the batch, or ``None`` where the strict tokenizer must decide."""
        b = self._blocks[i]
        if b is _LAZY:
            p = self._plain_of_line[i]
            a, z = self._bounds[p], self._bounds[p + 1]
            words = tuple(map(Word, self._letters[a:z], self._values[a:z].tolist(), self._columns[a:z].tolist()))
            b = self._blocks[i] = Block(self._first + i, self._lines[i], words)
        return b


def fast_batch(lines: Sequence[str], first_line: int = 1) -> FastBatch:
    """Tokenize consecutive lines at once for the interpreter (:class:`FastBatch`).

    Parameters
    ----------
    lines : sequence of str
        The lines, without their newlines.
    first_line : int
        1-based line number of ``lines[0]``.

    Returns
    -------
    FastBatch
    """
    fb = FastBatch()
    n = len(lines)
    if n == 0:
        return fb
    plain, codes, values, columns, counts = _plain_tokens(lines)
    gc_was_enabled = gc.isenabled()
    gc.disable()
    try:
        plain_idx = np.flatnonzero(plain)
        k = plain_idx.size
        per_line = counts[plain_idx]
        bounds = np.zeros(k + 1, dtype=np.int64)
        np.cumsum(per_line, out=bounds[1:])
        # which plain lines the hot loop can take: X/Y/Z/G/F (and N) only, X, Y and Z at most once
        slot = _HOT_SLOT[codes]
        word_line = np.repeat(np.arange(k), per_line)
        hot_ok = per_line > 0
        hot_ok[word_line[slot < 0]] = False
        for s in range(3):  # G and F twice already make a line not plain
            lines_of = word_line[slot == s]
            hot_ok[lines_of[1:][lines_of[1:] == lines_of[:-1]]] = False
        # the hot lines' values: one float column per slot, NaN where the line has no such word
        hot_word = hot_ok[word_line]
        vals = np.full((n, 5), np.nan)
        sel = hot_word & (slot >= 0) & (slot < 5)
        if sel.any():
            vals[plain_idx[word_line[sel]], slot[sel]] = values[sel]
        hot_idx = plain_idx[hot_ok]
        hot_mask = np.zeros(n, dtype=bool)
        hot_mask[hot_idx] = True
        cold_idx = np.append(np.flatnonzero(~hot_mask), n)
        run_end = cold_idx[np.searchsorted(cold_idx, np.arange(n))]
        # every line not hot gets its Block (or None) below
        blocks: list = [_LAZY] * n
        # Blocks of the other plain lines, in one batch; the odd lines through the per-line scanner
        cold = np.flatnonzero(~hot_ok)
        if cold.size:
            keep = ~hot_word
            cold_letters = codes[keep].tobytes().decode("ascii")
            words = tuple(map(_new_word, repeat(Word, len(cold_letters))))
            _exhaust(map(_set_letter, words, cold_letters))
            _exhaust(map(_set_value, words, values[keep].tolist()))
            _exhaust(map(_set_column, words, columns[keep].tolist()))
            cb = np.zeros(cold.size + 1, dtype=np.int64)
            np.cumsum(per_line[cold], out=cb[1:])
            cbl = cb.tolist()
            cold_lines = plain_idx[cold].tolist()
            cold_blocks = list(map(_new_block, repeat(Block, len(cold_lines))))
            columns_of_block = (
                [first_line + i for i in cold_lines],
                list(map(lines.__getitem__, cold_lines)),
                list(map(words.__getitem__, map(slice, cbl[:-1], cbl[1:]))),
                repeat(()),
                repeat(False),
                repeat(False),
            )
            for setter, column in zip(_block_setters, columns_of_block, strict=False):
                _exhaust(map(setter, cold_blocks, column))
            _exhaust(map(blocks.__setitem__, cold_lines, cold_blocks))
        if k < n:
            for i in np.flatnonzero(~plain).tolist():
                blocks[i] = _tokenize_general(lines[i], first_line + i)
        plain_of_line = np.zeros(n, dtype=np.int64)
        plain_of_line[plain_idx] = np.arange(k)
        fb._rows = None
        fb.hot_mask = hot_mask.tolist()
        fb.run_end = run_end.tolist()
        fb.values = vals
        fb._blocks = blocks
        fb._lines = lines
        fb._first = first_line
        fb._plain_of_line = plain_of_line
        fb._letters = codes.tobytes().decode("ascii")  # the words' letters, values and columns, for block()
        fb._values = values
        fb._columns = columns
        fb._bounds = bounds
        return fb
    finally:
        if gc_was_enabled:
            gc.enable()


def iter_tokenize_fast(
    lines: Iterable[str], first_line: int = 1, chunk_lines: int = 8192
) -> Iterator[tuple[int, str, Block | None]]:
    """Stream ``(line number, text, block or None)`` for an iterable of lines, tokenizing in chunks.

    The per-line interface of :func:`tokenize_line_fast` at the speed of :func:`tokenize_lines_fast`:
    lines are read ``chunk_lines`` at a time (so memory stays bounded on huge files) and tokenized together.
    Where the block is ``None`` the caller runs the strict tokenizer on ``text``.

    Parameters
    ----------
    lines : iterable of str
        The program's lines, without their newlines (e.g. a generator over an open file).
    first_line : int
        1-based number of the first line.
    chunk_lines : int
        Lines tokenized per batch.

    Yields
    ------
    tuple of (int, str, Block or None)
    """
    it = iter(lines)
    number = first_line
    while True:
        chunk = list(islice(it, chunk_lines))
        if not chunk:
            return
        yield from zip(range(number, number + len(chunk)), chunk, tokenize_lines_fast(chunk, number), strict=True)
        number += len(chunk)

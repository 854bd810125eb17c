"""The NC interpreter: blocks → machine state → :class:`~gcode_stiffness.ncprogram.moves.MoveTable` rows.

Use it through :func:`gcode_stiffness.ncprogram.read_program` / :func:`~gcode_stiffness.ncprogram.iter_move_chunks`
(:mod:`.reader` imports this module, never the other way round); the supported language, the choices and the
error messages are documented in :mod:`gcode_stiffness.ncprogram`.

State is kept as the **machine-frame pose of the controlled point** ``m`` (x, y, z [mm], a, b, c [rad]) and the
**program position** ``p`` (current work system, G92 and tool length removed), related by
``m = p + wcs[current] + g92 + L·R(abc)·[0, 0, 1]`` (xyz) and ``m = p + wcs + g92`` (abc), where ``abc`` for the
tool axis is the placement-frame orientation ``m_abc − G54₀_abc``. Rows are written in the placement frame
(``m − G54₀``, G54₀ being the G54 value given to the reader) or, for G53/G28/G30 moves, in the machine frame.

Rows are appended to one flat ``array('d')`` (28 numbers per row) and converted to the table's columns per chunk,
so the per-block cost is a few float operations and one ``extend``.

The class is split by concern into mixins: :mod:`.parameters` (``#`` parameters, expressions), :mod:`.control`
(o-words, loops, subprograms), :mod:`.motion` (pose bookkeeping, straight moves, arcs), :mod:`.cycles` (canned
cycles); the tables are in :mod:`.modal`. This module keeps the run loop (with its inlined hot path), block
execution and the row buffer.
"""

from __future__ import annotations

import itertools
import math
from array import array
from dataclasses import replace

import numpy as np

from gcode_stiffness.errors import NCProgramError
from gcode_stiffness.ncprogram.blocks import Block, Word
from gcode_stiffness.ncprogram.compensation import CompensationMixin
from gcode_stiffness.ncprogram.compiled import CompiledMixin
from gcode_stiffness.ncprogram.control import ControlMixin
from gcode_stiffness.ncprogram.curves import CurvesMixin
from gcode_stiffness.ncprogram.cycles import CyclesMixin
from gcode_stiffness.ncprogram.expressions import ExprError
from gcode_stiffness.ncprogram.modal import (
    _HOT_LETTERS,
    _MAYBE_OWORD,
    _NO_BATCH,
    AXES,
    BATCH_LINES,
    CYCLES,
    DEG,
    G_GROUP,
    M_GROUP,
    M_TEXT,
    MAX_CALL_DEPTH,
    NAN,
    ROW,
    SAVED_STATE,
    SCALAR_STREAK,
    STREAK_ROWS,
    UNSUPPORTED_G,
    VECTOR_RUN,
    _End,
    _Frame,
    _gname,
)
from gcode_stiffness.ncprogram.motion import MotionMixin
from gcode_stiffness.ncprogram.moves import DWELL, RAPID, Message, MoveTable
from gcode_stiffness.ncprogram.parameters import ParametersMixin
from gcode_stiffness.ncprogram.rotary import ROTARY_KINDS, check_kind, to_hexapod
from gcode_stiffness.ncprogram.scan import ScanError, scan_line
from gcode_stiffness.ncprogram.side_files import WCS_NAMES, Tool
from gcode_stiffness.ncprogram.strict_tokens import block_from_scan


def _parse_ignore_codes(codes) -> tuple[frozenset, frozenset]:
    """G and M codes to skip (``"M428"``, ``"G5.3"``): (10×G numbers, M numbers)."""
    g, m = set(), set()
    for raw in codes:
        code = str(raw).strip().upper()
        if len(code) < 2 or code[0] not in "GM":
            raise ValueError(f"ignore_codes: {raw!r} is not a G or M code (e.g. 'M428')")
        try:
            num = float(code[1:])
        except ValueError:
            raise ValueError(f"ignore_codes: {raw!r} is not a G or M code (e.g. 'M428')") from None
        if code[0] == "G":
            g.add(round(num * 10))
        elif num != int(num):
            raise ValueError(f"ignore_codes: {raw!r}: M codes are integers")
        else:
            m.add(int(num))
    return frozenset(g), frozenset(m)


#: M codes that take a P word (LinuxCNC): M19 direction, M50–M53 overrides/hold, M62–M68 digital/analog I/O.
_P_MCODES = frozenset((19, 50, 51, 52, 53, 62, 63, 64, 65, 66, 67, 68))
#: M codes that take a Q word: M61 tool, M19 timeout, M66 timeout, M67/M68 value.
_Q_MCODES = frozenset((61, 19, 66, 67, 68))


class Interpreter(
    ParametersMixin, ControlMixin, MotionMixin, CyclesMixin, CurvesMixin, CompensationMixin, CompiledMixin
):
    """One run of an NC program; see :func:`gcode_stiffness.ncprogram.iter_move_chunks`."""

    def __init__(
        self,
        path,
        *,
        work_offsets,
        tools,
        rapid_mm_per_min,
        fast_tokenizer,
        max_blocks,
        block_delete,
        require_end=False,
        subroutine_path=(),
        ignore_codes=(),
        rotary="hexapod",
        ini_values=None,
        machine_units="mm",
    ):
        self.path = path
        self.require_end = bool(require_end)
        self.subroutine_path = tuple(subroutine_path)
        self.ignore_g, self.ignore_m = _parse_ignore_codes(ignore_codes)
        self.rotary = check_kind(rotary)
        self.unused_rotary = ROTARY_KINDS[rotary]  # the rotary word this kind has no use for
        self.ini_values = ini_values  # #<_ini[section]key> (LinuxCNC INI_VARS), None without an INI
        if machine_units not in ("mm", "inch"):
            raise ValueError(f"machine_units must be 'mm' or 'inch', not {machine_units!r}")
        #: mm per machine unit: LinuxCNC keeps offsets and tool data in #5161-#5413 in machine units
        self.machine_scale = 25.4 if machine_units == "inch" else 1.0
        self.segments: list[tuple[int, object]] = []  # (first line index, path) of subroutine files read in
        self.fast = fast_tokenizer
        self.max_blocks = int(max_blocks)
        self.block_delete = block_delete
        if not rapid_mm_per_min > 0:
            raise ValueError("rapid_mm_per_min must be positive")
        self.rapid = float(rapid_mm_per_min)
        offsets = dict(work_offsets or {})
        unknown = set(offsets) - set(WCS_NAMES) - {"G28", "G30", "G92"}
        if unknown:
            raise ValueError(f"unknown work_offsets keys: {sorted(unknown)}")

        def six(key):
            vals = [float(v) for v in offsets.get(key, ())]
            if len(vals) not in (0, 3, 6):
                raise ValueError(f"work_offsets[{key!r}] needs 3 or 6 values (x, y, z[, a, b, c]) [mm, deg]")
            vals += [0.0] * (6 - len(vals))
            return vals[:3] + [v * DEG for v in vals[3:]]

        self.wcs = [six(k) for k in WCS_NAMES]
        self.g540 = tuple(self.wcs[0])
        self.g28 = six("G28")
        self.g30 = six("G30")
        self.g92_saved = six("G92")
        self.g92 = [0.0] * 6
        self.g92_on = False  # #5210: G92 (or G52) applied
        self.tool_radius: dict[int, float] = {}
        self.tool_xy: dict[int, tuple[float, float]] = {}  # lateral tool offsets [mm], #5401/#5402 only
        if tools is None:
            self.tools = None
        else:
            self.tools = {}
            for k, t in tools.items():
                self.tools[int(k)] = float(t.length if isinstance(t, Tool) else t)
                if isinstance(t, Tool) and t.diameter == t.diameter:
                    self.tool_radius[int(k)] = 0.5 * float(t.diameter)
                if isinstance(t, Tool) and (t.x_offset or t.y_offset):
                    self.tool_xy[int(k)] = (float(t.x_offset), float(t.y_offset))
        # modal state
        self.units = 1.0
        self.incremental = False
        self.arc_abs = False
        self.plane = 2
        self.inverse_time = False
        self.feed_mode = 94
        self.feed = 0.0  # [mm/min]; in G95 the per-revolution feed times the spindle speed
        self.feed_rev = 0.0  # G95 feed [mm/rev]
        self.slow = False  # True: the hot path is off (inverse time, G95, XY rotation, cutter compensation)
        self.motion = 800
        self.wcs_idx = 0
        self.retract_r = True  # G99 (LinuxCNC starts in R_PLANE retract mode, interp_setup.cc)
        self.tool = 0
        self.tool_next = 0
        self.param_tool = 0  # the tool whose data #5400-#5413 show: set by M6, not by M61 (as rs274)
        self.tlen = 0.0
        self.tvec = (0.0, 0.0, 0.0)
        self.spindle = 0.0
        self.spindle_on = False
        self.spindle_cw = False  # M3 (not M4) when turning
        #: LinuxCNC's coolant and override switches, for #<_mist>, #<_flood>, #<_speed_override>, ...
        self.switches = {"mist": 0.0, "flood": 0.0, "speed_override": 1.0, "feed_override": 1.0,
                         "adaptive_feed": 0.0, "feed_hold": 1.0}  # fmt: skip
        self.s_set = False
        self.css = False  # G96
        self.wcs_rot = [0.0] * 9  # G10 L2 R per work system [deg]
        self.rotation = 0.0  # XY rotation of the current work system [deg]
        self.rpm = NAN  # spindle_rpm column: NaN until an S word, then S while M3/M4, 0 when stopped
        self.comp = 400
        self.cycle: dict[str, float] = {}
        self.cycle_il: float | None = None
        self.cur_wcs = list(self.wcs[0])  # the offset in force: #52xx writes take effect when selected again
        self.m = [self.wcs[0][k] for k in range(6)]  # program position 0 in G54
        self.p = [0.0] * 6
        self._sync_p()
        # parameters and flow
        self.numbered: dict[int, float] = {}
        self.named_global: dict[str, float] = {"_value": 0.0, "_value_returned": 0.0}
        self.named_local: dict[str, float] = {}
        self.local_numbered: dict[int, float] | None = None
        self.calls: list[_Frame] = []
        self.loops: list[list] = []
        self.subs: dict = {}
        self.oword_lines: dict = {}  # (sub context, label) -> (line index, keyword) where a control label ran first
        self.fanuc: dict = {}
        self.scan_cache: dict[int, object] = {}
        self.compiled: dict[int, object] = {}  # line index -> closure (CompiledMixin), for lines that run again
        self.executed = 0
        self.seen_content = False
        self.percent_open = False
        self.open_percent_at: int | None = None  # line index of the opening %
        self.fanuc_main = False  # inside an O<n> main program (a bare O line reached by the flow)
        self.saved_modal: dict | None = None  # M70
        self.g5_pq = None  # the last G5's P, Q [mm] (continuity of a series of G5)
        self.nurbs: dict | None = None  # an open G5.2 block
        self.comp_r = 0.0  # cutter radius in force [mm] (0: compensation not applied)
        self.comp_side = 0  # +1 G41 (tool left of the path), -1 G42
        self.comp_first = False  # the next move is the entry move
        self.comp_plane = 2  # the plane compensation was turned on in
        self.comp_q: list = []  # LinuxCNC's queue of canonical calls (CompensationMixin)
        self.comp_cur = (0.0, 0.0)  # the tool's point in plane coordinates (LinuxCNC's current_x/y in comp)
        self.comp_endpoint = (0.0, 0.0)  # interp_queue.cc's endpoint and endpoint_valid
        self.comp_endpoint_valid = False
        self.comp_emitted = (0.0, 0.0)  # plane coordinates and normal of the last emitted compensated point
        self.comp_emit_n = 0.0
        self.comp_exit = False  # the move after G40: must be straight
        self._tl_marker = None  # rows marker at the first tool length change since the last move (M6 resync)
        self._tl_undo = [0.0, 0.0, 0.0]  # how far those changes moved the program position back [mm]
        self.ended = False
        self.buf = array("d")
        self.comments: list = []
        self.messages: list = []
        # The texts of the lines read, from line index ``_lines_base`` on (``lines[i - _lines_base]``). While the
        # program's lines are ``_flow_linear`` (no line read so far may be an o-word line, no M98 ran, no subroutine
        # file was read) nothing can jump back, so the run loop releases what lies more than one batch behind the
        # line it reads next (:meth:`_release`): a plain CAM program holds at most three batches of texts. The
        # first line read that may be an o-word line (:data:`_MAYBE_OWORD`, a superset of ``_OWORD_RE``), an M98
        # or a subroutine file ends that for good: from then on every line is kept, as loops, sub bodies, Fanuc
        # programs, call returns and their error messages may index back into them. The lines released before
        # hold no o-word line, so a search from line 0 (a call of a sub not defined yet, M98's O<n>) starts at
        # ``_lines_base`` and finds what it found before; they hold no ``%`` after the opening one either (in a
        # linear run that ends the program), so such a search fails no earlier.
        self.lines: list[str] = []
        self._lines_base = 0
        self._flow_linear = True
        self.fast_batch = None
        if fast_tokenizer is not None:
            try:
                from gcode_stiffness.ncprogram.fast_tokens import fast_batch

                self.fast_batch = fast_batch
            except ImportError:  # pragma: no cover - the per-line tokenizer is enough
                self.fast_batch = None
        self._blk = _NO_BATCH  # the fast tokenizer's FastBatch of the lines read last
        self._blk_base = 0
        self._sbuf = array("d")
        self._ss: tuple = ()
        self._src = iter(())
        self._eof = False
        self._line = 0
        self._text = ""
        self._warned: set = set()

    # ------------------------------------------------------------------ errors, lines
    def _seq_line(self) -> int:
        """The current line number within its file (a subroutine file counts from its own first line)."""
        if self.segments and self._line > self.segments[0][0]:
            for start, _ in reversed(self.segments):
                if self._line > start:
                    return self._line - start
        return self._line

    def err(self, column: int, reason: str) -> NCProgramError:
        if self.segments and self._line > self.segments[0][0]:
            for start, seg_path in reversed(self.segments):
                if self._line > start:
                    return NCProgramError(seg_path, self._line - start, column, self._text, reason)
        return NCProgramError(self.path, self._line, column, self._text, reason)

    def _text_at(self, i: int) -> str:
        """The text of line index ``i`` (a line read and not released: see ``_lines_base``)."""
        k = i - self._lines_base
        if k < 0:  # pragma: no cover - released lines are those no jump, call or message can reach
            raise RuntimeError(f"line {i + 1} was released")
        return self.lines[k]

    def _line_count(self) -> int:
        """How many lines have been read (the released ones included)."""
        return self._lines_base + len(self.lines)

    def _release(self, keep_from: int) -> None:
        """Drop the texts of the lines before index ``keep_from`` (only while ``_flow_linear``: nothing jumps back)."""
        del self.lines[: keep_from - self._lines_base]
        self._lines_base = keep_from

    def _read_all(self) -> None:
        """Read the rest of the program (before subroutine files are appended after its last line)."""
        self._get(1 << 62)

    def _load_sub_file(self, stem: str):
        """Append the file ``stem`` (.ngc, .nc) found on ``subroutine_path`` after the program; its first index."""
        import os

        for folder in self.subroutine_path:
            for name in (stem, stem.lower(), stem.upper()):
                for ext in (".ngc", ".nc", ".NGC", ".NC"):
                    candidate = os.path.join(os.fspath(folder), name + ext)
                    if os.path.isfile(candidate):
                        break
                else:
                    continue
                break
            else:
                continue
            self._flow_linear = False
            self._read_all()
            try:
                with open(candidate, encoding="utf-8", errors="replace", newline=None) as fh:
                    text = fh.read().split("\n")
            except OSError as exc:
                raise self.err(1, f"cannot read the subroutine file {candidate}: {exc.strerror}") from None
            start = self._line_count()
            self.segments.append((start, candidate))
            self.lines.extend(text)
            self.message(f"subroutine file {candidate} read", "subroutine-file")
            return start
        return None

    def _get(self, i: int) -> str | None:
        lines = self.lines
        lbase = self._lines_base
        while i >= lbase + len(lines):
            if self._eof:
                return None
            base = lbase + len(lines)
            batch = list(itertools.islice(self._src, BATCH_LINES))
            if len(batch) < BATCH_LINES:
                self._eof = True
            if self._flow_linear:
                text = "\n" + "\n".join(batch)  # 0.08 ms a batch of 8,192 CAM lines (the regex: 0.5 ms)
                if ("o" in text or "O" in text) and _MAYBE_OWORD.search(text) is not None:
                    self._flow_linear = False  # a line that may be an o-word: keep every line from here on
            lines.extend(batch)
            if self.fast_batch is not None and batch:
                self._blk = self.fast_batch(batch, base + 1)
                self._blk_base = base
        return self._text_at(i)

    def message(self, text: str, code: str = "record") -> None:
        """Record a :class:`~gcode_stiffness.ncprogram.moves.Message` at the current line."""
        self.messages.append(Message(self._line, code, text))

    def warn_once(self, key, text: str, code: str = "record") -> None:
        if key not in self._warned:
            self._warned.add(key)
            self.message(text, code)

    def _restore_modal(self, state: dict) -> None:
        """M72 / the return of a sub with M73: the saved modal state back (a G20/G21 change keeps the position)."""
        for k, val in state.items():
            setattr(self, k, val)
        self._sync_p()
        self._update_slow()
        self.message("modal state restored", "record")

    def _update_slow(self) -> None:
        """The hot path handles only G94 moves in an unrotated system without cutter compensation."""
        self.slow = self.feed_mode != 94 or self.rotation != 0.0 or self.comp != 400 or self.comp_exit

    def _update_rpm(self) -> None:
        self.rpm = NAN if not self.s_set or self.css else (self.spindle if self.spindle_on else 0.0)
        if self.feed_mode == 95:
            self.feed = self.feed_rev * (self.rpm if self.rpm == self.rpm else 0.0)

    # ------------------------------------------------------------------ run
    def run(self, lines, chunk_moves: int):
        """Interpret ``lines`` (an iterable of str), yielding MoveTables of at most ``chunk_moves`` rows.

        The loop below inlines :meth:`_hot` for the hot lines of the batch tokenizer (``FastBatch.hot``: their
        X, Y, Z, G and F values, no Block needed): while consecutive lines take that path (``live``) the program
        position stays in locals and each line appends six numbers to the streak buffer (:meth:`_materialize`
        turns them into full rows, vectorised); any other line is executed from its Block. Before any other block the
        locals are written back, and read again after it. :meth:`_hot` does the same for blocks from the
        per-line tokenizers; the corpus test checks that both tokenizers give identical tables.
        """
        self._src = iter(lines)
        limit = chunk_moves * ROW
        slimit = 6 * min(chunk_moves, STREAK_ROWS)
        i = 0
        yielded = False
        maxb = self.max_blocks
        executed = 0
        lines = self.lines
        lbase = self._lines_base  # lines[i - lbase] is line index i's text
        nkept = 0  # len(lines) when last looked at
        nlines = 0  # lines read: lbase + nkept
        blk = self._blk
        hotm = blk.hot_mask
        runend = blk.run_end
        hot = None  # the batch's per-line [x, y, z, g, f] values (FastBatch.rows), each made when a short run needs it
        base = self._blk_base
        nblk = 0
        compiled = self.compiled
        sbuf = self._sbuf
        sext = sbuf.extend
        live = False
        moved = False
        # locals of the hot path (valid while live)
        p0 = p1 = p2 = 0.0
        feed = u = 0.0
        motion_mode = 0
        incremental = False
        ox = oy = oz = tx = ty = tz = 0.0
        try:
            while True:
                if i >= nlines:
                    if self._flow_linear and i - self._lines_base > 2 * BATCH_LINES:
                        self._release(i - BATCH_LINES)  # once a batch: nothing can jump back (see __init__)
                    if self._get(i) is None:
                        break
                    lbase = self._lines_base
                    nkept = len(lines)
                    nlines = lbase + nkept
                    blk = self._blk
                    hotm = blk.hot_mask
                    runend = blk.run_end
                    hot = None
                    base = self._blk_base
                    nblk = len(hotm)
                executed += 1
                j = i - base
                done = False
                # hot line: only X, Y, Z, G and F words (FastBatch.hot_mask)
                if 0 <= j < nblk and hotm[j] and executed <= maxb:
                    if not live and self.seen_content and not self.slow:
                        if not sbuf:
                            self._capture()
                        ss = self._ss
                        pp = self.p
                        p0, p1, p2 = pp[0], pp[1], pp[2]
                        ox, oy, oz, tx, ty, tz = ss[6:12]
                        feed = self.feed
                        u = self.units
                        motion_mode = self.motion
                        incremental = self.incremental
                        live = True
                        moved = False
                    if live and runend[j] - j >= VECTOR_RUN:
                        # a long run of hot lines (CAM output): all of it at once, up to the first line the
                        # general path must see
                        k, p0, p1, p2, feed, motion_mode = self._vector_run(
                            blk, j, runend[j], i, p0, p1, p2, feed, motion_mode, incremental, u, maxb - executed + 1
                        )
                        if k:
                            executed += k - 1
                            i += k
                            moved = True
                            if len(sbuf) >= slimit:
                                self._write_back(p0, p1, p2, ox, oy, oz, tx, ty, tz, feed, motion_mode)
                                live = False
                                self._materialize()
                                if len(self.buf) >= limit:
                                    yield from self._flush_full(chunk_moves)
                                    yielded = True
                            continue
                    elif live:
                        if hot is None:
                            hot = blk.rows
                        # NaN (v != v) where the line has no such word
                        r = hot[j]
                        x, y, z, gv, f = r if r is not None else blk.row(j)
                        if gv != gv:
                            code = motion_mode
                        elif gv == 1.0:
                            code = 10
                        elif gv == 0.0:
                            code = 0
                        else:
                            code = -1
                        if (
                            (code == 10 or code == 0)
                            and (
                                motion_mode == 10
                                or motion_mode == 0
                                # after a modal arc: code 0 or 10 is an explicit G0/G1
                                or ((motion_mode == 20 or motion_mode == 30) and self.cycle_il is None)
                            )
                            and not (x != x and y != y and z != z)
                            and (x != x or -1e15 < x < 1e15)
                            and (y != y or -1e15 < y < 1e15)
                            and (z != z or -1e15 < z < 1e15)
                        ):
                            nfeed = feed if f != f else (f * u if 0.0 <= f < 1e15 else -1.0)
                            if nfeed >= 0.0 and not (code == 10 and nfeed == 0.0):
                                if incremental:
                                    if x == x:
                                        p0 = p0 + x * u
                                    if y == y:
                                        p1 = p1 + y * u
                                    if z == z:
                                        p2 = p2 + z * u
                                else:
                                    if x == x:
                                        p0 = x * u
                                    if y == y:
                                        p1 = y * u
                                    if z == z:
                                        p2 = z * u
                                sext((i + 1.0, 0.0 if code == 0 else 1.0, p0, p1, p2, nfeed))
                                feed = nfeed
                                motion_mode = code
                                moved = True
                                done = True
                if done:
                    i += 1
                    if len(sbuf) >= slimit:
                        self._write_back(p0, p1, p2, ox, oy, oz, tx, ty, tz, feed, motion_mode)
                        live = False
                        self._materialize()
                        if len(self.buf) >= limit:
                            yield from self._flush_full(chunk_moves)
                            yielded = True
                else:
                    if live:
                        if moved:
                            self._write_back(p0, p1, p2, ox, oy, oz, tx, ty, tz, feed, motion_mode)
                        live = False
                    self.executed = executed
                    c = compiled.get(i)
                    if c is not None and executed <= maxb:
                        i = c(i)
                    else:
                        i = self._exec_line(i, lines[i - lbase])
                    executed = self.executed
                    if len(lines) != nkept or self._blk is not blk:
                        lbase = self._lines_base
                        nkept = len(lines)
                        nlines = lbase + nkept
                        blk = self._blk
                        hotm = blk.hot_mask
                        runend = blk.run_end
                        hot = None
                        base = self._blk_base
                        nblk = len(hotm)
                    if len(self.buf) >= limit:
                        yield from self._flush_full(chunk_moves)
                        yielded = True
        except _End:
            self._comp_flush()
        else:
            self._comp_flush()
            if live and moved:
                self._write_back(p0, p1, p2, ox, oy, oz, tx, ty, tz, feed, motion_mode)
            if self.loops:
                kind, label, start, _ = self.loops[-1]
                self._line, self._text = start + 1, self._text_at(start)
                raise self.err(1, f"File ended inside the o{self._label(label)} {kind} loop")
            if self.calls:
                f = self.calls[-1]
                self._line, self._text = f.line, self._text_at(f.line - 1)
                raise self.err(1, "File ended inside a subroutine call")
            if self.percent_open:
                self._line = self._line_count()
                self._text = self.lines[-1] if self.lines else ""
                raise self.err(1, "File ended with no percent sign (%)")
            if self.seen_content and not self.ended:
                self._line = self._line_count()
                self._text = self.lines[-1] if self.lines else ""
                if self.require_end:
                    raise self.err(1, "File ended with no percent sign or program end (M2, M30)")
                self.message("file ended with no program end (M2, M30, %): LinuxCNC refuses this program", "no-end")
        if len(self.buf) > chunk_moves * ROW:
            yield from self._flush_full(chunk_moves)
            yielded = True
        if len(self.buf) or not yielded:
            yield self._flush()

    def _vector_run(self, blk, a, b, i, p0, p1, p2, feed, motion, incremental, u, budget):
        """Execute the hot lines ``a..b-1`` of batch ``blk`` (line index ``i`` is ``a``) at once with numpy.

        The same rules as the per-line hot path, in the same floating-point operations: a line's G value must be
        0 or 1 (modal otherwise), one of X/Y/Z present and within ±1e15, F within [0, 1e15) (modal otherwise), no
        G1 at zero feed; absolute words replace the position (``x·u``), incremental ones add to it in order (a
        running sum from the start position). After a modal arc (G2/G3) the run's first line must say G0 or G1
        (the general path's only change of state on leaving an arc is the motion mode itself: the cycle's initial
        level is already unset, no spline or NURBS is open); the first line of CAM rows that end in arcs, which
        went to the general path before, is then part of the run. The run stops before the first line that breaks
        a rule (the general path then executes it and reports any error) and after ``budget`` lines. Appends one
        streak row ``(line, 0|1, x, y, z, feed)`` per line to the streak buffer.

        Returns
        -------
        tuple
            ``(lines done, p0, p1, p2, feed, motion)``: the state after the last line done.
        """
        if motion != 10 and motion != 0 and not (
            (motion == 20 or motion == 30) and self.cycle_il is None and blk.values[a, 3] in (0.0, 1.0)
        ):
            return 0, p0, p1, p2, feed, motion
        v = blk.values[a : min(b, a + budget)]
        k = len(v)
        if k == 0:
            return 0, p0, p1, p2, feed, motion
        x, y, z, g, f = v[:, 0], v[:, 1], v[:, 2], v[:, 3], v[:, 4]
        hx, hy, hz, hg, hf = ~np.isnan(x), ~np.isnan(y), ~np.isnan(z), ~np.isnan(g), ~np.isnan(f)
        steps = np.arange(k)
        last_g = np.maximum.accumulate(np.where(hg, steps, -1))
        is_g1 = np.where(last_g >= 0, g[last_g] == 1.0, motion == 10)
        last_f = np.maximum.accumulate(np.where(hf, steps, -1))
        with np.errstate(invalid="ignore"):
            fu = f * u
            nfeed = np.where(last_f >= 0, fu[np.maximum(last_f, 0)], feed)
            bad = hg & (g != 0.0) & (g != 1.0)
            bad |= ~(hx | hy | hz)
            for col, has in ((x, hx), (y, hy), (z, hz)):
                bad |= has & ~((col > -1e15) & (col < 1e15))
            bad |= hf & ~((f >= 0.0) & (f < 1e15))
            bad |= is_g1 & (nfeed == 0.0)
        stop = np.flatnonzero(bad)
        if stop.size:
            k = int(stop[0])
            if k == 0:
                return 0, p0, p1, p2, feed, motion
        rows = np.empty((k, 6))
        rows[:, 0] = np.arange(i + 1.0, i + 1.0 + k)
        rows[:, 1] = is_g1[:k]
        rows[:, 5] = nfeed[:k]
        for slot, (col, has, start) in enumerate(((x, hx, p0), (y, hy, p1), (z, hz, p2))):
            has = has[:k]
            if incremental:
                d = np.empty(k + 1)
                d[0] = start
                d[1:] = np.where(has, col[:k] * u, 0.0)
                rows[:, 2 + slot] = np.add.accumulate(d)[1:]
            else:
                last = np.maximum.accumulate(np.where(has, steps[:k], -1))
                rows[:, 2 + slot] = np.where(last >= 0, col[np.maximum(last, 0)] * u, start)
        self._sbuf.frombytes(memoryview(rows).cast("B"))  # the array's own bytes, no tobytes() copy
        end = rows[-1]
        return k, float(end[2]), float(end[3]), float(end[4]), float(end[5]), 10 if end[1] else 0

    def _write_back(self, p0, p1, p2, ox, oy, oz, tx, ty, tz, feed, motion) -> None:
        """Store the hot loop's position (program frame) and the machine pose it implies."""
        p, m = self.p, self.m
        self.p = [p0, p1, p2, p[3], p[4], p[5]]
        self.m = [p0 + ox + tx, p1 + oy + ty, p2 + oz + tz, m[3], m[4], m[5]]
        self.feed = feed
        self.motion = motion

    def _capture(self) -> None:
        """Snapshot the state a streak of hot rows is computed with (constant while the streak lasts)."""
        m, p, g = self.m, self.p, self.g540
        o = self._ofs()
        t = self.tvec
        self._ss = (
            m[0], m[1], m[2], p[0], p[1], p[2], o[0], o[1], o[2], t[0], t[1], t[2],
            g[0], g[1], g[2], m[3] - g[3], m[4] - g[4], m[5] - g[5],
            float(self.plane), float(self.tool), self.tlen, self.spindle, self.rapid, self.rpm,
            float(self.feed_mode),
        )  # fmt: skip

    def _materialize(self) -> None:
        """Turn the streak of hot rows (line, 0|1, program x, y, z, feed) into full rows, vectorised.

        Every number is computed with the same operations in the same order as the scalar general path
        (IEEE arithmetic is the same in numpy), so a row does not depend on which path made it.
        """
        sbuf = self._sbuf
        n = len(sbuf) // 6
        if n == 0:
            return
        (m0, m1, m2, p0, p1, p2, ox, oy, oz, tx, ty, tz, g0, g1, g2, ra, rb, rc, plane, tool, tlen, spindle, rapid,
         rpm, feed_mode) = self._ss  # fmt: skip
        if n <= SCALAR_STREAK:
            # A short streak (a loop's pass between two dynamic lines): the same operations in the same order in
            # Python floats, without numpy's per-call cost (80 % of a loop-heavy program's time otherwise).
            out = []
            sx, sy, sz = m0 - g0, m1 - g1, m2 - g2
            qx, qy, qz = p0, p1, p2
            for k in range(0, 6 * n, 6):
                line, kind, ex, ey, ez, f = sbuf[k : k + 6]
                dx, dy, dz = ex - qx, ey - qy, ez - qz
                dist = math.sqrt(dx * dx + dy * dy + dz * dz)
                if kind != 0.0:
                    duration = dist / f * 60.0
                    fcol = f
                else:
                    duration = dist / rapid * 60.0
                    fcol = NAN
                wx, wy, wz = ex + ox + tx - g0, ey + oy + ty - g1, ez + oz + tz - g2
                out += (line, kind, kind, sx, sy, sz, ra, rb, rc, wx, wy, wz, ra, rb, rc, 0.0, NAN, NAN, NAN, plane,
                        0.0, 0.0, NAN, fcol, duration, tool, tlen, spindle, rpm, feed_mode)  # fmt: skip
                sx, sy, sz = wx, wy, wz
                qx, qy, qz = ex, ey, ez
            del sbuf[:]
            self.buf.extend(out)
            return
        h = np.frombuffer(sbuf, dtype=np.float64).reshape(n, 6).copy()  # a copy: sbuf is cleared below
        pe = h[:, 2:5]
        ps = np.empty_like(pe)
        ps[0] = (p0, p1, p2)
        ps[1:] = pe[:-1]
        d = pe - ps
        dist = np.sqrt(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] + d[:, 2] * d[:, 2])
        is_feed = h[:, 1] != 0.0
        feed = h[:, 5]
        with np.errstate(divide="ignore", invalid="ignore"):
            duration = np.where(is_feed, dist / feed * 60.0, dist / rapid * 60.0)
        rows = np.empty((n, ROW))
        rows[:, 0] = h[:, 0]
        rows[:, 1] = h[:, 1]
        rows[:, 2] = h[:, 1]
        end = rows[:, 9:12]
        end[:, 0] = pe[:, 0] + ox + tx - g0
        end[:, 1] = pe[:, 1] + oy + ty - g1
        end[:, 2] = pe[:, 2] + oz + tz - g2
        rows[0, 3:6] = (m0 - g0, m1 - g1, m2 - g2)
        rows[1:, 3:6] = end[:-1]
        rows[:, 6:9] = (ra, rb, rc)
        rows[:, 12:15] = (ra, rb, rc)
        rows[:, 15] = 0.0
        rows[:, 16:19] = NAN
        rows[:, 19] = plane
        rows[:, 20:22] = 0.0
        rows[:, 22] = NAN
        rows[:, 23] = np.where(is_feed, feed, NAN)
        rows[:, 24] = duration
        rows[:, 25] = tool
        rows[:, 26] = tlen
        rows[:, 27] = spindle
        rows[:, 28] = rpm
        rows[:, 29] = feed_mode
        del sbuf[:]
        self.buf.frombytes(memoryview(rows).cast("B"))  # the array's own bytes, no tobytes() copy

    def _spend(self, n: int) -> None:
        """Count ``n`` more executed blocks (cycle repeats, pecks), so no single line can run unbounded."""
        self.executed += n
        if self.executed > self.max_blocks:
            raise self._budget_error()

    def _budget_error(self) -> NCProgramError:
        """The error for a program that ran past ``max_blocks``, at the innermost loop (or call) in progress."""
        where = ""
        if self.loops:
            kind, label, start, _ = self.loops[-1]
            self._line, self._text = start + 1, self._text_at(start)
            where = f" in the o{self._label(label)} {kind} loop"
        elif self.calls:
            f = self.calls[-1]
            self._line, self._text = f.line, self._text_at(f.line - 1)
            where = " in a subroutine call"
        return replace(
            self.err(
                1,
                f"More than {self.max_blocks} blocks executed{where} ({self.executed} ran): the program does not "
                "end within the budget (an endless loop?)",
            ),
            budget="max_blocks",
        )

    def _flush_full(self, chunk_moves: int):
        """Yield tables of exactly ``chunk_moves`` rows while the buffer holds that many (a cycle adds several)."""
        self._materialize()
        n = chunk_moves * ROW
        while len(self.buf) >= n:
            rest = self.buf[n:]
            del self.buf[n:]
            yield self._flush()
            self.buf = rest

    def _flush(self) -> MoveTable:
        self._materialize()
        a = np.frombuffer(self.buf, dtype=np.float64).reshape(-1, ROW) if len(self.buf) else np.zeros((0, ROW))
        if self.rotary != "hexapod" and len(a):
            a = a.copy()
            a[:, 6:9] = to_hexapod(self.rotary, a[:, 6:9])
            a[:, 12:15] = to_hexapod(self.rotary, a[:, 12:15])
        cols = {
            "line": a[:, 0].astype(np.int64),
            "motion": a[:, 1].astype(np.int8),
            "cutting": a[:, 2] != 0.0,
            "start": a[:, 3:9],
            "end": a[:, 9:15],
            "in_machine_frame": a[:, 15] != 0.0,
            "center": a[:, 16:19],
            "plane_axis": a[:, 19].astype(np.int8),
            "direction": a[:, 20].astype(np.int8),
            "turns": a[:, 21].astype(np.int32),
            "radius": a[:, 22],
            "feed": a[:, 23],
            "duration": a[:, 24],
            "tool": a[:, 25].astype(np.int32),
            "tool_length": a[:, 26],
            "spindle_speed": a[:, 27],
            "spindle_rpm": a[:, 28],
            "feed_mode": a[:, 29].astype(np.int16),
        }
        table = MoveTable.from_columns(
            self.path, {k: np.array(v) for k, v in cols.items()}, self.comments, self.messages
        )
        self.buf = array("d")
        self.comments = []
        self.messages = []
        return table

    # ------------------------------------------------------------------ lines
    def _scan(self, i: int, text: str):
        sc = self.scan_cache.get(i)
        if sc is None:
            try:
                sc = scan_line(text)
            except ScanError as exc:
                raise self.err(exc.column, exc.reason) from None
            if sc.dynamic and (self.loops or self.calls or sc.oword is not None):
                # only lines that can run again (inside loops and subroutines, o-word lines) are kept,
                # so a long straight program with expressions does not hold every parsed line
                self.scan_cache[i] = sc
        return sc

    def _exec_line(self, i: int, text: str) -> int:
        self._line = i + 1
        self._text = text
        if self.executed > self.max_blocks:
            raise self._budget_error()
        blk = None
        j = i - self._blk_base
        if 0 <= j < len(self._blk):
            blk = self._blk.block(j)
        elif self.fast is not None:
            blk = self.fast(text, i + 1)
        if blk is None:
            sc = self._scan(i, text)
            if sc.dynamic:
                if i in self.scan_cache and self.seen_content:  # a line that can run again: compile it
                    run = self._compile_line(i, sc)
                    if run is not None:
                        self.compiled[i] = run
                        return run(i)
                return self._exec_dynamic(i, sc)
            blk = block_from_scan(sc, text, i + 1, self.path)
        return self._exec_block(i, blk)

    def _start_of_content(self, percent: bool, has_content: bool) -> bool:
        """Handle % delimiters; True when the line is a % line (nothing else to do)."""
        if percent:
            if self.segments and self._line > self.segments[0][0]:
                return True  # a % line of a subroutine file delimits that file only
            if self.seen_content:
                self.message("% program delimiter: end of program (the rest of the file is not read)", "end")
                raise _End
            self.seen_content = True
            self.percent_open = True
            self.open_percent_at = self._line - 1
            return True
        if has_content:
            self.seen_content = True
        return False

    def _active_comments(self, comments) -> None:
        """LinuxCNC's active comments: (ABORT,...) stops with its text as the error; MSG, DEBUG, PRINT recorded."""
        for c in comments:
            if "," not in c:
                continue
            head, _, rest = c.partition(",")
            kind = head.strip().lower()
            if kind == "abort":
                raise self.err(1, f"(ABORT) {self._substitute(rest.strip())}")
            if kind in ("msg", "debug", "print"):
                self.message(f"({kind.upper()}) {self._substitute(rest.strip()) if kind != 'msg' else rest.strip()}",
                             kind)  # fmt: skip

    def _substitute(self, text: str) -> str:
        """Parameters in a DEBUG/PRINT/ABORT text replaced by their values: LinuxCNC's ``convert_param_comment``.

        ``#123`` and ``#<name>`` (blanks inside the name dropped) print with ``%lf`` (6 decimals); ``%d``, ``%f``
        (4 decimals) and ``%.Nf`` before them set the format for the rest of the text and are not printed; a value
        within 0.0001 of zero prints as 0; an unknown parameter prints ``######``.
        """
        if "#" not in text and "%" not in text:
            return text
        out = []
        fmt = "{:f}"
        k, n = 0, len(text)
        while k < n:
            c = text[k]
            if c == "%":
                nxt = text[k + 1 : k + 2]
                if nxt == "d":
                    fmt, k = "{:.0f}", k + 2
                elif nxt == "f":
                    fmt, k = "{:.4f}", k + 2
                elif nxt == "." and text[k + 2 : k + 3].isdigit() and text[k + 3 : k + 4] == "f":
                    fmt, k = "{:." + text[k + 2] + "f}", k + 4
                elif nxt == ".":
                    out.append(".")  # LinuxCNC drops the % and keeps the dot
                    k += 2
                else:
                    out.append("%")
                    k += 1
                continue
            if c != "#":
                out.append(c)
                k += 1
                continue
            k += 1
            value = None
            if k < n and text[k].isdigit():
                j = k
                while j < n and text[j].isdigit():
                    j += 1
                try:
                    value = self.get_numbered(float(text[k:j]), 1)
                except ExprError:
                    value = None
                k = j
            elif k < n and text[k] == "<":
                j = text.find(">", k)
                if j < 0:
                    raise self.err(1, "Named parameter not terminated")
                try:
                    value = self.get_named("".join(text[k + 1 : j].split()).lower(), 1)
                except ExprError:
                    value = None
                k = j + 1
            else:
                out.append("#")
                continue
            if value is None:
                out.append("######")
            else:
                out.append(fmt.format(0.0 if abs(value) < 0.0001 else value))
        return "".join(out)

    def _exec_block(self, i: int, blk: Block) -> int:
        if blk.comments:
            ln = i + 1
            self.comments.extend((ln, c) for c in blk.comments)
        if self._start_of_content(blk.percent, bool(blk.words or blk.comments)):
            return i + 1
        if blk.block_delete and self.block_delete:
            self.message("block deleted (/): line skipped", "block-delete")
            return i + 1
        if blk.comments:
            self._active_comments(blk.comments)
        if blk.words:
            if self._hot(blk.words, i + 1):
                return i + 1
            return self._exec_words(i, blk.words)
        return i + 1

    def _hot(self, words, line: int) -> bool:
        """The common case, done with few operations: a G0/G1 (explicit or modal) with X/Y/Z/F/N words only.

        Returns False (nothing done) for anything else; the general path then handles the block, and also
        reports every error, so the two paths cannot disagree on what is valid.
        """
        d = {w.letter: w.value for w in words}
        if len(d) != len(words) or not d.keys() <= _HOT_LETTERS:
            return False
        return self._hot_values(d.get("X"), d.get("Y"), d.get("Z"), d.get("G"), d.get("F"), line)

    def _hot_values(self, x, y, z, g, f, line: int) -> bool:
        """:meth:`_hot` from the word values (None: no such word); compiled lines call it directly."""
        if self.motion != 10 and self.motion != 0 and not (
            g is not None and (self.motion == 20 or self.motion == 30) and self.cycle_il is None
        ):
            return False  # coming from a cycle, G80 or a modal arc: the general path resets the cycle state
        if g is None:
            code = self.motion
        elif g == 1.0:
            code = 10
        elif g == 0.0:
            code = 0
        else:
            return False
        if x is None and y is None and z is None:
            return False
        if self.slow:
            return False
        u = self.units
        if f is not None:
            if not 0.0 <= f < 1e15:
                return False
            feed = f * u
        else:
            feed = self.feed
        if code == 10 and feed == 0.0:
            return False
        for v in (x, y, z):
            if v is not None and not -1e15 < v < 1e15:
                return False
        p = self.p
        p0, p1, p2 = p[0], p[1], p[2]
        if self.incremental:
            ex = p0 + x * u if x is not None else p0
            ey = p1 + y * u if y is not None else p1
            ez = p2 + z * u if z is not None else p2
        else:
            ex = x * u if x is not None else p0
            ey = y * u if y is not None else p1
            ez = z * u if z is not None else p2
        if not self._sbuf:
            self._capture()
        ss = self._ss
        self._sbuf.extend((line, 0.0 if code == 0 else 1.0, ex, ey, ez, feed))
        m = self.m
        mx, my, mz = ex + ss[6] + ss[9], ey + ss[7] + ss[10], ez + ss[8] + ss[11]
        self.feed = feed
        self.motion = code
        self.m = [mx, my, mz, m[3], m[4], m[5]]
        self.p = [ex, ey, ez, p[3], p[4], p[5]]
        return True

    def _exec_dynamic(self, i: int, sc) -> int:
        # No _materialize here: o-word lines and named parameters change nothing a streak of hot rows was
        # computed with, so a loop of plain moves stays one streak (materializing per pass cost 80 % of the time).
        if sc.comments:
            ln = i + 1
            self.comments.extend((ln, c) for c in sc.comments)
        if self._start_of_content(sc.percent, True):
            return i + 1
        if sc.block_delete and self.block_delete:
            self.message("block deleted (/): line skipped", "block-delete")
            return i + 1
        if sc.comments:
            self._active_comments(sc.comments)
        if sc.oword is not None:
            return self._exec_oword(i, sc.oword)
        words = []
        for letter, value, col, spelled in sc.words:
            if spelled is None:
                value = self._eval(value)
            words.append(Word(letter, value, col))
        pending = []
        for target, node, col in sc.assigns:
            value = self._eval(node)
            if target[0] == "named":
                pending.append((target[1], value, col))
            else:
                pending.append((self._eval(target[1]), value, col))
        for key, value, col in pending:
            if isinstance(key, str):
                if key.startswith("_ini[") or (
                    key.startswith("_") and key not in self.named_global and self._predefined(key) is not None
                ):
                    raise self.err(col, f"Cannot assign to read-only parameter #<{key}>")
                (self.named_global if key.startswith("_") else self.named_local)[key] = value
            else:
                if key >= 5000 and self._sbuf:  # system parameters may be offsets the streak was computed with
                    self._materialize()
                try:
                    self.set_numbered(key, value, col)
                except ExprError as exc:
                    raise self.err(exc.column, exc.reason) from None
        if words:
            words = tuple(words)
            if not self.seen_content or not self._hot(words, i + 1):  # a G0/G1 with computed X/Y/Z/F words
                return self._exec_words(i, words)
        return i + 1

    # ------------------------------------------------------------------ words
    def _exec_words(self, i: int, words) -> int:
        if self._sbuf:
            self._materialize()
        gs = []
        ms = []
        v: dict[str, float] = {}
        col: dict[str, int] = {}
        for w in words:
            letter = w.letter
            if not -1e15 < w.value < 1e15:
                raise self.err(w.column, f"Number too large in {letter} word")
            if letter == "G":
                gs.append(w)
            elif letter == "M":
                ms.append(w)
            elif letter == "N":
                continue
            elif letter in v:
                raise self.err(w.column, f"Multiple {letter} words on one line")
            else:
                v[letter] = w.value
                col[letter] = w.column
        # --- G codes and modal groups
        groups: dict[int, int] = {}
        motion_code = None
        g0 = None
        gcodes = set()
        for w in gs:
            code = round(w.value * 10.0)
            if abs(w.value * 10.0 - code) > 1e-6 or w.value < 0:
                raise self.err(w.column, f"Unknown G code used: G{w.value:g}")
            if code in self.ignore_g:
                self.message(f"{_gname(code)} ignored (ignore_codes)", "remap")
                continue
            if code in UNSUPPORTED_G:
                raise self.err(w.column, f"{UNSUPPORTED_G[code]} is not supported")
            grp = G_GROUP.get(code)
            if grp is None:
                raise self.err(w.column, f"Unknown G code used: {_gname(code)}")
            if grp in groups:
                if grp == 1 and 800 in (code, groups[1]) and code != groups[1]:
                    # Fanuc posts write "G0 G80 ..." (cancel the cycle, then G0); LinuxCNC rejects it. Accepted.
                    code = code if code != 800 else groups[1]
                    self.warn_once(
                        "g80pair", "G80 with another motion code on one line: cycle cancelled, then that code"
                    )
                    self.cycle = {}
                    motion_code = code
                    groups[grp] = code
                    gcodes.add(800)
                    continue
                raise self.err(w.column, "Two G codes used from same modal group")
            groups[grp] = code
            gcodes.add(code)
            if grp == 1:
                motion_code = code
            elif grp == 0:
                g0 = code
        mcodes = []
        mgroups: dict[int, int] = {}
        for w in ms:
            code = round(w.value)
            if abs(w.value - code) > 1e-9 or code < 0:
                raise self.err(w.column, f"Unknown M code used: M{w.value:g}")
            if code in self.ignore_m:
                self.message(f"M{code} ignored (ignore_codes)", "remap")
                continue
            grp = M_GROUP.get(code)
            if grp is None:
                extra = " (remapped and machine-specific M codes are not supported)" if code >= 200 else ""
                raise self.err(w.column, f"Unknown M code used: M{code}{extra}")
            if grp in mgroups and {mgroups[grp], code} != {7, 8}:
                raise self.err(w.column, "Two M codes used from same modal group")
            mgroups[grp] = code
            mcodes.append((code, w.column))
        if self.unused_rotary is not None and self.unused_rotary in v:
            bad = self.unused_rotary
            raise self.err(col[bad], f"{bad} axis word: rotary={self.rotary!r} has no {bad} axis")
        for bad in "UVW":
            if bad in v:
                raise self.err(col[bad], f"{bad} axis words are not supported (this machine has X Y Z A B C)")
        has_axes = any(a in v for a in AXES) or "@" in v or "^" in v
        if ("@" in v or "^" in v) and ("X" in v or "Y" in v):
            raise self.err(col.get("@", col.get("^", 1)), "Cannot specify X or Y words with polar coordinate")
        if ("@" in v or "^" in v) and g0 == 530:
            raise self.err(col.get("@", col.get("^", 1)), "Cannot use polar coordinates with G53")
        if motion_code is not None and not has_axes and motion_code not in (0, 10, 20, 30, 52, 53, 800):
            raise self.err(1, "All axes missing with motion code")  # LinuxCNC enhance_block
        axis_user = g0 in (100, 280, 300, 520, 920) or 431 in gcodes
        if has_axes and axis_user and motion_code is not None:
            raise self.err(1, "Cannot use two G codes that both use axis values")
        if g0 in (100, 280, 300, 920) and 431 in gcodes:
            raise self.err(1, "Cannot use two G codes that both use axis values")
        effective = motion_code if motion_code is not None else self.motion
        moving = (motion_code is not None or has_axes) and not axis_user
        if has_axes and not axis_user:
            if effective == 800:
                if motion_code == 800:
                    raise self.err(1, "Cannot use axis values with G80")
                raise self.err(1, "Cannot use axis values without a g code that uses them")
        # --- which letters are used by something
        m_set = {c for c, _ in mcodes}
        arc_now = moving and effective in (20, 30)
        if self.nurbs is not None and moving and effective not in (52, 53):
            raise self.err(1, "G5.2 NURBS block not closed with G5.3 before another motion")
        for letter in ("I", "J", "K"):
            if letter == "K" and "K" in v and moving and effective in (330, 331):
                continue
            if letter in "IJ" and letter in v and moving and effective in (50, 51):
                continue
            if letter in v and not (arc_now or (moving and effective == 870)):
                raise self.err(col[letter], f"{letter} word with no G2, G3 or G87 to use it")
        if "R" in v and not ((moving and (effective in (20, 30) or effective in CYCLES)) or g0 == 100 or 19 in m_set):
            raise self.err(col["R"], "R word with no G code that uses it")
        if "P" in v and not (
            g0 in (40, 100)
            or 640 in gcodes
            or 98 in m_set
            or not m_set.isdisjoint(_P_MCODES)
            or (moving and effective in (20, 30, 50, 52, 820, 840, 860, 880, 890))
        ):
            raise self.err(col["P"], "P word with no G code that uses it")
        if "Q" in v and not (
            (moving and effective in (50, 730, 830)) or 640 in gcodes or not m_set.isdisjoint(_Q_MCODES)
        ):
            raise self.err(col["Q"], "Q word with no G code that uses it")
        if "E" in v and not m_set & {67, 68}:
            raise self.err(col["E"], "E word with no M67 or M68 to use it")
        if "L" in v and not (
            g0 == 100 or 98 in m_set or 66 in m_set or (moving and (effective in CYCLES or effective == 52))
        ):
            raise self.err(col["L"], "L word with no canned cycle or G10 to use it")
        if "H" in v and 430 not in gcodes and 490 not in gcodes:
            raise self.err(col["H"], "H word with no G43 to use it")
        if "D" in v and not gcodes & {410, 420, 411, 421, 960}:  # G96 D: the spindle speed limit (LinuxCNC's rule)
            raise self.err(col["D"], "D word with no G41, G41.1, G42, G42.1, or G96 to use it")
        if self.comp != 400 and self.comp_r > 0.0:
            if g0 in (100, 520, 920, 921, 922, 923) or 12 in groups or 8 in groups:
                raise self.err(1, "Cannot change offsets or the coordinate system with cutter radius compensation on")
            if g0 in (280, 300) or g0 == 530:
                raise self.err(1, f"Cannot use {_gname(g0)} with cutter radius compensation on")
            if moving and effective in CYCLES:
                raise self.err(1, "Cannot use canned cycles with cutter radius compensation on")
        if g0 == 530 and not (moving and effective in (0, 10)):
            raise self.err(1, "Must use G0 or G1 with G53")
        # --- units first: every length word of the block is in the block's units
        if 6 in groups:
            self.units = 25.4 if groups[6] == 200 else 1.0
        u = self.units
        # 1-2: feed mode, feed
        if 5 in groups:
            self.feed_mode = groups[5] // 10
            self.inverse_time = groups[5] == 930
            if self.feed_mode == 95:
                self.warn_once("g95", "G95 feed per revolution: converted to mm/min with the spindle speed S",
                               "feed-per-rev")  # fmt: skip
            self._update_slow()
        inv_f = None
        if "F" in v:
            f = v["F"]
            if f < 0:
                raise self.err(col["F"], "Negative F word used")
            if self.inverse_time:
                inv_f = f
            elif self.feed_mode == 95:
                self.feed_rev = f * u
            else:
                self.feed = f * u
        # 3-5: S, T, M6
        if "S" in v:
            if v["S"] < 0:
                raise self.err(col["S"], "Negative spindle speed used")
            if v["S"] != self.spindle or not self.s_set:
                self.spindle = v["S"]
                self.message(f"spindle speed S{v['S']:g}", "spindle")
            self.s_set = True
        spindle_m = [c for c, _ in mcodes if c in (3, 4, 5)]
        if spindle_m:
            self.spindle_on = spindle_m[0] != 5
            self.spindle_cw = spindle_m[0] == 3
        if "S" in v or spindle_m or self.feed_mode == 95:
            self._update_rpm()
        if "T" in v:
            t = v["T"]
            if t < 0 or t != int(t):
                raise self.err(col["T"], "T word must be a non-negative integer")
            self.tool_next = int(t)
            self.message(f"tool T{int(t)} selected", "tool")
        for code, mcol in mcodes:
            if code == 6:
                self.tool = self.tool_next
                self.param_tool = self.tool
                self.message(f"tool change M6: T{self.tool} in the spindle", "tool")
            elif code == 61:
                if "Q" not in v or v["Q"] < 0 or v["Q"] != int(v["Q"]):
                    raise self.err(mcol, "M61 needs a non-negative integer Q word")
                self.tool = int(v["Q"])
                self.message(f"M61: T{self.tool} in the spindle", "tool")
            elif code in M_TEXT:
                if code in (7, 8, 9):  # #<_mist>, #<_flood>
                    self.switches["mist"] = 1.0 if code == 7 else (0.0 if code == 9 else self.switches["mist"])
                    self.switches["flood"] = 1.0 if code == 8 else (0.0 if code == 9 else self.switches["flood"])
                self.message(M_TEXT[code], "spindle" if code in (3, 4, 5) else "machine")
            elif 62 <= code <= 68 or 48 <= code <= 53:
                on = 1.0 if v.get("P", 1.0) != 0.0 else 0.0  # M50-M53: P0 off, P1 or no P on
                for key in {48: ("speed_override", "feed_override"), 49: ("speed_override", "feed_override"),
                            50: ("feed_override",), 51: ("speed_override",), 52: ("adaptive_feed",),
                            53: ("feed_hold",)}.get(code, ()):  # fmt: skip
                    self.switches[key] = 1.0 if code == 48 else (0.0 if code == 49 else on)
                self.message(f"M{code} recorded (no motion)", "machine")
            elif code == 19:
                self.message("M19 spindle orientation recorded (no motion)", "spindle")
            elif code in (70, 73):
                state = {k: getattr(self, k) for k in SAVED_STATE}
                if code == 70:
                    self.saved_modal = state
                elif self.calls:
                    self.calls[-1].auto_restore = state
                self.message(f"M{code}: modal state saved", "record")
            elif code == 71:
                self.saved_modal = None
            elif code == 72:
                if self.saved_modal is None:
                    raise self.err(mcol, "Cannot restore context from invalid stack frame - missing M70/M73?")
                self._restore_modal(self.saved_modal)
            elif 100 <= code <= 199:
                self.message(f"user M code M{code} (an external program in LinuxCNC) not executed", "user-m")
        # 10: dwell
        if g0 == 40:
            if "P" not in v:
                raise self.err(1, "Dwell time missing with G4")
            if v["P"] < 0:
                raise self.err(col["P"], "Negative dwell time")
            if not self._comp_dwell(v["P"]):
                self._emit(DWELL, False, list(self.m), False, None, 0, 0, NAN, NAN, v["P"])
        # 11: plane
        if 2 in groups:
            plane = {170: 2, 180: 1, 190: 0}[groups[2]]
            if self.comp != 400 and plane != self.plane:
                raise self.err(1, "Cannot change planes with cutter radius compensation on")
            self.plane = plane
        # 13: cutter compensation (CompensationMixin: the rows are the tool-centre path)
        if 7 in groups:
            code = groups[7]
            if code == 400:
                if self.comp != 400 and self.comp_r > 0.0:
                    self._comp_stop()
            else:
                if self.comp != 400:
                    raise self.err(1, "Cannot turn cutter radius comp on when already on")
                self._comp_start(code, v, col)
            self.comp = code
            self._update_slow()
        # 14: tool length
        if 8 in groups:
            self._tool_length(groups[8], v, col)
        # 15: coordinate system
        if 12 in groups:
            self.wcs_idx = (540, 550, 560, 570, 580, 590, 591, 592, 593).index(groups[12])
            self._select_wcs()
        # 16: path control (recorded)
        if 13 in groups:
            self.warn_once(
                ("path", groups[13]), f"{_gname(groups[13])} path control recorded (no effect on poses)", "machine"
            )
        if 14 in groups:
            self.css = groups[14] == 960
            if self.css:
                self.warn_once("g96", "G96 constant surface speed: the spindle speed depends on the radius (a lathe "
                               "feature); spindle_rpm is NaN while it is on", "spindle")  # fmt: skip
            else:
                self.warn_once("g97", "G97 recorded (RPM spindle mode)", "spindle")
            self._update_rpm()
        # 17-18: distance modes, retract mode
        if 3 in groups:
            self.incremental = groups[3] == 910
        if 4 in groups:
            self.arc_abs = groups[4] == 901
        if 10 in groups:
            self.retract_r = groups[10] == 990
        # 19: G10, G28, G30, G92
        if g0 is not None and g0 not in (40, 530):
            self._nonmodal(g0, v, col)
        # 20: motion
        if motion_code is not None:
            if motion_code not in CYCLES:
                self.cycle_il = None
            if motion_code == 800:
                self.cycle = {}
            self.motion = motion_code
        if moving and effective != 800:
            if effective in (0, 10):
                self._linear(effective, v, g0 == 530, inv_f)
            elif effective in (20, 30):
                self._arc(effective, v, col, inv_f, motion_code is not None)
            elif effective in (50, 51):
                self._spline(effective, v, col, inv_f)
            elif effective == 52:
                self._nurbs_point(effective, v, col, inv_f)
            elif effective == 53:
                self._nurbs_close(inv_f)
            elif effective in (382, 383, 384, 385):
                self._probe(effective, v)
            elif effective in (330, 331):
                self._spindle_synchronized(effective, v, col)
            else:
                if self.inverse_time:
                    raise self.err(1, "Canned cycles cannot be used in G93 inverse-time mode")
                if not has_axes:
                    raise self.err(1, "All axes missing with motion code")
                self._cycle(effective, v, col, motion_code is not None)
        if 6 in m_set or 61 in m_set:
            self._resync_after_tool_change()
        # 21: stops and subprograms
        for code, mcol in mcodes:
            if code in (0, 1, 60) and self.comp_q:  # convert_stop flushes the compensation queue
                self._comp_flush()
            if code in (2, 30):
                self.message(f"program end M{code} (the rest of the file is not read)", "end")
                self.ended = True
                raise _End
            if code == 98:
                if "P" not in v or v["P"] != int(v["P"]) or v["P"] < 0:
                    raise self.err(mcol, "M98 needs a program number P")
                reps = v.get("L", 1.0)
                if reps != int(reps) or reps < 0:
                    raise self.err(col.get("L", mcol), "M98 L must be a non-negative integer")
                if reps == 0:
                    return i + 1
                self._spend(int(reps))
                num = int(v["P"])
                self._flow_linear = False  # a jump back to O<num> (and returns): keep every line from here on
                start = self.fanuc.get(num)
                if start is None:
                    start = self._find_fanuc(num)
                if len(self.calls) >= MAX_CALL_DEPTH:
                    raise self.err(mcol, f"Subprogram calls nested deeper than {MAX_CALL_DEPTH}")
                self.calls.append(_Frame("m98", num, i + 1, start, int(reps), None, None, self.loops, i + 1))
                self.loops = []
                return start + 1
            if code == 99:
                frame = self.calls[-1] if self.calls else None
                if frame is None:
                    self.message("M99 in the main program: program end", "end")
                    raise _End
                if frame.kind != "m98":
                    raise self.err(mcol, "M99 inside an o-word subroutine")
                frame.remaining -= 1
                if frame.remaining > 0:
                    self.loops = []
                    return frame.start + 1
                return self._return()
        return i + 1

    def _select_wcs(self) -> None:
        """Put the stored offsets and rotation of the selected work system in force (G54…G59.3)."""
        self.cur_wcs = list(self.wcs[self.wcs_idx])
        self.rotation = self.wcs_rot[self.wcs_idx]
        self._update_slow()
        self._sync_p()

    def _moves_marker(self) -> tuple:
        """Changes whenever a row is written (rows are only ever appended between two flushes)."""
        return id(self.buf), len(self.buf), len(self._sbuf)

    def _resync_after_tool_change(self) -> None:
        """M6/M61: LinuxCNC re-reads the position after the block (``read_inputs``, ``refresh_actual_position``).

        rs274's canon (``saicanon.cc``) answers with the end of the last move in program coordinates, which does not
        follow a tool length change, so a G43/G49 since the last move no longer shifts the program position: the
        machine then moves by the tool length at the next move (``T1 M6 G43 H1`` then ``G0 X1``: X1 at the old
        program Z). The reader follows rs274, the reference (skeleton.ngc, example3.gcode).
        """
        if self._tl_marker is not None and self._tl_marker == self._moves_marker():
            u = self._tl_undo
            self.p = [self.p[0] + u[0], self.p[1] + u[1], self.p[2] + u[2], *self.p[3:]]
            self.message("tool change: the position is re-read after the block (LinuxCNC): a tool length set since the "
                         "last move takes effect at the next move", "tool-length")  # fmt: skip
        self._tl_marker = None

    def _tool_length(self, code: int, v, col) -> None:
        marker = self._moves_marker()
        if self._tl_marker != marker:
            self._tl_marker = marker
            self._tl_undo = [0.0, 0.0, 0.0]
        old = self.p[:3]
        self._tool_length_set(code, v, col)
        for k in range(3):
            self._tl_undo[k] += old[k] - self.p[k]

    def _tool_length_set(self, code: int, v, col) -> None:
        if code == 490:
            self.tlen = 0.0
            if "H" in v:
                self.message(f"G49 with H{v['H']:g}: H ignored", "tool")
        elif code == 430:
            h = v.get("H", float(self.tool))
            if h < 0 or h != int(h):
                raise self.err(col.get("H", 1), "H word must be a non-negative integer")
            h = int(h)
            if h == 0:
                self.tlen = 0.0
            elif self.tools is None:
                self.tlen = 0.0
                self.message(f"G43 H{h}: no tool table given, tool length 0 used", "tool-length")
            elif h not in self.tools:
                raise self.err(col.get("H", 1), f"Tool H{h} is not in the tool table")
            else:
                x, y = self.tool_xy.get(h, (0.0, 0.0))
                if x or y:
                    raise self.err(
                        col.get("H", 1), f"G43 H{h}: tool {h} has an X/Y offset ({x:g}, {y:g} mm), which is not "
                        "supported (only the tool length along the tool axis is modelled)",
                    )  # fmt: skip
                self.tlen = self.tools[h]
        elif code == 431:
            for a in ("X", "Y", "A", "B", "C"):
                if a in v:
                    raise self.err(col[a], f"G43.1 with an {a} offset is not supported (only Z)")
            if "Z" not in v:
                raise self.err(1, "G43.1 needs a Z word (the tool length)")
            self.tlen = v["Z"] * self.units
        self._sync_p()

    def _g10_tool(self, L: int, v, col) -> None:
        """G10 L1 (tool table entry), L10 (length so the current position reads Z), L11 (same, in G59.3).

        L1's X and Y set the entry's lateral offsets (reported in #5401/#5402; G43 refuses a tool that has one);
        L10/L11 with X or Y are refused (their offsets depend on the XY rotation, and only the length is modelled).
        """
        if "P" not in v or v["P"] != int(v["P"]) or v["P"] < 0:
            raise self.err(col.get("P", 1), f"G10 L{L} needs a tool number P")
        n = int(v["P"])
        if self.tools is None:
            self.tools = {}
            self.message(f"G10 L{L}: a tool table is started in the program", "tool")
        u = self.units
        if "X" in v or "Y" in v:
            if L != 1:
                a = "X" if "X" in v else "Y"
                raise self.err(col[a], f"G10 L{L} with an {a} word is not supported (only Z, the tool length)")
            x, y = self.tool_xy.get(n, (0.0, 0.0))
            self.tool_xy[n] = (v["X"] * u if "X" in v else x, v["Y"] * u if "Y" in v else y)
        if "Z" in v:
            if L == 1:
                length = v["Z"] * u
            else:
                w = self.wcs[8] if L == 11 else self.cur_wcs
                s_z = self.m[2] - self.tvec[2]  # the spindle reference without the tool length
                length = s_z - w[2] - (self.g92[2] if L == 10 else 0.0) - v["Z"] * u
            self.tools[n] = length
        if "R" in v:
            self.tool_radius[n] = v["R"] * u
        self.message(f"G10 L{L} P{n}: tool table entry set", "tool")

    def _nonmodal(self, g0: int, v, col) -> None:
        u = self.units
        axes_given = [k for k, a in enumerate(AXES) if a in v]

        def val(k):
            x = v[AXES[k]]
            return x * u if k < 3 else x * DEG

        if g0 == 100:
            if "L" not in v:
                raise self.err(1, "Line with G10 does not have L1, L2, L10, L11 or L20")
            L = v["L"]
            if L in (1.0, 10.0, 11.0):
                self._g10_tool(int(L), v, col)
                return
            if L not in (2.0, 20.0):
                raise self.err(col["L"], f"Unsupported L value with G10: L{L:g}")
            if "P" not in v or v["P"] != int(v["P"]) or not 0 <= v["P"] <= 9:
                raise self.err(col.get("P", 1), "P value out of range with G10 L2 (0…9)")
            if "R" in v and L == 20.0:
                raise self.err(col["R"], "R not allowed in G10 L20")
            idx = self.wcs_idx if v["P"] == 0 else int(v["P"]) - 1
            w = self.wcs[idx]
            if "R" in v:
                self.wcs_rot[idx] = v["R"]
            rot = self.wcs_rot[idx]
            m = self.m
            t = self.tvec
            g = self.g92
            if L == 2.0:
                for k in axes_given:
                    w[k] = val(k)
            else:
                # L20: the offsets that make the current position read the given values in system P (rotated)
                c, s = math.cos(rot * DEG), math.sin(rot * DEG)
                sx, sy = m[0] - t[0], m[1] - t[1]
                qx, qy = sx - w[0], sy - w[1]
                q = [c * qx + s * qy - g[0], -s * qx + c * qy - g[1]]
                for k in axes_given:
                    if k < 2:
                        q[k] = val(k)
                    else:
                        w[k] = m[k] - g[k] - (t[k] if k < 3 else 0.0) - val(k)
                if 0 in axes_given or 1 in axes_given:
                    px, py = q[0] + g[0], q[1] + g[1]
                    w[0] = sx - (c * px - s * py)
                    w[1] = sy - (s * px + c * py)
            if idx == self.wcs_idx:  # G10 on the system in force takes effect at once
                self._select_wcs()
        elif g0 == 520:  # G52 local offset: LinuxCNC keeps it in the G92 offsets (#5211-), the values as given
            self.g92_on = True
            for k in axes_given:
                self.g92[k] = val(k)
            self.g92_saved = list(self.g92)
            self._sync_p()
        elif g0 == 920:
            if not axes_given:
                raise self.err(1, "All axes missing with G92")
            self.g92_on = True
            for k in axes_given:
                self.g92[k] = self.p[k] + self.g92[k] - val(k)
            self.g92_saved = list(self.g92)
            self._sync_p()
        elif g0 == 921:
            self.g92_on = False
            self.g92 = [0.0] * 6
            self.g92_saved = [0.0] * 6
            self._sync_p()
        elif g0 == 922:
            self.g92_on = False
            self.g92 = [0.0] * 6
            self._sync_p()
        elif g0 == 923:
            self.g92_on = True
            self.g92 = list(self.g92_saved)
            self._sync_p()
        elif g0 in (280, 300):
            home = self.g28 if g0 == 280 else self.g30
            if axes_given:
                tp = list(self.p)
                for k in axes_given:
                    tp[k] = tp[k] + val(k) if self.incremental else val(k)
                self._straight(RAPID, tp, False)
                end = list(self.m)
                for k in axes_given:
                    end[k] = home[k]
            else:
                end = list(home)
            self._machine_move(end, False)
        elif g0 in (281, 301):
            store = self.g28 if g0 == 281 else self.g30
            store[:] = self.m
        else:  # pragma: no cover - every group-0 code is handled above
            raise self.err(1, f"{_gname(g0)} not handled")

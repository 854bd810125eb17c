"""Tables and small types of the interpreter: modal groups, unsupported codes, LinuxCNC tolerances, limits."""

from __future__ import annotations

import math
import re

NAN = float("nan")
TWO_PI = 2.0 * math.pi
DEG = math.pi / 180.0
#: LinuxCNC CENTER_ARC_RADIUS_TOLERANCE (interp_internal.hh): 2·0.001·√2 in = 2·0.01·√2 mm (rounded as in LinuxCNC).
ARC_TOL_ABS = {1.0: 2 * 0.01 * math.sqrt(2.0), 25.4: 2 * 0.001 * math.sqrt(2.0) * 25.4}
#: LinuxCNC SPIRAL_RELATIVE_TOLERANCE.
ARC_TOL_REL = 0.001
#: LinuxCNC RADIUS_TOLERANCE: 0.00005 in, 0.00127 mm (R-arc reach, zero-radius test).
RADIUS_TOL = {1.0: 0.00127, 25.4: 0.00005 * 25.4}
#: LinuxCNC G83_RAPID_DELTA / G73 retract: 0.010 in.
PECK_RAPID_DELTA = 0.254
ROW = 30  # numbers per row in the flat buffer
BATCH_LINES = 8192  # lines read (and fast-tokenized) at a time


class _NoBatch:
    """Stands for a FastBatch where the fast tokenizer is off (or before the first batch): no lines."""

    rows: tuple = ()
    hot_mask: tuple = ()
    run_end: tuple = ()

    def __len__(self) -> int:
        return 0

    def block(self, i: int) -> None:
        return None


_NO_BATCH = _NoBatch()
STREAK_ROWS = 16384  # hot rows collected before they are turned into full rows
MAX_CALL_DEPTH = 200
MAX_TURNS = 10_000

# Modal groups (LinuxCNC rs274ngc), keyed by 10×G number.
G_GROUP = {0: 1, 10: 1, 20: 1, 30: 1, 40: 0, 100: 0, 170: 2, 180: 2, 190: 2, 200: 6, 210: 6, 280: 0, 281: 0}
G_GROUP.update({300: 0, 301: 0, 400: 7, 410: 7, 420: 7, 430: 8, 431: 8, 490: 8, 530: 0})
G_GROUP.update({c: 12 for c in (540, 550, 560, 570, 580, 590, 591, 592, 593)})
G_GROUP.update({610: 13, 611: 13, 640: 13, 730: 1, 800: 1, 900: 3, 910: 3, 901: 4, 911: 4})
G_GROUP.update({c: 1 for c in range(810, 900, 10)})
G_GROUP.update({411: 7, 421: 7})
G_GROUP.update({50: 1, 51: 1, 52: 1, 53: 1, 330: 1, 331: 1, 382: 1, 383: 1, 384: 1, 385: 1, 960: 14})
G_GROUP.update({520: 0, 920: 0, 921: 0, 922: 0, 923: 0, 930: 5, 940: 5, 950: 5, 970: 14, 980: 10, 990: 10})
UNSUPPORTED_G = {
    70: "G7 lathe diameter mode (lathe-only)",
    80: "G8 lathe radius mode (lathe-only)",
    150: "G15 polar coordinates",
    160: "G16 polar coordinates",
    171: "G17.1 UV plane",
    181: "G18.1 WU plane",
    191: "G19.1 VW plane",
    432: "G43.2 additional tool length offset",
    700: "G70 lathe finishing cycle (lathe-only)",
    710: "G71 lathe roughing cycle (lathe-only)",
    711: "G71.1 lathe roughing cycle (lathe-only)",
    712: "G71.2 lathe roughing cycle (lathe-only)",
    720: "G72 lathe facing cycle (lathe-only)",
    721: "G72.1 lathe facing cycle (lathe-only)",
    722: "G72.2 lathe facing cycle (lathe-only)",
    740: "G74 left-hand tapping cycle",
    760: "G76 lathe threading cycle (lathe-only)",
}
M_GROUP = {0: 4, 1: 4, 2: 4, 30: 4, 60: 4, 6: 6, 61: 6, 3: 7, 4: 7, 5: 7, 7: 8, 8: 8, 9: 8}
M_GROUP.update({48: 9, 49: 9, 50: 9, 51: 9, 52: 9, 53: 9, 98: 10, 99: 10})
M_GROUP.update({c: 5 for c in range(62, 69)})
M_GROUP.update({c: 11 for c in range(100, 200)})
M_GROUP.update({19: 7, 70: 12, 71: 12, 72: 12, 73: 12})
#: The modal state M70/M73 save and M72 restores (LinuxCNC "Save Modal State").
SAVED_STATE = (
    "units", "incremental", "arc_abs", "plane", "feed_mode", "inverse_time", "feed", "feed_rev", "spindle",
    "spindle_on", "s_set", "rpm", "wcs_idx", "retract_r",
)  # fmt: skip
M_TEXT = {
    0: "program pause (M0)",
    1: "optional pause (M1)",
    3: "spindle clockwise (M3)",
    4: "spindle counter-clockwise (M4)",
    5: "spindle stop (M5)",
    7: "mist coolant on (M7)",
    8: "flood coolant on (M8)",
    9: "coolant off (M9)",
    60: "pallet change pause (M60)",
}
AXES = "XYZABC"
_HOT_LETTERS = frozenset("XYZGFN")
CYCLES = frozenset((730, 810, 820, 830, 840, 850, 860, 870, 880, 890))
# Plane → (first, second, normal) axis indices; (first, second, normal) is right-handed.
PLANE_AXES = {2: (0, 1, 2), 1: (2, 0, 1), 0: (1, 2, 0)}
_OWORD_RE = re.compile(r"^\s*(?:/\s*)?[oO]\s*(\d+|<[^>]*>)\s*([a-zA-Z][a-zA-Z \t]*)?")
#: A line that may be an o-word line, searched in ``"\n" + "\n".join(lines)``: after the newline, blanks and a
#: ``/``, an o. Every line ``_OWORD_RE`` matches has one (``\s`` less the newline: it stays within a line). The
#: leading newline, not ``^`` with re.MULTILINE, lets the regex engine skip to newlines (3x faster).
_MAYBE_OWORD = re.compile(r"\n[^\S\n]*(?:/[^\S\n]*)?[oO]")


def _gname(code: int) -> str:
    return f"G{code // 10}" if code % 10 == 0 else f"G{code // 10}.{code % 10}"


def _fmt(v: float) -> str:
    return f"{v:.4f}"


class _Frame:
    """A subroutine call (o-word or M98)."""

    __slots__ = (
        "auto_restore", "kind", "label", "line", "loops", "remaining", "ret", "saved_named", "saved_numbered",
        "start",
    )  # fmt: skip

    def __init__(self, kind, label, ret, start, remaining, saved_numbered, saved_named, loops, line):
        self.kind = kind
        self.label = label
        self.ret = ret
        self.start = start
        self.remaining = remaining
        self.saved_numbered = saved_numbered
        self.saved_named = saved_named
        self.loops = loops
        self.line = line
        self.auto_restore = None


class _End(Exception):
    """Program end (M2, M30, closing %, M99 in the main program)."""


#: Default budget of executed blocks (every pass of a loop counts): about 15 s of a loop-heavy program on one core
#: of a small machine, so an endless loop ends with an error well within 30 s; real programs with millions of
#: executed blocks raise it (``max_blocks``, the CLI's ``--max-blocks``).
DEFAULT_MAX_BLOCKS = 5_000_000

#: Streaks of hot rows up to this many are materialized in Python floats, not numpy (same numbers, less overhead).
SCALAR_STREAK = 16

#: Runs of at least this many hot lines are executed at once with numpy (Interpreter._vector_run); shorter ones,
#: such as a loop's body, line by line.
VECTOR_RUN = 48

"""Interpolate the moves of an NC program into poses at a step length and a chord tolerance.

:func:`interpolate` turns a :class:`~gcode_stiffness.ncprogram.moves.MoveTable` (one row per straight move, arc,
canned-cycle leg or dwell, from :mod:`gcode_stiffness.ncprogram`) into a :class:`Toolpath`: N steps of
the controlled point with their NC line, motion, feed, cumulative time and unit feed direction. It is
vectorised over moves: per-move segment counts, ``np.repeat`` to the steps, lines and arcs evaluated in
bulk. :func:`iter_interpolate` does the same chunk by chunk for programs too large to hold at once.

Steps
-----
Move ``i`` is cut into ``n_i`` segments and contributes the ``n_i`` poses at the ends of its segments,
at arc parameters ``s = k / n_i``, ``k = 1 … n_i`` (so a move's last step is its end point). With
``include_start`` the path begins with one more step, the start of the first move (``s = 0``, belonging
to move 0). A move's start is the previous move's end, so no point is repeated; where consecutive rows are
in different frames (G53 rows are in the machine frame) the boundary point is the previous row's last
step, in that row's frame.

* straight moves (rapid, feed, cycle legs): ``n_i = max(1, ceil(L / step_mm))`` with ``L`` the length of
  the position change; with ``step_rad`` also ``ceil(max |Δa|, |Δb|, |Δc| / step_rad)`` so rotary-only
  moves can be subdivided;
* arcs and helices: the larger of the count from the step length (on the helix length) and the count
  from the chord tolerance. Poses lie on the arc, so a chord of angle θ deviates from it by the sagitta
  ``r (1 - cos(θ/2))``; keeping that ≤ ``chord_tol_mm`` gives ``θ ≤ 2 acos(1 - e/r)`` (with ``r`` the larger
  of the start and end radius), and never more than 120° (at least three segments per turn, as CAMotics).
  CAMotics' ``4 atan(√(e/r))`` is the same bound for chords that straddle an enlarged arc; we keep the
  vertices on the programmed arc instead;
* dwells and zero-length moves: one step (at the end point).

Geometry
--------
An arc is evaluated in its plane axes ``(u, v)`` with normal ``w``: G17 ``(x, y; z)``, G18 ``(z, x; y)``,
G19 ``(y, z; x)``, so ``u × v = w`` and ``direction = +1`` (G3) is counter-clockwise seen down ``+w``
in all three planes (the :mod:`~gcode_stiffness.ncprogram.moves` convention). The swept angle is the angle from
the start to the end radius vector in the arc's direction in ``(0, 2π]`` (a zero angle, start equal to
end, is a full circle) plus ``2π`` per extra turn. The radius goes linearly from the start radius to the
end radius (a spiral when the interpreter accepted a small mismatch, so the path ends exactly at the end
point), the normal coordinate (helix) and the rotary axes linearly in the arc parameter.

Orientation ``(a, b, c)`` is interpolated linearly in the angles on every kind of move. That is what a
controller with rotary axes does joint-wise; for large orientation changes it is not the shortest
rotation (not a slerp), but it reproduces the programmed A/B/C at every step.

Tangent
-------
``tangent`` is the unit derivative of the position with respect to the arc parameter of the move the step
belongs to: constant on a straight move, analytic on an arc (``d/ds`` of the helix or spiral). A step that
ends one move and starts the next (a corner) belongs to the earlier move, so it carries the **incoming**
tangent; the optional first step carries the tangent of the first move at its start. Moves that do not
change the position (rotary-only moves, dwells, zero-length moves) have NaN tangents.

Time
----
``t`` is the cumulative time at each step [s]: each move's ``duration`` is spread over it in proportion to
the arc parameter, which is proportional to length on straight moves, circles and helices (for a spiral it
is the parameter, not the exact length). A dwell adds its time at its single step.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, fields
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from gcode_stiffness.ncprogram.moves import ARC, DWELL, MOTION_NAMES, MoveTable
from gcode_stiffness.units import DEG_PER_RAD

if TYPE_CHECKING:  # imported in to_frame: the command line starts without pandas
    import pandas as pd

__all__ = ["COLUMNS", "MAX_STEPS", "PLUNGE_ANGLE_DEG", "STEP_KINDS", "Toolpath", "interpolate", "iter_interpolate"]

#: Largest interpolated path allowed by default (about 120 bytes a step in a tool path, a few hundred in an
#: evaluation): a mistyped step or tolerance is an error, not an hour of work. Streamed runs apply it per chunk of the
#: program. The evaluation settings take their default from here (:data:`gcode_stiffness.evaluate.settings.MAX_STEPS`).
MAX_STEPS = 10_000_000

#: Step kinds (:attr:`Toolpath.kind`): a step that is not at feed rate (``rapid``: rapids and the rapid legs of
#: canned cycles), a feed step across the tool (``contour``), a feed step along the tool axis (``plunge``), a feed
#: leg of a canned cycle (``cycle``: drilling, boring, tapping), a dwell (``dwell``).
STEP_RAPID, STEP_CONTOUR, STEP_PLUNGE, STEP_CYCLE, STEP_DWELL = 0, 1, 2, 3, 4
STEP_KINDS = ("rapid", "contour", "plunge", "cycle", "dwell")
#: A feed step is a plunge when its direction is within this angle of the tool axis [deg]: it moves more along the
#: tool than across it, so a tangential load is mostly axial (where a hexapod is about twice as stiff).
PLUNGE_ANGLE_DEG = 45.0

#: Columns of :meth:`Toolpath.to_frame` and of ``gcode-stiffness toolpath``.
COLUMNS = ("step", "line", "motion", "x", "y", "z", "a", "b", "c", "feed", "t", "tx", "ty", "tz")

# In-plane axes (u, v) for plane normal w = 0 (G19), 1 (G18), 2 (G17): u × v = w.
_PLANE_U = np.array([1, 2, 0])
_PLANE_V = np.array([2, 0, 1])
# Smallest segment angle count per turn (CAMotics uses 3 too).
_MAX_SEGMENT_ANGLE = 2.0 * math.pi / 3.0
# In-plane start–end distance below which an arc is a full circle [mm]. Far below any programmable
# resolution (1e-4 mm) and far above the rounding of unit conversions.
_FULL_CIRCLE_TOL_MM = 1e-9


@dataclass(frozen=True)
class Toolpath:
    """N interpolated steps of an NC program, as parallel arrays.

    Attributes
    ----------
    poses : ndarray, shape (N, 6)
        Controlled-point poses ``(x, y, z, a, b, c)``, in the placement frame or, where
        ``in_machine_frame``, the machine frame [mm, rad].
    in_machine_frame : ndarray of bool, shape (N,)
        The step's pose is in the machine frame (G53, G28/G30 moves), not the placement frame.
    line : ndarray of int64, shape (N,)
        1-based NC line of the move the step belongs to.
    motion : ndarray of int8, shape (N,)
        Motion kind of that move (:data:`gcode_stiffness.ncprogram.moves.MOTION_NAMES`).
    cutting : ndarray of bool, shape (N,)
        The move is at feed rate (feed, arc, cycle feed legs).
    feed : ndarray, shape (N,)
        Programmed feed [mm/min]; NaN for rapids and dwells.
    t : ndarray, shape (N,)
        Cumulative time at the step [s].
    tangent : ndarray, shape (N, 3)
        Unit feed direction of the position, same frame as ``poses``; NaN where the position does not
        change (rotary-only moves, dwells). At a corner: the incoming move's direction (module docstring).
    tool_length : ndarray, shape (N,)
        Tool length offset in force [mm] (already included in ``poses``).
    tool : ndarray of int32, shape (N,)
        Tool number in the spindle.
    spindle_rpm : ndarray, shape (N,)
        Spindle speed [rev/min]: S while M3/M4 turn the spindle, 0 when stopped, NaN when no S was programmed
        (:attr:`MoveTable.spindle_rpm <gcode_stiffness.ncprogram.moves.MoveTable>`).
    feed_mode : ndarray of int16, shape (N,)
        94 (G94), 93 (G93 inverse time) or 95 (G95 per revolution); ``feed`` is mm/min in all three.
    move_index : ndarray of int64, shape (N,)
        Row of the :class:`~gcode_stiffness.ncprogram.moves.MoveTable` the step belongs to.
    source : str or None
        File name of the program.
    """

    poses: NDArray[np.float64]
    in_machine_frame: NDArray[np.bool_]
    line: NDArray[np.int64]
    motion: NDArray[np.int8]
    cutting: NDArray[np.bool_]
    feed: NDArray[np.float64]
    t: NDArray[np.float64]
    tangent: NDArray[np.float64]
    tool_length: NDArray[np.float64]
    tool: NDArray[np.int32]
    spindle_rpm: NDArray[np.float64]
    feed_mode: NDArray[np.int16]
    move_index: NDArray[np.int64]
    source: str | None = None

    def __len__(self) -> int:
        return int(self.line.shape[0])

    @cached_property
    def kind(self) -> NDArray[np.int8]:
        """What each step does, shape (N,): an index into :data:`STEP_KINDS` (computed once, on first use).

        From the motion and the feed direction against the tool axis ``R(a, b, c)·[0, 0, 1]`` of the step's pose
        (both in the step's frame, so a placement or a spindle yaw does not change it): a feed or arc step whose
        direction is within :data:`PLUNGE_ANGLE_DEG` of the tool axis, either way, is a ``plunge``; other feed and
        arc steps (and those with no direction: rotary-only moves) are ``contour``; feed legs of canned cycles are
        ``cycle``; dwells ``dwell``; the rest (not at feed rate) ``rapid``.
        """
        from gcode_stiffness.frames import tool_axes
        from gcode_stiffness.ncprogram.moves import CYCLE

        kind = np.full(len(self), STEP_RAPID, dtype=np.int8)
        cut = np.asarray(self.cutting, dtype=bool)
        feed = cut & (self.motion != CYCLE) & (self.motion != DWELL)
        kind[feed] = STEP_CONTOUR
        kind[cut & (self.motion == CYCLE)] = STEP_CYCLE
        kind[self.motion == DWELL] = STEP_DWELL
        rows = np.flatnonzero(feed)
        if rows.size:
            if np.any(self.poses[:, 3]) or np.any(self.poses[:, 4]):
                along = np.abs(np.einsum("ij,ij->i", tool_axes(self.poses[rows]), self.tangent[rows]))  # R·ẑ
            else:  # no tilt anywhere: the axis is ẑ, and ẑ·t is t_z exactly
                along = np.abs(self.tangent[rows, 2])
            with np.errstate(invalid="ignore"):
                plunge = along >= math.cos(math.radians(PLUNGE_ANGLE_DEG)) - 1e-12  # NaN (no direction): contour
            kind[rows[plunge]] = STEP_PLUNGE
        kind.setflags(write=False)
        return kind

    @staticmethod
    def concat(paths: Sequence[Toolpath]) -> Toolpath:
        """Join the tool paths of consecutive chunks (e.g. from :func:`iter_interpolate`) into one.

        Raises
        ------
        ValueError
            If ``paths`` is empty.
        """
        if not paths:
            raise ValueError("concat needs at least one tool path")
        names = [f.name for f in fields(Toolpath) if f.name != "source"]
        columns = {name: np.concatenate([getattr(p, name) for p in paths]) for name in names}
        for arr in columns.values():
            arr.setflags(write=False)
        return Toolpath(source=paths[0].source, **columns)

    def to_frame(self) -> pd.DataFrame:
        """The steps as a DataFrame with the columns of :data:`COLUMNS` (the CLI's output).

        ``step`` counts from 0; ``motion`` is the name (``"rapid"``, ``"feed"``, ``"arc"``, ``"cycle"``,
        ``"dwell"``); ``x, y, z`` [mm]; ``a, b, c`` **in degrees** (this is an output edge); ``feed``
        [mm/min]; ``t`` [s]; ``tx, ty, tz`` the unit tangent.
        """
        import pandas as pd  # imported here: the command line starts without it

        names = np.asarray(MOTION_NAMES, dtype=object)
        return pd.DataFrame(
            {
                "step": np.arange(len(self), dtype=np.int64),
                "line": self.line,
                "motion": names[self.motion],
                "x": self.poses[:, 0],
                "y": self.poses[:, 1],
                "z": self.poses[:, 2],
                "a": self.poses[:, 3] * DEG_PER_RAD,
                "b": self.poses[:, 4] * DEG_PER_RAD,
                "c": self.poses[:, 5] * DEG_PER_RAD,
                "feed": self.feed,
                "t": self.t,
                "tx": self.tangent[:, 0],
                "ty": self.tangent[:, 1],
                "tz": self.tangent[:, 2],
            },
            columns=list(COLUMNS),
        )


def _arc_geometry(moves: MoveTable, arc: NDArray[np.bool_]):
    """Per-arc plane axes, centre, start angle, swept angle, radii and normal travel (arc rows only)."""
    idx = np.flatnonzero(arc)
    w = moves.plane_axis[idx].astype(np.int64)
    u = _PLANE_U[w]
    v = _PLANE_V[w]
    start = moves.start[idx]
    end = moves.end[idx]
    center = moves.center[idx]
    rows = np.arange(idx.size)
    su = start[rows, u] - center[rows, u]
    sv = start[rows, v] - center[rows, v]
    eu = end[rows, u] - center[rows, u]
    ev = end[rows, v] - center[rows, v]
    r0 = np.hypot(su, sv)
    r1 = np.hypot(eu, ev)
    theta0 = np.arctan2(sv, su)
    direction = moves.direction[idx].astype(float)
    # Angle from start to end in the arc's direction, in [0, 2π).
    sweep = np.mod(direction * (np.arctan2(ev, eu) - theta0), 2.0 * np.pi)
    full = np.hypot(eu - su, ev - sv) <= _FULL_CIRCLE_TOL_MM
    sweep = np.where(full, 2.0 * np.pi, sweep)
    sweep = direction * (sweep + 2.0 * np.pi * moves.turns[idx])
    h = end[rows, w] - start[rows, w]
    return idx, u, v, w, center, theta0, sweep, r0, r1, h


def _check_options(step_mm: float, chord_tol_mm: float, step_rad: float | None) -> None:
    if not (math.isfinite(step_mm) and step_mm > 0):
        raise ValueError(f"step_mm must be a positive finite length, got {step_mm!r}")
    if not (math.isfinite(chord_tol_mm) and chord_tol_mm > 0):
        raise ValueError(f"chord_tol_mm must be a positive finite length, got {chord_tol_mm!r}")
    if step_rad is not None and not (math.isfinite(step_rad) and step_rad > 0):
        raise ValueError(f"step_rad must be a positive finite angle, got {step_rad!r}")


class TooManyStepsError(ValueError):
    """The step and chord tolerance asked for would cut the path into more than ``max_steps`` steps.

    Raised before any step is made. ``reason`` says how many steps it would be and the budget; ``str()`` adds
    that ``max_steps`` raises it.
    """

    def __init__(self, reason: str) -> None:
        self.reason = reason
        super().__init__(f"{reason} (raise it with max_steps)")


def _count_text(count: float) -> str:
    """A step count for a message: exact below 10¹², else three digits; "an unbounded number of" for inf/NaN."""
    if not math.isfinite(count):
        return "an unbounded number of"
    return f"{int(count):,}" if count < 1e12 else f"{count:.3g}"


def interpolate(
    moves: MoveTable,
    *,
    step_mm: float = 1.0,
    chord_tol_mm: float = 0.01,
    step_rad: float | None = None,
    include_start: bool = True,
    t_start: float = 0.0,
    move_index_start: int = 0,
    max_steps: int = MAX_STEPS,
) -> Toolpath:
    """Interpolate moves into steps (see the module docstring for the rules).

    Parameters
    ----------
    moves : MoveTable
        M moves of a program (or one chunk of it).
    step_mm : float
        Largest distance between consecutive steps along a move [mm].
    chord_tol_mm : float
        Largest distance between an arc and the chord between consecutive steps [mm].
    step_rad : float or None
        Largest change of any of a, b, c between consecutive steps [rad]; ``None``: no angular limit.
    include_start : bool
        Begin with a step at the start of the first move.
    t_start : float
        Time at the start of the first move [s] (for chunked interpolation).
    move_index_start : int
        Row number of the first move in the whole program (for chunked interpolation).
    max_steps : int
        Refuse to produce more steps than this (about 120 bytes each): a guard against a mistyped tolerance;
        interpolate long programs chunk by chunk with :func:`iter_interpolate`.

    Returns
    -------
    Toolpath
        ``include_start + Σ n_i`` steps.

    Raises
    ------
    ValueError
        If a step or tolerance is not positive and finite.
    TooManyStepsError
        (a ValueError) If the path would exceed ``max_steps``.
    """
    plan = _plan(moves, step_mm, chord_tol_mm, step_rad, max_steps)
    lead = 1 if (include_start and len(moves) > 0) else 0
    plan.check_total(lead, max_steps)
    return _emit(moves, plan, lead, 0, plan.total, t_start, move_index_start)


@dataclass(frozen=True)
class _Plan:
    """Per-move step counts and geometry of a move table (what :func:`_emit` cuts into steps)."""

    n: NDArray[np.int64]
    delta: NDArray[np.float64]
    length: NDArray[np.float64]
    geometry: tuple | None
    line: NDArray[np.int64]

    @property
    def total(self) -> int:
        return int(self.n.sum())

    def check_total(self, lead: int, max_steps: int) -> None:
        n = self.n
        total = lead + self.total
        if total > max_steps:
            worst = int(np.argmax(n))
            raise TooManyStepsError(
                f"{_count_text(total)} steps (NC line {int(self.line[worst])} alone {int(n[worst]):,}), over the "
                f"budget of {max_steps:,} steps: use a larger step or chord tolerance"
            )


def _plan(moves: MoveTable, step_mm: float, chord_tol_mm: float, step_rad: float | None, max_steps: int) -> _Plan:
    """Step counts per move (module docstring), checked against the budget before any step exists."""
    _check_options(step_mm, chord_tol_mm, step_rad)
    start = moves.start
    end = moves.end
    delta = end - start
    length = np.linalg.norm(delta[:, :3], axis=1)
    arc = moves.motion == ARC
    count = np.ceil(length / step_mm)
    if step_rad is not None:
        count = np.maximum(count, np.ceil(np.max(np.abs(delta[:, 3:]), axis=1, initial=0.0) / step_rad))
    geometry = None
    if arc.any():
        geometry = _arc_geometry(moves, arc)
        idx, _u, _v, _w, _c, _t0, sweep, r0, r1, h = geometry
        r_max = np.maximum(r0, r1)
        r_mean = 0.5 * (r0 + r1)
        arc_len = np.hypot(r_mean * sweep, h)
        length = length.copy()
        length[idx] = arc_len
        cos_half = np.clip(1.0 - chord_tol_mm / np.maximum(r_max, 1e-300), -1.0, 1.0)
        seg_angle = np.minimum(2.0 * np.arccos(cos_half), _MAX_SEGMENT_ANGLE)
        with np.errstate(divide="ignore"):  # a tolerance below the float resolution of r: infinitely many
            n_chord = np.ceil(np.abs(sweep) / seg_angle)
        n_step = np.ceil(arc_len / step_mm)
        if step_rad is not None:
            n_step = np.maximum(n_step, count[idx])
        count[idx] = np.maximum(n_chord, n_step)
    count[moves.motion == DWELL] = 1
    count = np.maximum(count, 1)
    # The budget is checked on the counts, before any step is allocated.
    too_many = ~(count <= max_steps)  # also NaN and inf
    if too_many.any():
        worst = int(np.argmax(np.where(too_many, np.nan_to_num(count, nan=np.inf), -1.0)))
        raise TooManyStepsError(
            f"NC line {int(moves.line[worst])} alone would need {_count_text(float(count[worst]))} steps, over the "
            f"budget of {max_steps:,} steps: use a larger step or chord tolerance"
        )
    return _Plan(count.astype(np.int64), delta, length, geometry, moves.line)


def _emit(
    moves: MoveTable, plan: _Plan, lead: int, first: int, stop: int, t_start: float, move_index_start: int
) -> Toolpath:
    """The steps ``first`` … ``stop - 1`` of the moves (0-based over the steps after the optional start step), after
    ``lead`` (0 or 1) start steps. Any cut gives the same values as the whole: ``s = k / n_i`` per step."""
    m = len(moves)
    n = plan.n
    start, end, delta, length, geometry = moves.start, moves.end, plan.delta, plan.length, plan.geometry
    arc = moves.motion == ARC
    count = stop - first
    total = lead + count
    move_of_step = np.empty(total, dtype=np.int64)
    s = np.empty(total)
    if lead:
        move_of_step[0] = 0
        s[0] = 0.0
    if count:
        # the moves the range touches, and in each the step numbers k (1-based) it takes
        cum = np.cumsum(n)
        first_of_move = cum - n
        i0 = int(np.searchsorted(cum, first, side="right"))
        i1 = int(np.searchsorted(cum, stop - 1, side="right"))
        rows = np.arange(i0, i1 + 1, dtype=np.int64)
        lo = np.maximum(first - first_of_move[rows], 0)
        hi = np.minimum(stop - first_of_move[rows], n[rows])
        taken = hi - lo
        move_of_step[lead:] = np.repeat(rows, taken)
        k = np.arange(count, dtype=np.int64) - np.repeat(np.cumsum(taken) - taken, taken) + np.repeat(lo, taken) + 1
        s[lead:] = k / n[move_of_step[lead:]]

    sc = s[:, None]
    poses = start[move_of_step] + sc * delta[move_of_step]
    line_dir = np.full((m, 3), np.nan)
    moving = length > 0
    line_dir[moving] = delta[moving, :3] / length[moving, None]
    tangent = line_dir[move_of_step]

    if geometry is not None:
        idx, u, v, w, center, theta0, sweep, r0, r1, h = geometry
        arc_slot = np.full(m, -1, dtype=np.int64)
        arc_slot[idx] = np.arange(idx.size)
        steps = np.flatnonzero(arc[move_of_step])
        j = arc_slot[move_of_step[steps]]
        sj = s[steps]
        theta = theta0[j] + sweep[j] * sj
        dr = r1[j] - r0[j]
        r = r0[j] + dr * sj
        cos_t, sin_t = np.cos(theta), np.sin(theta)
        uj, vj, wj = u[j], v[j], w[j]
        cj = center[j]
        rows = np.arange(j.size)
        poses[steps, uj] = cj[rows, uj] + r * cos_t
        poses[steps, vj] = cj[rows, vj] + r * sin_t
        # d/ds of (u, v, w): the spiral radius, the rotation and the helix pitch.
        d = np.empty((j.size, 3))
        d[rows, uj] = dr * cos_t - r * sweep[j] * sin_t
        d[rows, vj] = dr * sin_t + r * sweep[j] * cos_t
        d[rows, wj] = h[j]
        norm = np.linalg.norm(d, axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            tangent[steps] = np.where(norm[:, None] > 0, d / norm[:, None], np.nan)

    # A move's last step is its programmed end pose exactly (start + 1·(end − start) can be off by an ulp,
    # and cos/sin of the end angle by more).
    last = s == 1.0
    poses[last] = end[move_of_step[last]]
    t_before = t_start + np.cumsum(moves.duration) - moves.duration
    t = t_before[move_of_step] + s * moves.duration[move_of_step]
    columns = {
        "poses": poses,
        "in_machine_frame": moves.in_machine_frame[move_of_step],
        "line": moves.line[move_of_step],
        "motion": moves.motion[move_of_step],
        "cutting": moves.cutting[move_of_step],
        "feed": moves.feed[move_of_step],
        "t": t,
        "tangent": tangent,
        "tool_length": moves.tool_length[move_of_step],
        "tool": moves.tool[move_of_step],
        "spindle_rpm": moves.spindle_rpm[move_of_step],
        "feed_mode": moves.feed_mode[move_of_step],
        "move_index": move_of_step + move_index_start,
    }
    for arr in columns.values():
        arr.setflags(write=False)  # read-only like MoveTable's columns
    return Toolpath(source=moves.source, **columns)


#: Steps per tool path that :func:`iter_interpolate` yields at most: a single move of millions of steps (a helix of
#: many turns) comes out in pieces, so a streamed run's memory is bounded by this, not by the program.
CHUNK_STEPS = 1 << 18


def iter_interpolate(
    chunks: Iterable[MoveTable],
    *,
    step_mm: float = 1.0,
    chord_tol_mm: float = 0.01,
    step_rad: float | None = None,
    include_start: bool = True,
    max_steps: int = MAX_STEPS,
    chunk_steps: int = CHUNK_STEPS,
) -> Iterator[Toolpath]:
    """Interpolate consecutive chunks of one program, in tool paths of at most ``chunk_steps`` steps.

    The concatenation of the yielded tool paths equals ``interpolate`` of the concatenated chunks: time
    and move indices continue across chunks, only the first non-empty chunk gets the start step, and a move cut
    between two tool paths has the same steps as whole.

    Parameters
    ----------
    chunks : iterable of MoveTable
        Consecutive pieces of one program's move table (e.g. from a streaming reader).
    step_mm, chord_tol_mm, step_rad, include_start, max_steps
        As for :func:`interpolate` (``max_steps`` per chunk of moves, checked before any of its steps is made).
    chunk_steps : int
        Most steps per yielded tool path [steps] (:data:`CHUNK_STEPS`).

    Yields
    ------
    Toolpath
        The steps of each chunk, in pieces of at most ``chunk_steps`` (an empty chunk gives one empty tool path).
    """
    _check_options(step_mm, chord_tol_mm, step_rad)
    if isinstance(chunk_steps, bool) or not isinstance(chunk_steps, int) or chunk_steps < 1:
        raise ValueError(f"chunk_steps must be a whole number >= 1, got {chunk_steps!r}")
    t0 = 0.0
    offset = 0
    first = include_start
    for chunk in chunks:
        plan = _plan(chunk, step_mm, chord_tol_mm, step_rad, max_steps)
        lead = 1 if (first and len(chunk) > 0) else 0
        plan.check_total(lead, max_steps)
        total = plan.total
        if lead + total <= chunk_steps:
            yield _emit(chunk, plan, lead, 0, total, t0, offset)
        else:
            at = 0
            while at < total:
                stop = min(total, at + chunk_steps - lead)
                yield _emit(chunk, plan, lead, at, stop, t0, offset)
                at, lead = stop, 0
        if len(chunk):
            first = False
            t0 = t0 + float(np.sum(chunk.duration))
            offset += len(chunk)

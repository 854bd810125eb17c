"""Load directions at every step: the load rules, their one text grammar, and the one tangent filler.

Load rules (:class:`LoadSpec`)
------------------------------
``tangential`` (default, as the paper)
    Along the feed direction at the step: the tool path's unit tangent (the incoming move's direction at
    a corner: a corner step belongs to the move that ends there, so the stiffness there is the one the
    cut arriving at the corner sees; the paper notes the discontinuities the direction change causes).
    Steps whose position does not change (dwells, rotary-only moves) take a filled tangent
    (:func:`tangent_sources`). Since ``k`` along ``d`` equals ``k`` along ``−d``, the sign is immaterial.
``x``, ``y``, ``z``, or a vector ``DX,DY,DZ``
    A fixed direction in the machine frame.
``radial``
    In the plane perpendicular to the spindle axis, from the tool toward a point (default: the machine
    axis ``x = y = 0``), as the paper's Fig. 8 ("a planar force vector in the direction from the current
    position of the spindle to the center of the workspace"). Undefined (NaN) exactly at the point.
``cutting``
    A simple milling-force model: ``F = F_t·(−T) + F_r·R + F_a·A`` with ``T`` the feed direction, ``A`` the
    tool axis (from the tip toward the spindle) and ``R = A × T`` the radial direction to the left of the
    feed; the ratios ``(F_t, F_r, F_a)`` default to ``(1, 0.3, 0.2)``, typical of end milling (the radial
    and axial components a fraction of the tangential one). The stiffness is along the resulting direction.

The text grammar (:meth:`LoadSpec.parse`, used by the command line, the configuration file and the pytest
plugin): ``tangential``, ``x``, ``y``, ``z``, ``DX,DY,DZ``, ``radial``, ``radial:X,Y`` [mm], ``cutting``,
``cutting:FT,FR,FA``.

Filling tangents
----------------
A step with no feed direction of its own takes the last defined tangent of a *cutting* step before it (or the
last one of an earlier chunk of the same program, ``previous``; the first one after it when there is none
before), so a dwell or a zero-length move inside a cut is loaded like the cut, never like the rapid that brought
the tool there. :func:`tangent_sources` computes, once per path, the step whose tangent each step takes; the
gather happens per chunk (:func:`fill_tangents`), after the tangents were turned into the machine frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from gcode_stiffness.errors import ParameterError
from gcode_stiffness.frames import tool_axes
from gcode_stiffness.machine.spec import MachineSpec

Array = NDArray[np.float64]
LoadMode = Literal["tangential", "x", "y", "z", "vector", "radial", "cutting"]
LOAD_MODES = ("tangential", "x", "y", "z", "vector", "radial", "cutting")
#: Load rules that need a feed direction (meaningless on a stiffness map).
FEED_LOADS = ("tangential", "cutting")

LOAD_GRAMMAR = "tangential, x, y, z, DX,DY,DZ, radial[:X,Y] or cutting[:FT,FR,FA]"


@dataclass(frozen=True)
class LoadSpec:
    """How the load direction is chosen at each step (module docstring).

    Attributes
    ----------
    mode : str
        One of :data:`LOAD_MODES`.
    vector : tuple of 3 floats
        The direction for ``vector`` (machine frame).
    point : tuple of 2 floats
        The ``(x, y)`` the ``radial`` load points to [mm].
    ratios : tuple of 3 floats
        ``(F_t, F_r, F_a)`` of the ``cutting`` model.
    """

    mode: LoadMode = "tangential"
    vector: tuple[float, float, float] = (1.0, 0.0, 0.0)
    point: tuple[float, float] = (0.0, 0.0)
    ratios: tuple[float, float, float] = (1.0, 0.3, 0.2)

    def __post_init__(self) -> None:
        if self.mode not in LOAD_MODES:
            raise ParameterError("load", f"mode must be one of {', '.join(LOAD_MODES)}, got {self.mode!r}")
        for name, values in (("vector", self.vector), ("point", self.point), ("ratios", self.ratios)):
            if not all(isinstance(v, int | float) and math.isfinite(v) for v in values):
                raise ParameterError("load", f"{name} must be finite numbers, got {values!r}")
        if self.mode == "vector" and not any(self.vector):
            raise ParameterError("load", "the load vector must not be zero")
        if self.mode == "cutting" and not any(self.ratios):
            raise ParameterError("load", "the force ratios must not all be zero")

    @staticmethod
    def parse(text: str) -> LoadSpec:
        """A load rule from its text form (module docstring).

        Raises
        ------
        ParameterError
            Naming the parameter ``load``, for anything else.
        """
        key = text.strip().lower()
        if key in ("tangential", "x", "y", "z", "radial", "cutting"):
            return LoadSpec(key)  # type: ignore[arg-type]

        def floats(part: str, count: int, what: str) -> tuple[float, ...]:
            try:
                values = tuple(float(p) for p in part.split(","))
            except ValueError:
                raise ParameterError("load", f"expected {what}, got {text!r}") from None
            if len(values) != count or not all(math.isfinite(v) for v in values):
                raise ParameterError("load", f"expected {what}, got {text!r}")
            return values

        if key.startswith("radial:"):
            x, y = floats(key[7:], 2, "radial:X,Y with finite X, Y [mm]")
            return LoadSpec("radial", point=(x, y))
        if key.startswith("cutting:"):
            ft, fr, fa = floats(key[8:], 3, "cutting:FT,FR,FA with finite ratios")
            return LoadSpec("cutting", ratios=(ft, fr, fa))
        dx, dy, dz = floats(key, 3, LOAD_GRAMMAR)
        return LoadSpec("vector", vector=(dx, dy, dz))

    def describe(self) -> str:
        """The rule in words (reports)."""
        if self.mode == "vector":
            return "vector ({:g}, {:g}, {:g})".format(*self.vector)
        if self.mode == "radial":
            return "radial toward ({:g}, {:g})".format(*self.point)
        if self.mode == "cutting":
            return "cutting force model F_t:F_r:F_a = {:g}:{:g}:{:g}".format(*self.ratios)
        return self.mode

    @property
    def needs_feed(self) -> bool:
        """The rule uses the feed direction (``tangential``, ``cutting``)."""
        return self.mode in FEED_LOADS


def load_directions(load: LoadSpec, poses: Array, tangent: Array, machine: MachineSpec) -> Array:
    """Unit load directions in the machine frame.

    Parameters
    ----------
    load : LoadSpec
    poses : ndarray, shape (N, 6)
        Controlled-point poses, machine frame [mm, rad].
    tangent : ndarray, shape (N, 3)
        Feed directions, machine frame (NaN where there is none).
    machine : MachineSpec
        For its spindle axis (platform frame).

    Returns
    -------
    ndarray, shape (N, 3)
        NaN rows where the direction is undefined (no feed direction, a radial load at its point).
    """
    n = poses.shape[0]
    if load.mode in ("x", "y", "z"):
        d = np.zeros((n, 3))
        d[:, "xyz".index(load.mode)] = 1.0
        return d
    if load.mode == "vector":
        v = np.asarray(load.vector, dtype=float)
        v = v / np.max(np.abs(v))  # so that the norm of (1e308, 1e308, 0) does not overflow
        return np.broadcast_to(v / np.linalg.norm(v), (n, 3)).copy()
    if load.mode == "tangential":
        return _normalise(tangent)
    axis = tool_axes(poses, machine.spindle_axis)
    if load.mode == "radial":
        toward = np.zeros((n, 3))
        toward[:, 0] = load.point[0] - poses[:, 0]
        toward[:, 1] = load.point[1] - poses[:, 1]
        # keep only the part perpendicular to the spindle axis ("planar force vector")
        toward -= np.einsum("ni,ni->n", toward, axis)[:, None] * axis
        return _normalise(toward)
    # only the ratios' proportions matter: scaled to a largest of 1, so 1e-310 or 1e300 neither vanish nor overflow
    f_t, f_r, f_a = np.asarray(load.ratios, dtype=float) / np.max(np.abs(load.ratios))
    feed = _normalise(tangent)
    radial = _normalise(np.cross(axis, feed))
    return _normalise(-f_t * feed + f_r * radial + f_a * axis)


def _normalise(v: Array) -> Array:
    """Unit rows; NaN where the largest component is 1e-12 or less (no direction) or not finite.

    Rows whose norm would underflow or overflow (components near 1e-200 or 1e200) are scaled by their largest
    component first, so they keep their direction; the others are divided by their norm as they are.
    """
    # Column by column: numpy's reductions along an axis of length 3 cost four times these (the same values: the
    # norm sums x², y², z² in that order, as ``np.linalg.norm`` does).
    x, y, z = v[:, 0], v[:, 1], v[:, 2]
    with np.errstate(invalid="ignore", divide="ignore", over="ignore", under="ignore"):
        scale = np.maximum(np.maximum(np.abs(x), np.abs(y)), np.abs(z))
        ok = (scale > 1e-12) & np.isfinite(scale)
        norm = np.sqrt(x * x + y * y + z * z)
        out = v / norm[:, None]
        extreme = ok & ~((norm > 1e-150) & (norm < 1e150))
        if extreme.any():
            w = v[extreme] / scale[extreme, None]
            out[extreme] = w / np.linalg.norm(w, axis=1)[:, None]
    out[~ok] = np.nan
    return out


def finite_rows(v: Array) -> NDArray[np.bool_]:
    """Rows of ``v`` (shape (N, 3)) whose three entries are finite, shape (N,) (column by column: four times faster
    than ``np.isfinite(v).all(axis=1)``, whose reduction along an axis of 3 is slow)."""
    return np.isfinite(v[:, 0]) & np.isfinite(v[:, 1]) & np.isfinite(v[:, 2])


def tangent_sources(tangent: Array, cutting: NDArray[np.bool_], *, continues: bool = False) -> NDArray[np.int64] | None:
    """For each step, the step whose tangent it takes (module docstring).

    Parameters
    ----------
    tangent : ndarray, shape (N, 3)
        The steps' own feed directions (NaN rows have none).
    cutting : ndarray of bool, shape (N,)
        Feed-rate steps (the only ones a gap is filled from).
    continues : bool
        The path continues an earlier chunk of the same program that had a cutting tangent: steps before the
        first cutting tangent take that one (index −1) instead of the first one after them.

    Returns
    -------
    ndarray of int64, shape (N,), or None
        Source step per step (itself where it has a tangent; −1: the earlier chunk's); None when nothing needs
        or can be filled.
    """
    own = finite_rows(tangent)
    source = own & cutting
    if own.all() or (not source.any() and not continues):
        return None
    idx = np.where(source, np.arange(own.size), -1)
    np.maximum.accumulate(idx, out=idx)  # last cutting step with a tangent, at or before each step
    if not continues:
        idx[idx < 0] = int(np.argmax(source))  # before the first one: the first one
    return np.where(own, np.arange(own.size), idx)


def filled_rows(
    tangent: Array, in_machine_frame: NDArray[np.bool_], sources: NDArray[np.int64] | None, rows: slice
) -> tuple[Array, NDArray[np.bool_], NDArray[np.bool_] | None]:
    """The tangents the rows ``rows`` take, still in their own frames (turn them with
    :func:`gcode_stiffness.work_offset.directions_to_machine`).

    Parameters
    ----------
    tangent : ndarray, shape (N, 3)
        Every step's own tangent (placement frame, or machine frame where ``in_machine_frame``).
    in_machine_frame : ndarray of bool, shape (N,)
    sources : ndarray of int64, shape (N,), or None
        From :func:`tangent_sources` (None: the rows' own tangents).
    rows : slice

    Returns
    -------
    tangents : ndarray, shape (n, 3)
    in_machine_frame : ndarray of bool, shape (n,)
        The frame of each returned tangent (its source step's).
    from_previous : ndarray of bool, shape (n,), or None
        Rows that take the earlier chunk's tangent (source −1), None when there are none.
    """
    if sources is None:
        return tangent[rows], in_machine_frame[rows], None
    src = sources[rows]
    at = np.maximum(src, 0)
    previous = src < 0
    return tangent[at], in_machine_frame[at], (previous if previous.any() else None)

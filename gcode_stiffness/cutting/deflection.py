"""Cutting force, tool-tip deflection and surface error at every step of a tool path.

Per step, in the machine frame:

* the mean cutting force on the tool ``F`` [N] (:mod:`.forces`, eqs. C3–C5, turned from the book's
  feed/normal/axis frame into the machine frame);
* the tool-tip deflection ``δ = C·F`` [µm], ``C`` the 3×3 translational compliance at the tip [mm/N] of the chosen
  stiffness model (what :func:`gcode_stiffness.machine.stiffness.tip_stiffness` returns as ``.compliance``);
* the **surface error** ``e = −δ·m̂`` [µm], with ``m̂`` the unit vector from the tool into the material across the
  machined surface. **Positive = the tool is pushed away from the material = material left standing (undercut)**;
  negative = overcut.

Which surface (``StepEngagement.surface``, the file's ``surface`` key; ``auto`` by default):

* side milling (``auto``: the material is on one side, ``0 < ae < D``, and the motion is mostly sideways): the
  side wall, ``m̂ = ±ŷ`` in the tool plane normal to the feed, toward the material (``+ŷ``, the left of the feed,
  for up-milling; ``−ŷ`` for down-milling, with an M3 spindle);
* face, slot and plunge (``auto``: material on both sides, or the feed mostly along the tool axis): the floor,
  ``m̂ = −ẑ`` (the material is below the tool), so ``e = δ·ẑ`` with ``ẑ`` the tool axis toward the spindle;
* ``surface = "side"`` on a slot reports the left wall (``m̂ = +ŷ``; the right wall has the opposite error).

Everything is affine in the feed per tooth ``c``: ``F = c·A + B`` (cutting and edge terms), so per step
``e(c) = α c + β`` (``error_slope_um_per_mm`` and ``error_offset_um``), which :mod:`.feed_advice` inverts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gcode_stiffness.cutting.conditions import CuttingConditions, CuttingConditionsError
from gcode_stiffness.cutting.engagement import (
    FLOOR,
    SIDE,
    StepEngagement,
    StepTools,
    engagement_from_conditions,
    loaded_steps,
    step_tools,
)
from gcode_stiffness.cutting.forces import (
    book_frame,
    book_to_machine,
    mean_force_terms,
    plunge_force_terms,
)
from gcode_stiffness.frames import tool_axes
from gcode_stiffness.toolpath import Toolpath
from gcode_stiffness.units import UM_PER_MM
from gcode_stiffness.work_offset import Placement, directions_to_machine, to_machine

__all__ = [
    "COLUMNS",
    "STEP_FIELDS",
    "CuttingResult",
    "CuttingSummary",
    "PreparedCutting",
    "allocate_steps",
    "assemble_result",
    "cutting_response",
    "deflection_um",
    "loaded_steps",
    "machine_directions",
    "per_line_worst",
    "prepare_cutting",
    "resolve_spindle_speed",
    "response_rows",
    "tool_axes",
]

Array = NDArray[np.float64]

#: Per-step output columns, in order (CSV/Parquet names).
COLUMNS = ("force_x_N", "force_y_N", "force_z_N", "defl_x_um", "defl_y_um", "defl_z_um", "surface_error_um")
#: ``CuttingResult.surface_kind`` codes.
NO_SURFACE, SIDE_SURFACE, FLOOR_SURFACE = 0, 1, 2


@dataclass(frozen=True)
class CuttingSummary:
    """Largest |surface error| of a run and where it is.

    Attributes
    ----------
    max_abs_surface_error_um : float
        Largest |e| over the valid engaged steps [µm] (0 when nothing cuts, NaN when no step is valid).
    surface_error_um : float
        The signed error there [µm] (positive: undercut).
    step, line : int
        Step index and NC line (−1 when nothing cuts).
    engaged_steps : int
    invalid_steps : int
        Engaged steps without a valid compliance (singular or unreachable poses): not in the maximum.
    engagement_source : str
    """

    max_abs_surface_error_um: float
    surface_error_um: float
    step: int
    line: int
    engaged_steps: int
    invalid_steps: int
    engagement_source: str

    def to_dict(self) -> dict:
        return dict(self.__dict__)


@dataclass(frozen=True)
class CuttingResult:
    """Forces, deflections and surface errors along a tool path.

    Attributes
    ----------
    force_x_N, force_y_N, force_z_N : ndarray, shape (N,)
        Mean cutting force on the tool, machine frame [N] (0 where the tool does not cut).
    defl_x_um, defl_y_um, defl_z_um : ndarray, shape (N,)
        Tool-tip deflection ``δ = C·F``, machine frame [µm] (NaN where the compliance is NaN).
    surface_error_um : ndarray, shape (N,)
        ``e = −δ·m̂`` [µm], positive = undercut (module docstring); 0 where the tool does not cut.
    surface_normal : ndarray, shape (N, 3)
        ``m̂``, unit, from the tool into the material, machine frame (0 where the tool does not cut).
    surface_kind : ndarray of int8, shape (N,)
        0 none, 1 side wall, 2 floor.
    feed_per_tooth_mm : ndarray, shape (N,)
        ``c = F/(S N)`` [mm/tooth] (0 where the tool does not cut).
    spindle_rpm : ndarray, shape (N,)
        Spindle speed used [rev/min] (program S, else the file's; NaN where not cutting and unknown).
    teeth : ndarray of int64, shape (N,)
    error_slope_um_per_mm : ndarray, shape (N,)
        ``α`` of ``e(c) = α c + β`` [µm per mm/tooth].
    error_offset_um : ndarray, shape (N,)
        ``β`` [µm] (the edge forces' share, independent of feed).
    engaged : ndarray of bool, shape (N,)
        The tool cuts at the step (side or end edges).
    valid : ndarray of bool, shape (N,)
        The compliance is finite at the step.
    lines : ndarray of int64, shape (L,)
        NC lines with an engaged step, ascending.
    line_worst_um : ndarray, shape (L,)
        Per line, the signed surface error of largest magnitude over its valid engaged steps [µm] (NaN: none valid).
    line_worst_step : ndarray of int64, shape (L,)
        The step where it occurs (−1: none valid).
    engagement_source : str
        Which engagement ran (``"conditions file"`` or ``"height map"``).
    step_line : ndarray of int64, shape (N,)
        NC line of each step (the path's).
    """

    force_x_N: Array
    force_y_N: Array
    force_z_N: Array
    defl_x_um: Array
    defl_y_um: Array
    defl_z_um: Array
    surface_error_um: Array
    surface_normal: Array
    surface_kind: NDArray[np.int8]
    feed_per_tooth_mm: Array
    spindle_rpm: Array
    teeth: NDArray[np.int64]
    error_slope_um_per_mm: Array
    error_offset_um: Array
    engaged: NDArray[np.bool_]
    valid: NDArray[np.bool_]
    lines: NDArray[np.int64]
    line_worst_um: Array
    line_worst_step: NDArray[np.int64]
    engagement_source: str

    def __len__(self) -> int:
        return int(self.force_x_N.shape[0])

    def columns(self) -> dict[str, Array]:
        """The per-step output columns (:data:`COLUMNS`), for CSV/Parquet."""
        return {name: getattr(self, name) for name in COLUMNS}

    def summary(self) -> CuttingSummary:
        """Largest |surface error| and where (see :class:`CuttingSummary`)."""
        counted = self.engaged & self.valid
        n_eng = int(np.count_nonzero(self.engaged))
        invalid = n_eng - int(np.count_nonzero(counted))
        if not n_eng:
            return CuttingSummary(0.0, 0.0, -1, -1, 0, 0, self.engagement_source)
        if not counted.any():
            return CuttingSummary(math.nan, math.nan, -1, -1, n_eng, invalid, self.engagement_source)
        idx = np.flatnonzero(counted)
        k = int(idx[np.argmax(np.abs(self.surface_error_um[idx]))])
        return CuttingSummary(
            float(abs(self.surface_error_um[k])),
            float(self.surface_error_um[k]),
            k,
            int(self.step_line[k]),
            n_eng,
            invalid,
            self.engagement_source,
        )

    step_line: NDArray[np.int64]


def machine_directions(
    path: Toolpath,
    placement: Placement | None = None,
    spindle_axis: ArrayLike = (0.0, 0.0, 1.0),
    *,
    poses_in_machine: ArrayLike | None = None,
) -> tuple[Array, Array]:
    """Feed direction and tool axis of every step in the machine frame.

    Parameters
    ----------
    path : Toolpath
        Tangents and orientations in the placement frame (rows ``in_machine_frame``: machine frame).
    placement : Placement, optional
        Where the program sits (``--offset``); default the machine origin. Turned by the one work-offset transform,
        :func:`gcode_stiffness.work_offset.to_machine`.
    spindle_axis : array_like, shape (3,)
        Spindle axis in the platform frame, from the tip toward the spindle (the machine file's
        ``geometry.spindle_axis``, ``MachineSpec.spindle_axis``).
    poses_in_machine : array_like, shape (N, 6), optional
        The placed poses, when the caller has them already (the evaluation does).

    Returns
    -------
    feed_dir : ndarray, shape (N, 3)
        Unit tangent, machine frame (NaN where the position does not change).
    tool_axis : ndarray, shape (N, 3)
        Unit tool axis from the tip toward the spindle, machine frame.
    """
    placement = placement or Placement()
    if poses_in_machine is None:
        poses_in_machine = to_machine(path.poses, path.in_machine_frame, placement)[0][0]
    feed = directions_to_machine(path.tangent, path.in_machine_frame, placement)[0]
    return feed, tool_axes(poses_in_machine, spindle_axis)


def resolve_spindle_speed(
    path: Toolpath,
    conditions: CuttingConditions,
    spindle_rpm: ArrayLike | None,
    file_rpm: Array,
    loaded: ArrayLike | None = None,
) -> Array:
    """Spindle speed per step: the program's where it has one (> 0), else the file's ``spindle_rpm``.

    Parameters
    ----------
    spindle_rpm : array_like, shape (N,), optional
        The program's spindle speed per step [rev/min] (default ``path.spindle_rpm``: the S word in force while
        M3/M4 turn the spindle, 0 when stopped, NaN when no S was programmed); 0 and NaN count as "none".
    file_rpm : ndarray, shape (N,)
        The file's fallback speed per step (NaN where it gives none).
    loaded : array_like of bool, shape (N,), optional
        Steps that need a speed (default :func:`loaded_steps`).

    Raises
    ------
    CuttingConditionsError
        Naming ``tool.N.spindle_rpm`` and the first NC line that cuts with neither.
    """
    n = len(path)
    raw = path.spindle_rpm if spindle_rpm is None else spindle_rpm
    prog = np.broadcast_to(np.asarray(raw, dtype=float), (n,))
    with np.errstate(invalid="ignore"):
        prog = np.where(np.isfinite(prog) & (prog > 0), prog, np.nan)
    speed = np.where(np.isfinite(prog), prog, file_rpm)
    need = loaded_steps(path) if loaded is None else np.asarray(loaded, dtype=bool)
    missing = np.flatnonzero(need & ~np.isfinite(speed))
    if missing.size:
        k = int(missing[0])
        tool = int(path.tool[k])
        raise CuttingConditionsError(
            conditions.source,
            f"tool.{tool}.spindle_rpm",
            f"missing: NC line {int(path.line[k])} cuts with T{tool} and the program has no S word in force",
        )
    return speed


def deflection_um(compliance: ArrayLike, force_N: ArrayLike) -> Array:
    """Tool-tip deflection ``δ = C·F`` [µm].

    Parameters
    ----------
    compliance : array_like, shape (N, 3, 3)
        Translational compliance at the tip [mm/N].
    force_N : array_like, shape (N, 3)
        Force on the tool, same frame [N].

    Returns
    -------
    ndarray, shape (N, 3)
        [µm], same frame.
    """
    c = np.asarray(compliance, dtype=float)
    f = np.asarray(force_N, dtype=float)
    # written out: several times faster than einsum/matmul on (N, 3, 3)·(N, 3) for large N
    out = np.empty(f.shape)
    for i in range(3):
        out[:, i] = c[:, i, 0] * f[:, 0] + c[:, i, 1] * f[:, 1] + c[:, i, 2] * f[:, 2]
    out *= UM_PER_MM
    return out


def per_line_worst(
    lines: ArrayLike, values: ArrayLike, counted: ArrayLike
) -> tuple[NDArray[np.int64], Array, NDArray[np.int64]]:
    """Per NC line, the value of largest magnitude among the counted steps (vectorised, sort-based).

    Parameters
    ----------
    lines : array_like of int, shape (N,)
    values : array_like, shape (N,)
        Signed values (NaN where not valid).
    counted : array_like of bool, shape (N,)
        Steps that belong to a line's result (a line appears when at least one of its steps is counted).

    Returns
    -------
    line_numbers : ndarray of int64, shape (L,)
        Ascending.
    worst : ndarray, shape (L,)
        Signed value of largest |value| (NaN when all of the line's counted values are NaN).
    step : ndarray of int64, shape (L,)
        Its step index (−1 when NaN).
    """
    lines = np.asarray(lines, dtype=np.int64)
    values = np.asarray(values, dtype=float)
    idx = np.flatnonzero(np.asarray(counted, dtype=bool))
    if not idx.size:
        return np.zeros(0, dtype=np.int64), np.zeros(0), np.zeros(0, dtype=np.int64)
    sel_lines = lines[idx]
    mag = np.abs(values[idx])
    mag = np.where(np.isfinite(mag), mag, -1.0)  # NaN below every real magnitude
    if sel_lines.size < 2 or np.all(sel_lines[1:] >= sel_lines[:-1]):
        # lines in order (no loops or subroutines): one pass per reduction over contiguous groups
        start = np.flatnonzero(np.concatenate(([True], sel_lines[1:] != sel_lines[:-1])))
        best = np.maximum.reduceat(mag, start)
        group = np.repeat(np.arange(start.size), np.diff(np.append(start, mag.size)))
        position = np.where(mag == best[group], np.arange(mag.size), mag.size)
        first = np.minimum.reduceat(position, start)
        pick = idx[first]
        out_lines = sel_lines[start]
    else:
        order = np.lexsort((-mag, sel_lines))
        sorted_lines = sel_lines[order]
        head = np.concatenate(([True], sorted_lines[1:] != sorted_lines[:-1]))
        pick = idx[order][head]
        out_lines = sorted_lines[head]
    worst = values[pick]
    step = np.where(np.isfinite(worst), pick, -1).astype(np.int64)
    return out_lines, worst, step


@dataclass(frozen=True)
class PreparedCutting:
    """What the per-step response needs of a whole tool path, gathered once (:func:`prepare_cutting`).

    The evaluation computes it before its chunks run, so that a missing tool, engagement or spindle speed is one
    error before any work, and each chunk only slices these arrays.

    Attributes
    ----------
    conditions : CuttingConditions
    engagement : StepEngagement
    tools : StepTools
    spindle_rpm : ndarray, shape (N,)
        Speed used per step [rev/min] (:func:`resolve_spindle_speed`).
    loaded : ndarray of bool, shape (N,)
        :func:`loaded_steps`.
    """

    conditions: CuttingConditions
    engagement: StepEngagement
    tools: StepTools
    spindle_rpm: Array
    loaded: NDArray[np.bool_]


def prepare_cutting(
    path: Toolpath,
    conditions: CuttingConditions,
    *,
    engagement: StepEngagement | None = None,
    spindle_rpm: ArrayLike | None = None,
) -> PreparedCutting:
    """Engagement, tool data and spindle speed of every step (:class:`PreparedCutting`).

    Raises
    ------
    CuttingConditionsError
        A loaded step's tool missing from the file, no engagement for it (file engagement), or no spindle speed.
    ValueError
        For an engagement of another length.
    """
    n = len(path)
    loaded = loaded_steps(path)
    eng = engagement_from_conditions(path, conditions, loaded) if engagement is None else engagement
    if len(eng) != n:
        raise ValueError(f"engagement has {len(eng)} steps, the path {n}")
    tools = step_tools(path, conditions, loaded)
    speed = resolve_spindle_speed(path, conditions, spindle_rpm, tools.spindle_rpm, loaded)
    return PreparedCutting(conditions, eng, tools, speed, loaded)


#: The per-step arrays of :func:`response_rows` (the :class:`CuttingResult` fields of one step each).
STEP_FIELDS = (
    "force_x_N", "force_y_N", "force_z_N", "defl_x_um", "defl_y_um", "defl_z_um", "surface_error_um",
    "surface_normal", "surface_kind", "feed_per_tooth_mm", "spindle_rpm", "teeth", "error_slope_um_per_mm",
    "error_offset_um", "engaged", "valid",
)  # fmt: skip


def allocate_steps(n: int) -> dict[str, np.ndarray]:
    """Uninitialised arrays of :data:`STEP_FIELDS` for ``n`` steps (every row is written by :func:`response_rows`)."""
    out: dict[str, np.ndarray] = {name: np.empty(n) for name in STEP_FIELDS}
    out["surface_normal"] = np.empty((n, 3))
    out["surface_kind"] = np.empty(n, dtype=np.int8)
    out["teeth"] = np.empty(n, dtype=np.int64)
    out["engaged"] = np.empty(n, dtype=bool)
    out["valid"] = np.empty(n, dtype=bool)
    return out


def response_rows(
    prepared: PreparedCutting,
    feed_mm_per_min: Array,
    feed_dir: Array,
    tool_axis: Array,
    compliance: Array,
    rows: tuple[int, int],
    out: dict[str, np.ndarray],
) -> None:
    """Forces, deflection and surface error of steps ``lo:hi`` into rows ``lo:hi`` of ``out`` (module docstring).

    By the compiled loop of :mod:`.response_kernel` (one pass over the steps); :func:`response_rows_reference` is the
    same in numpy, whole arrays at a time (the tests hold one to the other). Every per-step output depends on that
    step alone, so chunks may run in any order, on any thread.

    Parameters
    ----------
    prepared : PreparedCutting
        Of the whole path (rows ``lo:hi`` are used).
    feed_mm_per_min : ndarray, shape (m,)
        Programmed feed of the rows [mm/min].
    feed_dir, tool_axis : ndarray, shape (m, 3)
        Machine frame (:func:`machine_directions`), the rows only.
    compliance : ndarray, shape (m, 3, 3)
        Translational compliance at the tip, machine frame [mm/N] (NaN rows: invalid poses), the rows only.
    rows : (int, int)
    out : dict of str to ndarray
        From :func:`allocate_steps` for the whole path.
    """
    from gcode_stiffness.cutting import response_kernel

    response_kernel.run(prepared, feed_mm_per_min, feed_dir, tool_axis, compliance, rows, out)


def response_rows_reference(
    prepared: PreparedCutting,
    feed_mm_per_min: Array,
    feed_dir: Array,
    tool_axis: Array,
    compliance: Array,
    rows: tuple[int, int],
    out: dict[str, np.ndarray],
) -> None:
    """:func:`response_rows` in numpy, whole arrays at a time: the reference the compiled loop is tested against.

    Parameters
    ----------
    prepared : PreparedCutting
        Of the whole path (rows ``lo:hi`` are used).
    feed_mm_per_min : ndarray, shape (m,)
        Programmed feed of the rows [mm/min].
    feed_dir, tool_axis : ndarray, shape (m, 3)
        Machine frame (:func:`machine_directions`), the rows only.
    compliance : ndarray, shape (m, 3, 3)
        Translational compliance at the tip, machine frame [mm/N] (NaN rows: invalid poses), the rows only.
    rows : (int, int)
    out : dict of str to ndarray
        From :func:`allocate_steps` for the whole path.
    """
    lo, hi = rows
    sl = slice(lo, hi)
    n = hi - lo
    eng = prepared.engagement
    comp = compliance
    x_hat, y_hat, z_hat, lateral, down = book_frame(feed_dir, tool_axis)
    loaded = prepared.loaded[sl]
    side = loaded & eng.engaged[sl] & (lateral > 0)
    bottom = loaded & eng.bottom_engaged[sl] & (down > 0)
    engaged = side | bottom
    teeth = np.where(engaged, prepared.tools.teeth[sl], 0)
    speed = prepared.spindle_rpm[sl]
    with np.errstate(invalid="ignore", divide="ignore"):
        c = np.asarray(feed_mm_per_min, dtype=float) / (speed * teeth)
    c[~engaged] = 0.0
    c[~np.isfinite(c)] = 0.0

    # book frame: F = c·A + B, the side edges scaled by the lateral fraction, the end edges by the downward one
    material = prepared.conditions.material
    a_book, b_book = mean_force_terms(
        np.where(side, eng.axial_depth_mm[sl], 0.0), eng.phi_start[sl], eng.phi_exit[sl], teeth, material
    )
    lat = np.where(side, lateral, 0.0)[:, None]
    a_book *= lat
    b_book *= lat
    a_end, b_end = plunge_force_terms(np.nan_to_num(prepared.tools.diameter_mm[sl]), teeth, material)
    s_down = np.where(bottom, down, 0.0)
    a_book[:, 2] += a_end * s_down
    b_book[:, 2] += b_end * s_down
    force = book_to_machine(c[:, None] * a_book + b_book, x_hat, y_hat, z_hat)
    defl = deflection_um(comp, force)

    # the surface and its normal m̂ (into the material)
    surface = eng.surface[sl]
    material_side = eng.material_side[sl]
    has_side_frame = lateral > 0
    auto_side = has_side_frame & (lateral >= down) & side & (material_side != 0)
    is_side = np.where(surface == SIDE, has_side_frame, (surface != FLOOR) & auto_side) & engaged
    is_floor = engaged & ~is_side
    kind = out["surface_kind"][sl]
    kind[:] = 0
    kind[is_side] = SIDE_SURFACE
    kind[is_floor] = FLOOR_SURFACE
    sign = np.where(material_side < 0, -1.0, 1.0)
    normal = out["surface_normal"][sl]
    normal[:] = np.where(is_side[:, None], sign[:, None] * y_hat, 0.0)
    normal -= np.where(is_floor[:, None], z_hat, 0.0)

    # e = −(C F)·m̂ = −F·(Cᵀ m̂): with w = Cᵀ m̂ the error and its affine parts need one more product, not two
    w = np.empty((n, 3))
    for i in range(3):
        w[:, i] = comp[:, 0, i] * normal[:, 0] + comp[:, 1, i] * normal[:, 1] + comp[:, 2, i] * normal[:, 2]
    w *= UM_PER_MM
    w_book = np.empty((n, 3))
    for j, axis in enumerate((x_hat, y_hat, z_hat)):
        w_book[:, j] = axis[:, 0] * w[:, 0] + axis[:, 1] * w[:, 1] + axis[:, 2] * w[:, 2]
    alpha = out["error_slope_um_per_mm"][sl]
    beta = out["error_offset_um"][sl]
    error = out["surface_error_um"][sl]
    np.negative(a_book[:, 0] * w_book[:, 0] + a_book[:, 1] * w_book[:, 1] + a_book[:, 2] * w_book[:, 2], out=alpha)
    np.negative(b_book[:, 0] * w_book[:, 0] + b_book[:, 1] * w_book[:, 1] + b_book[:, 2] * w_book[:, 2], out=beta)
    np.negative(defl[:, 0] * normal[:, 0] + defl[:, 1] * normal[:, 1] + defl[:, 2] * normal[:, 2], out=error)
    for arr in (error, alpha, beta):
        arr[~engaged] = 0.0
    for i, axis in enumerate("xyz"):
        out[f"force_{axis}_N"][sl] = force[:, i]
        out[f"defl_{axis}_um"][sl] = defl[:, i]
    out["feed_per_tooth_mm"][sl] = c
    out["spindle_rpm"][sl] = speed
    out["teeth"][sl] = teeth
    out["engaged"][sl] = engaged
    out["valid"][sl] = np.isfinite(comp.reshape(n, 9)).all(axis=1)


def assemble_result(path: Toolpath, steps: dict[str, np.ndarray], engagement_source: str) -> CuttingResult:
    """A :class:`CuttingResult` from the per-step arrays of a whole path (the per-line worst computed here)."""
    lines, worst, worst_step = per_line_worst(path.line, steps["surface_error_um"], steps["engaged"])
    result = CuttingResult(
        **steps,
        lines=lines,
        line_worst_um=worst,
        line_worst_step=worst_step,
        engagement_source=engagement_source,
        step_line=np.asarray(path.line),
    )
    for name in (*STEP_FIELDS, "lines", "line_worst_um", "line_worst_step"):
        getattr(result, name).setflags(write=False)
    return result


def cutting_response(
    path: Toolpath,
    compliance: ArrayLike,
    conditions: CuttingConditions,
    *,
    placement: Placement | None = None,
    spindle_axis: ArrayLike = (0.0, 0.0, 1.0),
    engagement: StepEngagement | None = None,
    spindle_rpm: ArrayLike | None = None,
    poses_in_machine: ArrayLike | None = None,
) -> CuttingResult:
    """Forces, deflection and surface error at every step (module docstring), in one call.

    ``gcode_stiffness.evaluate.evaluate(..., cutting=...)`` computes the same inside the evaluation's chunks, with the
    compliance its kernel computes anyway; this is the stand-alone form.

    Parameters
    ----------
    path : Toolpath
        N steps (placement frame, as interpolated).
    compliance : array_like, shape (N, 3, 3)
        Translational compliance at the tool tip, machine frame [mm/N] (NaN rows: invalid poses).
    conditions : CuttingConditions
        Material coefficients, tools (diameter, teeth, fallback spindle speed) and, for the file engagement, the
        engagement.
    placement : Placement, optional
        Where the program sits (the placement the compliance was computed at); it turns the feed and the tool axis
        (:func:`gcode_stiffness.work_offset.to_machine`).
    spindle_axis : array_like, shape (3,)
        Spindle axis in the platform frame (``MachineSpec.spindle_axis``).
    engagement : StepEngagement, optional
        From :func:`~.engagement.height_map_engagement`; default :func:`~.engagement.engagement_from_conditions`.
    spindle_rpm : array_like, shape (N,), optional
        The program's spindle speed per step [rev/min], default ``path.spindle_rpm``; 0 or NaN where it has none.
        Program speed wins, else the file's ``spindle_rpm``, else an error.
    poses_in_machine : array_like, shape (N, 6), optional
        The placed poses, when the caller has them.

    Returns
    -------
    CuttingResult

    Raises
    ------
    CuttingConditionsError
        A loaded step's tool missing from the file, no engagement for it (file engagement), or no spindle speed.
    ValueError
        For arrays of the wrong shape.
    """
    n = len(path)
    comp = np.asarray(compliance, dtype=float)
    if comp.shape != (n, 3, 3):
        raise ValueError(f"compliance must have shape ({n}, 3, 3), got {comp.shape}")
    prepared = prepare_cutting(path, conditions, engagement=engagement, spindle_rpm=spindle_rpm)
    feed_dir, tool_axis = machine_directions(path, placement, spindle_axis, poses_in_machine=poses_in_machine)
    steps = allocate_steps(n)
    response_rows(prepared, np.asarray(path.feed, dtype=float), feed_dir, tool_axis, comp, (0, n), steps)
    return assemble_result(path, steps, prepared.engagement.source)

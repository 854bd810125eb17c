"""Per-step engagement (axial depth, engagement arc): from the cutting-conditions file or from a height-map stock.

Two sources give the same :class:`StepEngagement` arrays:

* :func:`engagement_from_conditions` — the engagement the file states per tool or NC-line range (``a``, ``ae``,
  up/down/slot), the same at every step of those lines;
* :func:`height_map_engagement` — the stronger option for 3-axis programs: a height map (dexel) stock model is cut
  along the path and each step gets the real ``a`` and engagement arc from the material the tool meets there.

Height map
----------
The stock is a grid of square cells (``cell_mm``, 0.5 mm by default) over a box in the program's XY plane, each
holding the height of the material's top surface [mm], initialised to the stock top (the box's, or the highest
cutting z, or ``stock_top_mm``). Walking the cutting steps in order, for step ``k`` at tip position ``p`` with feed
direction ``x̂`` (the path tangent, horizontal part) and ``ŷ = ẑ × x̂``:

1. **Engagement, before removal.** ``M`` points on the front half of a ring just outside the tool,
   ``p + ρ (sin φ' x̂ + cos φ' ŷ)``, ``0 ≤ φ' ≤ π``, with ``ρ = r + b``: ``r`` the tool radius and ``b`` half a cell
   diagonal, so every probed cell lies wholly outside the tool at ``p`` and was not cut by the straight motion that
   brought it there. Only probes whose cell centre lies in the tool's swath (lateral offset ≤ ``r``) count — a cell
   beside it is a wall the tool runs along. A probe meets material when the cell's height exceeds the tool's bottom
   there (the tip for a flat end mill). The arc runs from the first to the last probe meeting material (gaps are
   merged), to the tool's edge when it reaches the swath's first or last probe; each end is moved from the ring to
   the tool radius keeping its lateral offset, ``φ = acos(ρ cos φ' / r)`` — exact for a wall parallel to the feed,
   which is why the ring may lie outside the tool without widening the engagement. Then ``a`` is the highest
   material met minus the tip height, ``ae = r (cos φst − cos φex)``, and the material side is
   ``+ŷ`` (left, up-milling) when the arc starts at 0, ``−ŷ`` (right, down-milling) when it ends at π, both (slot)
   when it does both.
2. **Removal.** Every cell whose centre lies within the tool radius of the segment from the previous step to ``p``
   gets ``min(height, tool bottom)``: the tip height for a flat end mill, the ball's surface
   ``z + r − √(r² − d²)`` for a ball end mill (``d`` the cell's distance from the segment), with ``z`` interpolated
   at the closest point of the segment (exact for level moves; a ramp is approximated).

A ball end mill's engagement arc is taken where its cross-section is that of the cut's mid-depth: radius
``√(a/2 (D − a/2))`` (for ``a < D/2``), found with a second probe after ``a``.

Plunges (no horizontal feed) have no arc; they engage when the tool's sweep meets material (``bottom_engaged``).

Limits: engagement is resolved to about one cell; the tool axis must be vertical (3-axis programs; others are
refused with :class:`EngagementError`); rapids do not cut; a ramp's removal is approximated; gaps in the arc are
merged; the ball's force model is the flat end mill's with that arc (``docs/cutting.md``).

Speed: one numpy evaluation per step over only the cells under the tool and the ring (no Python loop per cell); the
case study at 0.5 mm cells takes well under a second (``benchmarks/bench_engagement.py``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from gcode_stiffness.cutting.conditions import MAX_DEPTH_DIAMETERS, CuttingConditions, ToolConditions
from gcode_stiffness.errors import GCodeStiffnessError, ParameterError
from gcode_stiffness.frames import tool_axes
from gcode_stiffness.toolpath import STEP_CONTOUR, STEP_PLUNGE, Toolpath

__all__ = [
    "FLOOR",
    "SIDE",
    "SOURCE_FILE",
    "SOURCE_HEIGHT_MAP",
    "EngagementError",
    "StepEngagement",
    "StockBudgetError",
    "engagement_from_conditions",
    "height_map_engagement",
    "loaded_steps",
    "step_tools",
]

Array = NDArray[np.float64]

#: ``StepEngagement.surface`` codes: 0 = decide per step ("auto"), side wall, floor.
AUTO, SIDE, FLOOR = 0, 1, 2
_SURFACE_CODES = {"auto": AUTO, "side": SIDE, "floor": FLOOR}
SOURCE_FILE = "conditions file"
SOURCE_HEIGHT_MAP = "height map"
# Probes on the front half ring: enough that neighbouring probes are closer than a cell on a 25 mm tool at 0.5 mm.
_MIN_PROBES = 33
# Material is "above" the tool bottom by more than this [mm] (heights are copied from tool z, so exact ties are
# common: a second pass at the same depth must not see the floor of the first as material).
_Z_EPS = 1e-6
# Horizontal part of the tangent below which a step is a plunge (no engagement arc).
_PLUNGE_TOL = 1e-9
# A tool axis further than this from vertical (|R·ẑ − ẑ|) is not a 3-axis step.
_AXIS_TOL = 1e-9


class EngagementError(GCodeStiffnessError):
    """The height map cannot be built for this program (a tilted tool axis, a stock too big for the budget)."""


class StockBudgetError(ParameterError, EngagementError):
    """A height map over its cell budget (``max_cells``) or a cell too coarse for the tool: an
    :class:`EngagementError` that names the parameter to change (``stock_box_mm``, ``cell_mm``), so the command
    line shows it under its flag."""


@dataclass(frozen=True)
class StepEngagement:
    """Engagement of the tool at every step of a tool path, as parallel arrays.

    Attributes
    ----------
    axial_depth_mm : ndarray, shape (N,)
        Axial depth of cut ``a`` [mm]; 0 where the tool does not cut.
    radial_width_mm : ndarray, shape (N,)
        Radial width of cut ``ae`` [mm] (lateral extent of the arc).
    phi_start, phi_exit : ndarray, shape (N,)
        Engagement arc ``φst ≤ φex`` [rad], measured in the book's convention (:mod:`.forces`): from the left of
        the feed (``+ŷ``) toward the feed direction.
    material_side : ndarray of int8, shape (N,)
        +1: material on the left of the feed (``+ŷ``, up-milling with an M3 spindle); −1: on the right (``−ŷ``,
        down-milling); 0: both sides (slot) or none.
    surface : ndarray of int8, shape (N,)
        Which surface the error is reported on: 0 decide per step (``auto``), 1 side wall, 2 floor.
    engaged : ndarray of bool, shape (N,)
        The side edges cut (``a > 0`` and an arc).
    bottom_engaged : ndarray of bool, shape (N,)
        The end edges meet material (what a plunge or a ramp's downward part needs).
    source : str
        :data:`SOURCE_FILE` or :data:`SOURCE_HEIGHT_MAP` (the integration prints which one ran).
    """

    axial_depth_mm: Array
    radial_width_mm: Array
    phi_start: Array
    phi_exit: Array
    material_side: NDArray[np.int8]
    surface: NDArray[np.int8]
    engaged: NDArray[np.bool_]
    bottom_engaged: NDArray[np.bool_]
    source: str

    def __len__(self) -> int:
        return int(self.axial_depth_mm.shape[0])


@dataclass(frozen=True)
class StepTools:
    """Tool data per step (from the conditions file)."""

    diameter_mm: Array
    teeth: NDArray[np.int64]
    ball: NDArray[np.bool_]
    spindle_rpm: Array  # the file's fallback speed; NaN where the file gives none


def loaded_steps(path: Toolpath) -> NDArray[np.bool_]:
    """Steps that carry a milling load: contour and plunge steps (:attr:`Toolpath.kind`).

    Rapids, dwells and the feed legs of canned cycles carry none: a drilling, boring or tapping cycle cuts with a
    drill or a tap, which the end-mill model does not describe (``docs/cutting.md``, "Which steps carry a load").
    A plunge (a feed step within 45° of the tool axis) gets the end edges' thrust (C7) and the side edges' load for
    its lateral part, and reports the floor.
    """
    kind = path.kind
    return (kind == STEP_CONTOUR) | (kind == STEP_PLUNGE)


def _tool_numbers(tool: NDArray) -> NDArray:
    """The distinct tool numbers of the steps (one tool for the whole program is the usual case: no sort)."""
    if not tool.size:
        return tool[:0]
    first = tool[0]
    return np.array([first]) if bool(np.all(tool == first)) else np.unique(tool)


def step_tools(path: Toolpath, conditions: CuttingConditions, loaded: NDArray[np.bool_] | None = None) -> StepTools:
    """Diameter, teeth, shape and fallback spindle speed of the tool at each step.

    Steps that do not cut get the data of their tool when the file has it, else NaN / 0. ``loaded`` (default
    ``path.cutting``) marks the steps that need their tool in the file.

    Raises
    ------
    CuttingConditionsError
        When a loaded step uses a tool the file does not have (naming ``tool.N`` and the NC line).
    """
    need = np.asarray(path.cutting if loaded is None else loaded, dtype=bool)
    n = len(path)
    diameter = np.full(n, np.nan)
    teeth = np.zeros(n, dtype=np.int64)
    ball = np.zeros(n, dtype=bool)
    rpm = np.full(n, np.nan)
    for number in _tool_numbers(path.tool):
        rows = path.tool == number
        if int(number) not in conditions.tools:
            cutting = np.flatnonzero(rows & need)
            if cutting.size:
                conditions.tool(int(number), int(path.line[cutting[0]]))  # raises, naming the line
            continue
        tool = conditions.tools[int(number)]
        diameter[rows] = tool.diameter_mm
        teeth[rows] = tool.teeth
        ball[rows] = tool.shape == "ball"
        rpm[rows] = np.nan if tool.spindle_rpm is None else tool.spindle_rpm
    return StepTools(diameter, teeth, ball, rpm)


def _range_overrides(tool: ToolConditions, lines: NDArray[np.int64]):
    """Per-row engagement of one tool's rows: index into ``[tool.engagement, *ranges]`` (0 = the tool's own)."""
    which = np.zeros(lines.shape[0], dtype=np.int64)
    for i, r in enumerate(tool.ranges, start=1):
        which[(lines >= r.first) & (lines <= r.last)] = i
    return which


def engagement_from_conditions(
    path: Toolpath, conditions: CuttingConditions, loaded: NDArray[np.bool_] | None = None
) -> StepEngagement:
    """The engagement the cutting-conditions file states, at every cutting step.

    Parameters
    ----------
    path : Toolpath
    conditions : CuttingConditions
    loaded : ndarray of bool, shape (N,), optional
        The steps to engage (default ``path.cutting``; the response uses :func:`loaded_steps`).

    Returns
    -------
    StepEngagement
        ``source = "conditions file"``; other steps are not engaged.

    Raises
    ------
    CuttingConditionsError
        When a cutting step's tool is missing from the file, or has no engagement for its line (naming
        ``tool.N.engagement`` and the line).
    """
    from gcode_stiffness.cutting.conditions import CuttingConditionsError
    from gcode_stiffness.cutting.forces import MODE_CODES, immersion_angles

    n = len(path)
    cutting = np.asarray(path.cutting if loaded is None else loaded, dtype=bool)
    # one value per (tool, engagement) option, gathered per step through an index: no per-step trigonometry
    option = np.full(n, -1, dtype=np.int64)
    table: list[tuple[float, float, float, float, int, int]] = []  # a, ae, φst, φex, side, surface
    for number in _tool_numbers(path.tool[cutting]):
        rows = np.flatnonzero(cutting & (path.tool == number))
        tool = conditions.tool(int(number), int(path.line[rows[0]]))
        options = [tool.engagement, *(r.engagement for r in tool.ranges)]
        which = _range_overrides(tool, path.line[rows])
        for i, eng in enumerate(options):
            sel = rows[which == i]
            if not sel.size:
                continue
            if eng is None:
                raise CuttingConditionsError(
                    conditions.source,
                    f"tool.{int(number)}.engagement",
                    f"missing: NC line {int(path.line[sel[0]])} cuts with T{int(number)} outside every range "
                    "(give an engagement, or use the height-map engagement)",
                )
            st, ex = immersion_angles(eng.radial_width_mm, tool.diameter_mm, MODE_CODES[eng.mode])
            side = {"up": 1, "down": -1}.get(eng.mode, 0)
            option[sel] = len(table)
            table.append((eng.axial_depth_mm, eng.radial_width_mm, float(st), float(ex), side,
                          _SURFACE_CODES[eng.surface]))  # fmt: skip
    values = np.array([*table, (0.0, 0.0, 0.0, 0.0, 0, 0)], dtype=float).T.copy()  # the last row: not cutting
    if len(table) == 1:  # one engagement for every cutting step (the common case): no gather through the index
        axial, width, phi_st, phi_ex = (np.where(cutting, values[i][0], 0.0) for i in range(4))
        side = np.where(cutting, values[4][0], 0).astype(np.int8)
        surface = np.where(cutting, values[5][0], 0).astype(np.int8)
    else:  # option −1 picks the last row
        axial, width, phi_st, phi_ex = (values[i][option] for i in range(4))
        side = values[4].astype(np.int8)[option]
        surface = values[5].astype(np.int8)[option]
    engaged = cutting & (axial > 0)
    return _frozen(
        StepEngagement(
            axial_depth_mm=axial,
            radial_width_mm=width,
            phi_start=phi_st,
            phi_exit=phi_ex,
            material_side=side,
            surface=surface,
            engaged=engaged,
            bottom_engaged=engaged.copy(),
            source=SOURCE_FILE,
        )
    )


def _frozen(e: StepEngagement) -> StepEngagement:
    for name in ("axial_depth_mm", "radial_width_mm", "phi_start", "phi_exit", "material_side", "surface",
                 "engaged", "bottom_engaged"):  # fmt: skip
        getattr(e, name).setflags(write=False)
    return e


def _check_three_axis(path: Toolpath, cutting: NDArray[np.bool_]) -> None:
    rows = np.flatnonzero(cutting)
    if not rows.size:
        return
    machine = rows[path.in_machine_frame[rows]]
    if machine.size:
        raise EngagementError(
            f"height-map engagement: NC line {int(path.line[machine[0]])} cuts in the machine frame (G53); "
            "the stock is in the program's frame"
        )
    p = path.poses[rows]
    axis = tool_axes(p)  # R·ẑ
    tilted = np.flatnonzero(np.linalg.norm(axis - np.array([0.0, 0.0, 1.0]), axis=1) > _AXIS_TOL)
    if tilted.size:
        k = rows[tilted[0]]
        a_deg, b_deg = np.degrees(path.poses[k, 3]), np.degrees(path.poses[k, 4])
        raise EngagementError(
            f"height-map engagement needs a 3-axis path (tool axis along Z): NC line {int(path.line[k])} tilts the "
            f"tool (A={a_deg:g}°, B={b_deg:g}°); use the engagement of the cutting-conditions file"
        )


def height_map_engagement(
    path: Toolpath,
    conditions: CuttingConditions,
    *,
    cell_mm: float = 0.5,
    stock_box_mm: Sequence[float] | None = None,
    stock_top_mm: float | None = None,
    max_cells: int = 20_000_000,
    probes: int | None = None,
) -> StepEngagement:
    """Engagement from a height-map stock cut along the path (module docstring).

    Parameters
    ----------
    path : Toolpath
        A 3-axis program (tool axis along the program's Z at every cutting step), program frame.
    conditions : CuttingConditions
        Tool diameters and shapes; a tool's or range's ``surface`` choice is kept.
    cell_mm : float
        Cell size of the height map [mm].
    stock_box_mm : sequence of 6 floats, optional
        ``(x_min, y_min, z_min, x_max, y_max, z_max)`` of the stock, program frame [mm]. Default: the XY extent of
        the cutting steps plus the largest tool radius, no bottom, top at ``stock_top_mm``.
    stock_top_mm : float, optional
        Stock top when ``stock_box_mm`` is not given [mm]; default the highest z of a cutting step (the first cut at
        that level then meets no material: give the real top).
    max_cells : int
        Budget: refuse a grid with more cells than this (8 bytes each).
    probes : int, optional
        Probes on the front half ring; default from the largest tool radius and the cell size.

    Returns
    -------
    StepEngagement
        ``source = "height map"``.

    Raises
    ------
    EngagementError
        For a path that is not 3-axis, a bad box or cell size, or a grid over ``max_cells``.
    CuttingConditionsError
        When a cutting step's tool is missing from the file.
    """
    n = len(path)
    cutting = np.asarray(path.cutting, dtype=bool) & np.all(np.isfinite(path.poses[:, :3]), axis=1)
    _check_three_axis(path, cutting)
    if not (math.isfinite(cell_mm) and cell_mm > 0):
        raise EngagementError(f"height-map engagement: cell_mm must be a positive length, got {cell_mm!r}")
    tools = step_tools(path, conditions)
    radius = 0.5 * tools.diameter_mm
    rows = np.flatnonzero(cutting)
    surface = _surface_choice(path, conditions, cutting)
    out_a = np.zeros(n)
    out_ae = np.zeros(n)
    out_st = np.zeros(n)
    out_ex = np.zeros(n)
    out_side = np.zeros(n, dtype=np.int8)
    out_eng = np.zeros(n, dtype=bool)
    out_bottom = np.zeros(n, dtype=bool)
    if rows.size:
        r_max = float(np.max(radius[rows]))
        d_min = 2.0 * float(np.min(radius[rows]))
        if cell_mm > 0.25 * d_min:  # a coarser grid resolves no engagement arc: the verdict would be the grid's
            k = rows[int(np.argmin(radius[rows]))]
            raise StockBudgetError(
                "cell_mm",
                f"height-map engagement: a cell of {cell_mm:g} mm is larger than a quarter of the diameter of tool "
                f"{int(path.tool[k])} ({d_min:g} mm, NC line {int(path.line[k])}): use at most {0.25 * d_min:g} mm",
            )
        x0, y0, z_bottom, nx, ny, top = _grid(path, rows, r_max, cell_mm, stock_box_mm, stock_top_mm, max_cells)
        h = np.full((nx, ny), top)
        cx = x0 + (np.arange(nx) + 0.5) * cell_mm
        cy = y0 + (np.arange(ny) + 0.5) * cell_mm
        # π (r + c) / (c/2) written so a huge cell cannot overflow it
        m = probes or max(_MIN_PROBES, math.ceil(math.pi * (2.0 * r_max / cell_mm + 2.0)) + 1)
        ring_phi = np.linspace(0.0, math.pi, m)
        _walk(path, rows, radius, tools.ball, h, x0, y0, z_bottom, cell_mm, cx, cy, ring_phi,
              out_a, out_ae, out_st, out_ex, out_side, out_eng, out_bottom)  # fmt: skip
        # a cut many diameters deep is a stock top far above the part (or a typo), not a cut: refuse it
        deep = rows[out_a[rows] > MAX_DEPTH_DIAMETERS * 2.0 * radius[rows]]
        if deep.size:
            k = int(deep[0])
            raise StockBudgetError(
                "stock_box_mm" if stock_box_mm is not None else "stock_top_mm",
                f"height-map engagement: NC line {int(path.line[k])} cuts {out_a[k]:g} mm deep, more than "
                f"{MAX_DEPTH_DIAMETERS:g} diameters of tool {int(path.tool[k])} ({2.0 * radius[k]:g} mm): the stock "
                "top is far above the part",
            )
    return _frozen(
        StepEngagement(
            axial_depth_mm=out_a,
            radial_width_mm=out_ae,
            phi_start=out_st,
            phi_exit=out_ex,
            material_side=out_side,
            surface=surface,
            engaged=out_eng,
            bottom_engaged=out_bottom,
            source=SOURCE_HEIGHT_MAP,
        )
    )


def _surface_choice(path: Toolpath, conditions: CuttingConditions, cutting) -> NDArray[np.int8]:
    """The file's ``surface`` key per step (tool or range), 0 (auto) where the file says nothing."""
    surface = np.zeros(len(path), dtype=np.int8)
    for number in np.unique(path.tool[cutting]):
        tool = conditions.tools.get(int(number))
        if tool is None:
            continue
        rows = np.flatnonzero(cutting & (path.tool == number))
        options = [tool.engagement, *(r.engagement for r in tool.ranges)]
        which = _range_overrides(tool, path.line[rows])
        for i, eng in enumerate(options):
            if eng is not None:
                surface[rows[which == i]] = _SURFACE_CODES[eng.surface]
    return surface


def _count(cells: float) -> str:
    """A cell count for a message: digits with commas up to 10¹⁵, then ``:.3g`` (never hundreds of digits)."""
    if not math.isfinite(cells):
        return "an unbounded number of"
    return f"{math.ceil(cells):,}" if cells < 1e15 else f"{cells:.3g}"


def _grid(path, rows, r_max, cell_mm, box, top_mm, max_cells):
    p = path.poses[rows, :3]
    if box is not None:
        if len(box) != 6 or not all(math.isfinite(float(v)) for v in box):
            raise EngagementError(f"height-map engagement: stock_box_mm must be 6 finite numbers, got {box!r}")
        x_min, y_min, z_min, x_max, y_max, z_max = (float(v) for v in box)
        if not (x_max > x_min and y_max > y_min and z_max > z_min):
            raise EngagementError(f"height-map engagement: stock_box_mm is empty: {tuple(box)!r}")
    else:
        x_min, y_min = np.min(p[:, :2], axis=0) - r_max
        x_max, y_max = np.max(p[:, :2], axis=0) + r_max
        z_min = -math.inf
        z_max = float(np.max(p[:, 2])) if top_mm is None else float(top_mm)
    # counted in floats first: a huge box overflows the widths to inf (math.ceil would raise) or the cell count to
    # hundreds of digits; both are the budget's error, naming the parameter that made the grid too big
    width, depth = float(x_max - x_min), float(y_max - y_min)
    cells = (width / cell_mm) * (depth / cell_mm) if math.isfinite(width) and math.isfinite(depth) else math.inf
    if not (math.isfinite(cells) and cells <= max_cells):
        raise StockBudgetError(
            "stock_box_mm" if box is not None else "cell_mm",
            f"height-map engagement: the stock ({width:g} x {depth:g} mm) needs {_count(cells)} cells of "
            f"{cell_mm:g} mm, more than max_cells={max_cells:,}: use a larger cell size or a smaller stock box",
        )
    nx = math.ceil(width / cell_mm)
    ny = math.ceil(depth / cell_mm)
    if nx * ny > max_cells:  # the float count rounds; the integer one decides
        raise StockBudgetError(
            "stock_box_mm" if box is not None else "cell_mm",
            f"height-map engagement: the stock ({width:g} x {depth:g} mm) needs {nx * ny:,} cells of "
            f"{cell_mm:g} mm, more than max_cells={max_cells:,}: use a larger cell size or a smaller stock box",
        )
    return float(x_min), float(y_min), float(z_min), max(nx, 1), max(ny, 1), float(z_max)


def _walk(path, rows, radius, ball, h, x0, y0, z_bottom, cell, cx, cy, ring_phi,
          out_a, out_ae, out_st, out_ex, out_side, out_eng, out_bottom) -> None:  # fmt: skip
    """Cut the stock step by step: engagement before removal, then removal (module docstring)."""
    nx, ny = h.shape
    band = cell * math.sqrt(0.5)  # half a cell diagonal
    sin_r, cos_r = np.sin(ring_phi), np.cos(ring_phi)
    spacing = ring_phi[1] - ring_phi[0]
    poses = path.poses
    tangent = path.tangent
    for k in rows:
        px, py, pz = poses[k, 0], poses[k, 1], poses[k, 2]
        qx, qy, qz = (poses[k - 1, 0], poses[k - 1, 1], poses[k - 1, 2]) if k > 0 else (px, py, pz)
        r = radius[k]
        tx, ty = tangent[k, 0], tangent[k, 1]
        lat = math.hypot(tx, ty) if math.isfinite(tx) and math.isfinite(ty) else 0.0
        floor_z = max(pz, z_bottom)
        if lat > _PLUNGE_TOL:
            ux, uy = tx / lat, ty / lat  # x̂
            vx, vy = -uy, ux  # ŷ = ẑ × x̂
            # probe 1: ring just outside the tool radius, material above the tip
            a, st, ex, ok = _probe(h, x0, y0, cell, nx, ny, px, py, ux, uy, vx, vy, r + band, r, floor_z,
                                   sin_r, cos_r, spacing, None)  # fmt: skip
            r_eval = r
            if ok and ball[k] and a < r:
                # ball: the arc where the cross-section is that of mid-depth
                half = 0.5 * a
                r_eval = math.sqrt(half * (2.0 * r - half))
                _, st, ex, ok = _probe(h, x0, y0, cell, nx, ny, px, py, ux, uy, vx, vy, r_eval + band, r_eval,
                                       floor_z + half, sin_r, cos_r, spacing, a)  # fmt: skip
            if ok:
                out_a[k] = a
                out_st[k] = st
                out_ex[k] = ex
                out_ae[k] = r_eval * (math.cos(st) - math.cos(ex))
                out_eng[k] = True
                at_start, at_end = st <= 1e-12, ex >= math.pi - 1e-12
                if at_start and at_end:
                    out_side[k] = 0
                elif at_start or (not at_end and st < math.pi - ex):
                    out_side[k] = 1
                else:
                    out_side[k] = -1
        # removal over the segment q -> p (cells whose centre is within r of it)
        lo_x = int(max(0, math.floor((min(px, qx) - r - x0) / cell)))
        hi_x = int(min(nx, math.ceil((max(px, qx) + r - x0) / cell)))
        lo_y = int(max(0, math.floor((min(py, qy) - r - y0) / cell)))
        hi_y = int(min(ny, math.ceil((max(py, qy) + r - y0) / cell)))
        if lo_x >= hi_x or lo_y >= hi_y:
            continue
        gx = cx[lo_x:hi_x, None] - qx
        gy = cy[None, lo_y:hi_y] - qy
        dx, dy = px - qx, py - qy
        seg2 = dx * dx + dy * dy
        if seg2 > 0:
            t = np.clip((gx * dx + gy * dy) / seg2, 0.0, 1.0)
            ex_ = gx - t * dx
            ey_ = gy - t * dy
            z_c = qz + t * (pz - qz)
        else:
            ex_ = gx + 0.0 * gy
            ey_ = gy + 0.0 * gx
            z_c = np.minimum(pz, qz)
        d2 = ex_ * ex_ + ey_ * ey_
        inside = d2 <= r * r
        if ball[k]:
            z_tool = z_c + r - np.sqrt(np.maximum(r * r - d2, 0.0))
        else:
            z_tool = z_c + 0.0 * d2
        window = h[lo_x:hi_x, lo_y:hi_y]
        meets = inside & (window > np.maximum(z_tool, z_bottom) + _Z_EPS)
        if meets.any():
            out_bottom[k] = True
            if not out_eng[k]:  # a plunge: report the material above the tip within the sweep
                out_a[k] = max(float(np.max(window[meets])) - floor_z, 0.0)
            np.minimum(window, np.where(inside, z_tool, np.inf), out=window)


def _probe(h, x0, y0, cell, nx, ny, px, py, ux, uy, vx, vy, rho, r_tool, z_ref, sin_r, cos_r, spacing, a_known):
    """Probe the front half ring of radius ``rho``; return (a, φst, φex, engaged) with the ends moved to ``r_tool``.

    Only probes whose *cell centre* lies within the tool's swath (lateral offset ``|v| ≤ r_tool``) count: a cell
    beside the swath is a wall the tool runs along, not material it cuts.
    """
    qx = px + rho * (sin_r * ux + cos_r * vx)
    qy = py + rho * (sin_r * uy + cos_r * vy)
    ix = np.floor((qx - x0) / cell).astype(np.int64)
    iy = np.floor((qy - y0) / cell).astype(np.int64)
    inside = (ix >= 0) & (ix < nx) & (iy >= 0) & (iy < ny)
    heights = np.full(ix.shape[0], -np.inf)
    heights[inside] = h[ix[inside], iy[inside]]
    lateral = (x0 + (ix + 0.5) * cell - px) * vx + (y0 + (iy + 0.5) * cell - py) * vy
    swath = np.flatnonzero(np.abs(lateral) <= r_tool)
    if not swath.size:
        return 0.0, 0.0, 0.0, False
    hits = swath[heights[swath] > z_ref + _Z_EPS]
    if not hits.size:
        return 0.0, 0.0, 0.0, False
    a = float(np.max(heights[hits])) - z_ref if a_known is None else a_known
    first, last = int(hits[0]), int(hits[-1])
    # an arc reaching the first (last) probe of the swath starts (ends) at the tool's edge; otherwise the boundary
    # lies half way between the probe without material and the one with it
    phi_first = 0.0 if first == swath[0] else (first - 0.5) * spacing
    phi_last = math.pi if last == swath[-1] else (last + 0.5) * spacing
    # keep the lateral offset ρ cos φ' when moving the ends to the tool radius
    st = math.acos(max(-1.0, min(1.0, rho * math.cos(phi_first) / r_tool)))
    ex = math.acos(max(-1.0, min(1.0, rho * math.cos(phi_last) / r_tool)))
    return max(a, 0.0), st, ex, a > 0

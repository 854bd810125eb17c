"""Tool-path evaluation: stiffness along the load and reachability at every step of an NC program.

This is Clinton et al.'s section 6 (tool-path planning) run on real programs: the interpolated tool path is
placed on the machine (:mod:`gcode_stiffness.work_offset`), and at each step the stiffness at the tool tip is
computed for a load of a chosen direction (:mod:`gcode_stiffness.evaluate.loads`), together with Masory & Wang's
reachability constraints (:mod:`gcode_stiffness.evaluate.kernel`). The results are an
:class:`~gcode_stiffness.evaluate.results.Evaluation`.

Rapid moves (and cycle rapids, dwells) are evaluated for reachability but are not *cutting* steps: the cutting
statistics use only steps of feed-rate moves. Machine-frame steps (G53, G28/G30) are not moved by the placement.

Stiffness is computed at the actual tool tip: the controlled point moved by the tool length in force along the
tool (``Toolpath.tool_length``), so a long tool is softer, as the paper's tool element models.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from gcode_stiffness._runtime import SERIAL, Executor
from gcode_stiffness.errors import ParameterError
from gcode_stiffness.evaluate.kernel import (
    BINDING_NAMES,
    CHUNK,
    FULL_OUTPUTS,
    VALUE_COLUMNS,
    KernelSetup,
    evaluate_rows,
    violation_values,
)
from gcode_stiffness.evaluate.loads import filled_rows, finite_rows, load_directions, tangent_sources
from gcode_stiffness.evaluate.results import (
    Evaluation,
    SparseValues,
    SummaryAccumulator,
    find_violations,
)
from gcode_stiffness.evaluate.settings import Settings
from gcode_stiffness.machine.constraints import CONSTRAINT_KINDS
from gcode_stiffness.machine.pose_kernel import allocate, compiled_for, prepare_kernel
from gcode_stiffness.machine.spec import MachineSpec
from gcode_stiffness.toolpath import Toolpath
from gcode_stiffness.units import UM_PER_MM
from gcode_stiffness.work_offset import Placement, directions_to_machine, to_machine

Array = NDArray[np.float64]


def evaluate(
    toolpath: Toolpath,
    machine: MachineSpec,
    placement: Placement | None = None,
    settings: Settings | None = None,
    *,
    executor: Executor | None = None,
    tool_length: float | None = None,
    previous_tangent: Array | None = None,
    **overrides,
) -> Evaluation:
    """Evaluate stiffness and reachability at every step of a tool path.

    Parameters
    ----------
    toolpath : Toolpath
        Interpolated program (:func:`gcode_stiffness.toolpath.interpolate`), placement frame.
    machine : MachineSpec
    placement : Placement, optional
        Where the program's work zero sits (default: the origin, i.e. program coordinates are machine
        coordinates).
    settings : Settings, optional
        Model, load, force, interference pairs... (default :class:`Settings`); keyword ``overrides`` of its
        fields (``model="rigid"``) are applied on top.
    executor : Executor, optional
        Runs the chunks of :data:`~gcode_stiffness.evaluate.kernel.CHUNK` steps (default the calling thread); it
        must share memory (serial or threads). The results do not depend on it.
    tool_length : float, optional
        Override the tool length in force (the load point's distance beyond the controlled point along the
        tool) [mm]; by default the tool path's per-step ``tool_length``.
    previous_tangent : ndarray, shape (3,), optional
        The last cutting feed direction before this tool path (machine frame), when it continues an earlier
        chunk of the same program: steps with no direction of their own at its start take it.

    Returns
    -------
    Evaluation

    Raises
    ------
    ParameterError
        For an executor that does not share memory, or a bad setting.
    """
    settings = Settings.resolve(settings, overrides)
    placement = placement or Placement()
    executor = executor or SERIAL
    if not executor.shares_memory:
        raise ParameterError("executor", f"{executor.describe()} does not share memory with this process")
    n = len(toolpath)
    sources = tangent_sources(toolpath.tangent, toolpath.cutting, continues=previous_tangent is not None)
    previous = None if previous_tangent is None else np.asarray(previous_tangent, dtype=float)
    tl = toolpath.tool_length if tool_length is None else np.full(n, float(tool_length))
    setup = KernelSetup.of(machine, settings.model, settings.all_pairs)
    tools = setup.tools(tl, n)

    # Every chunk writes every entry of its rows, so the arrays need no fill.
    poses = np.empty((n, 6))
    dirs = np.empty((n, 3))
    cutting = _CuttingPass.of(settings, toolpath, machine, placement)  # its input errors before any work
    out = allocate(n, FULL_OUTPUTS if cutting is None else (*FULL_OUTPUTS, "compliance"))

    def run(start: int) -> tuple[NDArray[np.int64], dict[str, Array]]:
        # One task per chunk: placement, load direction, then the kernel, while the chunk is in cache.
        rows = (start, min(start + CHUNK, n))
        sl = slice(*rows)
        p = poses[sl] = to_machine(toolpath.poses[sl], toolpath.in_machine_frame[sl], placement)[0][0]
        raw, frames, from_previous = filled_rows(toolpath.tangent, toolpath.in_machine_frame, sources, sl)
        tangent = directions_to_machine(raw, frames, placement)[0]
        if from_previous is not None and previous is not None:
            tangent[from_previous] = previous
        dirs[sl] = load_directions(settings.load, p, tangent, machine)
        evaluate_rows(setup, poses, dirs, tools, out, rows)
        if cutting is not None:
            cutting.rows(p, directions_to_machine(toolpath.tangent[sl], toolpath.in_machine_frame[sl], placement)[0],
                         out["compliance"][sl], rows)  # fmt: skip
        return violation_values(setup, poses, out, rows)

    if n and compiled_for(n, settings.model == "truss"):
        prepare_kernel()  # compile or load it once, before the threads start
    parts = executor.map(run, range(0, n, CHUNK))
    k_load, k_min, lengths, valid, margins = (out[key] for key in ("k_load", "k_min", "lengths", "valid", "margins"))
    reachable = out["reachable"]
    columns = {key: out[key] for key in VALUE_COLUMNS}
    binding = np.asarray(BINDING_NAMES, dtype=object)[out["binding"]]
    constraints = {f"margin_{kind}": margins[i] for i, kind in enumerate(CONSTRAINT_KINDS)}
    constraints.update(columns)
    with np.errstate(invalid="ignore", divide="ignore"):
        deflection = (settings.force_N / k_load) * UM_PER_MM if settings.force_N is not None else np.full(n, np.nan)
    margin_of = {kind: margins[i] for i, kind in enumerate(CONSTRAINT_KINDS)}
    violations = find_violations(toolpath.line, machine, margin_of, SparseValues.join(parts), valid, settings.all_pairs)
    acc = SummaryAccumulator(settings.weakest_lines, settings.include_plunges)
    acc.add(toolpath, k_load, k_min, deflection, reachable, violations)
    cutting_result = None if cutting is None else cutting.result()
    if cutting_result is not None:
        acc.add_cutting(settings.cutting, toolpath, cutting_result)
    # The results are read-only, like the frozen Evaluation holding them.
    codes = out["binding"]
    for arr in (poses, dirs, k_load, k_min, deflection, lengths, reachable, binding, valid, margins, *columns.values()):
        arr.flags.writeable = False
    codes.flags.writeable = False
    return Evaluation(
        toolpath=toolpath,
        placement=placement,
        poses=poses,
        load_dirs=dirs,
        k_load=k_load,
        k_min=k_min,
        deflection_um=deflection,
        lengths=lengths,
        constraints=constraints,
        reachable=reachable,
        binding=binding,
        stiffness_valid=valid,
        summary=acc.result(),
        machine_name=machine.name,
        settings=settings,
        last_cutting_tangent=_last_cutting_tangent(toolpath, placement, previous),
        binding_code=codes,
        cutting=cutting_result,
    )


class _CuttingPass:
    """Forces, deflection and surface error computed in the evaluation's chunks (``Settings.cutting``), from the
    compliance the kernel writes for the same rows (:mod:`gcode_stiffness.cutting.deflection`)."""

    def __init__(self, prepared, toolpath: Toolpath, spindle_axis) -> None:
        from gcode_stiffness.cutting.deflection import allocate_steps

        self.prepared = prepared
        self.toolpath = toolpath
        self.spindle_axis = spindle_axis
        self.feed = np.asarray(toolpath.feed, dtype=float)
        self.steps = allocate_steps(len(toolpath))

    @staticmethod
    def of(settings: Settings, toolpath: Toolpath, machine: MachineSpec, placement: Placement) -> _CuttingPass | None:
        if settings.cutting is None:
            return None
        return _CuttingPass(settings.cutting.prepare(toolpath), toolpath, machine.spindle_axis)

    def rows(self, poses_in_machine: Array, feed_dir: Array, compliance: Array, rows: tuple[int, int]) -> None:
        from gcode_stiffness.cutting.deflection import response_rows
        from gcode_stiffness.frames import tool_axes

        lo, hi = rows
        axis = tool_axes(poses_in_machine, self.spindle_axis)
        response_rows(self.prepared, self.feed[lo:hi], feed_dir, axis, compliance, rows, self.steps)

    def result(self):
        from gcode_stiffness.cutting.deflection import assemble_result

        return assemble_result(self.toolpath, self.steps, self.prepared.engagement.source)


def _last_cutting_tangent(toolpath: Toolpath, placement: Placement, previous: Array | None) -> Array | None:
    """The machine-frame feed direction of the path's last cutting step that has one (else ``previous``)."""
    cut = np.flatnonzero(toolpath.cutting & finite_rows(toolpath.tangent))
    if not cut.size:
        return previous
    last = int(cut[-1])
    return directions_to_machine(
        toolpath.tangent[last : last + 1], toolpath.in_machine_frame[last : last + 1], placement
    )[0, 0]

"""gcode-stiffness: stiffness and reachability of a hexapod milling machine along NC programs.

The public API (``docs/api.md``): everything a program needs, from a machine file and an NC program to the per-step
results, a placement search, a check and the reports::

    from gcode_stiffness import Placement, analyse, load_machine

    machine = load_machine("samples/machines/ingersoll-nist.toml")
    run = analyse("samples/case-study/planar-path.nc", machine, placement=Placement(0, 0, 700))
    print(run.evaluation.summary.k_mean)          # N/mm
    frame = run.evaluation.to_frame()             # one row per step

The pipeline runs one way (``docs/architecture.md``): NC text → :mod:`~gcode_stiffness.ncprogram` →
:mod:`~gcode_stiffness.toolpath` → :mod:`~gcode_stiffness.evaluate` → results → :mod:`~gcode_stiffness.output`;
:mod:`~gcode_stiffness.machine` knows nothing of G-code. Names are imported on first use, so ``import
gcode_stiffness`` (and the command line's ``--help``) stays cheap. Version 0.1's module paths that moved
(``gcode_stiffness.checks``, ``gcode_stiffness.pipeline``, ...) still import, as deprecated aliases
(:mod:`gcode_stiffness._compat`).
"""

from __future__ import annotations

import importlib
from typing import Any

from gcode_stiffness import _compat

# Version 0.1's module paths (gcode_stiffness.checks, .pipeline, ...) as deprecated aliases; costs one finder.
_compat.install()


def _version() -> str:
    """The installed distribution's version (importlib.metadata costs ~50 ms, so it is looked up on first use)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("gcode-stiffness")
    except PackageNotFoundError:  # running from a source tree that was not installed
        return "0.0.0+unknown"


#: Public name → (module, attribute).
_API = {
    # machine
    "MachineSpec": ("gcode_stiffness.machine.spec", "MachineSpec"),
    "load_machine": ("gcode_stiffness.machine.spec", "load_machine"),
    "tip_stiffness": ("gcode_stiffness.machine.stiffness", "tip_stiffness"),
    "evaluate_constraints": ("gcode_stiffness.machine.constraints", "evaluate_constraints"),
    "workspace_volume": ("gcode_stiffness.machine.workspace", "workspace_volume"),
    # reading programs
    "read_program": ("gcode_stiffness.ncprogram", "read_program"),
    "iter_move_chunks": ("gcode_stiffness.ncprogram", "iter_move_chunks"),
    "interpolate": ("gcode_stiffness.toolpath", "interpolate"),
    "Toolpath": ("gcode_stiffness.toolpath", "Toolpath"),
    # evaluating
    "Placement": ("gcode_stiffness.work_offset", "Placement"),
    "Settings": ("gcode_stiffness.evaluate.settings", "Settings"),
    "LoadSpec": ("gcode_stiffness.evaluate.loads", "LoadSpec"),
    "evaluate": ("gcode_stiffness.evaluate.evaluation", "evaluate"),
    "Evaluation": ("gcode_stiffness.evaluate.results", "Evaluation"),
    "Summary": ("gcode_stiffness.evaluate.results", "Summary"),
    "Violation": ("gcode_stiffness.evaluate.results", "Violation"),
    "ReaderOptions": ("gcode_stiffness.evaluate.pipeline", "ReaderOptions"),
    "reader_options": ("gcode_stiffness.evaluate.pipeline", "reader_options"),
    "analyse": ("gcode_stiffness.evaluate.pipeline", "analyse_program"),
    "stream_evaluations": ("gcode_stiffness.evaluate.pipeline", "stream_evaluations"),
    "stiffness_map": ("gcode_stiffness.maps", "stiffness_map"),
    # natural frequencies (docs/dynamics.md)
    "natural_frequencies": ("gcode_stiffness.dynamics", "natural_frequencies"),
    "resonance_risk": ("gcode_stiffness.dynamics", "resonance_risk"),
    "DynamicsSettings": ("gcode_stiffness.evaluate.frequencies", "DynamicsSettings"),
    "program_dynamics": ("gcode_stiffness.evaluate.frequencies", "program_dynamics"),
    "frequency_map": ("gcode_stiffness.maps", "frequency_map"),
    # cutting forces, deflection, surface error, feed advice (docs/cutting.md)
    "load_cutting_conditions": ("gcode_stiffness.cutting.conditions", "load_cutting_conditions"),
    "CuttingSetup": ("gcode_stiffness.cutting.setup", "CuttingSetup"),
    "cutting_response": ("gcode_stiffness.cutting.deflection", "cutting_response"),
    "advise_feeds": ("gcode_stiffness.cutting.feed_advice", "advise_feeds"),
    "rewrite_feeds": ("gcode_stiffness.cutting.feed_advice", "rewrite_feeds"),
    # placement
    "Candidates": ("gcode_stiffness.placement.candidates", "Candidates"),
    "Objective": ("gcode_stiffness.placement.objective", "Objective"),
    "SearchPlan": ("gcode_stiffness.placement.optimise", "SearchPlan"),
    "search_placement": ("gcode_stiffness.placement.optimise", "search"),
    # checking
    "Thresholds": ("gcode_stiffness.check.rules", "Thresholds"),
    "check_program": ("gcode_stiffness.check.rules", "check_program"),
    # outputs
    "step_geometry": ("gcode_stiffness.evaluate.geometry", "step_geometry"),
    "write_html_report": ("gcode_stiffness.output.html_report", "write_html_report"),
    "write_rerun": ("gcode_stiffness.output.rerun_log", "write_rerun"),
    # where work runs
    "default_executor": ("gcode_stiffness._runtime", "default_executor"),
    "SERIAL": ("gcode_stiffness._runtime", "SERIAL"),
    "ThreadExecutor": ("gcode_stiffness._runtime", "ThreadExecutor"),
    "ProcessPoolExecutor": ("gcode_stiffness._runtime", "ProcessPoolExecutor"),
    "DaskExecutor": ("gcode_stiffness._runtime", "DaskExecutor"),
    # errors
    "GCodeStiffnessError": ("gcode_stiffness.errors", "GCodeStiffnessError"),
}

__all__ = ["__version__", *sorted(_API)]


def __getattr__(name: str) -> Any:
    if name == "__version__":
        globals()[name] = value = _version()
        return value
    try:
        module, attribute = _API[name]
    except KeyError:
        raise AttributeError(f"module 'gcode_stiffness' has no attribute {name!r}") from None
    value = getattr(importlib.import_module(module), attribute)
    globals()[name] = value  # the next access is a plain attribute
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_API))

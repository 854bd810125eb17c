"""Many programs at once: a local process pool or a Dask cluster, with results identical to a serial run.

The unit of work is one program. A :class:`ProgramTask` carries everything as **data** — the program's text,
the machine file's parsed TOML, the reader options and the evaluation settings — so a worker on another host
needs no access to the client's files. :func:`run_tasks` runs a picklable function over tasks serially, in a
process pool (``workers``) or on a ``dask.distributed`` scheduler (``dask_address``) and returns the results
**in task order**; a task that fails returns its one-line error instead of stopping the others.

Results are bit-for-bit those of a serial run: every task runs the same code on the same data, and the
kernels' chunking (which fixes the order of floating-point operations) does not depend on the number of
threads or processes.

Dask is an optional extra (``pip install 'gcode-stiffness[dask]'``); workers need gcode-stiffness installed
(the same version as the client) and nothing else.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from gcode_stiffness.errors import GCodeStiffnessError, UsageError
from gcode_stiffness.evaluate import LoadSpec, Placement, Summary


@dataclass(frozen=True)
class ProgramTask:
    """One program to evaluate, self-contained.

    Attributes
    ----------
    name : str
        The program's name for messages (its path on the client).
    text : str
        The program text.
    machine : dict
        The machine file as parsed TOML (``MachineSpec.raw``).
    machine_source : str
        The machine file's name, for messages.
    work_offsets, tools, rapid_mm_per_min
        Reader options (:class:`gcode_stiffness.pipeline.ReaderOptions`).
    placement : Placement or None
        ``None``: the program's G54.
    load, model, force_N, step_mm, chord_tol_mm, all_pairs
        Evaluation settings (:func:`gcode_stiffness.evaluate.evaluate`).
    """

    name: str
    text: str
    machine: dict[str, Any]
    machine_source: str
    work_offsets: dict[str, tuple[float, ...]] = field(default_factory=dict)
    tools: dict[int, Any] | None = None
    rapid_mm_per_min: float = 10_000.0
    placement: Placement | None = None
    load: LoadSpec = field(default_factory=LoadSpec)
    model: str = "truss"
    force_N: float | None = None
    step_mm: float = 1.0
    chord_tol_mm: float = 0.01
    all_pairs: bool = False


@dataclass(frozen=True)
class ProgramResult:
    """The outcome of one :class:`ProgramTask`: a summary, or the error that stopped it.

    Attributes
    ----------
    name : str
    summary : Summary or None
    moves : int
    placement : Placement or None
        The placement used.
    error : str or None
        The one-line error (``file:line:col: reason``) when the program could not be evaluated.
    """

    name: str
    summary: Summary | None
    moves: int = 0
    placement: Placement | None = None
    error: str | None = None


def make_tasks(programs: Sequence[str | os.PathLike[str]], machine, options, **settings) -> list[ProgramTask]:
    """Tasks for programs on one machine; a missing or unreadable program file is a :class:`UsageError`."""
    tasks = []
    for program in programs:
        path = Path(program)
        try:
            # as the reader opens files: UTF-8 with replacement characters, universal newlines
            text = path.read_text(encoding="utf-8", errors="replace")
        except FileNotFoundError:
            raise UsageError("PROGRAM", f"no such file: {str(program)!r}") from None
        except OSError as exc:
            raise UsageError("PROGRAM", f"cannot read {str(program)!r}: {exc.strerror}") from None
        tasks.append(
            ProgramTask(
                name=str(program),
                text=text,
                machine=machine.raw,
                machine_source=machine.source or machine.name,
                work_offsets=dict(options.work_offsets),
                tools=options.tools,
                rapid_mm_per_min=options.rapid_mm_per_min,
                **settings,
            )
        )
    return tasks


def _machine_of(task: ProgramTask):
    from gcode_stiffness.machine.spec import machine_from_dict

    return machine_from_dict(task.machine, source=task.machine_source)


def _options_of(task: ProgramTask):
    from gcode_stiffness.pipeline import ReaderOptions

    return ReaderOptions(task.work_offsets, task.tools, task.rapid_mm_per_min)


def analyse_task(task: ProgramTask) -> ProgramResult:
    """Evaluate one task (runs in a worker: top-level, picklable, no access to the client's files)."""
    from gcode_stiffness.pipeline import analyse_program

    try:
        run = analyse_program(
            task.name, _machine_of(task), _options_of(task), placement=task.placement, load=task.load,
            model=task.model, force_N=task.force_N, step_mm=task.step_mm, chord_tol_mm=task.chord_tol_mm,
            all_pairs=task.all_pairs, text=task.text,
        )  # fmt: skip
    except GCodeStiffnessError as exc:
        return ProgramResult(task.name, None, error=str(exc))
    ev = run.evaluation
    return ProgramResult(task.name, ev.summary, moves=len(run.moves), placement=ev.placement)


def check_task(job: tuple[ProgramTask, Any]):
    """Check one task against thresholds: ``job = (task, Thresholds)`` → ``checks.ProgramCheck``."""
    from gcode_stiffness import checks

    task, thresholds = job
    try:
        machine = _machine_of(task)
    except GCodeStiffnessError as exc:
        return checks.ProgramCheck(task.name, "error", error=str(exc))
    return checks.check_program(
        task.name, machine, thresholds, _options_of(task), placement=task.placement, load=task.load,
        model=task.model, step_mm=task.step_mm, text=task.text,
    )  # fmt: skip


def default_workers() -> int:
    """All cores (at least 1)."""
    return max(1, os.cpu_count() or 1)


def run_tasks(
    fn: Callable[[Any], Any],
    tasks: Sequence[Any],
    *,
    workers: int | None = None,
    dask_address: str | None = None,
) -> list[Any]:
    """Run ``fn`` over ``tasks``; results in task order.

    Parameters
    ----------
    fn : callable
        A top-level (picklable) function of one task.
    tasks : sequence
    workers : int, optional
        Local processes (default all cores); 1 runs in this process.
    dask_address : str, optional
        A ``dask.distributed`` scheduler address (``tcp://host:8786``); overrides ``workers``.

    Raises
    ------
    UsageError
        When Dask is asked for but not installed, or the scheduler cannot be reached.
    """
    if dask_address:
        return _run_dask(fn, tasks, dask_address)
    n = default_workers() if workers is None else workers
    if n < 1:
        raise UsageError("--workers", f"must be at least 1, got {n}")
    if n == 1 or len(tasks) <= 1:
        return [fn(t) for t in tasks]
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    # forkserver: workers do not inherit the parent's threads (numpy's kernels use some), which fork would copy
    # in an undefined state
    context = multiprocessing.get_context("forkserver")
    with ProcessPoolExecutor(max_workers=min(n, len(tasks)), mp_context=context, initializer=_one_thread) as pool:
        return list(pool.map(fn, tasks, chunksize=max(1, len(tasks) // (4 * n))))


def _one_thread() -> None:
    """Pool workers run their kernels on one thread: the pool already has a process per core."""
    from gcode_stiffness.machine.chunks import THREADS_ENV

    os.environ[THREADS_ENV] = "1"


def _run_dask(fn: Callable[[Any], Any], tasks: Sequence[Any], address: str) -> list[Any]:
    try:
        from distributed import Client
    except ImportError:
        raise UsageError("--dask", "needs dask.distributed: pip install 'gcode-stiffness[dask]'") from None
    try:
        client = Client(address, timeout=30)
    except (OSError, TimeoutError) as exc:
        raise UsageError("--dask", f"cannot reach the scheduler at {address}: {exc}") from None
    try:
        client.run(_one_thread)  # a worker per core already: kernels on one thread each
        futures = client.map(fn, list(tasks), pure=False)
        return client.gather(futures)
    finally:
        client.close()

"""From an NC file and a machine to a tool path and its evaluation: the steps every command shares.

``analyse``, ``check``, ``place`` and the pytest plugin all read a program with the same reader options (work
offsets from the machine file, overridden by an offsets file; a tool table; the machine's rapid rate),
interpolate it, and place it on the machine. This module does that once, so the commands cannot drift apart,
in memory (:func:`analyse_program`) or chunk by chunk for programs of any length (:func:`stream_evaluations`,
whose summary, folded by :class:`~gcode_stiffness.evaluate.results.SummaryAccumulator`, equals the in-memory one
wherever the chunks are cut: step indices continue across chunks, and the tangential load at a chunk's first
steps uses the previous chunk's last cutting direction).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from functools import cached_property
from os import PathLike
from pathlib import Path
from typing import TYPE_CHECKING, Any

from gcode_stiffness.errors import DataFileError, GCodeStiffnessError, ParameterError
from gcode_stiffness.io.files import MAX_PROGRAM_BYTES, check_input
from gcode_stiffness.ncprogram.moves import MoveTable
from gcode_stiffness.toolpath import Toolpath, TooManyStepsError, interpolate, iter_interpolate
from gcode_stiffness.units import DEG_PER_RAD, RAD_PER_DEG
from gcode_stiffness.work_offset import Placement

if TYPE_CHECKING:  # only for annotations: `toolpath` needs the reader options, not the kernel (start-up)
    from gcode_stiffness._runtime import Executor
    from gcode_stiffness.evaluate.results import Evaluation, SummaryAccumulator
    from gcode_stiffness.evaluate.settings import Settings
    from gcode_stiffness.machine.spec import MachineSpec

#: Moves per chunk read from the program when streaming.
CHUNK_MOVES = 50_000


@dataclass(frozen=True)
class ReaderOptions:
    """What the NC reader needs besides the program text.

    Attributes
    ----------
    work_offsets : dict
        ``{"G54": (x, y, z[, a, b, c]), ...}`` [mm, deg], as :func:`gcode_stiffness.ncprogram.read_program` takes.
    tools : dict or None
        Tool table (tool number → length or ``Tool``); None when no table was given.
    rapid_mm_per_min : float
        Rapid traverse rate [mm/min].
    extra : dict
        Further :func:`gcode_stiffness.ncprogram.read_program` keywords (``max_blocks``, ``rotary``,
        ``ignore_codes``, ``subroutine_path``, ``ini``, ``tool_table_units``), passed through as given.
    """

    work_offsets: dict[str, tuple[float, ...]] = field(default_factory=dict)
    tools: dict[int, Any] | None = None
    rapid_mm_per_min: float = 10_000.0
    extra: dict[str, Any] = field(default_factory=dict)

    def g54_placement(self) -> Placement | None:
        """The placement the program's own G54 gives, or None when there is none."""
        g54 = self.work_offsets.get("G54")
        if g54 is None:
            return None
        values = list(g54) + [0.0] * (6 - len(g54))
        return Placement.from_offset(tuple(values[:3]) + tuple(v * RAD_PER_DEG for v in values[3:]))

    def reader_kwargs(self) -> dict[str, Any]:
        """The keyword arguments of :func:`gcode_stiffness.ncprogram.read_program` these options set."""
        return {
            "work_offsets": self.work_offsets or None,
            "tools": self.tools,
            "rapid_mm_per_min": self.rapid_mm_per_min,
            **self.extra,
        }


def reader_options(
    machine: MachineSpec | None = None,
    *,
    offsets_file: str | PathLike[str] | None = None,
    tools_file: str | PathLike[str] | None = None,
    rapid_mm_per_min: float | None = None,
    tools_units: str | None = None,
    **extra: Any,
) -> ReaderOptions:
    """Gather the reader options: the machine file's ``[work_offsets]`` and rapid rate, then an offsets file
    (which overrides system by system), a tool table, and an explicit rapid rate.

    ``tools_units`` ("mm" or "inch") is the length unit of a ``.tbl`` tool table; None takes the machine file's
    ``[motion] tool_table_units``, else mm. Which was used is said in a ``tool-table-units`` message of the
    program's table. Other keywords go to :func:`gcode_stiffness.ncprogram.read_program` as they are."""
    from gcode_stiffness import ncprogram

    offsets: dict[str, tuple[float, ...]] = {}
    rapid = 10_000.0
    if machine is not None:
        rapid = machine.rapid_mm_per_min
        for name, values in machine.work_offsets.items():  # the spec stores [mm, rad]; the reader takes deg
            v = list(values)
            offsets[name] = tuple(v[:3] + [a * DEG_PER_RAD for a in v[3:]])
    if offsets_file is not None:
        offsets.update(ncprogram.load_offsets_file(offsets_file))
    units = tools_units or (machine.tool_table_units if machine is not None else None)
    source = "given" if tools_units else ("the machine file" if units else "default")
    units = units or "mm"
    tools = ncprogram.load_tool_table(tools_file, units=units) if tools_file is not None else None
    extra = dict(extra)
    if tools_file is not None:
        extra["tool_table_units"] = f"{units} ({source})"
    if rapid_mm_per_min is not None:
        rapid = float(rapid_mm_per_min)
    return ReaderOptions(offsets, tools, rapid, extra)


@dataclass(frozen=True)
class ProgramRun:
    """A program read, interpolated and (optionally) evaluated.

    Attributes
    ----------
    path : str
    moves : MoveTable
    toolpath : Toolpath
    options : ReaderOptions
    evaluation : Evaluation or None
    placement_source : str
        What placed the program: ``"given"`` (an explicit placement), ``"G54"`` (the reader options' G54) or
        ``"none"`` (nothing: the work zero is the machine origin).
    text : str or None
        The program's text when it was given as data.
    """

    path: str
    moves: MoveTable
    toolpath: Toolpath
    options: ReaderOptions
    evaluation: Evaluation | None = None
    placement_source: str = "none"
    text: str | None = field(default=None, repr=False)

    @property
    def notes(self) -> tuple:
        """The reader's notes a user must see (modelling assumptions), once each
        (:func:`gcode_stiffness.evaluate.results.reader_notes`)."""
        from gcode_stiffness.evaluate.results import reader_notes

        return reader_notes(self.moves.messages)

    @cached_property
    def source_lines(self) -> list[str] | None:
        """The program's lines as read (for reports that quote NC lines); None when the file cannot be read."""
        if self.text is not None:
            return self.text.splitlines()
        try:
            from gcode_stiffness.ncprogram.reader import decode_program

            return decode_program(Path(self.path).read_bytes()).splitlines()
        except (OSError, ValueError):
            return None


def _source(program: str | PathLike[str], text: str | None) -> str | Path:
    """What the reader reads: the file, or ``text`` (a trailing newline keeps a one-line program from being
    taken for a file name)."""
    if text is not None:
        return text if text.endswith("\n") else text + "\n"
    path = Path(program)
    check_input(path, lambda why: DataFileError(str(program), None, why), "NC program", MAX_PROGRAM_BYTES)
    return path


def read_toolpath(
    program: str | PathLike[str],
    options: ReaderOptions,
    settings: Settings | None = None,
    *,
    tokenizer: str = "auto",
    text: str | None = None,
    **overrides,
) -> ProgramRun:
    """Read and interpolate a program (raises :class:`~gcode_stiffness.errors.NCProgramError` for bad NC).

    With ``text`` the program is that text (``program`` only names it in messages); otherwise it is read from
    the file ``program``. The settings' step, chord tolerance and step budget apply (keyword ``overrides`` of
    :class:`Settings` fields on top).
    """
    from gcode_stiffness import ncprogram
    from gcode_stiffness.evaluate.settings import Settings

    settings = Settings.resolve(settings, overrides)
    moves = ncprogram.read_program(
        _source(program, text), name=str(program), tokenizer=tokenizer, **options.reader_kwargs()
    )
    try:
        toolpath = interpolate(
            moves, step_mm=settings.step_mm, chord_tol_mm=settings.chord_tol_mm, max_steps=settings.max_steps
        )
    except TooManyStepsError as exc:
        raise interpolation_error(program, exc) from None
    return ProgramRun(str(program), moves, toolpath, options, text=text)


def interpolation_error(program: str | PathLike[str], exc: TooManyStepsError) -> GCodeStiffnessError:
    """The error for an interpolation that cannot be done (a step far too small for the program)."""
    return ParameterError("step_mm/chord_tol_mm", exc.reason, subject=str(program), budget="max_steps")


def placement_for(placement: Placement | None, options: ReaderOptions) -> tuple[Placement, str]:
    """The placement a run uses and where it came from (see :attr:`ProgramRun.placement_source`)."""
    if placement is not None:
        return placement, "given"
    g54 = options.g54_placement()
    if g54 is not None:
        return g54, "G54"
    return Placement(), "none"


def analyse_program(
    program: str | PathLike[str],
    machine: MachineSpec,
    options: ReaderOptions | None = None,
    settings: Settings | None = None,
    *,
    placement: Placement | None = None,
    executor: Executor | None = None,
    text: str | None = None,
    **overrides,
) -> ProgramRun:
    """Read, interpolate and evaluate a program on a machine, in memory.

    Parameters
    ----------
    program : path-like
        The NC file (or only its name, with ``text``).
    machine : MachineSpec
    options : ReaderOptions, optional
        Default: from the machine (:func:`reader_options`).
    settings : Settings, optional
        Keyword ``overrides`` of its fields are applied on top.
    placement : Placement, optional
        Overrides the program's G54; with neither, the work zero is the machine origin (said by
        :attr:`ProgramRun.placement_source`).
    executor : Executor, optional
        Runs the evaluation's chunks (default the calling thread).
    text : str, optional
        The program's text, when it travels as data.
    """
    from gcode_stiffness.evaluate.evaluation import evaluate
    from gcode_stiffness.evaluate.settings import Settings

    settings = Settings.resolve(settings, overrides)
    options = options or reader_options(machine)
    run = read_toolpath(program, options, settings, text=text)
    where, source = placement_for(placement, options)
    evaluation = evaluate(run.toolpath, machine, where, settings, executor=executor)
    return ProgramRun(run.path, run.moves, run.toolpath, options, evaluation, source, text=text)


def stream_evaluations(
    program: str | PathLike[str],
    machine: MachineSpec,
    options: ReaderOptions,
    settings: Settings | None = None,
    *,
    placement: Placement | None = None,
    executor: Executor | None = None,
    chunk_moves: int = CHUNK_MOVES,
    on_moves: Callable[[MoveTable], None] | None = None,
    text: str | None = None,
    read_ahead: int = 0,
    **overrides,
) -> Iterator[tuple[int, Evaluation]]:
    """Evaluate a program chunk by chunk; yields ``(first_step, evaluation_of_the_chunk)``.

    Memory stays bounded by the chunk size, whatever the program's length: ``chunk_moves`` moves are read at a time
    and interpolated into tool paths of at most :data:`gcode_stiffness.toolpath.CHUNK_STEPS` steps. Fold the chunks
    with :meth:`SummaryAccumulator.add` (or use :func:`stream_summary`). ``on_moves`` is called with each chunk of
    moves as it is read (for reports that count moves and quote comments). With ``text`` the program is that text
    (``program`` only names it).

    ``read_ahead`` > 0 reads and interpolates the program in a thread of its own, up to that many tool paths
    ahead of the evaluation (:func:`gcode_stiffness._runtime.read_ahead`; the same chunks, in the same order):
    the reader is Python and holds the GIL, the evaluation's kernels release it, so on two cores the two overlap.
    ``on_moves`` is then called in that thread. 0 (the default) reads in the calling thread.

    Raises
    ------
    NCProgramError
        When the reader reaches a bad line (the chunks before it have been yielded already; callers that write
        outputs must not keep a partial file).
    """
    from gcode_stiffness import ncprogram
    from gcode_stiffness.evaluate.evaluation import evaluate
    from gcode_stiffness.evaluate.settings import Settings

    settings = Settings.resolve(settings, overrides)
    where, _ = placement_for(placement, options)
    if settings.cutting is not None and settings.cutting.whole_path:
        # the height-map engagement cuts the stock in program order: the whole program at once (max_steps bounds it)
        run = read_toolpath(program, options, settings, text=text)
        if on_moves is not None:
            on_moves(run.moves)
        if len(run.toolpath):
            yield 0, evaluate(run.toolpath, machine, where, settings, executor=executor)
        return
    chunks = ncprogram.iter_move_chunks(
        _source(program, text), name=str(program), chunk_moves=chunk_moves, **options.reader_kwargs()
    )
    if on_moves is not None:
        chunks = _observed(chunks, on_moves)
    paths = iter_interpolate(
        chunks, step_mm=settings.step_mm, chord_tol_mm=settings.chord_tol_mm, max_steps=settings.max_steps
    )
    if read_ahead > 0:
        from gcode_stiffness._runtime import read_ahead as ahead

        paths = ahead(paths, read_ahead)
    offset = 0
    carry = None
    for path in _interpolated(program, paths):
        if not len(path):
            continue
        ev = evaluate(path, machine, where, settings, executor=executor, previous_tangent=carry)
        yield offset, ev
        offset += len(path)
        carry = ev.last_cutting_tangent


def _observed(chunks: Iterator[MoveTable], on_moves: Callable[[MoveTable], None]) -> Iterator[MoveTable]:
    for chunk in chunks:
        on_moves(chunk)
        yield chunk


def add_chunk(acc: SummaryAccumulator, ev: Evaluation, step_offset: int) -> None:
    """Fold one streamed chunk's evaluation into a program's accumulator."""
    acc.add(ev.toolpath, ev.k_load, ev.k_min, ev.deflection_um, ev.reachable, ev.summary.violations, step_offset)
    if ev.cutting is not None:
        acc.add_cutting(ev.settings.cutting, ev.toolpath, ev.cutting, step_offset)


def _interpolated(program: str | PathLike[str], paths: Iterator[Toolpath]) -> Iterator[Toolpath]:
    """``paths``, with an interpolation that cannot be done turned into the step error (the reader runs inside
    ``paths`` too; its errors stay what they are)."""
    while True:
        try:
            path = next(paths)
        except StopIteration:
            return
        except TooManyStepsError as exc:
            raise interpolation_error(program, exc) from None
        yield path

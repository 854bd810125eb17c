"""``gcode-stiffness analyse``: stiffness along the load and reachability at every step of an NC program.

Prints the program summary (the paper's mean and range of the cutting stiffness, the weakest NC lines, the
unreachable steps grouped into NC line ranges with the constraint they break). ``--csv``/``--parquet`` write
the per-step table, ``--json`` the summary and violations, ``--html`` a self-contained report and ``--rerun``
a timeline for the rerun viewer.

Exit code 0 when every step is reachable, 1 when some step is not (the program fails the reachability
check), 2 for bad input. Output files are written through a temporary file and renamed, so an interrupted
run leaves no half-written file; an existing output is replaced only with ``--force`` (every command's rule,
:func:`gcode_stiffness.cli.options.check_output_targets`), an input never. The cutting force is ``--force-N``.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import sys
import textwrap
from pathlib import Path

from gcode_stiffness.cli.cutting_options import CUTTING_FLAGS, add_cutting_options, cutting_setup_of
from gcode_stiffness.cli.dynamics_options import DYNAMICS_FLAGS, add_dynamics_options
from gcode_stiffness.cli.options import (
    EXAMPLES_NOTE,
    LOAD_HELP,
    STDIN_PROGRAM,
    UNPLACED_WARNING,
    add_force_option,
    add_path_options,
    add_plunges_option,
    default_executor,
    parse_offset,
    program_executor,
    reader_kwargs,
    render_error,
    settings_of,
    stdin_program,
    tell,
)
from gcode_stiffness.errors import UsageError, escape_line, safe_json

#: Tool paths the reader may run ahead of the evaluation, in a thread of its own, when there are two or more cores
#: (``stream_evaluations(read_ahead=...)``): the reader (Python, holding the GIL) overlaps the evaluation's kernels.
READ_AHEAD = 2
#: Python's thread switch interval while the reader runs ahead [s] (the default is 5 ms): the evaluation's threads
#: take the GIL back after every numpy operation and kernel call, and with the reader busy each of those waited up
#: to the interval for it (evaluating 2 M steps took 4.6 s instead of 2.7 s beside the reader at 5 ms, 3.7-4.2 s at
#: 0.5 ms; docs/performance.md, big input).
READ_AHEAD_SWITCH_S = 0.0005

EXAMPLES = f"""\
examples:
  # the case study at z = 700 mm: stiffness along the feed and reachability at every step
  gcode-stiffness analyse samples/case-study/planar-path.nc --machine samples/machines/ingersoll-nist.toml \\
      --offset 0,0,700
  # off the axis, turned by 10 deg, a cutting-force load of 500 N: the per-step table and the summary as files
  gcode-stiffness analyse samples/case-study/planar-path.nc --machine samples/machines/ingersoll-nist.toml \\
      --offset -150,150,900,10 --load cutting --force-N 500 --csv out/steps.csv --json out/summary.json --force
  # cutting forces, tool-tip deflection and surface error at every step (a cutting-conditions file; the
  # engagement from a height-map stock whose top is z = 5 mm), with the per-step columns in a CSV
  gcode-stiffness analyse samples/case-study/planar-path.nc --machine samples/machines/ingersoll-nist.toml \\
      --offset 0,0,300 --cutting samples/cutting/aluminium-7075.toml --engagement height-map --stock-top 5 \\
      --csv out/cutting.csv --force
  # turned by 30 deg the platform turns too and its joints pass their 20 deg limit: the violations say where
  gcode-stiffness analyse samples/case-study/planar-path.nc --machine samples/machines/ingersoll-nist.toml \\
      --offset -150,150,700,30   # exits 1
  # the program from standard input
  cat samples/case-study/planar-path.nc | gcode-stiffness analyse - --machine samples/machines/ingersoll-nist.toml \\
      --offset 0,0,700
  # natural frequencies (the machine file's [mass]) and the resonance risk of a 4-tooth cutter at 780 rpm
  gcode-stiffness analyse samples/case-study/planar-path.nc --machine samples/machines/ingersoll-nist.toml \\
      --offset 0,0,1200 --teeth 4 --spindle-rpm 780
{EXAMPLES_NOTE}
"""


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "analyse",
        aliases=["analyze"],
        help="stiffness and reachability at every step of an NC program",
        description=textwrap.dedent(
            """\
            Interpolate an NC program, place it on the machine and compute, at every step, the stiffness at the
            tool tip along the load [N/µm] (tangential to the feed by default, as Clinton et al. 1996, section 6)
            and the reachability constraints (Masory & Wang 1994). Rapids are checked for reachability but are
            not counted in the cutting statistics. Exit 1 when a step is unreachable."""
        ),
        epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "program", metavar="PROGRAM", nargs="+", help="NC program file(s); '-' reads one from standard input"
    )
    parser.add_argument("--machine", required=True, metavar="FILE", help="machine file (TOML)")
    parser.add_argument(
        "--offset",
        metavar="X,Y,Z[,C]",
        help="placement: the program's work zero in the machine frame [mm] and its rotation about the spindle "
        "axis [deg]; overrides G54",
    )
    parser.add_argument("--load", metavar="MODE", help=LOAD_HELP)
    parser.add_argument(
        "--force-N", dest="force_N", metavar="N", help="cutting force for the deflection column and summary [N]"
    )
    add_path_options(parser)
    parser.add_argument(
        "--all-pairs", action="store_true", default=None, help="check all 15 strut pairs for interference"
    )
    add_plunges_option(parser)
    parser.add_argument("--format", choices=("table", "json"), default="table", help="summary format on stdout")
    parser.add_argument("--csv", metavar="FILE", help="write the per-step table as CSV")
    parser.add_argument("--parquet", metavar="FILE", help="write the per-step table as Parquet")
    parser.add_argument("--json", metavar="FILE", help="write the summary and violations as JSON")
    parser.add_argument("--html", metavar="FILE", help="write a self-contained HTML report")
    parser.add_argument("--rerun", metavar="FILE.rrd", help="write a rerun recording")
    parser.add_argument("--spawn", action="store_true", help="open the rerun viewer on the recording")
    add_force_option(parser)
    add_cutting_options(parser)
    parser.add_argument(
        "--workers", type=int, metavar="N", help="analyse several programs in N local processes (default: all cores)"
    )
    parser.add_argument(
        "--dask", metavar="ADDRESS", help="analyse the programs on a dask.distributed scheduler (tcp://host:8786)"
    )
    add_dynamics_options(parser)  # issue 19 (cli/dynamics_options.py): after --cutting, which it then leaves
    parser.set_defaults(run=run, parameter_flags={**CUTTING_FLAGS, **DYNAMICS_FLAGS})


def run(args: argparse.Namespace) -> int:
    from gcode_stiffness.evaluate.pipeline import reader_options
    from gcode_stiffness.io.atomic import write_atomic
    from gcode_stiffness.machine.spec import load_machine
    from gcode_stiffness.output.summary import render_summary

    settings = settings_of(
        model=args.model, load=args.load, force=args.force_N, step=args.step, chord_tol=args.chord_tol,
        all_pairs=args.all_pairs, max_steps=args.max_steps, include_plunges=args.include_plunges,
    )  # fmt: skip
    settings = dataclasses.replace(settings, cutting=cutting_setup_of(args))
    placement = parse_offset(args.offset) if args.offset else None
    if args.spawn and args.rerun in (None, "-"):
        raise UsageError("--spawn", "needs --rerun FILE.rrd (a file the viewer can open)")
    args.text = stdin_program(args.program)  # 'analyse -': the program is standard input's text
    machine = load_machine(args.machine)
    options = reader_options(
        machine, offsets_file=args.offsets, tools_file=args.tools, tools_units=args.tools_units, **reader_kwargs(args)
    )
    if len(args.program) > 1 or args.workers is not None or args.dask:
        return _run_many(args, machine, options, settings, placement)
    args.program = STDIN_PROGRAM if args.text is not None else args.program[0]
    from gcode_stiffness.cli.dynamics_options import dynamics_stream_of
    from gcode_stiffness.output.dynamics_text import dynamics_dict, render_dynamics

    dynamics, no_dynamics = dynamics_stream_of(args, machine, settings, default_executor())
    report = _stream(args, machine, options, settings, placement, dynamics, no_dynamics)
    tell(args, [n.describe(report.path) for n in report.notes])
    if report.placement_source == "none":
        tell(args, [UNPLACED_WARNING])
    dyn_summary = dynamics.result() if dynamics is not None else None
    data = {**report.to_dict(), "dynamics": dynamics_dict(dyn_summary, no_dynamics)}
    if args.json:
        text = json.dumps(data, indent=2) + "\n"
        write_atomic(args.json, lambda h: h.write(text))
    if args.format == "json":
        print(safe_json(json.dumps(data, indent=2)))
    else:
        print(render_summary(report) + render_dynamics(dyn_summary, no_dynamics), end="")
    return 0 if report.summary.reachable else 1


def _run_many(args, machine, options, settings, placement) -> int:
    """Several programs: one task each, serially, in a process pool or on Dask; summaries in program order."""
    from gcode_stiffness.evaluate.batch import analyse_task, make_tasks, run_programs
    from gcode_stiffness.evaluate.results import ProgramReport
    from gcode_stiffness.io.atomic import write_atomic
    from gcode_stiffness.output.summary import render_summary

    for option in ("csv", "parquet", "html", "rerun"):
        if getattr(args, option):
            raise UsageError(f"--{option}", "per-step outputs need a single program (use --json for several)")
    from gcode_stiffness.cli.dynamics_options import several_programs_reason
    from gcode_stiffness.output.dynamics_text import dynamics_dict, render_dynamics

    no_dynamics = several_programs_reason(args)  # issue 19: said in each summary
    executor = program_executor(args.workers, args.dask)
    tasks = make_tasks(args.program, machine, options, settings, placement)
    results = run_programs(analyse_task, tasks, executor)
    reports, texts = [], []
    for r in results:
        if r.error is not None:
            error = r.error if r.exception is None else render_error(r.exception, args)  # flags, not parameters
            reports.append({"program": r.name, "error": error})
            texts.append(f"{escape_line(f'program:   {r.name}')}\n{escape_line(f'error:     {error}')}\n")
            sys.stderr.write(f"{escape_line(error)}\n")
            continue
        report = ProgramReport(
            r.name, r.moves, machine.name, settings, r.placement, r.placement_source, r.summary, r.notes
        )
        reports.append({**report.to_dict(), "dynamics": dynamics_dict(None, no_dynamics)})
        texts.append(render_summary(report) + render_dynamics(None, no_dynamics))
        tell(args, [n.describe(r.name) for n in r.notes])
    if any(r.error is None and r.placement_source == "none" for r in results):
        tell(args, [UNPLACED_WARNING])
    if args.json:
        text = json.dumps(reports, indent=2) + "\n"
        write_atomic(args.json, lambda h: h.write(text))
    if args.format == "json":
        print(safe_json(json.dumps(reports, indent=2)))
    else:
        print("\n".join(texts), end="")
    if any(r.error is not None for r in results):
        return 2
    return 0 if all(r.summary.reachable for r in results) else 1


def _stream(args: argparse.Namespace, machine, options, settings, placement, dynamics=None, no_dynamics=None):
    """Evaluate chunk by chunk and feed every output as the chunks come: memory is bounded by the chunk size, whatever
    the program's length or the outputs asked for (docs/robustness.md). Each output goes to a temporary file that is
    renamed only when the whole run has succeeded."""
    from gcode_stiffness.evaluate.pipeline import add_chunk, placement_for, stream_evaluations
    from gcode_stiffness.evaluate.results import ProgramReport, SummaryAccumulator
    from gcode_stiffness.output.html_report import MovesDigest

    acc = SummaryAccumulator(settings.weakest_lines, settings.include_plunges)
    moves = MovesDigest()
    live = sys.stderr.isatty() and not getattr(args, "quiet", False)
    executor = default_executor()
    where, source = placement_for(placement, options)
    outputs = [
        (target, opener)
        for target, opener in (
            (args.csv, _csv_sink),
            (args.parquet, _parquet_sink),
            (args.html, _html_sink),
            (args.rerun, _rerun_sink),
        )
        if target
    ]
    context = {"args": args, "machine": machine, "options": options, "settings": settings, "placement": where,
               "moves": moves, "placement_source": source, "dynamics": dynamics,
               "no_dynamics": no_dynamics}  # fmt: skip

    ahead = READ_AHEAD if executor.workers > 1 else 0

    def run_all(sinks: list) -> None:
        with _switch_interval(READ_AHEAD_SWITCH_S if ahead else None):
            stream_all(sinks)

    def stream_all(sinks: list) -> None:
        for offset, ev in stream_evaluations(
            args.program,
            machine,
            options,
            settings,
            placement=placement,
            executor=executor,
            on_moves=moves.add,
            text=args.text,
            read_ahead=ahead,
        ):
            add_chunk(acc, ev, offset)
            if dynamics is not None:  # issue 19: the chunk's frequencies, read by the sinks as dynamics.latest
                dynamics.add(ev, offset)
            if live:  # a one-line progress display, only on a terminal
                sys.stderr.write(
                    f"\ranalyse: {offset + len(ev.toolpath):,} steps, NC line {int(ev.toolpath.line[-1]):,}\033[K"
                )
                sys.stderr.flush()
            for sink in sinks:
                sink.add(ev, offset)
        summary = acc.result()
        for sink in sinks:
            sink.finish(summary)

    _with_outputs(outputs, context, run_all)
    if live:
        sys.stderr.write("\r\033[K")
    if args.rerun and args.spawn:
        from gcode_stiffness.output.rerun_log import _start_viewer

        _start_viewer(Path(args.rerun))
    return ProgramReport(args.program, len(moves), machine.name, settings, where, source, acc.result(), moves.notes)


@contextlib.contextmanager
def _switch_interval(seconds: float | None):
    """Python's thread switch interval set to ``seconds`` for the block (None: left as it is)."""
    if seconds is None:
        yield
        return
    before = sys.getswitchinterval()
    sys.setswitchinterval(seconds)
    try:
        yield
    finally:
        sys.setswitchinterval(before)


def _with_outputs(outputs: list, context: dict, body, sinks: list | None = None) -> None:
    """Run ``body(sinks)`` with one sink per output, each writing a temporary file in the target's folder that is
    renamed onto the target when everything succeeded (nested :func:`~gcode_stiffness.io.atomic.write_via_temp`,
    so an error or Ctrl-C anywhere removes every temporary file and leaves every target as it was)."""
    from gcode_stiffness.io.atomic import write_via_temp

    sinks = sinks or []
    if not outputs:
        body(sinks)
        return
    (target, opener), rest = outputs[0], outputs[1:]

    def fill(tmp: Path) -> None:
        with opener(tmp, context) as sink:
            _with_outputs(rest, context, body, [*sinks, sink])

    write_via_temp(target, fill)


@contextlib.contextmanager
def _csv_sink(tmp: Path, context: dict):
    from gcode_stiffness.output.tables import CsvTableWriter, evaluation_table

    with open(tmp, "wb") as handle:
        writer = CsvTableWriter(handle)
        try:
            yield _Sink(lambda ev, offset: writer.write(_table(evaluation_table(ev, offset), context)))
        finally:
            writer.close()


def _table(table, context: dict):
    """A chunk's per-step table with the columns of the other computations that ran (issue 19's frequencies)."""
    dynamics = context.get("dynamics")
    if dynamics is not None:
        from gcode_stiffness.output.dynamics_text import with_dynamics_columns

        table = with_dynamics_columns(table, dynamics.latest)
    return table


@contextlib.contextmanager
def _parquet_sink(tmp: Path, context: dict):
    from gcode_stiffness.output.tables import ParquetTableWriter, evaluation_table

    writer = ParquetTableWriter(tmp)
    try:
        yield _Sink(lambda ev, offset: writer.write(_table(evaluation_table(ev, offset), context)))
    finally:
        writer.close()


@contextlib.contextmanager
def _html_sink(tmp: Path, context: dict):
    from gcode_stiffness.output.cutting_report import CuttingSeriesBuilder, cutting_lines_quoted, cutting_section_of
    from gcode_stiffness.output.html_report import (
        EvaluationDigest,
        ProgramDigest,
        ReportSeriesBuilder,
        lines_quoted_by,
        render_html_report,
    )

    args, machine = context["args"], context["machine"]
    series = ReportSeriesBuilder()
    cutting = CuttingSeriesBuilder() if context["settings"].cutting is not None else None
    dynamics, dyn_series = context.get("dynamics"), None
    if dynamics is not None:  # issue 19: f1 along the path with the tooth-passing bands (output/dynamics_html.py)
        from gcode_stiffness.output.dynamics_html import DynamicsReportBuilder

        dyn_series = DynamicsReportBuilder()

    def add(ev, offset: int) -> None:
        series.add(ev, offset)
        if cutting is not None:
            cutting.add(ev, offset)
        if dyn_series is not None:
            dyn_series.add(dynamics.latest, ev.toolpath.line, offset)

    def finish(summary) -> None:
        evaluation = EvaluationDigest(
            summary, context["settings"], context["placement"], machine.name, args.program, series.result()
        )
        quoted = lines_quoted_by(summary) | cutting_lines_quoted(summary)
        program = ProgramDigest(
            args.program, context["moves"], context["options"], _quoted(args, quoted), evaluation,
            context["placement_source"],
        )  # fmt: skip
        sections = [] if cutting is None else [cutting_section_of(cutting.result(), summary.cutting)]
        sections.append(_dyn(context, dyn_series))
        tmp.write_text(render_html_report(machine=machine, program_run=program, sections=sections), encoding="utf-8")

    yield _Sink(add, finish)


def _dyn(context: dict, builder):
    """The HTML report's frequency section: the folded series, or why there is none (no section when the user turned
    them off: the summary and the JSON say so)."""
    from gcode_stiffness.output.dynamics_html import dynamics_section_of, not_computed

    if builder is None:
        reason = context.get("no_dynamics")
        return dynamics_section_of(None if reason == "--no-frequencies" else not_computed(reason or "not asked for"))
    return dynamics_section_of(builder.result(context["dynamics"].result()))


def _quoted(args: argparse.Namespace, lines: set[int]) -> dict[int, str]:
    """The NC text of ``lines``: from the file, or from standard input's text for ``analyse -``."""
    import io

    from gcode_stiffness.output.html_report import quoted_lines

    if args.text is None:
        return quoted_lines(args.program, lines)
    # split as the reader splits (universal newlines), so the numbers agree
    return {n: t.rstrip("\r\n") for n, t in enumerate(io.StringIO(args.text, newline=None), 1) if n in lines}


@contextlib.contextmanager
def _rerun_sink(tmp: Path, context: dict):
    import rerun as rr

    from gcode_stiffness.evaluate.geometry import step_geometry
    from gcode_stiffness.output.rerun_log import (
        RerunStream,
        _blueprint,
        _write_failed,
        finish_recording,
        recording_meta,
    )

    machine, args = context["machine"], context["args"]
    with_cutting = context["settings"].cutting is not None
    if with_cutting:  # analyse --cutting: surface error, forces, deflection arrows (output/cutting_rerun.py)
        from gcode_stiffness.output.cutting_rerun import CuttingRerun, cutting_views
    dynamics = context.get("dynamics")
    views = list(cutting_views()) if with_cutting else []
    if dynamics is not None:  # issue 19: frequencies and resonance (output/dynamics_rerun.py)
        from gcode_stiffness.output.dynamics_rerun import DynamicsRerun, frequency_views

        views += frequency_views()
    rec = rr.RecordingStream("gcode-stiffness")
    rec.set_log_time_enabled(False)  # the recording's own timelines only; no wall-clock column
    try:
        rec.save(tmp, default_blueprint=_blueprint(views))
    except RuntimeError as exc:  # rerun's words for a file it cannot write (a full disk from the start)
        raise _write_failed(tmp, str(exc)) from None
    try:
        stream = RerunStream(rec, machine)
        cutting = CuttingRerun(rec) if with_cutting else None
        dyn_log = DynamicsRerun(rec, dynamics.evaluator.settings.judges_resonance) if dynamics is not None else None

        def add(ev, offset: int) -> None:
            stream.add(ev, offset, step_geometry(ev, machine))
            if cutting is not None:
                cutting.add(ev, offset)
            if dyn_log is not None:
                dyn_log.add(dynamics.latest, ev.toolpath, offset)

        def finish(summary) -> None:
            stream.finish(summary, recording_meta(machine, args.program, context["settings"]))
            if dyn_log is not None:
                dyn_log.finish(dynamics.result())

        yield _Sink(add, finish)
    except BaseException:
        with contextlib.suppress(OSError):  # the temporary file goes; the first error is the one to tell
            finish_recording(rec, tmp)
        raise
    finish_recording(rec, tmp)  # rerun reports a failed write (a full disk) only to a flush and in a log line


class _Sink:
    """One output fed chunk by chunk: ``add(evaluation, first_step)``, then ``finish(summary)``."""

    def __init__(self, add, finish=None) -> None:
        self.add = add
        self.finish = finish or (lambda summary: None)

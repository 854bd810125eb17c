"""``gcode-stiffness analyse``: stiffness along the load and reachability at every step of an NC program.

Prints the program summary (the paper's mean and range of the cutting stiffness, the weakest NC lines, the
unreachable steps grouped into NC line ranges with the constraint they break). ``--csv``/``--parquet`` write
the per-step table, ``--json`` the summary and violations, ``--html`` a self-contained report and ``--rerun``
a timeline for the rerun viewer.

Exit code 0 when every step is reachable, 1 when some step is not (the program fails the reachability
check), 2 for bad input. Output files are written through a temporary file and renamed, so an interrupted
run leaves no half-written file; existing outputs are replaced, inputs never.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import textwrap
from dataclasses import dataclass

from gcode_stiffness.atomic import write_via_temp
from gcode_stiffness.cli.common import (
    LOAD_HELP,
    parse_load_spec,
    parse_offset,
    parse_positive,
    write_atomic,
    write_frame_csv,
)
from gcode_stiffness.errors import NotYetImplementedError, UsageError
from gcode_stiffness.evaluate import Evaluation, LoadSpec, Placement, Summary
from gcode_stiffness.machine.spec import load_machine
from gcode_stiffness.machine.stiffness import MODELS
from gcode_stiffness.pipeline import ProgramRun, analyse_program, reader_options
from gcode_stiffness.streaming import SummaryBuilder, stream_evaluations

EXAMPLES = """\
examples:
  gcode-stiffness analyse samples/case-study/planar-path.nc --machine samples/machines/ingersoll-nist.toml \\
      --offset 0,0,700
  gcode-stiffness analyse samples/case-study/planar-path.nc --machine samples/machines/ingersoll-nist.toml \\
      --offset -150,150,700,30 --load cutting --force 500 --csv steps.csv --json summary.json
"""


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "analyse",
        aliases=["analyze"],
        help="stiffness and reachability at every step of an NC program",
        description=textwrap.dedent(
            """\
            Interpolate an NC program, place it on the machine and compute, at every step, the stiffness at the
            tool tip along the load [N/mm] (tangential to the feed by default, as Clinton et al. 1996, section 6)
            and the reachability constraints (Masory & Wang 1994). Rapids are checked for reachability but are
            not counted in the cutting statistics. Exit 1 when a step is unreachable."""
        ),
        epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("program", metavar="PROGRAM", nargs="+", help="NC program file(s)")
    parser.add_argument("--machine", required=True, metavar="FILE", help="machine file (TOML)")
    parser.add_argument(
        "--offset",
        metavar="X,Y,Z[,C]",
        help="placement: the program's work zero in the machine frame [mm] and its rotation about the spindle "
        "axis [deg]; overrides G54",
    )
    parser.add_argument("--load", default="tangential", metavar="MODE", help=LOAD_HELP)
    parser.add_argument("--force", metavar="N", help="cutting force for the deflection column and summary [N]")
    parser.add_argument("--model", choices=MODELS, default="truss", help="stiffness model (default truss)")
    parser.add_argument("--step", default="1.0", metavar="MM", help="largest step along the path [mm] (1)")
    parser.add_argument("--chord-tol", default="0.01", metavar="MM", help="largest arc chord error [mm] (0.01)")
    parser.add_argument("--tools", metavar="FILE", help="tool table (LinuxCNC .tbl or CSV) for G43 H")
    parser.add_argument("--offsets", metavar="FILE", help="work offsets (TOML [work_offsets] or LinuxCNC .var)")
    parser.add_argument("--all-pairs", action="store_true", help="check all 15 strut pairs for interference")
    parser.add_argument("--format", choices=("table", "json"), default="table", help="summary format on stdout")
    parser.add_argument("--csv", metavar="FILE", help="write the per-step table as CSV")
    parser.add_argument("--parquet", metavar="FILE", help="write the per-step table as Parquet")
    parser.add_argument("--json", metavar="FILE", help="write the summary and violations as JSON")
    parser.add_argument("--html", metavar="FILE", help="write a self-contained HTML report")
    parser.add_argument("--rerun", metavar="FILE.rrd", help="write a rerun recording")
    parser.add_argument("--spawn", action="store_true", help="open the rerun viewer on the recording")
    parser.add_argument(
        "--workers", type=int, metavar="N", help="analyse several programs in N local processes (default: all cores)"
    )
    parser.add_argument(
        "--dask", metavar="ADDRESS", help="analyse the programs on a dask.distributed scheduler (tcp://host:8786)"
    )
    parser.set_defaults(run=run)


def _inputs(args: argparse.Namespace) -> list[str]:
    return [p for p in (*args.program, args.machine, args.tools, args.offsets) if p]


@dataclass(frozen=True)
class Report:
    """What the summary shows: the program, the setting and the :class:`Summary`."""

    path: str
    moves: int
    machine_name: str
    model: str
    load: LoadSpec
    force_N: float | None
    placement: Placement
    summary: Summary

    @staticmethod
    def of(run: ProgramRun) -> Report:
        ev = run.evaluation
        assert ev is not None
        return Report(
            run.path, len(run.moves), ev.machine_name, ev.model, ev.load, ev.force_N, ev.placement, ev.summary
        )


def summary_dict(report: Report) -> dict:
    """The summary as plain data (``--json`` and ``--format json``)."""
    s = report.summary

    def num(v: float) -> float | None:
        return None if v is None or not math.isfinite(v) else float(v)

    return {
        "program": report.path,
        "machine": report.machine_name,
        "model": report.model,
        "load": report.load.describe(),
        "force_N": report.force_N,
        "placement": {
            "x": report.placement.x,
            "y": report.placement.y,
            "z": report.placement.z,
            "c_deg": math.degrees(report.placement.c),
        },
        "reachable": s.reachable,
        "moves": report.moves,
        "steps": s.steps,
        "cutting_steps": s.cutting_steps,
        "unreachable_steps": s.unreachable_steps,
        "machining_time_s": num(s.machining_time_s),
        "cutting_stiffness_N_per_mm": {
            "min": num(s.k_min),
            "mean": num(s.k_mean),
            "max": num(s.k_max),
            "range": num(s.k_range),
            "std": num(s.k_std),
        },
        "weakest_direction_min_N_per_mm": num(s.weakest_k_min),
        "max_deflection_um": num(s.max_deflection_um),
        "weakest_lines": [{"line": ln, "k_N_per_mm": k} for ln, k in s.weakest_lines],
        "violations": [
            {
                "kind": v.kind,
                "first_line": v.first_line,
                "last_line": v.last_line,
                "steps": v.steps,
                "worst_value": num(v.worst_value),
                "limit": num(v.limit),
                "unit": v.unit,
                "detail": v.detail,
            }
            for v in s.violations
        ],
    }


def summary_text(report: Report) -> str:
    """The human-readable summary printed by ``analyse``."""
    s = report.summary
    p = report.placement
    lines = [
        f"program:   {report.path} ({report.moves:,} moves, {s.steps:,} steps, {s.cutting_steps:,} cutting, "
        f"{s.machining_time_s:.1f} s)",
        f"machine:   {report.machine_name}",
        f"model:     {report.model}; load {report.load.describe()}; placement X{p.x:g} Y{p.y:g} Z{p.z:g} "
        f"C{math.degrees(p.c):g}",
    ]
    if s.reachable:
        lines.append(f"verdict:   REACHABLE: all {s.steps:,} steps are reachable")
    else:
        lines.append(f"verdict:   UNREACHABLE: {s.unreachable_steps:,} of {s.steps:,} steps cannot be reached")
    if math.isfinite(s.k_mean):
        lines.append(
            f"cutting stiffness along the load [N/mm]: min {s.k_min:,.0f}  mean {s.k_mean:,.0f}  "
            f"max {s.k_max:,.0f}  range {s.k_range:,.0f}  std {s.k_std:,.0f}"
        )
        lines.append(f"weakest-direction stiffness [N/mm]: min {s.weakest_k_min:,.0f}")
        if report.force_N is not None and math.isfinite(s.max_deflection_um):
            lines.append(f"deflection along the load at {report.force_N:g} N: max {s.max_deflection_um:.2f} µm")
        weakest = ", ".join(f"{ln} ({k:,.0f})" for ln, k in s.weakest_lines[:5])
        lines.append(f"weakest NC lines: {weakest}")
    else:
        lines.append("cutting stiffness: no reachable cutting steps")
    if s.violations:
        lines.append(f"violations ({len(s.violations)}):")
        shown = s.violations[:50]
        lines.extend(f"  {v.describe()}" for v in shown)
        if len(s.violations) > len(shown):
            lines.append(f"  ... and {len(s.violations) - len(shown)} more (see --json)")
    else:
        lines.append("violations: none")
    return "\n".join(lines) + "\n"


def run(args: argparse.Namespace) -> int:
    step = parse_positive("--step", args.step, "a length in mm")
    chord_tol = parse_positive("--chord-tol", args.chord_tol, "a length in mm")
    force = parse_positive("--force", args.force, "a force in N") if args.force is not None else None
    load = parse_load_spec(args.load)
    placement = parse_offset(args.offset) if args.offset else None
    if args.spawn and not args.rerun:
        raise UsageError("--spawn", "needs --rerun FILE.rrd")
    inputs = _inputs(args)
    for option in ("csv", "parquet", "json", "html", "rerun"):
        target = getattr(args, option)
        if target and any(_same(target, p) for p in inputs):
            raise UsageError(f"--{option}", f"refusing to overwrite an input file: {target}")
    machine = load_machine(args.machine)
    options = reader_options(machine, offsets_file=args.offsets, tools_file=args.tools)
    if len(args.program) > 1 or args.workers is not None or args.dask:
        return _run_many(args, machine, options, placement, load, force, step, chord_tol)
    args.program = args.program[0]
    settings = dict(
        placement=placement, load=load, model=args.model, force_N=force, step_mm=step, chord_tol_mm=chord_tol,
        all_pairs=args.all_pairs,
    )  # fmt: skip
    if args.html or args.rerun:
        # the report and the recording show the whole program, so it is evaluated in memory
        result = analyse_program(args.program, machine, options, **settings)
        report = Report.of(result)
        ev = result.evaluation
        assert ev is not None
        if args.csv:
            frame = ev.to_frame()
            write_atomic(args.csv, lambda h: write_frame_csv(h, frame), binary=True)
        if args.parquet:
            _write_parquet_chunks(args.parquet, iter([ev.to_frame()]))
        if args.html:
            _write_html(args.html, result, machine)
        if args.rerun:
            _write_rerun(args.rerun, result, machine, spawn=args.spawn)
    else:
        report = _stream(args, machine, options, settings)
    if args.json:
        text = json.dumps(summary_dict(report), indent=2) + "\n"
        write_atomic(args.json, lambda h: h.write(text))
    if args.format == "json":
        print(json.dumps(summary_dict(report), indent=2))
    else:
        print(summary_text(report), end="")
    return 0 if report.summary.reachable else 1


def _run_many(args, machine, options, placement, load, force, step, chord_tol) -> int:
    """Several programs: one task each, serially, in a process pool or on Dask; summaries in program order."""
    from gcode_stiffness.parallel import analyse_task, make_tasks, run_tasks

    for option in ("csv", "parquet", "html", "rerun"):
        if getattr(args, option):
            raise UsageError(f"--{option}", "per-step outputs need a single program (use --json for several)")
    if args.workers is not None and args.workers < 1:
        raise UsageError("--workers", f"must be at least 1, got {args.workers}")
    tasks = make_tasks(
        args.program, machine, options, placement=placement, load=load, model=args.model, force_N=force,
        step_mm=step, chord_tol_mm=chord_tol, all_pairs=args.all_pairs,
    )  # fmt: skip
    results = run_tasks(analyse_task, tasks, workers=args.workers, dask_address=args.dask)
    reports, texts = [], []
    for r in results:
        if r.error is not None:
            reports.append({"program": r.name, "error": r.error})
            texts.append(f"program:   {r.name}\nerror:     {r.error}\n")
            sys.stderr.write(f"{r.error}\n")
            continue
        report = Report(r.name, r.moves, machine.name, args.model, load, force, r.placement, r.summary)
        reports.append(summary_dict(report))
        texts.append(summary_text(report))
    if args.json:
        text = json.dumps(reports, indent=2) + "\n"
        write_atomic(args.json, lambda h: h.write(text))
    if args.format == "json":
        print(json.dumps(reports, indent=2))
    else:
        print("\n".join(texts), end="")
    if any(r.error is not None for r in results):
        return 2
    return 0 if all(r.summary.reachable for r in results) else 1


def _stream(args: argparse.Namespace, machine, options, settings: dict) -> Report:
    """Evaluate chunk by chunk, writing the per-step table as it comes (bounded memory for any length)."""
    builder = SummaryBuilder()
    last_ev: list[Evaluation] = []
    moves = [0]

    live = sys.stderr.isatty() and not getattr(args, "quiet", False)

    def frames():
        for offset, ev in stream_evaluations(args.program, machine, options, **settings):
            builder.add(ev, offset)
            if live:  # a one-line progress display, only on a terminal
                sys.stderr.write(
                    f"\ranalyse: {offset + len(ev.toolpath):,} steps, NC line {int(ev.toolpath.line[-1]):,}\033[K"
                )
                sys.stderr.flush()
            moves[0] = int(ev.toolpath.move_index[-1]) + 1
            if not last_ev:
                last_ev.append(ev)
            frame = ev.to_frame()
            frame["step"] += offset
            yield frame

    def write_csv(handle) -> None:
        header = True
        for frame in frames():
            write_frame_csv(handle, frame, header=header)
            header = False

    if args.csv and args.parquet:
        raise UsageError("--parquet", "give --csv or --parquet, not both, for a streamed analysis")
    if args.csv:
        write_atomic(args.csv, write_csv, binary=True)
    elif args.parquet:
        _write_parquet_chunks(args.parquet, frames())
    else:
        for _ in frames():
            pass
    if live:
        sys.stderr.write("\r\033[K")
    first = last_ev[0] if last_ev else None
    where = settings["placement"] if settings["placement"] is not None else options.g54_placement()
    return Report(
        path=args.program,
        moves=moves[0],
        machine_name=machine.name,
        model=settings["model"],
        load=first.load if first else (settings["load"] or LoadSpec()),
        force_N=settings["force_N"],
        placement=where,
        summary=builder.result(),
    )


def _same(a: str, b: str) -> bool:
    from pathlib import Path

    pa, pb = Path(a), Path(b)
    try:
        return pa.exists() and pb.exists() and pa.samefile(pb)
    except OSError:
        return False


def _write_parquet_chunks(path: str, frames) -> None:
    """Write DataFrames as one Parquet file, chunk by chunk, through a temporary file and a rename."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError as exc:
        raise NotYetImplementedError(f"--parquet: needs pyarrow ({exc})") from None

    def fill(tmp) -> None:
        writer = None
        try:
            for frame in frames:
                table = pa.Table.from_pandas(frame, preserve_index=False)
                if writer is None:
                    writer = pq.ParquetWriter(tmp, table.schema)
                writer.write_table(table.cast(writer.schema))
        finally:
            if writer is not None:
                writer.close()

    write_via_temp(path, fill)


def _write_html(path: str, run: ProgramRun, machine) -> None:
    from gcode_stiffness.output.html_report import write_html_report

    write_html_report(path, evaluation=run.evaluation, machine=machine, program_run=run)


def _write_rerun(path: str, run: ProgramRun, machine, spawn: bool) -> None:
    from gcode_stiffness.output.rerun_log import write_rerun

    write_rerun(path, run.evaluation, machine, spawn=spawn)

"""``gcode-stiffness check``: gate NC programs on reachability, constraint margins and stiffness (CI).

The verdict rules are in :mod:`gcode_stiffness.checks`; thresholds come from the options, else from the
project configuration (:mod:`gcode_stiffness.config`), else none (reachability only).

Exit codes: 0 every program passes; 1 a program fails; 2 a program cannot be read (reported as an error
for that program; the others are still checked), or a bad machine file, configuration or option.
"""

from __future__ import annotations

import argparse
import json
import sys
import textwrap

from gcode_stiffness.cli.common import (
    LOAD_HELP,
    add_output_option,
    emit,
    parse_floats,
    parse_load_spec,
    parse_offset,
    write_atomic,
)
from gcode_stiffness.errors import UsageError

EXAMPLES = """\
examples:
  gcode-stiffness check samples/case-study/planar-path.nc --machine samples/machines/ingersoll-nist.toml \\
      --offset 0,0,700 --min-stiffness 45000
  gcode-stiffness check parts/*.nc --machine m.toml --min-margin 0.1 --min-margin singularity=0.2 \\
      --junit check.xml --github
  gcode-stiffness check part.nc            # machine and thresholds from [tool.gcode-stiffness] in pyproject.toml

exit codes: 0 all pass, 1 a program fails a check, 2 a program cannot be read or bad input/usage
"""


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "check",
        help="gate NC programs on reachability, margins and stiffness (CI)",
        description=textwrap.dedent(
            """\
            Evaluate each NC program on the machine and judge it. A program fails when a step is unreachable
            (any constraint margin < 0, or a singular pose), when a constraint margin is below --min-margin, or
            when a reachable cutting (feed-rate) step has a stiffness along the load below --min-stiffness.
            Violations are reported as runs of consecutive steps with their NC lines, worst value and limit.
            Options override the project configuration: [tool.gcode-stiffness] in pyproject.toml or a
            gcode-stiffness.toml, found by walking up from the current directory."""
        ),
        epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("programs", nargs="+", metavar="PROGRAM", help="NC program files")
    parser.add_argument("--machine", metavar="FILE", help="machine file (TOML); or 'machine' in the configuration")
    parser.add_argument(
        "--min-stiffness", metavar="N_PER_MM", help="least stiffness along the load at cutting steps [N/mm]"
    )
    parser.add_argument(
        "--min-margin",
        action="append",
        metavar="M|KIND=M",
        help="least constraint margin (0 at a limit, ~1 far inside), for every kind or one kind; repeatable",
    )
    parser.add_argument("--offset", metavar="X,Y,Z[,C]", help="work zero in the machine frame [mm, deg] (default G54)")
    parser.add_argument("--load", metavar="MODE", help=LOAD_HELP)
    parser.add_argument("--model", choices=("truss", "rigid"), help="stiffness model (default truss)")
    parser.add_argument("--step", metavar="MM", help="largest interpolation step [mm] (default 1)")
    parser.add_argument("--offsets", metavar="FILE", help="work offsets (TOML [work_offsets] or LinuxCNC .var)")
    parser.add_argument("--tools", metavar="FILE", help="tool table (LinuxCNC .tbl or CSV) for G43 H")
    config = parser.add_mutually_exclusive_group()
    config.add_argument("--config", metavar="FILE", help="configuration file (default: found from the cwd)")
    config.add_argument("--no-config", action="store_true", help="ignore configuration files")
    parser.add_argument("--format", choices=("text", "json"), default="text", help="report format (default text)")
    add_output_option(parser)
    parser.add_argument("--junit", metavar="FILE", help="also write a JUnit XML report (one testcase per program)")
    parser.add_argument(
        "--github", action="store_true", help="also print GitHub Actions annotations (::error file=...,line=...::)"
    )
    parser.add_argument(
        "--workers", type=int, metavar="N", help="check the programs in N local processes (default: all cores)"
    )
    parser.add_argument("--dask", metavar="ADDRESS", help="check the programs on a dask.distributed scheduler")
    parser.set_defaults(run=run)


def _positive(option: str, text: str) -> float:
    value = parse_floats(option, text, (1,), "a positive number")[0]
    if not value > 0:
        raise UsageError(option, f"must be positive, got {text!r}")
    return value


def _margins(texts: list[str], base: dict[str, float], option: str = "--min-margin") -> dict[str, float]:
    from gcode_stiffness.machine.constraints import CONSTRAINT_KINDS

    margins = dict(base)
    for text in texts:
        kind, sep, value = text.partition("=")
        kinds = [kind.strip()] if sep else list(CONSTRAINT_KINDS)
        number = value if sep else text
        if sep and kinds[0] not in CONSTRAINT_KINDS:
            known = ", ".join(CONSTRAINT_KINDS)
            raise UsageError(option, f"unknown constraint kind {kinds[0]!r} (known: {known})")
        m = parse_floats(option, number, (1,), "M or KIND=M")[0]
        if not 0 <= m <= 1:
            raise UsageError(option, f"must be between 0 and 1, got {text!r}")
        if not sep:
            margins = {}
        for k in kinds:
            margins[k] = m
    return margins


def settings_from_args(args: argparse.Namespace):
    """Merge options over the configuration: ``(machine_path, thresholds, evaluation kwargs, reader files, config)``."""
    from gcode_stiffness.checks import Thresholds, parse_load
    from gcode_stiffness.config import CheckConfig, discover_config, load_config
    from gcode_stiffness.evaluate import Placement
    from gcode_stiffness.units import RAD_PER_DEG

    if args.no_config:
        cfg = CheckConfig()
    elif args.config:
        cfg = load_config(args.config)
    else:
        cfg = discover_config()

    machine = args.machine or cfg.machine
    if machine is None:
        raise UsageError("--machine", "required (or set 'machine' in [tool.gcode-stiffness] / gcode-stiffness.toml)")
    min_stiffness = _positive("--min-stiffness", args.min_stiffness) if args.min_stiffness else cfg.min_stiffness
    margins = _margins(args.min_margin or [], cfg.min_margin)
    thresholds = Thresholds(min_stiffness, margins)

    # options parse as in `analyse` (cli.common); the configuration's values were validated when it was read
    placement = None
    if args.offset:
        placement = parse_offset(args.offset)
    elif cfg.offset is not None:
        c = cfg.offset[3] if len(cfg.offset) == 4 else 0.0
        placement = Placement(cfg.offset[0], cfg.offset[1], cfg.offset[2], c * RAD_PER_DEG)
    if args.load:
        load = parse_load_spec(args.load)
    else:
        load = parse_load(cfg.load or "tangential")
    step = _positive("--step", args.step) if args.step else (cfg.step_mm or 1.0)
    model = args.model or cfg.model or "truss"
    evaluation = {"placement": placement, "load": load, "model": model, "step_mm": step}
    files = {"offsets_file": args.offsets or cfg.offsets_file, "tools_file": args.tools or cfg.tools_file}
    return machine, thresholds, evaluation, files, cfg


def run(args: argparse.Namespace) -> int:
    from gcode_stiffness import checks, pipeline
    from gcode_stiffness.machine.spec import load_machine

    if args.github and args.format == "json" and args.output in (None, "-"):
        raise UsageError("--github", "annotations and the JSON report would share standard output; use -o FILE")
    _check_targets(args)  # before the (possibly long) evaluation, not after it
    machine_path, thresholds, evaluation, files, cfg = settings_from_args(args)
    machine = load_machine(machine_path)
    options = pipeline.reader_options(machine, **files)
    settings = {
        "machine_file": machine_path,
        "config": cfg.source,
        "load": evaluation["load"].describe(),
        "model": evaluation["model"],
        "step_mm": evaluation["step_mm"],
        "offset": None if evaluation["placement"] is None else _placement_text(evaluation["placement"]),
    }

    live = len(args.programs) > 1 and sys.stderr.isatty() and not getattr(args, "quiet", False)

    def progress(i: int, n: int, path: str) -> None:
        if getattr(args, "verbose", False):
            sys.stderr.write(f"[{i + 1}/{n}] {path}\n")
        elif live:  # a one-line progress display, only on a terminal
            sys.stderr.write(f"\r\033[K[{i + 1}/{n}] {path}"[:200])
            sys.stderr.flush()

    if args.workers is not None and args.workers < 1:
        raise UsageError("--workers", f"must be at least 1, got {args.workers}")
    if len(args.programs) > 1 and (args.workers != 1 or args.dask):
        report = _check_in_parallel(args, machine, thresholds, options, settings, evaluation)
    else:
        report = checks.check_programs(
            args.programs, machine, thresholds, options, progress=progress, settings=settings, **evaluation
        )
    if live and not getattr(args, "verbose", False):
        sys.stderr.write("\r\033[K")
    inputs = [*args.programs, machine_path]
    if args.junit:
        text = checks.render_junit(report)
        write_atomic(args.junit, lambda h: h.write(text), force=True, inputs=inputs)
    if args.github:
        lines = checks.github_annotations(report)
        if lines:
            sys.stdout.write("\n".join(lines) + "\n")
            sys.stdout.flush()
    if args.format == "json":
        body = json.dumps(checks.report_dict(report), indent=2) + "\n"
    else:
        to_stdout = args.output in (None, "-")
        body = checks.render_text(report, quiet=to_stdout and getattr(args, "quiet", False))
    if body:
        emit(body, args.output, force=args.force, inputs=inputs)
    return checks.exit_code(report)


def _check_in_parallel(args, machine, thresholds, options, settings, evaluation):
    """One task per program on a process pool (``--workers``) or Dask (``--dask``); the report in program order.

    Programs travel as text; one that cannot be read is reported as an error for that program only.
    """
    from pathlib import Path

    from gcode_stiffness import checks
    from gcode_stiffness.parallel import ProgramTask, check_task, run_tasks

    jobs, results = [], {}
    for i, program in enumerate(args.programs):
        try:
            text = Path(program).read_text(encoding="utf-8", errors="replace")
        except FileNotFoundError:  # the serial path's wording
            results[i] = checks.ProgramCheck(str(program), "error", error=f"{program}: no such file: {str(program)!r}")
            continue
        except OSError as exc:
            results[i] = checks.ProgramCheck(str(program), "error", error=f"{program}: cannot read: {exc.strerror}")
            continue
        task = ProgramTask(
            name=str(program), text=text, machine=machine.raw, machine_source=machine.source or machine.name,
            work_offsets=dict(options.work_offsets), tools=options.tools, rapid_mm_per_min=options.rapid_mm_per_min,
            placement=evaluation["placement"], load=evaluation["load"], model=evaluation["model"],
            step_mm=evaluation["step_mm"],
        )  # fmt: skip
        jobs.append((i, (task, thresholds)))
    for (i, _), result in zip(jobs, run_tasks(check_task, [j for _, j in jobs], workers=args.workers,
                                               dask_address=args.dask), strict=True):  # fmt: skip
        results[i] = result
    return checks.CheckReport([results[i] for i in range(len(args.programs))], thresholds, machine.name, settings)


def _check_targets(args: argparse.Namespace) -> None:
    """Refuse output files that cannot be written: a missing folder, an input, an existing report without --force."""
    from pathlib import Path

    programs = {Path(p).resolve() for p in args.programs}
    for target, force in ((args.junit, True), (args.output, args.force)):
        if target in (None, "-"):
            continue
        path = Path(target)
        if not path.resolve().parent.is_dir():
            raise UsageError(target, f"folder {str(path.parent)!r} does not exist")
        if path.resolve() in programs:
            raise UsageError(target, "refusing to overwrite an input file")
        if path.exists() and not force:
            raise UsageError(target, "file exists (use --force to overwrite)")


def _placement_text(p) -> str:
    import math

    return f"{p.x:g},{p.y:g},{p.z:g},{math.degrees(p.c):g}"

"""Per-step table writers (issue 20 goal 3): ``toolpath`` CSV and ``analyse --csv`` ≥ 1 M rows/s, ``--parquet``
≥ 5 M rows/s.

A generated pocket (bench_outputs.py's zig-zag of G1/G3 passes) is interpolated and evaluated once in memory
(``--steps``, default 1,000,000); then each writer is timed on it (best of ``--repeat``), against the writer it
replaced, measured in the same run on the same data, whose bytes it must reproduce (checked here):

* tool-path CSV: :func:`gcode_stiffness.output.tables.toolpath_csv_rows` (compiled ``%.10g``; numba's start-up is
  paid before timing, as ``toolpath`` pays it once per run) against ``"%d,%d,%s,%.10g,..." % row`` over
  ``Toolpath.to_frame()``;
* analyse CSV: :func:`~gcode_stiffness.output.tables.evaluation_table` + ``CsvTableWriter`` (compiled ``%.12g``,
  blocks on a thread per core) against the writer it replaced, pyarrow's ``write_csv`` of the same table (shortest
  round-trip floats); the text is checked against a per-row Python writer of the same dialect on the first rows;
* Parquet: ``evaluation_table`` + ``ParquetTableWriter`` (polars' encoder on its threads; snappy, no statistics)
  against the writer before it (the same table and settings through pyarrow's encoder, one column after another),
  against the one before that (snappy, statistics, NaN as null, texts as strings) and against
  ``write_parquet_chunks([ev.to_frame()])``; the tables read back are compared.

Each figure is the best of ``--repeat`` runs, as rows per second of wall time and per CPU-second of the process (all
threads): the machine is shared, so the wall rates move with its load; the CPU rates and the ratios move less. The
load average is printed. The last line is the headline.

    .venv/bin/python benchmarks/bench_tables.py [--steps 1000000] [--repeat 3]
"""

from __future__ import annotations

import argparse
import io
import os
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "benchmarks"))

from bench_outputs import pocket_program  # noqa: E402

from gcode_stiffness.evaluate import Placement  # noqa: E402
from gcode_stiffness.evaluate.pipeline import analyse_program  # noqa: E402
from gcode_stiffness.machine.spec import load_machine  # noqa: E402
from gcode_stiffness.output.tables import (  # noqa: E402
    CsvTableWriter,
    ParquetTableWriter,
    evaluation_table,
    toolpath_csv_rows,
    write_parquet_chunks,
)
from gcode_stiffness.toolpath import COLUMNS  # noqa: E402

MACHINE = REPO / "samples" / "machines" / "ingersoll-nist.toml"


def old_toolpath_csv(path) -> bytes:
    """The tool-path CSV writer before (cli/toolpath.py, issue 20): one printf-style format per row."""
    fmt = "%d,%d,%s," + ",".join(["%.10g"] * 11) + "\n"
    frame = path.to_frame()
    columns = [frame[name].tolist() for name in COLUMNS]
    return "".join(map(fmt.__mod__, zip(*columns, strict=True))).replace("nan", "").encode()


def strings(table):
    """The table with its dictionary texts as plain strings and NaN as null: what the writers before wrote."""
    import pyarrow as pa

    cols = {}
    for name in table.column_names:
        col = table[name].combine_chunks()
        if pa.types.is_dictionary(col.type):
            col = col.cast(pa.large_string())
        elif pa.types.is_floating(col.type):
            col = pa.array(col.to_numpy(), from_pandas=True)
        cols[name] = col
    return pa.table(cols)


def old_csv(table) -> bytes:
    import pyarrow.csv as pa_csv

    sink = io.BytesIO()
    pa_csv.write_csv(strings(table), sink, write_options=pa_csv.WriteOptions(quoting_style="needed"))
    return sink.getvalue()


def reference_csv(table) -> bytes:
    """Per-row Python text of CsvTableWriter's dialect (names and strings quoted, %.12g, NaN empty)."""
    import pyarrow as pa

    types = [f.type for f in table.schema]
    out = [",".join(f'"{name}"' for name in table.column_names)]
    for row in zip(*(table[name].to_pylist() for name in table.column_names), strict=True):
        out.append(",".join(
            ("" if v != v else f"{v:.12g}") if pa.types.is_floating(t) else ("true" if v else "false")
            if pa.types.is_boolean(t) else str(v) if pa.types.is_integer(t) else f'"{v}"'
            for v, t in zip(row, types, strict=True)
        ))  # fmt: skip
    return ("\n".join(out) + "\n").encode()


def best(fn, repeat: int) -> tuple[float, float]:
    """Lowest (wall, CPU) seconds over ``repeat`` runs."""
    walls, cpus = [], []
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    return min(walls), min(cpus)


def rates(n: int, t: tuple[float, float]) -> str:
    return f"{n / t[0] / 1e6:5.2f} M rows/s wall, {n / t[1] / 1e6:5.2f} M rows/CPU-s"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=1_000_000)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    machine = load_machine(MACHINE)
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        pocket_program(tmp / "pocket.nc", args.steps)
        run = analyse_program(tmp / "pocket.nc", machine, placement=Placement(0.0, 0.0, 700.0))
        tp, ev = run.toolpath, run.evaluation
        n = len(tp)
        print(f"{n:,} steps; load average {', '.join(f'{x:.1f}' for x in os.getloadavg())}")

        new_tp = toolpath_csv_rows(tp, 0, compiled=True)  # also loads the compiled kernel
        assert new_tp == old_toolpath_csv(tp), "tool-path CSV differs from the old writer"
        t_new = best(lambda: toolpath_csv_rows(tp, 0, compiled=True), args.repeat)
        t_old = best(lambda: old_toolpath_csv(tp), 1)
        print(f"toolpath CSV  new {rates(n, t_new)} | old {rates(n, t_old)} | CPU ratio {t_old[1] / t_new[1]:5.1f}x "
              f"| identical bytes")  # fmt: skip

        def new_csv() -> None:
            with open(tmp / "new.csv", "wb") as sink:
                writer = CsvTableWriter(sink)
                writer.write(evaluation_table(ev))
                writer.close()

        new_csv()
        head = evaluation_table(ev).slice(0, 20_000)
        with open(tmp / "new.csv", "rb") as f:
            start = f.read(len(reference_csv(head)) + 1)
        assert start[:-1] == reference_csv(head), "analyse CSV differs from its stated text"
        t_csv = best(new_csv, args.repeat)
        t_csv_old = best(lambda: (tmp / "old.csv").write_bytes(old_csv(evaluation_table(ev))), 1)
        print(f"analyse CSV   new {rates(n, t_csv)} | old {rates(n, t_csv_old)} | CPU ratio "
              f"{t_csv_old[1] / t_csv[1]:5.1f}x | the stated text ({(tmp / 'new.csv').stat().st_size / n:.0f} B/row, "
              f"old {(tmp / 'old.csv').stat().st_size / n:.0f})")  # fmt: skip

        def new_parquet() -> None:
            writer = ParquetTableWriter(tmp / "new.parquet")
            writer.write(evaluation_table(ev))
            writer.close()

        def old_parquet() -> None:
            import pyarrow.parquet as pq

            table = strings(evaluation_table(ev))
            texts = [f.name for f in table.schema if str(f.type) == "large_string"]
            with pq.ParquetWriter(tmp / "old.parquet", table.schema, use_dictionary=texts) as writer:
                writer.write_table(table)

        def pyarrow_parquet() -> None:
            # the writer before polars encoded for it: the same table and settings through pyarrow's encoder
            import pyarrow as pa
            import pyarrow.parquet as pq

            table = evaluation_table(ev)
            texts = [f.name for f in table.schema if pa.types.is_dictionary(f.type)]
            with pq.ParquetWriter(tmp / "pyarrow.parquet", table.schema, use_dictionary=texts, compression="snappy",
                                  write_statistics=False, store_schema=False) as writer:  # fmt: skip
                writer.write_table(table)

        new_parquet()
        t_pq = best(new_parquet, args.repeat)
        t_pq_old = best(old_parquet, args.repeat)
        t_pq_arrow = best(pyarrow_parquet, args.repeat)
        t_pq_pandas = best(lambda: write_parquet_chunks(tmp / "pandas.parquet", [ev.to_frame()]), 1)
        import pandas as pd

        same = pd.read_parquet(tmp / "new.parquet").equals(pd.read_parquet(tmp / "pandas.parquet"))
        same = same and pd.read_parquet(tmp / "pyarrow.parquet").equals(pd.read_parquet(tmp / "pandas.parquet"))
        print(f"Parquet       new {rates(n, t_pq)} | old {rates(n, t_pq_old)} | CPU ratio {t_pq_old[1] / t_pq[1]:5.1f}x"
              f" | pyarrow's encoder {rates(n, t_pq_arrow)}, wall ratio {t_pq_arrow[0] / t_pq[0]:.1f}x"
              f" | via pandas {rates(n, t_pq_pandas)} | same table read back: {same} | "
              f"{(tmp / 'new.parquet').stat().st_size / 1e6:.0f} MB, "
              f"old {(tmp / 'old.parquet').stat().st_size / 1e6:.0f}")  # fmt: skip
    print(f"{n:,} rows (load average {os.getloadavg()[0]:.1f}): toolpath CSV {n / t_new[0] / 1e6:.2f} M rows/s wall "
          f"({n / t_new[1] / 1e6:.2f} per CPU-s), analyse CSV {n / t_csv[0] / 1e6:.2f} ({n / t_csv[1] / 1e6:.2f}; "
          f"{t_csv_old[1] / t_csv[1]:.1f}x the old writer's CPU), Parquet {n / t_pq[0] / 1e6:.2f} "
          f"({n / t_pq[1] / 1e6:.2f}; {t_pq_old[1] / t_pq[1]:.1f}x, {t_pq_arrow[0] / t_pq[0]:.1f}x pyarrow's wall); "
          "targets 1 / 1 / 5 M rows/s")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

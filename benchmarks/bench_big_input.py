"""A very long program analysed end to end in bounded memory (issue 10: 5,000,000 lines on 2 cores, 24 GB).

Generates a CAM-like program (a raster of short G1 moves with G2/G3 arcs at the row ends) in a temporary
folder, then runs ``gcode-stiffness analyse --csv`` on it in a child process and reports the wall time, the
child's peak memory and the throughput. The baseline in the same run is the reader alone on the same file
(how much of the time is reading). The last line is the headline.

    .venv/bin/python benchmarks/bench_big_input.py [--lines 5000000]
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def write_program(path: Path, lines: int) -> None:
    with path.open("w") as f:
        f.write("%\n(generated raster for bench_big_input.py)\nG21 G90 G17 G94\nG0 Z5\nG0 X-100 Y-60\nG1 Z0 F800\n")
        n = 6
        row = 0
        y = -60.0
        while n < lines - 2:
            xs = range(-100, 101, 2) if row % 2 == 0 else range(100, -101, -2)
            for x in xs:
                f.write(f"G1 X{x:.3f} Y{y:.3f} F1500\n")
                n += 1
                if n >= lines - 3:
                    break
            y_next = y + 1.0 if y < 60 else -60.0
            if y_next > y:
                f.write(f"G{3 if row % 2 == 0 else 2} X{x:.3f} Y{y_next:.3f} I0 J0.5\n")
            else:
                f.write(f"G0 Z5\nG0 Y{y_next:.3f}\nG1 Z0\n")
                n += 2
            n += 1
            y = y_next
            row += 1
        f.write("G0 Z5\nM30\n")


def child_peak(cmd: list[str]) -> tuple[float, float, int]:
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True)
    dt = time.perf_counter() - t0
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024.0
    if proc.returncode not in (0, 1):
        sys.stderr.write(proc.stderr)
        raise SystemExit(f"command failed ({proc.returncode}): {' '.join(cmd)}")
    return dt, peak, proc.returncode


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--lines", type=int, default=5_000_000)
    parser.add_argument("--keep", action="store_true", help="keep the temporary folder")
    args = parser.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="bench-big-"))
    program = tmp / "big.nc"
    t0 = time.perf_counter()
    write_program(program, args.lines)
    size = program.stat().st_size
    print(
        f"generated {args.lines:,} lines ({size / 1e6:,.0f} MB) in {time.perf_counter() - t0:.1f} s; "
        f"{os.cpu_count()} CPUs"
    )
    exe = str(Path(sys.executable).with_name("gcode-stiffness"))
    count = (
        "import sys; from gcode_stiffness.ncprogram import iter_move_chunks\n"
        "print(sum(len(c) for c in iter_move_chunks(sys.argv[1], chunk_moves=50000)))"
    )
    reader = [sys.executable, "-c", count, str(program)]
    dt_read, peak_read, _ = child_peak(reader)
    print(f"reader alone:   {dt_read:7.1f} s  {args.lines / dt_read:10,.0f} lines/s  peak RSS {peak_read:,.0f} MB")
    machine = REPO / "samples" / "machines" / "ingersoll-nist.toml"
    csv = tmp / "steps.csv"
    cmd = [exe, "analyse", str(program), "--machine", str(machine), "--offset", "0,0,700", "--csv", str(csv)]
    dt, peak, code = child_peak(cmd)
    rows = sum(1 for _ in csv.open()) - 1
    print(
        f"analyse --csv:  {dt:7.1f} s  {args.lines / dt:10,.0f} lines/s  {rows / dt:10,.0f} steps/s  "
        f"({rows:,} steps, CSV {csv.stat().st_size / 1e9:.2f} GB, exit {code})"
    )
    print(f"reading is {dt_read / dt:.0%} of the analysis time")
    if not args.keep:
        for p in tmp.iterdir():
            p.unlink()
        tmp.rmdir()
    print(
        f"headline: {args.lines:,} lines analysed end to end in {dt:.0f} s, peak RSS {peak:,.0f} MB "
        f"(the largest child: reader or analyse)"
    )


if __name__ == "__main__":
    main()

"""Benchmark: workspace volume of the normalized platform at zero orientation, slices vs voxels (issue 3,
"must show" 3: slices within 1 % of a fine voxel volume in ≤ 5 s on 2 cores).

Reference: voxels with a fine cell (``h = 0.025``, about 6 M pose evaluations). Each method is run at several
resolutions; the table gives the time (best of 2), the relative error against the reference and the pose
evaluations. Masory & Wang's constraints (no singularity limit), as in the paper.

Baseline, measured in the same run: the voxel method at the resolution that matches the slice method's
accuracy (``h = 0.05``). The last line is the headline figure.

Run: ``.venv/bin/python benchmarks/bench_workspace.py``.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

from gcode_stiffness.machine.spec import load_machine
from gcode_stiffness.machine.workspace import PAPER_KINDS, workspace_volume

REPO = Path(__file__).resolve().parents[1]


def timed(machine, method, resolution, repeats=2):
    best = None
    res = None
    for _ in range(repeats):
        t0 = time.perf_counter()
        res = workspace_volume(machine, method=method, resolution=resolution, kinds=PAPER_KINDS)
        dt = time.perf_counter() - t0
        best = dt if best is None else min(best, dt)
    return res, best


def main() -> None:
    machine = load_machine(REPO / "samples/machines/masory-normalized.toml")
    ref, t_ref = timed(machine, "voxels", 0.025, repeats=1)
    print(f"cpus: {os.cpu_count()}")
    print(f"reference: voxels h=0.025: V = {ref.volume:.4f} ({ref.evaluations} evaluations, {t_ref:.1f} s)")
    print(f"{'method':8s} {'res':>6s} {'volume':>10s} {'error %':>8s} {'time s':>7s} {'evaluations':>12s}")
    rows = {}
    for method, resolutions in (("slices", (0.2, 0.1, 0.05)), ("voxels", (0.2, 0.1, 0.05))):
        for r in resolutions:
            res, dt = timed(machine, method, r)
            err = 100.0 * (res.volume / ref.volume - 1.0)
            rows[(method, r)] = (res, dt, err)
            print(f"{method:8s} {r:6.3f} {res.volume:10.4f} {err:8.3f} {dt:7.2f} {res.evaluations:12d}")
    _, t_slices, e_slices = rows[("slices", 0.1)]
    _, t_vox, e_vox = rows[("voxels", 0.05)]
    print(f"baseline voxels h=0.05: error {e_vox:.3f} %, {t_vox:.2f} s; ratio baseline/slices: {t_vox / t_slices:.2f}x")
    print(
        f"slices (dz = drho = 0.1, dgamma = 2 deg): error {e_slices:+.3f} % vs fine voxels, {t_slices:.2f} s "
        f"(target within 1 % and <= 5 s)"
    )


if __name__ == "__main__":
    main()

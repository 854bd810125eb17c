"""Placement search: where to put the part so the whole program is reachable and the machine is stiffest.

Clinton, Zhang & Wavering (1996, section 6) ran one planar tool path in four places of the Ingersoll hexapod's
workspace and compared the stiffness along it: higher placements were stiffer (Figs. 11–13), with more
variation. This module does that comparison automatically, for any number of candidate work offsets, and
refines the best ones with :func:`scipy.optimize.differential_evolution`.

Degrees of freedom
------------------
A placement is ``(x, y, z, c, ψ)``:

* ``x, y, z`` [mm] — the program's work zero (its G54 frame) in the machine frame;
* ``c`` [rad] — a rotation of the *part* about the machine's Z axis through the work zero (as
  :class:`gcode_stiffness.evaluate.Placement`): positions ``Rz(c)·p + t``, orientations ``Rz(c)·R``;
* ``ψ`` [rad] — the *spindle's* yaw about its own axis, added to the programmed C of every placement-frame
  step. On a hexapod the platform can turn about the spindle axis without changing the cut, so for a 3-axis
  program (``A = B = 0``) ``ψ`` is free. On the controller it is the C value of the work offset
  (``G10 L2 P1 … C ψ``), which LinuxCNC adds to every programmed C, exactly as
  :class:`~gcode_stiffness.evaluate.Placement`'s ``angle_offsets`` do.

Machine-frame steps (G53, G28/G30) are not moved by either.

Batched evaluation
------------------
:func:`evaluate_candidates` places the whole tool path at a chunk of candidates at once, ``(C·N, 6)``
machine-frame poses (chunks of at most ``chunk_poses`` poses bound the memory; one Python iteration per chunk
of candidates, never per candidate × step), calls :func:`~gcode_stiffness.machine.stiffness.tip_stiffness` and
:func:`~gcode_stiffness.machine.constraints.evaluate_constraints` on the flattened batch and reshapes the
results to ``(C, N)``. Orientations: for a 3-axis program (``a = b = 0`` on every step) the angle ``c + ψ``
simply adds to the programmed C; otherwise (where ``ψ`` is not offered) the rotations are composed batched,
``Rz(c)·R(a, b, c_prog)``, and converted back to angles.
The per-candidate figures are those of :class:`~gcode_stiffness.evaluate.Summary` (statistics over the
reachable cutting steps, the same load rule), so a candidate's row equals :func:`gcode_stiffness.evaluate.evaluate`
at that placement (the tests check it).

Objective and constraint
------------------------
:class:`Objective` names what is maximised over the reachable cutting steps' stiffness ``k`` along the load:
``max-min`` (``min k``), ``max-mean`` (``mean k``, the paper's "average stiffness"), ``min-range``
(``−(max k − min k)``), ``min-std`` (``−std k``) — the paper's two aims, high stiffness and low variation — or
``mix``, ``w_min·min k + w_mean·mean k − w_range·range k − w_std·std k`` (all in N/mm, so the weights are plain
numbers). The hard constraint: every step's margin (the smallest of the unit-free constraint margins of
:mod:`gcode_stiffness.machine.constraints`, −∞ where the stiffness is singular) is ``≥ margin``. A candidate
meeting it is *feasible*.

Ranking: feasible candidates first, by score; then the others by the fraction of the program's steps that
meet the margin, then by their smallest margin, then by score.

Refinement
----------
From the best ``starts`` distinct candidates, :func:`refine` runs a bounded differential evolution (seeded;
the population evaluated as one batch per generation, ``vectorized=True``) over ``(x, y, z)`` — and ``ψ`` with
``yaw="auto"`` — within ``±radius`` of the start (the part rotation ``c`` stays the start's). The start is in
the initial population and no polishing step is run, so a refined result is never worse than its start. The
penalised objective orders infeasible points after feasible ones as the ranking does. Same seed, same
inputs → same result (the kernels' threads split independent chunks and do not change any value).
"""

from __future__ import annotations

import logging
import math
import tomllib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from gcode_stiffness.errors import DataFileError
from gcode_stiffness.evaluate import LoadSpec, Placement, load_directions
from gcode_stiffness.frames import angles_from_rotation, rotation_matrix
from gcode_stiffness.machine.constraints import CONSTRAINT_KINDS, evaluate_constraints
from gcode_stiffness.machine.spec import MachineSpec
from gcode_stiffness.machine.stiffness import Model, tip_stiffness
from gcode_stiffness.tables import read_numeric_csv
from gcode_stiffness.toolpath import Toolpath
from gcode_stiffness.units import DEG_PER_RAD, RAD_PER_DEG

log = logging.getLogger(__name__)

Array = NDArray[np.float64]

OBJECTIVES = ("max-min", "max-mean", "min-range", "min-std", "mix")
YAW_MODES = ("fixed", "auto", "per-step")

#: Poses per evaluation batch (C·N): about 200 MB of working memory in the kernels at most.
CHUNK_POSES = 262_144
#: Angles closer than this to zero count as zero when deciding whether a program is 3-axis [rad].
_ANGLE_TOL = 1e-12
#: Penalty scale of the refinement's objective: far above any stiffness [N/mm].
_PENALTY = 1e12


# ------------------------------------------------------------------------------------------- inputs


@dataclass(frozen=True)
class Objective:
    """What a placement search maximises, and the hard reachability constraint (module docstring).

    Attributes
    ----------
    name : str
        One of :data:`OBJECTIVES`.
    weights : tuple of 4 floats
        ``(w_min, w_mean, w_range, w_std)`` for ``mix``.
    margin : float
        Every step's constraint margin must be at least this (unit-free, ≥ 0; 0 = just reachable).
    """

    name: str = "max-mean"
    weights: tuple[float, float, float, float] = (1.0, 1.0, 0.0, 0.0)
    margin: float = 0.0

    def __post_init__(self) -> None:
        if self.name not in OBJECTIVES:
            raise ValueError(f"objective must be one of {OBJECTIVES}, got {self.name!r}")
        if len(self.weights) != 4 or not all(math.isfinite(w) for w in self.weights):
            raise ValueError("weights must be 4 finite numbers (min, mean, range, std)")
        if not (math.isfinite(self.margin) and self.margin >= 0):
            raise ValueError("margin must be a finite number >= 0 (a step below 0 is not reachable)")

    def score(self, k_min: Array, k_mean: Array, k_range: Array, k_std: Array) -> Array:
        """Score (higher is better) [N/mm]; −∞ where no statistic exists."""
        if self.name == "max-min":
            s = k_min
        elif self.name == "max-mean":
            s = k_mean
        elif self.name == "min-range":
            s = -k_range
        elif self.name == "min-std":
            s = -k_std
        else:
            w_min, w_mean, w_range, w_std = self.weights
            s = w_min * k_min + w_mean * k_mean - w_range * k_range - w_std * k_std
        s = np.asarray(s, dtype=float)
        return np.where(np.isfinite(s), s, -np.inf)

    def describe(self) -> str:
        if self.name != "mix":
            return self.name
        return "mix {:g}·min + {:g}·mean − {:g}·range − {:g}·std".format(*self.weights)


@dataclass(frozen=True)
class Candidates:
    """C candidate placements (module docstring).

    Attributes
    ----------
    xyz : ndarray, shape (C, 3)
        Work zero in the machine frame [mm].
    c : ndarray, shape (C,)
        Part rotation about the machine Z axis [rad].
    yaw : ndarray, shape (C,)
        Spindle yaw ψ added to the programmed C [rad].
    origin : tuple of str
        Where each came from (``"file"``, ``"grid"``, ``"refined"``…), for the ranking table.
    """

    xyz: Array
    c: Array
    yaw: Array
    origin: tuple[str, ...]

    def __post_init__(self) -> None:
        n = self.xyz.shape[0]
        if self.xyz.shape != (n, 3) or self.c.shape != (n,) or self.yaw.shape != (n,) or len(self.origin) != n:
            raise ValueError("candidate arrays must have shapes (C, 3), (C,), (C,) and C origins")

    def __len__(self) -> int:
        return int(self.xyz.shape[0])

    @staticmethod
    def of(xyz, c=None, yaw=None, origin: str | Sequence[str] = "given") -> Candidates:
        """Build from array-likes; ``c`` and ``yaw`` default to 0 [rad]."""
        xyz = np.atleast_2d(np.asarray(xyz, dtype=float)).reshape(-1, 3)
        n = xyz.shape[0]
        c = np.zeros(n) if c is None else np.broadcast_to(np.asarray(c, dtype=float), (n,)).copy()
        yaw = np.zeros(n) if yaw is None else np.broadcast_to(np.asarray(yaw, dtype=float), (n,)).copy()
        origins = (origin,) * n if isinstance(origin, str) else tuple(origin)
        return Candidates(xyz, c, yaw, origins)

    def concat(self, other: Candidates) -> Candidates:
        return Candidates(
            np.concatenate([self.xyz, other.xyz]),
            np.concatenate([self.c, other.c]),
            np.concatenate([self.yaw, other.yaw]),
            self.origin + other.origin,
        )

    def take(self, idx) -> Candidates:
        idx = np.asarray(idx, dtype=np.int64).reshape(-1)
        return Candidates(self.xyz[idx], self.c[idx], self.yaw[idx], tuple(self.origin[i] for i in idx))

    def with_yaws(self, yaws: Array) -> Candidates:
        """Every candidate once per spindle yaw in ``yaws`` [rad] (candidate-major order)."""
        yaws = np.asarray(yaws, dtype=float).reshape(-1)
        rep = np.repeat(np.arange(len(self)), yaws.size)
        out = self.take(rep)
        return replace(out, yaw=np.tile(yaws, len(self)))

    def placement(self, i: int) -> Placement:
        """Candidate ``i`` as an :class:`~gcode_stiffness.evaluate.Placement` (for :func:`evaluate`)."""
        x, y, z = (float(v) for v in self.xyz[i])
        return Placement(x, y, z, float(self.c[i]), (0.0, 0.0, float(self.yaw[i])))


def read_candidates(path: str | PathLike[str]) -> Candidates:
    """Read candidate placements from CSV or TOML.

    CSV (``.csv``, or any other suffix): header ``x,y,z`` and optionally ``c`` (part rotation) and ``yaw``
    (spindle yaw), ``#`` comments; ``x, y, z`` [mm], ``c``, ``yaw`` [deg]. TOML (``.toml``): an array of tables
    ``[[candidate]]`` with keys ``x, y, z`` and optionally ``c``, ``yaw`` (same units).

    Raises
    ------
    DataFileError
        Naming the file and line (CSV) or ``candidate[i].key`` (TOML) and the reason.
    """
    p = Path(path)
    if p.suffix.lower() == ".toml":
        return _read_candidates_toml(p)
    cols = read_numeric_csv(p, ("x", "y", "z"), ("c", "yaw"))
    return Candidates.of(
        np.stack([cols["x"], cols["y"], cols["z"]], axis=1),
        cols["c"] * RAD_PER_DEG,
        cols["yaw"] * RAD_PER_DEG,
        "file",
    )


def _read_candidates_toml(p: Path) -> Candidates:
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise DataFileError(str(p), None, "file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise DataFileError(str(p), None, f"cannot read: {exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise DataFileError(str(p), None, f"not valid TOML: {exc}") from None
    unknown = set(data) - {"candidate"}
    if unknown:
        raise DataFileError(str(p), None, f"unknown key {sorted(unknown)[0]!r} (expected [[candidate]] tables)")
    rows = data.get("candidate")
    if not isinstance(rows, list) or not rows or not all(isinstance(r, dict) for r in rows):
        raise DataFileError(str(p), None, "expected one or more [[candidate]] tables with x, y, z")
    out = np.zeros((len(rows), 5))
    for i, row in enumerate(rows):
        for key in row:
            if key not in ("x", "y", "z", "c", "yaw"):
                raise DataFileError(str(p), None, f"candidate[{i}].{key}: unknown key (expected x, y, z, c, yaw)")
        for j, key in enumerate(("x", "y", "z", "c", "yaw")):
            if key not in row:
                if j < 3:
                    raise DataFileError(str(p), None, f"candidate[{i}]: missing key {key!r}")
                continue
            v = row[key]
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(float(v)):
                raise DataFileError(str(p), None, f"candidate[{i}].{key}: must be a finite number, got {v!r}")
            out[i, j] = float(v)
    return Candidates.of(out[:, :3], out[:, 3] * RAD_PER_DEG, out[:, 4] * RAD_PER_DEG, "file")


# ------------------------------------------------------------------------------------------- poses


def is_three_axis(toolpath: Toolpath) -> bool:
    """No programmed A or B on any placement-frame step (the spindle stays parallel to the machine Z axis)."""
    rows = ~toolpath.in_machine_frame
    return bool(np.all(np.abs(toolpath.poses[rows, 3:5]) <= _ANGLE_TOL))


def place_poses(toolpath: Toolpath, candidates: Candidates, step_yaw: Array | None = None) -> tuple[Array, Array]:
    """Machine-frame poses and tangents of the tool path at every candidate, batched.

    Parameters
    ----------
    toolpath : Toolpath
        N steps, placement frame (machine-frame rows are left as they are).
    candidates : Candidates
        C placements.
    step_yaw : ndarray, shape (N,) or (C, N), optional
        Per-step spindle yaw [rad] added to every step's C (machine-frame rows included: they are C words
        too), for 3-axis programs (``yaw="per-step"``).

    Returns
    -------
    poses : ndarray, shape (C, N, 6)
        Machine frame [mm, rad].
    tangent : ndarray, shape (C, N, 3)
        Unit feed directions in the machine frame, NaN gaps filled as :func:`gcode_stiffness.evaluate.evaluate`
        does (the last cutting step's tangent before, else the first one after).
    """
    n = len(toolpath)
    nc = len(candidates)
    rows = ~toolpath.in_machine_frame
    cos, sin = np.cos(candidates.c), np.sin(candidates.c)
    p = toolpath.poses
    poses = np.broadcast_to(p, (nc, n, 6)).copy()
    # positions: Rz(c)·p + t on placement-frame rows
    px, py, pz = p[:, 0], p[:, 1], p[:, 2]
    x = cos[:, None] * px - sin[:, None] * py + candidates.xyz[:, 0:1]
    y = sin[:, None] * px + cos[:, None] * py + candidates.xyz[:, 1:2]
    z = pz[None, :] + candidates.xyz[:, 2:3]
    poses[:, rows, 0] = x[:, rows]
    poses[:, rows, 1] = y[:, rows]
    poses[:, rows, 2] = z[:, rows]
    yaw_on = (candidates.yaw != 0).any()
    if is_three_axis(toolpath):
        # Rz(c)·Rz(c_prog) = Rz(c + c_prog); the spindle yaw ψ adds likewise (an angle offset on C)
        poses[:, rows, 5] += (candidates.c + candidates.yaw)[:, None]
    else:
        if yaw_on or step_yaw is not None:
            raise ValueError("a spindle yaw needs a 3-axis program (A = B = 0 on every step)")
        r_prog = rotation_matrix(p[rows, 3], p[rows, 4], p[rows, 5])  # (R, 3, 3)
        r_c = rotation_matrix(0.0 * candidates.c, 0.0 * candidates.c, candidates.c)  # (C, 3, 3)
        composed = np.einsum("cij,njk->cnik", r_c, r_prog)
        poses[:, rows, 3:] = angles_from_rotation(composed)
    if step_yaw is not None:
        poses[:, :, 5] += np.broadcast_to(step_yaw, (nc, n))

    t = toolpath.tangent
    tangent = np.broadcast_to(t, (nc, n, 3)).copy()
    tx = cos[:, None] * t[None, :, 0] - sin[:, None] * t[None, :, 1]
    ty = sin[:, None] * t[None, :, 0] + cos[:, None] * t[None, :, 1]
    tangent[:, rows, 0] = tx[:, rows]
    tangent[:, rows, 1] = ty[:, rows]
    fill = _tangent_fill_index(toolpath)
    if fill is not None:
        own = np.all(np.isfinite(t), axis=1)
        tangent = np.where(own[None, :, None], tangent, tangent[:, fill])
    return poses, tangent


def _tangent_fill_index(toolpath: Toolpath) -> NDArray[np.int64] | None:
    """For each step, the step whose tangent it takes (itself where it has one); None when nothing to fill."""
    own = np.all(np.isfinite(toolpath.tangent), axis=1)
    source = own & toolpath.cutting
    if own.all() or not source.any():
        return None
    idx = np.where(source, np.arange(len(own)), -1)
    np.maximum.accumulate(idx, out=idx)
    idx[idx < 0] = int(np.argmax(source))
    return np.where(own, np.arange(len(own)), idx)


# ------------------------------------------------------------------------------------------- evaluation


@dataclass(frozen=True)
class CandidateStats:
    """Per-candidate figures of a batched evaluation (arrays of shape (C,)).

    Attributes
    ----------
    candidates : Candidates
    k_min, k_mean, k_max, k_range, k_std : ndarray
        Statistics of the stiffness along the load over the reachable cutting steps [N/mm] (NaN if none).
    min_margin : ndarray
        Smallest constraint margin over all steps (unit-free; −∞ at a singular pose).
    reach_fraction : ndarray
        Fraction of all steps whose margin is at least the objective's ``margin``.
    unreachable_steps : ndarray of int
        Steps that are not reachable (margin < 0 or singular).
    weakest_line : ndarray of int
        NC line of the weakest reachable cutting step (0 if none).
    feasible : ndarray of bool
        Every step meets the margin and at least one cutting step has a stiffness (a program without cutting
        steps: every step meets the margin).
    score : ndarray
        The objective's score (higher is better) [N/mm].
    """

    candidates: Candidates
    k_min: Array
    k_mean: Array
    k_max: Array
    k_range: Array
    k_std: Array
    min_margin: Array
    reach_fraction: Array
    unreachable_steps: NDArray[np.int64]
    weakest_line: NDArray[np.int64]
    feasible: NDArray[np.bool_]
    score: Array

    def __len__(self) -> int:
        return len(self.candidates)

    def take(self, idx) -> CandidateStats:
        idx = np.asarray(idx, dtype=np.int64).reshape(-1)
        kw = {f: getattr(self, f)[idx] for f in _STAT_FIELDS}
        return CandidateStats(self.candidates.take(idx), **kw)

    def concat(self, other: CandidateStats) -> CandidateStats:
        kw = {f: np.concatenate([getattr(self, f), getattr(other, f)]) for f in _STAT_FIELDS}
        return CandidateStats(self.candidates.concat(other.candidates), **kw)

    def order(self) -> NDArray[np.int64]:
        """Ranking order, best first (module docstring); ties keep the input order."""
        neg = lambda a: -np.where(np.isfinite(a), a, -np.inf)  # noqa: E731 - sort keys, NaN last
        feasible_score = np.where(self.feasible, self.score, -np.inf)
        keys = (
            np.arange(len(self)),
            neg(self.score),
            neg(self.min_margin),
            neg(np.where(self.feasible, 1.0, self.reach_fraction)),
            neg(feasible_score),
            ~self.feasible,
        )
        return np.lexsort(keys)

    def to_frame(self) -> pd.DataFrame:
        """The table of candidates (CLI output): positions [mm], angles [deg], stiffness [N/mm]."""
        c = self.candidates
        return pd.DataFrame(
            {
                "x": c.xyz[:, 0],
                "y": c.xyz[:, 1],
                "z": c.xyz[:, 2],
                "c_deg": c.c * DEG_PER_RAD,
                "yaw_deg": c.yaw * DEG_PER_RAD,
                "origin": list(c.origin),
                "feasible": self.feasible,
                "reach_fraction": self.reach_fraction,
                "unreachable_steps": self.unreachable_steps,
                "min_margin": np.where(np.isfinite(self.min_margin), self.min_margin, np.nan),
                "k_min": self.k_min,
                "k_mean": self.k_mean,
                "k_max": self.k_max,
                "k_range": self.k_range,
                "k_std": self.k_std,
                "score": np.where(np.isfinite(self.score), self.score, np.nan),
                "weakest_line": self.weakest_line,
            }
        )


_STAT_FIELDS = (
    "k_min",
    "k_mean",
    "k_max",
    "k_range",
    "k_std",
    "min_margin",
    "reach_fraction",
    "unreachable_steps",
    "weakest_line",
    "feasible",
    "score",
)


def step_results(
    toolpath: Toolpath,
    machine: MachineSpec,
    candidates: Candidates,
    *,
    load: LoadSpec,
    model: Model = "rigid",
    step_yaw: Array | None = None,
    all_pairs: bool = False,
) -> tuple[Array, Array]:
    """Per-step stiffness along the load and constraint margin of one chunk of candidates.

    Returns
    -------
    k : ndarray, shape (C, N)
        Stiffness along the load [N/mm] (NaN where singular or the load is undefined).
    margin : ndarray, shape (C, N)
        Smallest constraint margin of each step (unit-free; −∞ where the stiffness is singular or a margin
        is undefined).
    """
    nc, n = len(candidates), len(toolpath)
    poses, tangent = place_poses(toolpath, candidates, step_yaw)
    flat = poses.reshape(nc * n, 6)
    dirs = load_directions(load, flat, tangent.reshape(nc * n, 3), machine)
    tl = np.tile(toolpath.tool_length, nc)
    ts = tip_stiffness(machine, flat, model, tool_length=tl)
    k = ts.along(dirs)
    cr = evaluate_constraints(machine, flat, all_pairs=all_pairs)
    stack = np.stack([cr.margins[kind] for kind in CONSTRAINT_KINDS], axis=0)
    margin = np.min(np.where(np.isnan(stack), -np.inf, stack), axis=0)
    margin = np.where(ts.valid, margin, -np.inf)
    return k.reshape(nc, n), margin.reshape(nc, n)


def stats_from_steps(k: Array, margin: Array, toolpath: Toolpath, objective: Objective) -> dict[str, np.ndarray]:
    """Per-row statistics of per-step results ``k, margin`` of shape (C, N) (see :class:`CandidateStats`)."""
    nc, n = k.shape
    reachable = margin >= 0.0
    use = reachable & toolpath.cutting[None, :] & np.isfinite(k)
    count = use.sum(axis=1)
    has = count > 0
    k_use = np.where(use, k, 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = k_use.sum(axis=1) / count
        dev = np.where(use, k - mean[:, None], 0.0)
        std = np.sqrt((dev * dev).sum(axis=1) / count)
    k_min = np.where(use, k, np.inf).min(axis=1) if n else np.full(nc, np.inf)
    k_max = np.where(use, k, -np.inf).max(axis=1) if n else np.full(nc, -np.inf)
    nan = np.full(nc, np.nan)
    k_min = np.where(has, k_min, nan)
    k_max = np.where(has, k_max, nan)
    mean = np.where(has, mean, nan)
    std = np.where(has, std, nan)
    rng = k_max - k_min
    ok = margin >= objective.margin
    frac = ok.mean(axis=1) if n else np.zeros(nc)
    min_margin = margin.min(axis=1) if n else np.full(nc, np.inf)
    weakest = np.where(has, toolpath.line[np.argmin(np.where(use, k, np.inf), axis=1)] if n else 0, 0)
    # a program without cutting steps (rapids only) has no stiffness statistics: reachability alone decides
    feasible = ok.all(axis=1) & (has | (not toolpath.cutting.any()))
    return {
        "k_min": k_min,
        "k_mean": mean,
        "k_max": k_max,
        "k_range": rng,
        "k_std": std,
        "min_margin": min_margin,
        "reach_fraction": frac,
        "unreachable_steps": (~reachable).sum(axis=1).astype(np.int64),
        "weakest_line": np.asarray(weakest, dtype=np.int64),
        "feasible": feasible,
        "score": objective.score(k_min, mean, rng, std),
    }


def evaluate_candidates(
    toolpath: Toolpath,
    machine: MachineSpec,
    candidates: Candidates,
    *,
    objective: Objective | None = None,
    load: LoadSpec | None = None,
    model: Model = "rigid",
    step_yaw: Array | None = None,
    chunk_poses: int = CHUNK_POSES,
    all_pairs: bool = False,
    progress: Callable[[int, int], None] | None = None,
    runner: Callable[[Callable[[Any], Any], list[Any]], list[Any]] | None = None,
    batches: int = 1,
) -> CandidateStats:
    """Evaluate stiffness and reachability of a tool path at C candidate placements, batched.

    Parameters
    ----------
    toolpath : Toolpath
        N interpolated steps (placement frame).
    machine : MachineSpec
    candidates : Candidates
    objective : Objective, optional
        Scores and the margin constraint (default ``max-mean``, margin 0).
    load : LoadSpec, optional
        Load rule (default tangential, as the paper).
    model : {"rigid", "truss"}
    step_yaw : ndarray, shape (N,) or (C, N), optional
        Per-step spindle yaw [rad] (:func:`place_poses`).
    chunk_poses : int
        At most this many poses (candidates × steps) per kernel call; whole candidates per chunk.
    progress : callable, optional
        Called as ``progress(done, total)`` candidates after each chunk.
    runner : callable, optional
        ``runner(fn, jobs) -> results in order`` (e.g. :func:`gcode_stiffness.parallel.run_tasks` bound to a
        process pool or a Dask scheduler): the candidates are split into ``batches`` batches that travel as data
        (tool path, machine TOML, candidates) to :func:`evaluate_candidates_job`. A candidate's statistics do
        not depend on which batch it is in, so the result is identical to the serial one.
    batches : int
        Number of batches for ``runner``. Below :data:`RUNNER_MIN_POSES` candidate-steps the batch is evaluated
        here: shipping it to other processes would cost more than it saves.

    Returns
    -------
    CandidateStats
    """
    objective = objective or Objective()
    load = load or LoadSpec()
    nc, n = len(candidates), len(toolpath)
    if n == 0:
        raise ValueError("the tool path has no steps")
    if runner is not None and nc > 1 and batches > 1 and nc * n >= RUNNER_MIN_POSES:
        size = -(-nc // int(batches))
        yaw = None if step_yaw is None else np.broadcast_to(np.asarray(step_yaw, dtype=float), (nc, n))
        jobs = [
            (
                toolpath, machine.raw, machine.source or machine.name,
                candidates.take(np.arange(a, min(a + size, nc))), None if yaw is None else yaw[a : a + size],
                objective, load, model, chunk_poses, all_pairs,
            )
            for a in range(0, nc, size)
        ]  # fmt: skip
        parts_stats = runner(evaluate_candidates_job, jobs)
        out = parts_stats[0]
        for part in parts_stats[1:]:
            out = out.concat(part)
        if progress is not None:
            progress(nc, nc)
        return out
    per = max(1, int(chunk_poses) // n)
    parts: list[dict[str, np.ndarray]] = []
    yaw2d = None if step_yaw is None else np.broadcast_to(np.asarray(step_yaw, dtype=float), (nc, n))
    for start in range(0, nc, per):
        stop = min(start + per, nc)
        sub = candidates.take(np.arange(start, stop))
        k, margin = step_results(
            toolpath,
            machine,
            sub,
            load=load,
            model=model,
            step_yaw=None if yaw2d is None else yaw2d[start:stop],
            all_pairs=all_pairs,
        )
        parts.append(stats_from_steps(k, margin, toolpath, objective))
        if progress is not None:
            progress(stop, nc)
    merged = {key: np.concatenate([p[key] for p in parts]) for key in _STAT_FIELDS} if parts else {}
    if not parts:
        merged = {key: np.zeros(0) for key in _STAT_FIELDS}
        merged["feasible"] = np.zeros(0, dtype=bool)
        merged["unreachable_steps"] = np.zeros(0, dtype=np.int64)
        merged["weakest_line"] = np.zeros(0, dtype=np.int64)
    return CandidateStats(candidates, **merged)


#: Candidate-steps below which :func:`evaluate_candidates` ignores its ``runner`` (about a second of work).
RUNNER_MIN_POSES = 1_000_000


def evaluate_candidates_job(job: tuple) -> CandidateStats:
    """One batch of :func:`evaluate_candidates` in a worker: everything arrives as data (no files)."""
    from gcode_stiffness.machine.spec import machine_from_dict

    toolpath, machine_raw, source, candidates, step_yaw, objective, load, model, chunk_poses, all_pairs = job
    machine = machine_from_dict(machine_raw, source=source)
    return evaluate_candidates(
        toolpath, machine, candidates, objective=objective, load=load, model=model, step_yaw=step_yaw,
        chunk_poses=chunk_poses, all_pairs=all_pairs,
    )  # fmt: skip


# ------------------------------------------------------------------------------------------- grid


@dataclass(frozen=True)
class GridSpec:
    """A grid of candidate placements over the machine's reachable region.

    Attributes
    ----------
    spacing : float
        Grid spacing in x and y (and z when ``z_levels`` is None) [mm].
    z_levels : tuple of float, optional
        Work-zero heights [mm]; default: every ``spacing`` over the heights where the program's extent fits
        (found on the machine axis).
    part_rotations : tuple of float
        Part rotations ``c`` [rad] (each grid point once per value).
    x_range, y_range : tuple of 2 floats, optional
        Restrict the work zero's x, y [mm]; default: the square the base joints span.
    """

    spacing: float = 100.0
    z_levels: tuple[float, ...] | None = None
    part_rotations: tuple[float, ...] = (0.0,)
    x_range: tuple[float, float] | None = None
    y_range: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        if not (math.isfinite(self.spacing) and self.spacing > 0):
            raise ValueError("grid spacing must be a positive number of mm")


def program_extent(toolpath: Toolpath) -> tuple[Array, Array]:
    """Lower and upper corner of the placement-frame steps' bounding box [mm] (the origin if there are none)."""
    rows = ~toolpath.in_machine_frame
    if not rows.any():
        return np.zeros(3), np.zeros(3)
    p = toolpath.poses[rows, :3]
    return p.min(axis=0), p.max(axis=0)


def _probe_points(lo: Array, hi: Array) -> Array:
    """The 8 corners and the centre of a box, shape (9, 3) [mm]."""
    corners = np.array([[(lo, hi)[(i >> a) & 1][a] for a in range(3)] for i in range(8)])
    return np.vstack([corners, (lo + hi) / 2.0])


def _lattice(lo: float, hi: float, step: float) -> Array:
    """Multiples of ``step`` within ``[lo, hi]`` (so 0 is on the grid when it is in range)."""
    a, b = math.ceil(lo / step - 1e-9), math.floor(hi / step + 1e-9)
    return np.arange(a, b + 1) * step if b >= a else np.zeros(0)


def grid_candidates(toolpath: Toolpath, machine: MachineSpec, grid: GridSpec) -> Candidates:
    """Candidate work zeros on a grid over the machine's reachable region, for this program's extent.

    Grid points are multiples of ``spacing`` in x, y (within the base joints' square, or the given ranges)
    and the given heights. A point is kept when the 8 corners and the centre of the program's bounding box,
    placed there (with the part rotation, spindle vertical), are all reachable; if no point passes, those
    that reach the box's centre are kept, so a program larger than the workspace is still ranked by how much
    of it is reached. The cheap probe (9 poses per point) is only a filter: every kept candidate is then
    evaluated at every step.

    Default heights: the heights where the box's centre is reachable on the machine axis (scanned at
    ``spacing / 4``), on multiples of ``spacing``.

    Raises
    ------
    ValueError
        When no grid point reaches even the program's centre.
    """
    lo, hi = program_extent(toolpath)
    probes = _probe_points(lo, hi)
    s = grid.spacing
    base = machine.base_joints
    reach = float(np.max(np.abs(base[:, :2]))) + float(np.max(np.linalg.norm(machine.platform_joints[:, :2], axis=1)))
    if grid.z_levels is not None:
        zs = np.asarray(grid.z_levels, dtype=float)
    else:
        z_hi = float(base[:, 2].max())
        z_lo = z_hi - 2.0 * float(np.max(machine.length_max))
        scan = np.arange(z_lo, z_hi, s / 4.0)
        centre = (lo + hi) / 2.0
        pts = np.zeros((scan.size, 6))
        pts[:, 2] = scan  # the box's centre on the machine axis at this height
        ok = evaluate_constraints(machine, pts).reachable
        if not ok.any():
            raise ValueError("no height on the machine axis reaches the program's centre; give the z levels")
        zs = _lattice(float(scan[ok].min()) - float(centre[2]), float(scan[ok].max()) - float(centre[2]), s)
        if zs.size == 0:
            zs = np.array([float(scan[ok].mean() - centre[2])])
    xr = grid.x_range or (-reach, reach)
    yr = grid.y_range or (-reach, reach)
    xs, ys = _lattice(xr[0], xr[1], s), _lattice(yr[0], yr[1], s)
    if xs.size == 0:
        xs = np.array([(xr[0] + xr[1]) / 2.0])
    if ys.size == 0:
        ys = np.array([(yr[0] + yr[1]) / 2.0])
    cs = np.asarray(grid.part_rotations, dtype=float)
    gx, gy, gz, gc = np.meshgrid(xs, ys, zs, cs, indexing="ij")
    xyz = np.stack([gx.ravel(), gy.ravel(), gz.ravel()], axis=1)
    c = gc.ravel()
    # probe: (G, 9) placed points, spindle vertical
    cos, sin = np.cos(c)[:, None], np.sin(c)[:, None]
    px = cos * probes[None, :, 0] - sin * probes[None, :, 1] + xyz[:, 0:1]
    py = sin * probes[None, :, 0] + cos * probes[None, :, 1] + xyz[:, 1:2]
    pz = probes[None, :, 2] + xyz[:, 2:3]
    poses = np.zeros((xyz.shape[0] * 9, 6))
    poses[:, 0], poses[:, 1], poses[:, 2] = px.ravel(), py.ravel(), pz.ravel()
    poses[:, 5] = np.repeat(c, 9)
    ok = evaluate_constraints(machine, poses).reachable.reshape(-1, 9)
    keep = ok.all(axis=1)
    if not keep.any():
        keep = ok[:, 8]
    if not keep.any():
        raise ValueError("no grid point reaches the program's centre (try other --grid-z levels or ranges)")
    log.info("grid: %d of %d points pass the reachability probe", int(keep.sum()), keep.size)
    return Candidates.of(xyz[keep], c[keep], None, "grid")


# ------------------------------------------------------------------------------------------- refinement


def _penalised(stats: CandidateStats) -> Array:
    """Minimisation value: −score when feasible; above every feasible value otherwise, ordered as the ranking."""
    score = np.where(np.isfinite(stats.score), stats.score, -_PENALTY / 10)
    margin = np.clip(np.where(np.isfinite(stats.min_margin), stats.min_margin, -1.0), -1.0, 1.0)
    infeasible = _PENALTY * (2.0 - stats.reach_fraction) - 1e9 * margin
    return np.where(stats.feasible, -score, infeasible)


def refine(
    toolpath: Toolpath,
    machine: MachineSpec,
    start: Candidates,
    *,
    radius: float,
    yaw_radius: float | None = None,
    objective: Objective | None = None,
    load: LoadSpec | None = None,
    model: Model = "rigid",
    seed: int = 0,
    maxiter: int = 15,
    popsize: int = 8,
) -> tuple[CandidateStats, int]:
    """Refine each start with a bounded, seeded differential evolution (module docstring).

    Parameters
    ----------
    start : Candidates
        K starts.
    radius : float
        Half-width of the search box in x, y, z around each start [mm].
    yaw_radius : float, optional
        Also search the spindle yaw ψ within ± this around the start's [rad] (``yaw="auto"``).
    seed : int
        Start ``i`` uses the seed sequence ``(seed, i)``.
    maxiter, popsize : int
        Passed to :func:`scipy.optimize.differential_evolution`.

    Returns
    -------
    CandidateStats
        The K refined placements (origin ``"refined"``), evaluated.
    int
        Placements evaluated by the optimiser.
    """
    from scipy.optimize import differential_evolution

    objective = objective or Objective()
    load = load or LoadSpec()
    if not (math.isfinite(radius) and radius > 0):
        raise ValueError("refinement radius must be positive")
    rows: list[Candidates] = []
    counter = [0]  # placements evaluated (scipy's nfev counts vectorised calls)
    for i in range(len(start)):
        x0 = start.xyz[i]
        c0, yaw0 = float(start.c[i]), float(start.yaw[i])
        bounds = [(float(v) - radius, float(v) + radius) for v in x0]
        with_yaw = yaw_radius is not None and yaw_radius > 0
        if with_yaw:
            bounds.append((yaw0 - yaw_radius, yaw0 + yaw_radius))
        first = np.append(x0, yaw0) if with_yaw else x0.copy()

        def f(x: Array, c0: float = c0, yaw0: float = yaw0, with_yaw: bool = with_yaw, dim: int = len(bounds)) -> Array:
            pts = np.atleast_2d(np.asarray(x, dtype=float).T).reshape(-1, dim)
            cands = Candidates.of(pts[:, :3], c0, pts[:, 3] if with_yaw else yaw0, "refined")
            stats = evaluate_candidates(toolpath, machine, cands, objective=objective, load=load, model=model)
            counter[0] += len(cands)
            return _penalised(stats)

        rng = np.random.default_rng([int(seed), i])
        res = differential_evolution(
            f,
            bounds,
            x0=first,
            seed=rng,
            maxiter=int(maxiter),
            popsize=int(popsize),
            polish=False,
            vectorized=True,
            updating="deferred",
            init="latinhypercube",
            tol=1e-6,
        )
        best = np.asarray(res.x, dtype=float)
        rows.append(Candidates.of(best[:3], c0, best[3] if with_yaw else yaw0, "refined"))
    out = rows[0]
    for r in rows[1:]:
        out = out.concat(r)
    return evaluate_candidates(toolpath, machine, out, objective=objective, load=load, model=model), counter[0]


# ------------------------------------------------------------------------------------------- search


@dataclass(frozen=True)
class SearchResult:
    """The outcome of :func:`search`.

    Attributes
    ----------
    ranking : CandidateStats
        Every evaluated candidate (the given or grid ones, then the refined ones), in ranking order.
    best : int
        Always 0: the ranking's first row is the winner.
    yaw_zero : CandidateStats or None
        With ``yaw="auto"``: the winner re-evaluated with ψ = 0 (its gain is the difference).
    objective : Objective
    evaluated : int
        Number of candidate placements evaluated in full (refinement included).
    """

    ranking: CandidateStats
    yaw_zero: CandidateStats | None
    objective: Objective
    evaluated: int
    best: int = 0
    notes: list[str] = field(default_factory=list)

    @property
    def winner(self) -> Placement:
        return self.ranking.candidates.placement(0)


def yaw_values(yaw_range: float, yaw_step: float) -> Array:
    """Spindle yaws ``0, ±step, ±2·step, …`` within ``±range`` [rad], 0 first."""
    if not (yaw_step > 0 and yaw_range >= 0):
        raise ValueError("yaw step must be positive and the range non-negative")
    k = math.floor(yaw_range / yaw_step + 1e-9)
    v = np.arange(-k, k + 1) * yaw_step
    return v[np.argsort(np.abs(v), kind="stable")]


def search(
    toolpath: Toolpath,
    machine: MachineSpec,
    candidates: Candidates,
    *,
    objective: Objective | None = None,
    load: LoadSpec | None = None,
    model: Model = "rigid",
    yaw: str = "fixed",
    yaw_range: float = math.radians(90.0),
    yaw_step: float = math.radians(15.0),
    starts: int = 3,
    radius: float = 50.0,
    seed: int = 0,
    maxiter: int = 15,
    popsize: int = 8,
    yaw_candidates: int = 20,
    progress: Callable[[int, int], None] | None = None,
    runner: Callable[[Callable[[Any], Any], list[Any]], list[Any]] | None = None,
    batches: int = 1,
) -> SearchResult:
    """Rank candidate placements and refine the best (module docstring).

    Parameters
    ----------
    yaw : {"fixed", "auto", "per-step"}
        ``fixed``: the candidates' own spindle yaw. ``auto`` (and ``per-step``, whose profile
        :mod:`gcode_stiffness.placement_yaw` builds on the winner): the candidates are ranked at their own
        yaw, the best ``yaw_candidates`` of them are tried at every spindle yaw of :func:`yaw_values`, and the
        refinement searches ψ too (within ``±yaw_step``).
    runner, batches
        Run the candidate evaluations (not the refinement's small populations) on a process pool or Dask
        (:func:`evaluate_candidates`).
    starts : int
        Refine the best ``starts`` candidates (0: no refinement).
    radius : float
        Refinement box half-width [mm].

    Raises
    ------
    ValueError
        For an unknown yaw mode, no candidates, or a yaw mode on a program that is not 3-axis.
    """
    objective = objective or Objective()
    load = load or LoadSpec()
    if yaw not in YAW_MODES:
        raise ValueError(f"yaw must be one of {YAW_MODES}, got {yaw!r}")
    if not len(candidates):
        raise ValueError("no candidates")
    notes: list[str] = []
    searching_yaw = yaw != "fixed"
    if searching_yaw:
        if not is_three_axis(toolpath):
            raise ValueError("--yaw auto/per-step needs a 3-axis program (A = B = 0 on every step)")
    kw = {"objective": objective, "load": load, "model": model}
    spread = {"runner": runner, "batches": batches}
    stats = evaluate_candidates(toolpath, machine, candidates, progress=progress, **kw, **spread)
    evaluated = len(stats)
    if searching_yaw:
        # yaw costs a factor of len(yaws): spend it on the candidates that rank best at their own yaw
        top = stats.order()[: max(1, int(yaw_candidates))]
        yaws = yaw_values(yaw_range, yaw_step)
        turned = stats.candidates.take(top).with_yaws(yaws)
        keep = np.flatnonzero(np.tile(yaws, top.size) != 0)  # yaw 0 rows were just evaluated
        extra = evaluate_candidates(toolpath, machine, turned.take(keep), **kw, **spread)
        evaluated += len(extra)
        stats = stats.concat(extra)
    order = stats.order()
    if starts > 0:
        # distinct starts: skip a candidate already inside an earlier start's box
        chosen: list[int] = []
        for i in order:
            if len(chosen) == starts:
                break
            if any(np.all(np.abs(stats.candidates.xyz[i] - stats.candidates.xyz[j]) < radius) for j in chosen):
                continue
            chosen.append(int(i))
        refined, nfev = refine(
            toolpath,
            machine,
            stats.candidates.take(chosen),
            radius=radius,
            yaw_radius=yaw_step if searching_yaw else None,
            seed=seed,
            maxiter=maxiter,
            popsize=popsize,
            **kw,
        )
        evaluated += nfev
        stats = stats.concat(refined)
        order = stats.order()
    ranking = stats.take(order)
    yaw_zero = None
    if searching_yaw:
        w = ranking.candidates.take([0])
        yaw_zero = evaluate_candidates(toolpath, machine, replace(w, yaw=np.zeros(1)), **kw)
    if not ranking.feasible[0]:
        notes.append("no candidate reaches every step with the required margin: the winner is the one reaching most")
    return SearchResult(ranking, yaw_zero, objective, evaluated, notes=notes)


def g10_line(placement: Placement, digits: int = 4) -> str:
    """The winner as an NC line setting G54: ``G10 L2 P1 X.. Y.. Z..`` (plus ``C`` for a spindle yaw, and
    LinuxCNC's ``R`` for a part rotation) [mm, deg]."""

    def fmt(v: float) -> str:
        s = f"{v:.{digits}f}".rstrip("0").rstrip(".")
        return "0" if s in ("-0", "") else s

    words = [f"X{fmt(placement.x)}", f"Y{fmt(placement.y)}", f"Z{fmt(placement.z)}"]
    yaw = placement.angle_offsets[2]
    if yaw != 0:
        words.append(f"C{fmt(yaw * DEG_PER_RAD)}")
    if placement.c != 0:
        words.append(f"R{fmt(placement.c * DEG_PER_RAD)}")
    return "G10 L2 P1 " + " ".join(words)

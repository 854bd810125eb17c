"""Evaluate programs of any length chunk by chunk, with a summary identical to the in-memory one.

:func:`stream_evaluations` reads the program lazily (:func:`gcode_stiffness.ncprogram.iter_move_chunks`),
interpolates each chunk (:func:`gcode_stiffness.toolpath.iter_interpolate`), evaluates it and yields the
per-chunk :class:`~gcode_stiffness.evaluate.Evaluation`; memory stays bounded by the chunk size, whatever the
program's length. :class:`SummaryBuilder` folds the chunks into the program's
:class:`~gcode_stiffness.evaluate.Summary`:

* statistics by the parallel (Chan et al.) combination of count, mean and sum of squared deviations;
* the weakest NC lines from a bounded table of per-line minima (a line split over two chunks keeps its minimum);
* violations: a run that ends on a chunk's last step and continues on the next chunk's first step is one
  violation (steps added, the worse of the two worst values kept).

Step indices continue across chunks (``Violation.first_step`` counts from the program's first step), and the
tangential load at a chunk's first steps uses the previous chunk's last cutting direction, so the result does
not depend on where the chunks were cut.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterator
from os import PathLike

import numpy as np

from gcode_stiffness.evaluate import Evaluation, LoadSpec, Placement, Summary, Violation, evaluate
from gcode_stiffness.machine.spec import MachineSpec
from gcode_stiffness.machine.stiffness import Model
from gcode_stiffness.pipeline import ReaderOptions, interpolation_error
from gcode_stiffness.toolpath import Toolpath, TooManyStepsError, iter_interpolate

#: Moves per chunk read from the program.
CHUNK_MOVES = 50_000
#: How many per-line minima the weakest-line table keeps while streaming.
_WEAKEST_KEEP = 200


def _severity(v: Violation) -> float:
    """How far past its limit a violation's worst value is (larger = worse), in its unit."""
    if v.kind == "strut_interference" or (v.kind == "strut_length" and "short" in v.detail):
        return v.limit - v.worst_value
    if v.kind == "stiffness":
        return math.inf
    return v.worst_value - v.limit


def _line_minima(lines: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The distinct lines and the smallest value of each."""
    if not lines.size:
        return lines.astype(np.int64), values.astype(float)
    order = np.lexsort((values, lines))
    lines, values = lines[order], values[order]
    first = np.ones(lines.size, dtype=bool)
    first[1:] = lines[1:] != lines[:-1]
    return lines[first].astype(np.int64), values[first]


class SummaryBuilder:
    """Fold per-chunk evaluations of one program into its :class:`Summary`."""

    def __init__(self, weakest_lines: int = 10) -> None:
        self.n_weakest = weakest_lines
        self.steps = 0
        self.cutting_steps = 0
        self.unreachable = 0
        self.count = 0
        self.mean = 0.0
        self.m2 = 0.0
        self.k_lo = math.inf
        self.k_hi = -math.inf
        self.weakest_k_min = math.inf
        self.max_deflection = -math.inf
        self.time = 0.0
        self.lines = np.zeros(0, dtype=np.int64)  # NC lines with their lowest cutting stiffness so far
        self.mins = np.zeros(0)
        self.violations: list[Violation] = []

    def add(self, ev: Evaluation, step_offset: int) -> None:
        """Add one chunk whose first step is the program's step ``step_offset``."""
        tp = ev.toolpath
        n = len(tp)
        s = ev.summary
        self.steps += n
        self.cutting_steps += s.cutting_steps
        self.unreachable += s.unreachable_steps
        if n:
            self.time = float(tp.t[-1])
        cutting = tp.cutting & ev.reachable & np.isfinite(ev.k_load)
        k = ev.k_load[cutting]
        if k.size:
            c_n, c_mean = k.size, float(k.mean())
            c_m2 = float(np.sum((k - c_mean) ** 2))
            total = self.count + c_n
            delta = c_mean - self.mean
            self.mean += delta * c_n / total
            self.m2 += c_m2 + delta * delta * self.count * c_n / total
            self.count = total
            self.k_lo = min(self.k_lo, float(k.min()))
            self.k_hi = max(self.k_hi, float(k.max()))
            self.weakest_k_min = min(self.weakest_k_min, float(np.nanmin(ev.k_min[cutting])))
            d = ev.deflection_um[cutting]
            if np.isfinite(d).any():
                self.max_deflection = max(self.max_deflection, float(np.nanmax(d)))
            # per-line minima of this chunk merged with those kept so far, in bulk (a line split over two chunks
            # keeps its minimum)
            self.lines, self.mins = _line_minima(
                np.concatenate([self.lines, tp.line[cutting]]), np.concatenate([self.mins, k])
            )
            if self.lines.size > 2 * _WEAKEST_KEEP:
                keep = np.argpartition(self.mins, _WEAKEST_KEEP)[:_WEAKEST_KEEP]
                self.lines, self.mins = self.lines[keep], self.mins[keep]
        for v in s.violations:
            v = dataclasses.replace(v, first_step=v.first_step + step_offset, last_step=v.last_step + step_offset)
            merged = False
            if v.first_step == step_offset:  # may continue a run that ended on the previous chunk's last step
                for i in range(len(self.violations) - 1, -1, -1):
                    w = self.violations[i]
                    if w.kind == v.kind and w.last_step == step_offset - 1:
                        worse = w if _severity(w) >= _severity(v) else v
                        self.violations[i] = dataclasses.replace(
                            w,
                            last_line=v.last_line,
                            last_step=v.last_step,
                            steps=w.steps + v.steps,
                            worst_value=worse.worst_value,
                            limit=worse.limit,
                            detail=worse.detail,
                        )
                        merged = True
                        break
            if not merged:
                self.violations.append(v)

    def result(self) -> Summary:
        """The program's summary (equal to :func:`evaluate`'s on the whole program)."""
        has = self.count > 0
        order = np.argsort(self.mins, kind="stable")[: self.n_weakest]
        weakest = list(zip(self.lines[order].tolist(), self.mins[order].tolist(), strict=True))
        violations = sorted(self.violations, key=lambda v: (v.first_step, v.kind))
        return Summary(
            steps=self.steps,
            cutting_steps=self.cutting_steps,
            unreachable_steps=self.unreachable,
            k_min=self.k_lo if has else math.nan,
            k_mean=self.mean if has else math.nan,
            k_max=self.k_hi if has else math.nan,
            k_range=self.k_hi - self.k_lo if has else math.nan,
            k_std=math.sqrt(self.m2 / self.count) if has else math.nan,
            weakest_k_min=self.weakest_k_min if has else math.nan,
            max_deflection_um=self.max_deflection if math.isfinite(self.max_deflection) else math.nan,
            machining_time_s=self.time,
            weakest_lines=[(int(ln), float(k)) for ln, k in weakest],
            violations=violations,
        )


def stream_evaluations(
    program: str | PathLike[str],
    machine: MachineSpec,
    options: ReaderOptions,
    *,
    placement: Placement | None = None,
    load: LoadSpec | None = None,
    model: Model = "truss",
    force_N: float | None = None,
    step_mm: float = 1.0,
    chord_tol_mm: float = 0.01,
    all_pairs: bool = False,
    chunk_moves: int = CHUNK_MOVES,
) -> Iterator[tuple[int, Evaluation]]:
    """Evaluate a program chunk by chunk; yields ``(first_step, evaluation_of_the_chunk)``.

    Raises :class:`~gcode_stiffness.errors.NCProgramError` when the reader reaches a bad line (the chunks
    before it have been yielded already; callers that write outputs must not keep a partial file).
    """
    from gcode_stiffness import ncprogram

    where = placement if placement is not None else options.g54_placement()
    chunks = ncprogram.iter_move_chunks(
        program,
        chunk_moves=chunk_moves,
        work_offsets=options.work_offsets or None,
        tools=options.tools,
        rapid_mm_per_min=options.rapid_mm_per_min,
    )
    offset = 0
    carry = None
    for path in _interpolated(program, iter_interpolate(chunks, step_mm=step_mm, chord_tol_mm=chord_tol_mm)):
        if not len(path):
            continue
        ev = evaluate(
            path,
            machine,
            where,
            load=load,
            model=model,
            force_N=force_N,
            all_pairs=all_pairs,
            previous_tangent=carry,
        )
        yield offset, ev
        offset += len(path)
        cut = np.flatnonzero(path.cutting & np.all(np.isfinite(path.tangent), axis=1))
        if cut.size:
            last = cut[-1]
            tangent = path.tangent[last]
            carry = tangent if path.in_machine_frame[last] else where.transform()[:3, :3] @ tangent


def _interpolated(program: str | PathLike[str], paths: Iterator[Toolpath]) -> Iterator[Toolpath]:
    """``paths``, with an interpolation that cannot be done turned into the user's error (the reader runs
    inside ``paths`` too; its errors stay what they are)."""
    while True:
        try:
            path = next(paths)
        except StopIteration:
            return
        except TooManyStepsError as exc:
            raise interpolation_error(program, exc) from None
        yield path

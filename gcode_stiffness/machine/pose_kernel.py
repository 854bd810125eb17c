"""The compiled per-pose kernel: stiffness at the tool tip, every constraint, its margin and the binding one.

Design: one numba function, compiled on first use and cached on disk (importing this module does not import
numba), evaluates a chunk of poses in blocks of :data:`BLOCK`, holding each matrix entry of a block as a row of a
small scratch array so that every step of the algebra is a SIMD loop over the block, with nothing allocated per
pose. It releases the GIL, so the caller's executor runs chunks on threads side by side, and as a pose's numbers
depend on nothing but the pose, they are the same whatever the chunking and the number of threads. A short call in
a process that has not loaded it runs the same functions interpreted (:data:`INTERPRETED_MAX_POSES`): numba's
start-up would cost more than the work, and the numbers are the same bit for bit.

Per pose (each step is the formula of the module that documents it):

* the strut vectors in the platform frame, the Jacobian at the load point, ``K = Jᵀ·diag(k)·J``, its Cholesky
  factor (a pivot below :data:`SINGULAR_PIVOT_RATIO` of the largest marks the pose singular) and the 3×3
  compliance at the load point, plus the platform-truss energy for the truss model
  (:mod:`gcode_stiffness.machine.stiffness`), turned to the machine frame; the stiffness along the load and the
  weakest-direction stiffness (closed-form eigenvalue of the 3×3 compliance);
* the constraint values and unit-free margins of Masory & Wang (:mod:`gcode_stiffness.machine.constraints`):
  strut lengths, joint angles, strut–strut segment distances and the condition number of the unit-free strut
  Jacobian ``Ĵ`` (below);
* reachability and the binding code (:data:`BINDING_CODES`).

The operations follow the order of the plain numpy formulation the tests keep (``tests/machine/numpy_kernel.py``),
so the two agree to rounding (most entries bit for bit). A pose's stiffness is *invalid* (NaN, ``valid = False``)
when a coordinate or its tool length is not finite, when a strut is shorter than :data:`MIN_STRUT_LENGTH_RATIO`
times the mean platform-joint radius (a zero-length strut has no direction: its Jacobian row would be rounding
noise), or at the singular-pivot test.

Condition number
----------------
``κ = σ_max/σ_min`` of ``Ĵ``: Householder QR ``Ĵ = Q·R`` (backward stable, so ``R`` has ``Ĵ``'s singular values to
``1e-16·σ_max``), then ``κ² = λ_max(RᵀR)·λ_max(X·Xᵀ)`` with ``X = R⁻¹`` (back substitution;
``λ_max(X·Xᵀ) = 1/σ_min²``). Only largest eigenvalues are computed, and the largest eigenvalue of a Gram matrix is
well conditioned, so ``κ`` is as accurate as the SVD behind ``numpy.linalg.cond``, about ``1e-12 + κ·1e-16``
relative, up to κ ≈ 1e15 (an earlier version took ``λ_min(ĴᵀĴ)``, whose rounding error is ``1e-16·λ_max``, so κ
saturated near 1e8 at true singularities). Each largest eigenvalue: Householder reduction to a tridiagonal ``T``,
scaled by an upper bound of its spectrum (Gershgorin, ``‖T‖_F``), then Laguerre's method on ``p(x) = det(xI − T)``
(the three-term recurrence of the leading minors and its first two derivatives) from that bound. For a polynomial
with real roots Laguerre's iterate moves monotonically toward the largest root from above, converging cubically
(linearly, ratio ≈ 0.28, to a double root: the symmetry axis of a symmetric hexapod), and every step comes with an
error bound ``m/|p′/p| − Δ``: it stops at 1e-12 relative. A pose not settled in the block's
:data:`_SIMD_LAGUERRE_STEPS` steps goes on alone, and the rare one not settled in :data:`_LAGUERRE_STEPS` more by
bisection on the signs of the leading minors (Sturm). An exactly singular ``R`` gives ``κ = inf``, a
non-finite ``Ĵ`` NaN.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

#: A Cholesky pivot of ``K`` (squared) below this fraction (squared) of its largest diagonal entry marks the pose
#: singular.
SINGULAR_PIVOT_RATIO = 1e-7
#: A strut shorter than this fraction of the mean platform-joint radius has no direction: the pose's stiffness is
#: invalid.
MIN_STRUT_LENGTH_RATIO = 1e-9
#: The constraint kinds, in the order of the kernel's margins.
KINDS = ("strut_length", "base_joint_angle", "platform_joint_angle", "strut_interference", "singularity")
#: Binding codes: an index into ``KINDS``, then a non-finite pose, then a singular stiffness.
BINDING_CODES = (*KINDS, "invalid_pose", "stiffness")
#: Poses per block (the SIMD loops' length). 256 rather than 64: 5 % less CPU a pose on this project's 2-core
#: machine (rigid 670 against 710–770 ns, truss 795 against 830–890; 128 and 512 no better): the set-up and
#: remainder of its hundreds of loops paid a quarter as often, though the scratch (~1.2 MB) no longer fits in L2.
BLOCK = 256

_DEG_PER_RAD = 180.0 / math.pi  # as numpy.degrees
_SIMD_LAGUERRE_STEPS = 6  # steps taken for every pose of a block; the few not settled by then go on alone
_LAGUERRE_STEPS = 40
_LAGUERRE_TOLERANCE = 1e-12  # relative error bound of each eigenvalue
_BISECTION_STEPS = 60  # halves a bracket inside [0, 1] (the scaled spectrum) to rounding

#: A call of at most this many poses (rigid model, truss model), in a process that has not loaded the compiled
#: kernel, runs the same Python functions interpreted, with nothing compiled (:func:`compiled_for`): numba's start-up
#: alone (importing it, its registries, the cached kernel) costs 0.56 s of a fresh process on the project's 2-core
#: machine when it is quiet, while interpreting costs 0.71 ms a rigid pose and 1.03 ms a truss pose, so these are the
#: break-even lengths. A ten-line program is checked in half a second, with the same numbers bit for bit (numba
#: compiles these functions without fast-math, and sin, cos, acos and log run pose by pose through the same C
#: library; tested on inputs that reach every branch).
INTERPRETED_MAX_POSES = (768, 512)
#: The budget is the process's, not each call's: many short calls (a folder of small programs in one ``analyse``)
#: would otherwise each pay the interpreter's price. Poses interpreted so far, in rigid-pose equivalents.
_interpreted_cost = 0.0

_KERNEL: Any = None
_KERNEL_LOCK = threading.Lock()


def compiled_for(n: int, truss: bool) -> bool:
    """Whether :func:`run` over ``n`` poses uses the compiled kernel (else it interprets the same functions, see
    :data:`INTERPRETED_MAX_POSES`): once the poses interpreted in this process and these ``n`` would exceed the
    limit, and always once the compiled kernel is loaded."""
    return _KERNEL is not None or _interpreted_cost + n * _pose_cost(truss) > INTERPRETED_MAX_POSES[0]


def _pose_cost(truss: bool) -> float:
    """Interpreting a pose, in rigid poses (a truss pose costs more)."""
    return INTERPRETED_MAX_POSES[0] / INTERPRETED_MAX_POSES[1] if truss else 1.0


def kernel() -> Any:
    """The compiled kernel (numba is imported and the kernel compiled, or loaded from its on-disk cache, on first
    use only, so importing this module stays cheap)."""
    global _KERNEL
    with _KERNEL_LOCK:
        if _KERNEL is None:
            import numba

            jit = numba.njit(cache=True, nogil=True, error_model="numpy")
            # Helpers first: numba resolves the kernel's global names when it compiles it, so each helper is
            # replaced by its compiled dispatcher (still callable from Python). The scalar helpers are inlined
            # into the loops that call them before LLVM sees them: a call inside a loop over a block stops it
            # from becoming SIMD code.
            inline = numba.njit(cache=True, nogil=True, error_model="numpy", inline="always")
            g = globals()
            for name in _HELPERS:
                g[name] = (inline if name in _INLINE else jit)(g[name])
            _KERNEL = jit(_pose_kernel)
    return _KERNEL


def prepare_kernel() -> None:
    """Compile the kernel now, or load it from numba's on-disk cache (the first time in an installation 34 s
    on this project's 2-core machine when quiet, about 80 s when busy; after that 0.5–0.8 s, most of it numba's own
    start-up, 0.3 s of which is numba importing scipy.linalg for BLAS). Every kernel user
    does this on its first call; a caller can do it up front."""
    kernel()  # loaded first, so that run() below takes it rather than interpreting the empty call
    z = np.zeros
    consts = KernelConstants(
        base=z((6, 3)), rel_c=z((6, 3)), n_base=z((6, 3)), n_plat=z((6, 3)), lmin=z(6), lmax=z(6), half=z(6),
        tb_max=z(6), tp_max=z(6), pairs=z((0, 2), dtype=np.int64), pair_r=z((0, 3)), scalars=z(_N_SCALARS),
    )  # fmt: skip
    run(consts, z((0, 6)), None, z(0, dtype=np.int64), z((1, 6, 3)), None, {})


@dataclass(frozen=True)
class KernelConstants:
    """A machine's pose-independent arrays, in the kernel's layout (build with :meth:`of`).

    Attributes
    ----------
    base, rel_c : ndarray, shape (6, 3)
        Base joints, machine frame, and platform joints relative to the controlled point, platform frame [mm].
    n_base, n_plat : ndarray, shape (6, 3)
        Base socket axes (machine frame) and platform socket axes (platform frame).
    lmin, lmax, half : ndarray, shape (6,)
        Strut limits and half strokes [mm].
    tb_max, tp_max : ndarray, shape (6,)
        Joint angle limits [rad].
    pairs : ndarray of int64, shape (P, 2)
        Strut pairs checked for interference.
    pair_r : ndarray, shape (P, 3)
        ``b_i − b_j`` per pair [mm].
    scalars : ndarray, shape (9,)
        Strut law (constant flag, ``k1`` [N/mm], slope [N/mm²], ``L2`` [mm], ``k2`` [N/mm]), strut diameter [mm],
        mean platform-joint radius ρ̄ [mm], ``ln κ_max``, and the shortest strut with a direction [mm].
    """

    base: Array
    rel_c: Array
    n_base: Array
    n_plat: Array
    lmin: Array
    lmax: Array
    half: Array
    tb_max: Array
    tp_max: Array
    pairs: NDArray[np.int64]
    pair_r: Array
    scalars: Array

    def __post_init__(self) -> None:
        for f in fields(self):
            value = kernel_array(getattr(self, f.name), np.int64 if f.name == "pairs" else np.float64)
            object.__setattr__(self, f.name, value)

    @staticmethod
    def of(machine, pairs: NDArray[np.int64]) -> KernelConstants:
        """The constants of ``machine`` (a :class:`~gcode_stiffness.machine.spec.MachineSpec`) checking the strut
        ``pairs`` (shape (P, 2)) for interference."""
        base = np.asarray(machine.base_joints, dtype=float)
        pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
        law = machine.strut_law
        constant = law.kind == "constant"
        slope = 0.0 if constant else (law.k1 - law.k2) / (law.L1 - law.L2)
        radius = float(machine.mean_platform_radius)
        scalars = np.array(
            [
                1.0 if constant else 0.0, law.k1, slope, 0.0 if constant else law.L2, law.k2,
                float(machine.strut_diameter), radius, math.log(machine.max_condition_number),
                MIN_STRUT_LENGTH_RATIO * radius,
            ]
        )  # fmt: skip
        return KernelConstants(
            base=base,
            rel_c=np.asarray(machine.platform_joints) - np.asarray(machine.tool_tip),
            n_base=machine.base_joint_axes,
            n_plat=machine.platform_joint_axes,
            lmin=machine.length_min,
            lmax=machine.length_max,
            half=0.5 * (np.asarray(machine.length_max) - np.asarray(machine.length_min)),
            tb_max=machine.base_max_angle,
            tp_max=machine.platform_max_angle,
            pairs=pairs,
            pair_r=base[pairs[:, 0]] - base[pairs[:, 1]],
            scalars=scalars,
        )


_N_SCALARS = 9


def load_points(machine, tool_lengths) -> Array:
    """Platform joints relative to the load point for each tool length, platform frame [mm], shape (L, 6, 3)."""
    axis = np.asarray(machine.spindle_axis, dtype=float)
    joints = np.asarray(machine.platform_joints, dtype=float)
    tip = np.asarray(machine.tool_tip, dtype=float)
    out = np.empty((len(tool_lengths), 6, 3))
    for i, length in enumerate(tool_lengths):
        out[i] = joints - (tip - float(length) * axis)
    return out


#: The kernel's outputs: name → (shape after the pose axis (``"P"``: the pair count), dtype).
OUTPUTS = {
    "lengths": ((6,), np.float64),
    "strut_stiffness": ((6,), np.float64),
    "valid": ((), np.bool_),
    "compliance": ((3, 3), np.float64),
    "k_load": ((), np.float64),
    "k_min": ((), np.float64),
    "margins": ((5,), np.float64),  # stored (5, n): one contiguous row per kind
    "min_margin": ((), np.float64),
    "binding": ((), np.int8),
    "reachable": ((), np.bool_),
    "theta_base_max_deg": ((), np.float64),
    "theta_platform_max_deg": ((), np.float64),
    "min_strut_distance_mm": ((), np.float64),
    "condition_number": ((), np.float64),
    "constraint_lengths": ((6,), np.float64),
    "theta_base": ((6,), np.float64),
    "theta_platform": ((6,), np.float64),
    "strut_distance": (("P",), np.float64),
}
#: What each output is (:func:`run`).
OUTPUT_DOC = """
lengths, strut_stiffness : (n, 6)
    Strut lengths [mm] and axial stiffness [N/mm] (stiffness; NaN for a non-finite pose or tool length).
valid : (n,)
    A finite stiffness exists (module docstring).
compliance : (n, 3, 3)
    Translational compliance at the load point, machine frame [mm/N]; NaN where not valid.
k_load : (n,)
    Stiffness along the load direction [N/mm] (needs ``directions``); NaN where not valid or undefined.
k_min : (n,)
    Weakest-direction stiffness [N/mm].
margins : (5, n)
    Unit-free margin per kind of :data:`KINDS` (NaN for a kind not asked for, or at a non-finite pose).
min_margin : (n,)
    The smallest asked-for margin; −∞ where a margin is NaN or (with the stiffness) the stiffness is not valid.
binding : (n,) int8
    :data:`BINDING_CODES`: the kind with the smallest margin (a NaN one first), 5 for a non-finite pose, 6 for a
    pose inside every asked-for limit whose stiffness is not valid.
reachable : (n,)
    Every asked-for margin ≥ 0 (and, with the stiffness, a valid stiffness).
theta_base_max_deg, theta_platform_max_deg : (n,)
    Largest base / platform joint angle [deg].
min_strut_distance_mm : (n,)
    Smallest distance between checked strut pairs [mm] (NaN with no pair).
condition_number : (n,)
    κ of the unit-free strut Jacobian [-].
constraint_lengths, theta_base, theta_platform : (n, 6); strut_distance : (n, P)
    The per-strut and per-pair constraint values [mm, rad, rad, mm].
"""


def allocate(n: int, names, npairs: int = 0) -> dict[str, np.ndarray]:
    """Uninitialised output arrays for ``n`` poses (:data:`OUTPUTS`; ``margins`` is (5, n))."""
    out = {}
    for name in names:
        tail, dtype = OUTPUTS[name]
        shape = tuple(npairs if t == "P" else t for t in tail)
        out[name] = np.empty((5, n) if name == "margins" else (n, *shape), dtype=dtype)
    return out


def run(
    consts: KernelConstants,
    poses: Array,
    directions: Array | None,
    tool_index: NDArray[np.int64],
    rel_p: Array,
    trusses: tuple[Array, Array, Array] | None,
    out: dict[str, np.ndarray],
    rows: tuple[int, int] | None = None,
    *,
    stiffness: bool = True,
    kinds: tuple[bool, ...] | None = (True,) * 5,
) -> dict[str, np.ndarray]:
    """Run the kernel over rows ``lo:hi`` of ``poses`` in the calling thread (numba releases the GIL), compiled or, for
    a few poses in a process without the compiled kernel, interpreted (:func:`compiled_for`; the same results).

    Parameters
    ----------
    consts : KernelConstants
    poses : ndarray, shape (n, 6), C-contiguous float64
        Controlled-point poses, machine frame [mm, rad].
    directions : ndarray, shape (n, 3), C-contiguous float64, or None
        Load directions, machine frame (normalised here; zero or NaN rows give NaN), for ``k_load``.
    tool_index : ndarray of int64, shape (n,)
        Row of ``rel_p`` (and of the truss arrays) for each pose; negative: the tool length is not finite.
    rel_p : ndarray, shape (L, 6, 3), L ≥ 1
        Platform joints relative to the load point per tool length (:func:`load_points`) [mm].
    trusses : (phi_pp, phi_tp, phi_tt) of shapes (L, 6, 6, 3, 3), (L, 6, 3, 3), (L, 3, 3), or None
        The platform-truss blocks per tool length for the truss model (``stiffness._Truss``); None: rigid.
    out : dict of str to ndarray
        Output arrays for all n poses (:func:`allocate`; any subset of :data:`OUTPUTS`, see
        :data:`OUTPUT_DOC`); rows ``lo:hi`` of each are written, the others left alone.
    rows : (int, int), optional
        ``(lo, hi)``, default all rows.
    stiffness : bool
        Compute the stiffness (the stiffness outputs need it).
    kinds : tuple of 5 bool, or None
        The constraint kinds to evaluate (order :data:`KINDS`); None: none (the constraint outputs need one).

    Returns
    -------
    dict of str to ndarray
        ``out``.
    """
    n = poses.shape[0]
    lo, hi = (0, n) if rows is None else rows
    npairs = consts.pairs.shape[0]
    truss = trusses is not None
    phi_pp, phi_tp, phi_tt = (kernel_array(a) for a in trusses) if truss else _NO_TRUSS
    poses = kernel_array(poses)
    tool_index = kernel_array(tool_index, np.int64)
    rel_p = kernel_array(rel_p)
    want = np.zeros(5, dtype=np.bool_) if kinds is None else np.asarray(kinds, dtype=np.bool_)
    cons = bool(want.any())
    args = []
    for name in OUTPUTS:
        arr = out.get(name)
        if arr is None or not (stiffness if name in _STIFFNESS_OUTPUTS else cons):
            arr = _nothing(name, npairs)
        args.append(arr)
    directions = _NO_DIRECTIONS if directions is None or out.get("k_load") is None else kernel_array(directions)
    call = (
        lo, hi, poses, directions, tool_index, rel_p, phi_pp, phi_tp, phi_tt, consts.base, consts.rel_c,
        consts.n_base, consts.n_plat, consts.lmin, consts.lmax, consts.half, consts.tb_max, consts.tp_max,
        consts.pairs, consts.pair_r, consts.scalars, float(SINGULAR_PIVOT_RATIO) ** 2, bool(stiffness), truss, want,
        *args,
    )  # fmt: skip
    if compiled_for(hi - lo, truss) or not _interpreted(call):
        kernel()(*call)
    else:
        global _interpreted_cost
        _interpreted_cost += (hi - lo) * _pose_cost(truss)  # not locked: a race only shifts the switch a little
    return out


def _interpreted(call: tuple) -> bool:
    """Run the kernel's Python functions as they are (:data:`INTERPRETED_MAX_POSES`); False if they stopped where the
    compiled code carries on: Python's ``math`` raises for ``cos(inf)``, ``sqrt(-1e-17)`` or ``1.0/0.0`` where the
    compiled code (``error_model="numpy"``) gives the inf or NaN that the kernel expects and handles (the rows are then
    the compiled kernel's to write). Numpy's warnings for the same cases are silenced for the same reason."""
    try:
        with np.errstate(all="ignore"):
            _pose_kernel(*call)
    except (ArithmeticError, ValueError):
        return False
    return True


def kernel_array(a, dtype=np.float64) -> np.ndarray:
    """``a`` as a writable C-contiguous array of ``dtype`` (a copy only where needed), as :func:`run` takes its
    inputs: numba types read-only and non-contiguous arrays differently, and one signature means one compilation."""
    return np.require(a, dtype=dtype, requirements=["C", "W"])


def _nothing(name: str, npairs: int) -> np.ndarray:
    """The empty stand-in for an output not asked for (the kernel writes an output only when it has rows)."""
    key = (name, npairs)
    arr = _EMPTY.get(key)
    if arr is None:
        tail, dtype = OUTPUTS[name]
        shape = tuple(npairs if t == "P" else t for t in tail)
        arr = _EMPTY[key] = np.empty((5, 0) if name == "margins" else (0, *shape), dtype=dtype)
    return arr


_EMPTY: dict[tuple[str, int], np.ndarray] = {}
_STIFFNESS_OUTPUTS = frozenset(("lengths", "strut_stiffness", "valid", "compliance", "k_load", "k_min"))
_NO_TRUSS = (np.zeros((1, 6, 6, 3, 3)), np.zeros((1, 6, 3, 3)), np.zeros((1, 3, 3)))
_NO_DIRECTIONS = np.zeros((0, 3))


def condition_numbers(matrices) -> Array:
    """2-norm condition numbers of 6×6 matrices by the kernel's method (module docstring).

    Parameters
    ----------
    matrices : array_like, shape (N, 6, 6)

    Returns
    -------
    ndarray, shape (N,)
        ``σ_max/σ_min`` [-]; ``inf`` for an exactly singular matrix, NaN for non-finite input.
    """
    m = np.ascontiguousarray(matrices, dtype=np.float64).reshape(-1, 6, 6)
    out = np.empty(m.shape[0])
    kernel()  # compiles the helpers
    _condition_numbers_loop()(m, out)
    return out


def segment_distances(d1, d2, r) -> Array:
    """Shortest distances between segments ``[p, p + d1]`` and ``[q, q + d2]``, ``r = p − q``, by the kernel's
    formula (``constraints`` module docstring).

    Parameters
    ----------
    d1, d2, r : array_like, shape (N, 3)
        Segment directions (end minus start, non-zero) and start offsets [mm].

    Returns
    -------
    ndarray, shape (N,)
        The distance [mm].
    """
    d1, d2, r = (np.ascontiguousarray(np.reshape(v, (-1, 3)), dtype=np.float64) for v in (d1, d2, r))
    out = np.empty(d1.shape[0])
    kernel()
    _segment_distances_loop()(d1, d2, r, out)
    return out


_LOOPS: dict[str, Any] = {}


def _condition_numbers_loop() -> Any:
    with _KERNEL_LOCK:
        if "cond" not in _LOOPS:
            import numba

            _LOOPS["cond"] = numba.njit(cache=True, nogil=True, error_model="numpy")(_condition_numbers_py)
    return _LOOPS["cond"]


def _segment_distances_loop() -> Any:
    with _KERNEL_LOCK:
        if "seg" not in _LOOPS:
            import numba

            _LOOPS["seg"] = numba.njit(cache=True, nogil=True, error_model="numpy")(_segment_distances_py)
    return _LOOPS["seg"]


def _condition_numbers_py(m, out):
    n = m.shape[0]
    bsz = BLOCK
    f = np.empty
    a, qr, x, gram = f((36, bsz)), f((36, bsz)), f((36, bsz)), f((36, bsz))
    d, e, v, p = f((6, bsz)), f((5, bsz)), f((6, bsz)), f((6, bsz))
    kap, lam, lam2, t1, t2, t3, t4, done = f(bsz), f(bsz), f(bsz), f(bsz), f(bsz), f(bsz), f(bsz), f(bsz)
    for start in range(0, n, bsz):
        nb = min(bsz, n - start)
        for q in range(36):
            for k in range(nb):
                a[q, k] = m[start + k, q // 6, q % 6]
        _condition_block(nb, a, kap, qr, x, gram, d, e, v, p, lam, lam2, t1, t2, t3, t4, done)
        for k in range(nb):
            out[start + k] = kap[k]


def _segment_distances_py(d1, d2, r, out):
    for i in range(d1.shape[0]):
        out[i] = _segment_distance(
            d1[i, 0], d1[i, 1], d1[i, 2], d2[i, 0], d2[i, 1], d2[i, 2], r[i, 0], r[i, 1], r[i, 2]
        )


# ------------------------------------------------------------------------------------------- kernel
# Plain Python compiled by numba (see kernel()). Entry (i, j) of a small matrix of a block is row ``c·i + j`` of a
# (rows, BLOCK) array (c its column count), and each step is a loop over the block's poses ``k`` (SIMD); the loops
# over matrix entries (fixed sizes) run around them. Only sin, cos, acos and log (no vector versions without SVML)
# run pose by pose. The operations follow the numpy formulation's order, left to right, sums from the first term.

_INLINE = frozenset(("_clamp01", "_clip1", "_nanmin", "_nanmax", "_segment_distance"))
_HELPERS = (
    "_clamp01",
    "_clip1",
    "_nanmin",
    "_nanmax",
    "_segment_distance",
    "_rotations",
    "_stiffness_block",
    "_platform_block",
    "_constraints_block",
    "_tridiagonal_block",
    "_largest_eigenvalues",
    "_largest_one",
    "_condition_block",
    "_finish_block",
)


def _clamp01(x):
    """``np.clip(x, 0, 1)`` (NaN stays NaN)."""
    return 0.0 if x < 0.0 else (1.0 if x > 1.0 else x)


def _clip1(x):
    """``np.clip(x, -1, 1)`` (NaN stays NaN)."""
    return -1.0 if x < -1.0 else (1.0 if x > 1.0 else x)


def _nanmin(a, b):
    """``np.minimum``: NaN if either is NaN."""
    return a if ((a <= b) | (a != a)) else b


def _nanmax(a, b):
    """``np.maximum``: NaN if either is NaN."""
    return a if ((a >= b) | (a != a)) else b


def _segment_distance(d1x, d1y, d1z, d2x, d2y, d2z, rx, ry, rz):
    """Shortest distance between segments ``[p, p + d1]`` and ``[q, q + d2]``, ``r = p − q`` [mm]: the interior
    minimiser, else one parameter clamped to an end and the other re-solved (``constraints`` module docstring)."""
    a = d1x * d1x + d1y * d1y + d1z * d1z
    e = d2x * d2x + d2y * d2y + d2z * d2z
    b = d1x * d2x + d1y * d2y + d1z * d2z
    cc = d1x * rx + d1y * ry + d1z * rz
    f = d2x * rx + d2y * ry + d2z * rz
    denom = a * e - b * b
    parallel = denom <= 1e-14 * a * e
    # every candidate first, then selects (as numpy.where): a division inside a branch would stop the SIMD loops
    s_inner = (b * f - cc * e) / denom
    s_low = _clamp01(-cc / a)
    s_high = _clamp01((b - cc) / a)
    s = 0.0 if parallel else _clamp01(s_inner)
    t = (b * s + f) / e
    s = s_low if t < 0.0 else (s_high if t > 1.0 else s)
    t = _clamp01(t)
    dx = rx + s * d1x - t * d2x
    dy = ry + s * d1y - t * d2y
    dz = rz + s * d1z - t * d2z
    return math.sqrt(dx * dx + dy * dy + dz * dz)


def _rotations(poses, start, nb, pos, r, finite):
    """Positions (3, B), rotations ``R = Rz(c)·Ry(b)·Rx(a)`` (9, B; ``frames.rotation_matrix``) and finiteness."""
    for k in range(nb):
        i = start + k
        px, py, pz = poses[i, 0], poses[i, 1], poses[i, 2]
        a_, b_, c_ = poses[i, 3], poses[i, 4], poses[i, 5]
        finite[k] = (
            math.isfinite(px) and math.isfinite(py) and math.isfinite(pz)
            and math.isfinite(a_) and math.isfinite(b_) and math.isfinite(c_)
        )  # fmt: skip
        # untilted programs have zero angles: cos 0 = 1 and sin ±0 = ±0 exactly, without the library calls
        ca = 1.0 if a_ == 0.0 else math.cos(a_)
        sa = a_ if a_ == 0.0 else math.sin(a_)
        cb = 1.0 if b_ == 0.0 else math.cos(b_)
        sb = b_ if b_ == 0.0 else math.sin(b_)
        cc = 1.0 if c_ == 0.0 else math.cos(c_)
        sc = c_ if c_ == 0.0 else math.sin(c_)
        pos[0, k] = px
        pos[1, k] = py
        pos[2, k] = pz
        r[0, k] = cc * cb
        r[1, k] = cc * sb * sa - sc * ca
        r[2, k] = cc * sb * ca + sc * sa
        r[3, k] = sc * cb
        r[4, k] = sc * sb * sa + cc * ca
        r[5, k] = sc * sb * ca - cc * sa
        r[6, k] = -sb
        r[7, k] = cb * sa
        r[8, k] = cb * ca


def _stiffness_block(
    nb, t, pos, r, base, rel_c, rel_p, scalars, ratio2, truss, phi_pp, phi_tp, phi_tt, jac, jk, ks, u, lens, low,
    chol, w, comp, rc, valid, acc, acc2, inv, z, t3, phi_tu, smat, st,
):  # fmt: skip
    """3×3 compliance at the load point, machine frame, into ``comp`` (9, B); ``valid`` (B,) (module docstring)."""
    constant_law = scalars[0] != 0.0
    k1, slope, l2, k2, min_len = scalars[1], scalars[2], scalars[3], scalars[4], scalars[8]
    for k in range(nb):
        valid[k] = True
    for s in range(6):
        b0, b1, b2 = base[s, 0], base[s, 1], base[s, 2]
        c0, c1, c2 = rel_c[s, 0], rel_c[s, 1], rel_c[s, 2]
        rx, ry, rz = rel_p[t, s, 0], rel_p[t, s, 1], rel_p[t, s, 2]
        for k in range(nb):
            # strut vector in the platform frame: Rᵀ·l = rel_c + Rᵀ·(tip − b)
            d0 = pos[0, k] - b0
            d1 = pos[1, k] - b1
            d2 = pos[2, k] - b2
            lp0 = c0 + r[0, k] * d0 + r[3, k] * d1 + r[6, k] * d2
            lp1 = c1 + r[1, k] * d0 + r[4, k] * d1 + r[7, k] * d2
            lp2 = c2 + r[2, k] * d0 + r[5, k] * d1 + r[8, k] * d2
            length = math.sqrt(lp0 * lp0 + lp1 * lp1 + lp2 * lp2)
            inv_l = 1.0 / length
            u0 = lp0 * inv_l
            u1 = lp1 * inv_l
            u2 = lp2 * inv_l
            u[3 * s, k] = u0
            u[3 * s + 1, k] = u1
            u[3 * s + 2, k] = u2
            j3 = ry * u2 - rz * u1
            j4 = rz * u0 - rx * u2
            j5 = rx * u1 - ry * u0
            jac[s, k] = u0
            jac[6 + s, k] = u1
            jac[12 + s, k] = u2
            jac[18 + s, k] = j3
            jac[24 + s, k] = j4
            jac[30 + s, k] = j5
            kk = k1 if constant_law else slope * (length - l2) + k2
            ks[s, k] = kk
            jk[s, k] = u0 * kk
            jk[6 + s, k] = u1 * kk
            jk[12 + s, k] = u2 * kk
            jk[18 + s, k] = j3 * kk
            jk[24 + s, k] = j4 * kk
            jk[30 + s, k] = j5 * kk
            lens[s, k] = length
            valid[k] = valid[k] & (length > min_len)
    # K = Jᵀ diag(k) J, lower triangle
    for a in range(6):
        for b in range(a + 1):
            row = 6 * a + b
            for k in range(nb):
                low[row, k] = jk[6 * a, k] * jac[6 * b, k]
            for s in range(1, 6):
                for k in range(nb):
                    low[row, k] += jk[6 * a + s, k] * jac[6 * b + s, k]
    # Cholesky; acc2 holds the pivot threshold ratio²·max|K_ii|
    for k in range(nb):
        scale = abs(low[0, k])
        fin = math.isfinite(scale)
        for i in range(1, 6):
            v = abs(low[7 * i, k])
            fin = fin & math.isfinite(v)
            scale = v if v > scale else scale
        valid[k] = valid[k] & fin
        acc2[k] = ratio2 * scale
    for j in range(6):
        for k in range(nb):
            acc[k] = low[7 * j, k]
        for p in range(j):
            for k in range(nb):
                acc[k] = acc[k] - chol[6 * j + p, k] * chol[6 * j + p, k]
        for k in range(nb):
            valid[k] = valid[k] & (acc[k] > acc2[k])
            djj = math.sqrt(acc[k])
            chol[7 * j, k] = djj
            inv[k] = 1.0 / djj
        for i in range(j + 1, 6):
            for k in range(nb):
                acc[k] = low[6 * i + j, k]
            for p in range(j):
                for k in range(nb):
                    acc[k] = acc[k] - chol[6 * i + p, k] * chol[6 * j + p, k]
            for k in range(nb):
                chol[6 * i + j, k] = acc[k] * inv[k]
    # W = L⁻¹·E (E: the first three unit columns); W is lower-trapezoidal, so the sums start at p = j
    for i in range(6):
        for k in range(nb):
            inv[k] = 1.0 / chol[7 * i, k]
        for j in range(3):
            for k in range(nb):
                acc[k] = 0.0
            for p in range(j, i):
                for k in range(nb):
                    acc[k] += chol[6 * i + p, k] * w[3 * p + j, k]
            delta = 1.0 if i == j else 0.0
            for k in range(nb):
                w[3 * i + j, k] = (delta - acc[k]) * inv[k]
    for a in range(3):
        for b in range(3):
            for k in range(nb):
                acc[k] = w[a, k] * w[b, k]
            for i in range(1, 6):
                for k in range(nb):
                    acc[k] += w[3 * i + a, k] * w[3 * i + b, k]
            for k in range(nb):
                comp[3 * a + b, k] = acc[k]
    if truss:
        _platform_block(nb, t, chol, w, jac, ks, u, phi_pp, phi_tp, phi_tt, comp, acc, inv, z, t3, phi_tu, smat, st)
    # machine frame: C_m = R·C·Rᵀ
    for a in range(3):
        for b in range(3):
            for k in range(nb):
                rc[3 * a + b, k] = (
                    r[3 * a, k] * comp[b, k] + r[3 * a + 1, k] * comp[3 + b, k] + r[3 * a + 2, k] * comp[6 + b, k]
                )
    for a in range(3):
        for b in range(a, 3):
            for k in range(nb):
                v = rc[3 * a, k] * r[3 * b, k] + rc[3 * a + 1, k] * r[3 * b + 1, k] + rc[3 * a + 2, k] * r[3 * b + 2, k]
                valid[k] = valid[k] & math.isfinite(v)
                comp[3 * a + b, k] = v
                comp[3 * b + a, k] = v


def _platform_block(nb, t, chol, w, jac, ks, u, phi_pp, phi_tp, phi_tt, comp, acc, inv, z, t3, phi_tu, smat, st):
    """Add the platform-truss energy terms (``stiffness`` module docstring) to the rigid compliance ``comp``
    (platform frame) for a block whose poses share the tool-length row ``t``."""
    for i in range(5, -1, -1):  # Z = K⁻¹·E: Lᵀ·Z = W
        for k in range(nb):
            inv[k] = 1.0 / chol[7 * i, k]
        for j in range(3):
            for k in range(nb):
                acc[k] = 0.0
            for p in range(i + 1, 6):
                for k in range(nb):
                    acc[k] += chol[6 * p + i, k] * z[3 * p + j, k]
            for k in range(nb):
                z[3 * i + j, k] = (w[3 * i + j, k] - acc[k]) * inv[k]
    for s in range(6):  # strut tensions for the three unit loads, t = diag(k)·J·K⁻¹·E
        for j in range(3):
            for k in range(nb):
                acc[k] = 0.0
            for a in range(6):
                for k in range(nb):
                    acc[k] += jac[6 * a + s, k] * z[3 * a + j, k]
            for k in range(nb):
                t3[3 * s + j, k] = ks[s, k] * acc[k]
    for a in range(3):  # Φ_{T,P_s}·u_s
        for s in range(6):
            f0, f1, f2 = phi_tp[t, s, a, 0], phi_tp[t, s, a, 1], phi_tp[t, s, a, 2]
            for k in range(nb):
                phi_tu[6 * a + s, k] = 0.0 + f0 * u[3 * s, k] + f1 * u[3 * s + 1, k] + f2 * u[3 * s + 2, k]
    for i in range(6):  # S_ij = u_iᵀ·Φ_ij·u_j
        for j in range(6):
            for k in range(nb):
                acc[k] = 0.0
            for a in range(3):
                f0, f1, f2 = phi_pp[t, i, j, a, 0], phi_pp[t, i, j, a, 1], phi_pp[t, i, j, a, 2]
                for k in range(nb):
                    vu = 0.0 + f0 * u[3 * j, k] + f1 * u[3 * j + 1, k] + f2 * u[3 * j + 2, k]
                    acc[k] += u[3 * i + a, k] * vu
            for k in range(nb):
                smat[6 * i + j, k] = acc[k]
    for i in range(6):
        for b in range(3):
            for k in range(nb):
                acc[k] = 0.0
            for j in range(6):
                for k in range(nb):
                    acc[k] += smat[6 * i + j, k] * t3[3 * j + b, k]
            for k in range(nb):
                st[3 * i + b, k] = acc[k]
    for a in range(3):
        for b in range(3):
            f = phi_tt[t, a, b]
            for k in range(nb):
                energy = 0.0
                cross_ab = 0.0
                cross_ba = 0.0
                for s in range(6):
                    energy += t3[3 * s + a, k] * st[3 * s + b, k]
                    cross_ab += phi_tu[6 * a + s, k] * t3[3 * s + b, k]
                    cross_ba += phi_tu[6 * b + s, k] * t3[3 * s + a, k]
                comp[3 * a + b, k] = comp[3 * a + b, k] + (energy - cross_ab - cross_ba + f)


def _constraints_block(
    nb, start, pos, r, finite, base, rel_c, n_base, n_plat, lmin, lmax, half, tb_max, tp_max, pairs, pair_r, scalars,
    want, do_values, lv, uc, rjv, clen, cosv, jc, margins, tbmax, tpmax, dmin, kappa, acc, out_tb, out_tp, out_dist,
    qr, xinv, gram, d, e, v, p, lam, lam2, t1, t2, t3, t4, done,
):  # fmt: skip
    """Constraint values and margins 0–3 and κ of a block (``constraints`` module docstring)."""
    nan = math.nan
    diameter, radius = scalars[5], scalars[6]
    npairs = pairs.shape[0]
    for s in range(6):
        c0, c1, c2 = rel_c[s, 0], rel_c[s, 1], rel_c[s, 2]
        b0, b1, b2 = base[s, 0], base[s, 1], base[s, 2]
        for k in range(nb):
            # strut vectors in the machine frame, l = tip + R·rel − b; rel turned, for the Jacobian
            rj0 = c0 * r[0, k] + c1 * r[1, k] + c2 * r[2, k]
            rj1 = c0 * r[3, k] + c1 * r[4, k] + c2 * r[5, k]
            rj2 = c0 * r[6, k] + c1 * r[7, k] + c2 * r[8, k]
            l0 = rj0 + (pos[0, k] - b0)
            l1 = rj1 + (pos[1, k] - b1)
            l2 = rj2 + (pos[2, k] - b2)
            length = math.sqrt(l0 * l0 + l1 * l1 + l2 * l2)
            inv_l = 1.0 / length
            lv[3 * s, k] = l0
            lv[3 * s + 1, k] = l1
            lv[3 * s + 2, k] = l2
            uc[3 * s, k] = l0 * inv_l
            uc[3 * s + 1, k] = l1 * inv_l
            uc[3 * s + 2, k] = l2 * inv_l
            rjv[3 * s, k] = rj0
            rjv[3 * s + 1, k] = rj1
            rjv[3 * s + 2, k] = rj2
            clen[s, k] = length
    for q in range(4):
        for k in range(nb):
            margins[q, k] = nan
    for k in range(nb):
        tbmax[k] = nan
        tpmax[k] = nan
        dmin[k] = nan
        kappa[k] = nan
    if want[0]:
        for k in range(nb):
            acc[k] = math.inf
        for s in range(6):
            lo, hi, h = lmin[s], lmax[s], half[s]
            for k in range(nb):
                slack = _nanmin(clen[s, k] - lo, hi - clen[s, k]) / h
                acc[k] = _nanmin(acc[k], slack)
        for k in range(nb):
            margins[0, k] = acc[k]
    for kind in (1, 2):
        if not want[kind]:
            if do_values:
                for k in range(nb):
                    for s in range(6):
                        if kind == 1:
                            out_tb[start + k, s] = nan
                        else:
                            out_tp[start + k, s] = nan
            continue
        limits = tb_max if kind == 1 else tp_max
        for s in range(6):
            if kind == 1:
                f0, f1, f2 = n_base[s, 0], n_base[s, 1], n_base[s, 2]
                for k in range(nb):
                    cosv[s, k] = uc[3 * s, k] * f0 + uc[3 * s + 1, k] * f1 + uc[3 * s + 2, k] * f2
            else:
                # u·(R·n_p) = (Rᵀ·u)·n_p
                f0, f1, f2 = n_plat[s, 0], n_plat[s, 1], n_plat[s, 2]
                for k in range(nb):
                    x0, x1, x2 = uc[3 * s, k], uc[3 * s + 1, k], uc[3 * s + 2, k]
                    cosv[s, k] = (
                        (x0 * r[0, k] + x1 * r[3, k] + x2 * r[6, k]) * f0
                        + (x0 * r[1, k] + x1 * r[4, k] + x2 * r[7, k]) * f1
                        + (x0 * r[2, k] + x1 * r[5, k] + x2 * r[8, k]) * f2
                    )
        same = True
        for s in range(1, 6):
            same = same and limits[s] == limits[0]
        if same and not do_values:
            # one limit: the smallest margin is the largest angle, the acos of the smallest cosine
            for k in range(nb):
                c = cosv[0, k]
                for s in range(1, 6):
                    c = _nanmin(c, cosv[s, k])
                acc[k] = _clip1(c)
            lim = limits[0]
            for k in range(nb):
                theta = math.acos(acc[k])
                margins[kind, k] = (lim - theta) / lim
                if kind == 1:
                    tbmax[k] = theta * _DEG_PER_RAD
                else:
                    tpmax[k] = theta * _DEG_PER_RAD
            continue
        for k in range(nb):
            m = math.inf
            big = -math.inf
            for s in range(6):
                theta = math.acos(_clip1(cosv[s, k]))
                m = _nanmin(m, (limits[s] - theta) / limits[s])
                big = _nanmax(big, theta)
                if do_values:
                    if kind == 1:
                        out_tb[start + k, s] = theta
                    else:
                        out_tp[start + k, s] = theta
            margins[kind, k] = m
            if kind == 1:
                tbmax[k] = big * _DEG_PER_RAD
            else:
                tpmax[k] = big * _DEG_PER_RAD
    if want[3]:
        for k in range(nb):
            acc[k] = math.inf
        for q in range(npairs):
            si, sj = pairs[q, 0], pairs[q, 1]
            rx, ry, rz = pair_r[q, 0], pair_r[q, 1], pair_r[q, 2]
            for k in range(nb):
                dist = _segment_distance(
                    lv[3 * si, k], lv[3 * si + 1, k], lv[3 * si + 2, k], lv[3 * sj, k], lv[3 * sj + 1, k],
                    lv[3 * sj + 2, k], rx, ry, rz,
                )  # fmt: skip
                acc[k] = _nanmin(acc[k], dist)
                t1[k] = dist
            if do_values:
                for k in range(nb):
                    out_dist[start + k, q] = t1[k]
        for k in range(nb):
            dmin[k] = acc[k] if npairs else nan
            margins[3, k] = (acc[k] - diameter) / radius if npairs else nan
    elif do_values:
        for k in range(nb):
            for q in range(npairs):
                out_dist[start + k, q] = nan
    if want[4]:
        inv_r = 1.0 / radius
        for s in range(6):  # the unit-free Jacobian Ĵ, rows [u, (r × u)/ρ̄]
            for k in range(nb):
                x0, x1, x2 = rjv[3 * s, k], rjv[3 * s + 1, k], rjv[3 * s + 2, k]
                u0, u1, u2 = uc[3 * s, k], uc[3 * s + 1, k], uc[3 * s + 2, k]
                jc[6 * s, k] = u0
                jc[6 * s + 1, k] = u1
                jc[6 * s + 2, k] = u2
                jc[6 * s + 3, k] = (x1 * u2 - x2 * u1) * inv_r
                jc[6 * s + 4, k] = (x2 * u0 - x0 * u2) * inv_r
                jc[6 * s + 5, k] = (x0 * u1 - x1 * u0) * inv_r
        _condition_block(nb, jc, kappa, qr, xinv, gram, d, e, v, p, lam, lam2, t1, t2, t3, t4, done)


def _condition_block(nb, a, kappa, qr, x, gram, d, e, v, p, lam, lam2, t1, t2, t3, t4, done):
    """κ of the 6×6 matrices of a block (rows of ``a`` (36, B); module docstring) into ``kappa``."""
    # t4: the sum of the entries, finite exactly when every entry is (they are O(1): no overflow)
    for k in range(nb):
        t4[k] = 0.0
    for q in range(36):
        for k in range(nb):
            qr[q, k] = a[q, k]
            t4[k] += a[q, k]
    # Householder QR: column j is reflected onto alpha·e_j; R (upper) stays in qr
    for j in range(5):
        for k in range(nb):
            t1[k] = 0.0
        for i in range(j + 1, 6):
            for k in range(nb):
                t1[k] += qr[6 * i + j, k] * qr[6 * i + j, k]
        for k in range(nb):
            x0 = qr[7 * j, k]
            norm = math.sqrt(x0 * x0 + t1[k])
            alpha = -norm if x0 >= 0.0 else norm
            v0 = x0 - alpha
            vtv = v0 * v0 + t1[k]
            beta = 2.0 / vtv  # outside the select: a division inside a branch would stop the SIMD loop
            t2[k] = beta if vtv > 1e-300 else 0.0
            t3[k] = alpha
            qr[7 * j, k] = v0  # the reflector's first entry, while the other columns are reflected
        for c in range(j + 1, 6):
            for k in range(nb):
                t1[k] = qr[7 * j, k] * qr[6 * j + c, k]
            for i in range(j + 1, 6):
                for k in range(nb):
                    t1[k] += qr[6 * i + j, k] * qr[6 * i + c, k]
            for k in range(nb):
                t1[k] *= t2[k]
            for i in range(j, 6):
                for k in range(nb):
                    qr[6 * i + c, k] -= t1[k] * qr[6 * i + j, k]
        for k in range(nb):
            qr[7 * j, k] = t3[k]
    # X = R⁻¹ (upper triangular), column by column
    for k in range(nb):
        done[k] = 0.0  # 1: R has a zero pivot
    for j in range(6):
        for k in range(nb):
            done[k] = 1.0 if qr[7 * j, k] == 0.0 else done[k]
    for j in range(6):
        for k in range(nb):
            x[7 * j, k] = 1.0 / qr[7 * j, k]
        for i in range(j - 1, -1, -1):
            for k in range(nb):
                t1[k] = qr[7 * i + 1, k] * x[6 * (i + 1) + j, k]
            for c in range(i + 2, j + 1):
                for k in range(nb):
                    t1[k] += qr[6 * i + c, k] * x[6 * c + j, k]
            for k in range(nb):
                x[6 * i + j, k] = -t1[k] * x[7 * i, k]
    # λ_max(RᵀR) = σ_max²
    for a_ in range(6):
        for b_ in range(a_, 6):
            for k in range(nb):
                t1[k] = qr[a_, k] * qr[b_, k]
            for c in range(1, a_ + 1):
                for k in range(nb):
                    t1[k] += qr[6 * c + a_, k] * qr[6 * c + b_, k]
            for k in range(nb):
                gram[6 * a_ + b_, k] = t1[k]
    _tridiagonal_block(nb, gram, d, e, v, p, t1, t2)
    _largest_eigenvalues(nb, d, e, lam, t1, t2, t3, v)
    # λ_max(X·Xᵀ) = 1/σ_min²
    for a_ in range(6):
        for b_ in range(a_, 6):
            for k in range(nb):
                t1[k] = x[6 * a_ + b_, k] * x[6 * b_ + b_, k]
            for c in range(b_ + 1, 6):
                for k in range(nb):
                    t1[k] += x[6 * a_ + c, k] * x[6 * b_ + c, k]
            for k in range(nb):
                gram[6 * a_ + b_, k] = t1[k]
    _tridiagonal_block(nb, gram, d, e, v, p, t1, t2)
    _largest_eigenvalues(nb, d, e, lam2, t1, t2, t3, v)
    for k in range(nb):
        kap = math.sqrt(lam[k] * lam2[k])
        # an exactly singular R, or one so close that X·Xᵀ overflows: κ = inf
        kap = kap if (done[k] == 0.0 and kap < math.inf) else math.inf
        kappa[k] = kap if math.isfinite(t4[k]) else math.nan


def _tridiagonal_block(nb, a, d, e, v, p, t1, t2):
    """Householder reduction of the symmetric 6×6 matrices of a block to tridiagonal form: diagonals ``d`` (6, B),
    sub-diagonals ``e`` (5, B). Only the upper triangle of ``a`` (36, B) is read and updated (overwritten)."""
    for kk in range(4):
        # x: column kk below the diagonal, read as row kk right of it
        for k in range(nb):
            t1[k] = 0.0
        for i in range(kk + 2, 6):
            for k in range(nb):
                t1[k] += a[6 * kk + i, k] * a[6 * kk + i, k]
        for k in range(nb):
            x0 = a[7 * kk + 1, k]
            norm = math.sqrt(x0 * x0 + t1[k])
            alpha = -norm if x0 >= 0.0 else norm
            e[kk, k] = alpha
            v0 = x0 - alpha
            v[kk + 1, k] = v0
            vtv = v0 * v0 + t1[k]
            beta = 2.0 / vtv
            t1[k] = beta if vtv > 1e-300 else 0.0
        for i in range(kk + 2, 6):
            for k in range(nb):
                v[i, k] = a[6 * kk + i, k]
        for i in range(kk + 1, 6):  # p = β·A·v over the trailing block
            for k in range(nb):
                p[i, k] = 0.0
            for j in range(kk + 1, 6):
                q = 6 * i + j if i <= j else 6 * j + i
                for k in range(nb):
                    p[i, k] += a[q, k] * v[j, k]
            for k in range(nb):
                p[i, k] *= t1[k]
        for k in range(nb):
            t2[k] = 0.0
        for i in range(kk + 1, 6):
            for k in range(nb):
                t2[k] += v[i, k] * p[i, k]
        for k in range(nb):
            t2[k] *= 0.5 * t1[k]
        for i in range(kk + 1, 6):  # w = p − (β/2·vᵀp)·v; A ← A − v·wᵀ − w·vᵀ
            for k in range(nb):
                p[i, k] -= t2[k] * v[i, k]
        for i in range(kk + 1, 6):
            for j in range(i, 6):
                q = 6 * i + j
                for k in range(nb):
                    a[q, k] = a[q, k] - v[i, k] * p[j, k] - p[i, k] * v[j, k]
        for k in range(nb):
            d[kk, k] = a[7 * kk, k]
    for k in range(nb):
        d[4, k] = a[28, k]
        d[5, k] = a[35, k]
        e[4, k] = a[29, k]


def _largest_eigenvalues(nb, d, e, out, up, xs, done, b2):
    """Largest eigenvalue of the symmetric tridiagonals of a block (``d`` (6, B) diagonals, overwritten by the
    scaled ones; ``e`` (5, B) sub-diagonals) by Laguerre's method from above (module docstring), into ``out``."""
    m = 6
    for k in range(nb):
        frob2 = d[0, k] * d[0, k]
        for i in range(1, 6):
            frob2 += d[i, k] * d[i, k]
        for i in range(5):
            frob2 += 2.0 * (e[i, k] * e[i, k])
        frob = math.sqrt(frob2)
        lower = frob / math.sqrt(6.0)
        gersh = d[0, k] + abs(e[0, k])
        for i in range(1, 5):
            gersh = max(gersh, d[i, k] + abs(e[i - 1, k]) + abs(e[i, k]))
        gersh = max(gersh, d[5, k] + abs(e[4, k]))
        for i in range(6):
            lower = max(lower, d[i, k])
        upper = max(min(frob, gersh), lower)
        up[k] = upper
        xs[k] = 1.0
        done[k] = 0.0
        out[k] = math.nan
    for i in range(6):
        for k in range(nb):
            d[i, k] = d[i, k] / up[k]
    for i in range(5):
        for k in range(nb):
            sc = e[i, k] / up[k]
            b2[i, k] = sc * sc
    for _ in range(_SIMD_LAGUERRE_STEPS):
        live_lanes = 0.0
        for k in range(nb):
            live_lanes += 1.0 - done[k]
        if live_lanes == 0.0:
            break
        for k in range(nb):
            x = xs[k]
            p0 = 1.0
            p1 = x - d[0, k]
            dp0 = 0.0
            dp1 = 1.0
            hp0 = 0.0
            hp1 = 0.0
            above = p1 > 0.0
            for i in range(1, 6):  # leading minors of xI − T and their derivatives
                a = x - d[i, k]
                b = b2[i - 1, k]
                p2 = a * p1 - b * p0
                dp2 = p1 + a * dp1 - b * dp0
                hp2 = 2.0 * dp1 + a * hp1 - b * hp0
                above = above & (p2 > 0.0)
                p0 = p1
                p1 = p2
                dp0 = dp1
                dp1 = dp2
                hp0 = hp1
                hp1 = hp2
            g = dp1 / p1
            h = g * g - hp1 / p1
            disc = math.sqrt(max((m - 1) * (m * h - g * g), 0.0))
            step = m / (g + disc)
            new = x - step
            settled = m / abs(g) - step <= _LAGUERRE_TOLERANCE * abs(new)
            live = done[k] == 0.0
            # an iterate at or below the root (rounding) is within rounding of it: taken
            finished = live & ((not above) | settled)
            out[k] = (x if not above else new) * up[k] if finished else out[k]
            done[k] = 1.0 if finished else done[k]
            xs[k] = new if (live & above & (not settled)) else x
    for k in range(nb):
        if done[k] == 0.0 and math.isfinite(up[k]):
            out[k] = _largest_one(d, b2, k, xs[k]) * up[k]


def _largest_one(d, b2, k, x):
    """Go on with Laguerre from ``x`` for pose ``k`` of a block (scaled), then bisection (module docstring)."""
    m = 6
    for _ in range(_LAGUERRE_STEPS):
        p0 = 1.0
        p1 = x - d[0, k]
        dp0 = 0.0
        dp1 = 1.0
        hp0 = 0.0
        hp1 = 0.0
        above = p1 > 0.0
        for i in range(1, 6):
            a = x - d[i, k]
            b = b2[i - 1, k]
            p2 = a * p1 - b * p0
            dp2 = p1 + a * dp1 - b * dp0
            hp2 = 2.0 * dp1 + a * hp1 - b * hp0
            above = above and p2 > 0.0
            p0, p1, dp0, dp1, hp0, hp1 = p1, p2, dp1, dp2, hp1, hp2
        if not above:
            return x
        g = dp1 / p1
        h = g * g - hp1 / p1
        disc = math.sqrt(max((m - 1) * (m * h - g * g), 0.0))
        step = m / (g + disc)
        new = x - step
        if m / abs(g) - step <= _LAGUERRE_TOLERANCE * abs(new):
            return new
        x = new
    lo = 0.0
    hi = x
    for _ in range(_BISECTION_STEPS):
        mid = 0.5 * (lo + hi)
        p0 = 1.0
        p1 = mid - d[0, k]
        above = p1 > 0.0
        for i in range(1, 6):
            p2 = (mid - d[i, k]) * p1 - b2[i - 1, k] * p0
            above = above and p2 > 0.0
            p0, p1 = p1, p2
        if above:
            hi = mid
        else:
            lo = mid
    return 0.5 * (lo + hi)


def _finish_block(
    nb, start, finite, tool_index, dirs, scalars, do_stiffness, valid, lens, ks, comp, want, margins, tbmax, tpmax,
    dmin, kappa, clen, out_lengths, out_kstrut, out_valid, out_comp, out_kload, out_kmin, out_margins,
    out_min_margin, out_binding, out_reachable, out_tbmax, out_tpmax, out_dmin, out_kappa, out_clen,
):  # fmt: skip
    """Per pose: the stiffness along the load and the weakest one, the singularity margin, reachability and the
    binding code; every asked-for output row of the block (an output is asked for when it is not empty)."""
    nan = math.nan
    log_kmax = scalars[7]
    do_cons = want[0] or want[1] or want[2] or want[3] or want[4]
    do_values = out_clen.shape[0] > 0
    for k in range(nb):
        i = start + k
        ok_pose = finite[k]
        ok = False
        if do_stiffness:
            usable = ok_pose and tool_index[i] >= 0
            ok = usable and valid[k]
            if out_valid.shape[0]:
                out_valid[i] = ok
            if out_lengths.shape[0]:
                for s in range(6):
                    out_lengths[i, s] = lens[s, k] if usable else nan
            if out_kstrut.shape[0]:
                for s in range(6):
                    out_kstrut[i, s] = ks[s, k] if usable else nan
            c00 = comp[0, k] if ok else nan
            c11 = comp[4, k] if ok else nan
            c22 = comp[8, k] if ok else nan
            c01 = comp[1, k] if ok else nan
            c02 = comp[2, k] if ok else nan
            c12 = comp[5, k] if ok else nan
            if out_comp.shape[0]:
                for q in range(9):
                    out_comp[i, q // 3, q % 3] = comp[q, k] if ok else nan
            if out_kload.shape[0]:
                x, y, z = dirs[i, 0], dirs[i, 1], dirs[i, 2]
                # dᵀ·C·d / |d|² (TipStiffness.along)
                quad = (
                    x * x * c00 + y * y * c11 + z * z * c22
                    + 2.0 * (x * y * c01 + x * z * c02 + y * z * c12)
                )  # fmt: skip
                norm2 = x * x + y * y + z * z
                out_kload[i] = norm2 / quad if (norm2 > 0.0 and quad > 0.0) else nan
            if out_kmin.shape[0]:
                # 1/λ_max of the symmetric 3×3 C, trigonometric solution of the characteristic cubic
                q = (c00 + c11 + c22) / 3.0
                p1 = c01 * c01 + c02 * c02 + c12 * c12
                e0, e1, e2 = c00 - q, c11 - q, c22 - q
                pp = math.sqrt((e0 * e0 + e1 * e1 + e2 * e2 + 2.0 * p1) / 6.0)
                inv_p = 1.0 / pp if pp > 0.0 else 0.0
                b00, b11, b22 = e0 * inv_p, e1 * inv_p, e2 * inv_p
                b01, b02, b12 = c01 * inv_p, c02 * inv_p, c12 * inv_p
                det_half = 0.5 * (
                    b00 * (b11 * b22 - b12 * b12) - b01 * (b01 * b22 - b12 * b02) + b02 * (b01 * b12 - b11 * b02)
                )
                phi = math.acos(_clip1(det_half)) / 3.0
                largest = q + 2.0 * pp * math.cos(phi)
                out_kmin[i] = 1.0 / largest if (ok and largest > 0.0) else nan
        if not do_cons:
            continue
        if not ok_pose:
            if out_margins.shape[1]:
                for kind in range(5):
                    out_margins[kind, i] = nan
            if out_min_margin.shape[0]:
                out_min_margin[i] = -math.inf
            if out_binding.shape[0]:
                out_binding[i] = 5
            if out_reachable.shape[0]:
                out_reachable[i] = False
            if out_tbmax.shape[0]:
                out_tbmax[i] = nan
            if out_tpmax.shape[0]:
                out_tpmax[i] = nan
            if out_dmin.shape[0]:
                out_dmin[i] = nan
            if out_kappa.shape[0]:
                out_kappa[i] = nan
            if do_values:
                for s in range(6):
                    out_clen[i, s] = nan
            continue
        kap = kappa[k]
        m4 = (log_kmax - math.log(kap)) / log_kmax if want[4] else nan
        # reachable: every asked-for margin ≥ 0; binding: the smallest margin, an undefined (NaN) one counting first
        inside = True
        code = 0
        best = math.inf
        first = True
        for kind in range(5):
            m = margins[kind, k] if kind < 4 else m4
            if out_margins.shape[1]:
                out_margins[kind, i] = m if want[kind] else nan
            if not want[kind]:
                continue
            if not m >= 0.0:
                inside = False
            key = -math.inf if m != m else m
            if first or key < best:
                best = key
                code = kind
                first = False
        if do_stiffness and inside and not ok:
            code = 6
        if out_min_margin.shape[0]:
            out_min_margin[i] = best if (ok or not do_stiffness) else -math.inf
        if out_binding.shape[0]:
            out_binding[i] = code
        if out_reachable.shape[0]:
            out_reachable[i] = inside and (ok or not do_stiffness)
        if out_tbmax.shape[0]:
            out_tbmax[i] = tbmax[k]
        if out_tpmax.shape[0]:
            out_tpmax[i] = tpmax[k]
        if out_dmin.shape[0]:
            out_dmin[i] = dmin[k]
        if out_kappa.shape[0]:
            out_kappa[i] = kap
        if do_values:
            for s in range(6):
                out_clen[i, s] = clen[s, k]


def _pose_kernel(
    lo, hi, poses, dirs, tool_index, rel_p, phi_pp, phi_tp, phi_tt, base, rel_c, n_base, n_plat, lmin, lmax, half,
    tb_max, tp_max, pairs, pair_r, scalars, ratio2, do_stiffness, truss, want, out_lengths, out_kstrut, out_valid,
    out_comp, out_kload, out_kmin, out_margins, out_min_margin, out_binding, out_reachable, out_tbmax, out_tpmax,
    out_dmin, out_kappa, out_clen, out_tb, out_tp, out_dist,
):  # fmt: skip
    """Rows ``lo:hi`` of every asked-for output (module docstring), block by block; a block's poses share a tool
    length."""
    bsz = BLOCK
    do_cons = want[0] or want[1] or want[2] or want[3] or want[4]
    do_values = out_tb.shape[0] > 0
    f = np.empty
    pos, r, finite, valid = f((3, bsz)), f((9, bsz)), f(bsz, dtype=np.bool_), f(bsz, dtype=np.bool_)
    jac, jk, ks, u, lens = f((36, bsz)), f((36, bsz)), f((6, bsz)), f((18, bsz)), f((6, bsz))
    low, chol, w, comp, rc = f((36, bsz)), f((36, bsz)), f((18, bsz)), f((9, bsz)), f((9, bsz))
    acc, acc2, inv = f(bsz), f(bsz), f(bsz)
    z, t3s, phi_tu, smat, st = f((18, bsz)), f((18, bsz)), f((18, bsz)), f((36, bsz)), f((18, bsz))
    lv, uc, rjv, clen, cosv, jc = f((18, bsz)), f((18, bsz)), f((18, bsz)), f((6, bsz)), f((6, bsz)), f((36, bsz))
    margins, tbmax, tpmax, dmin, kappa = f((4, bsz)), f(bsz), f(bsz), f(bsz), f(bsz)
    qr, xinv, gram = f((36, bsz)), f((36, bsz)), f((36, bsz))
    d, e, v, p = f((6, bsz)), f((5, bsz)), f((6, bsz)), f((6, bsz))
    lam, lam2, t1, t2, t3, t4, done = f(bsz), f(bsz), f(bsz), f(bsz), f(bsz), f(bsz), f(bsz)
    start = lo
    while start < hi:
        stop = min(start + bsz, hi)
        t = tool_index[start]
        for i in range(start + 1, stop):
            if tool_index[i] != t:
                stop = i
                break
        nb = stop - start
        _rotations(poses, start, nb, pos, r, finite)
        if do_stiffness:
            row = t if t >= 0 else 0  # a non-finite tool length: any row, the results are discarded
            _stiffness_block(
                nb, row, pos, r, base, rel_c, rel_p, scalars, ratio2, truss, phi_pp, phi_tp, phi_tt, jac, jk, ks,
                u, lens, low, chol, w, comp, rc, valid, acc, acc2, inv, z, t3s, phi_tu, smat, st,
            )  # fmt: skip
        if do_cons:
            _constraints_block(
                nb, start, pos, r, finite, base, rel_c, n_base, n_plat, lmin, lmax, half, tb_max, tp_max, pairs,
                pair_r, scalars, want, do_values, lv, uc, rjv, clen, cosv, jc, margins, tbmax, tpmax, dmin, kappa,
                acc, out_tb, out_tp, out_dist, qr, xinv, gram, d, e, v, p, lam, lam2, t1, t2, t3, t4, done,
            )  # fmt: skip
        _finish_block(
            nb, start, finite, tool_index, dirs, scalars, do_stiffness, valid, lens, ks, comp, want, margins, tbmax,
            tpmax, dmin, kappa, clen, out_lengths, out_kstrut, out_valid, out_comp, out_kload, out_kmin, out_margins,
            out_min_margin, out_binding, out_reachable, out_tbmax, out_tpmax, out_dmin, out_kappa, out_clen,
        )  # fmt: skip
        start = stop

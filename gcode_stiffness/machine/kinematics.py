"""Inverse (closed form) and forward (Newton) kinematics, batched over N poses.

A pose is the tool tip (the machine file's ``tool_tip``, the controlled point) in the machine frame:
``(x, y, z, a, b, c)`` [mm, rad], ``R = Rz(c)·Ry(b)·Rx(a)``. The platform frame's origin then sits at
``tip − R·tool_tip`` and platform joint ``i`` at ``R·p_i + origin`` (Clinton et al. 1996, eqs. 7–12;
Masory & Wang 1994, eqs. 2–3).

Twists are ``[v; ω]`` (translation first): ``v`` the velocity of the tool tip, ``ω`` the angular
velocity, both in the machine frame. The strut Jacobian maps a twist at the tip to strut length rates.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gcode_stiffness.frames import angles_from_rotation, as_poses, rotation_matrix
from gcode_stiffness.machine.spec import MachineSpec

Array = NDArray[np.float64]


@dataclass(frozen=True)
class StrutState:
    """The struts at N poses (result of :func:`inverse_kinematics`).

    Attributes
    ----------
    rotation : ndarray, shape (N, 3, 3)
        ``platform2machine`` rotation.
    platform_origin_in_machine : ndarray, shape (N, 3)
        Origin of the platform frame [mm].
    tip_in_machine : ndarray, shape (N, 3)
        The tool tip [mm].
    platform_joints_in_machine : ndarray, shape (N, 6, 3)
        Platform joint centres [mm].
    strut_vectors_in_machine : ndarray, shape (N, 6, 3)
        From base joint to platform joint [mm] (Masory & Wang's ``l_i``, eq. 2).
    lengths : ndarray, shape (N, 6)
        Strut lengths [mm].
    strut_dirs_in_machine : ndarray, shape (N, 6, 3)
        Unit strut directions, base → platform.
    """

    rotation: Array
    platform_origin_in_machine: Array
    tip_in_machine: Array
    platform_joints_in_machine: Array
    strut_vectors_in_machine: Array
    lengths: Array
    strut_dirs_in_machine: Array


def inverse_kinematics(machine: MachineSpec, poses: ArrayLike) -> StrutState:
    """Strut vectors, lengths and directions at N tool-tip poses.

    Parameters
    ----------
    machine : MachineSpec
    poses : array_like, shape (N, 6) or (N, 3)
        Tool-tip poses, machine frame [mm, rad].

    Returns
    -------
    StrutState

    Notes
    -----
    ``l_i = R·p_i + q − b_i`` and ``L_i = |l_i|`` (Masory & Wang 1994, eqs. 2–3; Clinton et al. 1996,
    eqs. 10–12), with ``q = tip − R·tool_tip``.
    """
    p = as_poses(poses)
    rot = rotation_matrix(p[:, 3], p[:, 4], p[:, 5])
    tip = p[:, :3]
    origin = tip - np.einsum("nij,j->ni", rot, machine.tool_tip)
    joints = np.einsum("nij,kj->nki", rot, machine.platform_joints) + origin[:, None, :]
    struts = joints - machine.base_joints[None, :, :]
    lengths = np.sqrt(np.einsum("nki,nki->nk", struts, struts))
    with np.errstate(invalid="ignore", divide="ignore"):
        dirs = struts / lengths[:, :, None]
    return StrutState(rot, origin, tip, joints, struts, lengths, dirs)


def strut_lengths(machine: MachineSpec, poses: ArrayLike) -> Array:
    """Strut lengths [mm] at N poses, shape (N, 6) (see :func:`inverse_kinematics`)."""
    return inverse_kinematics(machine, poses).lengths


def strut_jacobian(machine: MachineSpec, poses: ArrayLike, state: StrutState | None = None) -> Array:
    """Jacobian of the strut lengths with respect to a twist ``[v; ω]`` at the tool tip.

    Parameters
    ----------
    machine : MachineSpec
    poses : array_like, shape (N, 6)
        Tool-tip poses, machine frame [mm, rad].
    state : StrutState, optional
        The inverse kinematics of ``poses`` if already computed.

    Returns
    -------
    ndarray, shape (N, 6, 6)
        Row i is ``[u_iᵀ, (r_i × u_i)ᵀ]`` with ``u_i`` the unit strut direction and ``r_i`` the platform
        joint relative to the tip (machine frame): ``dL_i = u_i·v + (r_i × u_i)·ω`` [mm/mm, mm/rad].
        It is also the matrix whose transpose maps strut tensions to the wrench ``[f; m]`` at the tip.
    """
    st = inverse_kinematics(machine, poses) if state is None else state
    r = st.platform_joints_in_machine - st.tip_in_machine[:, None, :]
    u = st.strut_dirs_in_machine
    return np.concatenate([u, np.cross(r, u)], axis=2)


@dataclass(frozen=True)
class ForwardResult:
    """Result of :func:`forward_kinematics`.

    Attributes
    ----------
    poses : ndarray, shape (N, 6)
        Tool-tip poses [mm, rad] (the last iterate where not converged).
    converged : ndarray of bool, shape (N,)
        Every strut length matched within the tolerance.
    iterations : ndarray of int, shape (N,)
        Newton steps taken.
    residual : ndarray, shape (N,)
        Largest strut-length error at the returned pose [mm].
    """

    poses: Array
    converged: NDArray[np.bool_]
    iterations: NDArray[np.int64]
    residual: Array


def forward_kinematics(
    machine: MachineSpec,
    lengths: ArrayLike,
    guess: ArrayLike | None = None,
    *,
    tol_mm: float = 1e-9,
    max_iterations: int = 50,
) -> ForwardResult:
    """Poses with given strut lengths, by Newton iteration from a guess.

    Parameters
    ----------
    machine : MachineSpec
    lengths : array_like, shape (N, 6)
        Strut lengths [mm].
    guess : array_like, shape (N, 6) or (6,), optional
        Starting poses [mm, rad]; the machine's home pose by default. Newton converges to the assembly
        mode nearest the guess.
    tol_mm : float
        Convergence: every strut length within this of its target [mm].
    max_iterations : int
        Newton steps at most; poses that have not converged by then are flagged, not raised.

    Returns
    -------
    ForwardResult
        Never raises for an unreachable length set or a singular pose: ``converged`` is False there.

    Notes
    -----
    Each step solves ``J·δ = L_target − L(pose)`` for the twist ``δ = [δv; δω]`` at the tip and updates
    the position by ``δv`` and the orientation by the rotation vector ``δω`` (applied in the machine
    frame, ``R ← exp(δω)·R``), which keeps the iterate a proper rotation.
    """
    target = np.atleast_2d(np.asarray(lengths, dtype=float))
    n = target.shape[0]
    if guess is None:
        guess = machine.home
    pose = np.array(np.broadcast_to(as_poses(guess), (n, 6)) if np.ndim(guess) == 1 else as_poses(guess))
    tip = pose[:, :3].copy()
    rot = rotation_matrix(pose[:, 3], pose[:, 4], pose[:, 5])
    iterations = np.zeros(n, dtype=np.int64)
    active = np.all(np.isfinite(target), axis=1)
    residual = np.full(n, np.inf)
    for _ in range(max_iterations + 1):
        current = _poses_from(tip, rot)
        st = inverse_kinematics(machine, current)
        err = target - st.lengths
        residual = np.max(np.abs(err), axis=1)
        active &= ~(residual <= tol_mm)
        if not np.any(active) or _ >= max_iterations:
            break
        jac = strut_jacobian(machine, current, st)
        step, ok = solve_batched(jac[active], err[active])
        idx = np.flatnonzero(active)
        bad = idx[~ok]
        active[bad] = False
        good = idx[ok]
        step = step[ok]
        tip[good] += step[:, :3]
        rot[good] = np.einsum("nij,njk->nik", _rotvec_to_matrix(step[:, 3:]), rot[good])
        iterations[good] += 1
    poses_out = _poses_from(tip, rot)
    converged = residual <= tol_mm
    return ForwardResult(poses_out, converged, iterations, residual)


def _poses_from(tip: Array, rot: Array) -> Array:
    return np.concatenate([tip, angles_from_rotation(rot)], axis=1)


def _rotvec_to_matrix(w: Array) -> Array:
    """Rodrigues' formula, batched: rotation vectors (N, 3) [rad] → matrices (N, 3, 3)."""
    theta = np.linalg.norm(w, axis=1)
    small = theta < 1e-12
    safe = np.where(small, 1.0, theta)
    k = w / safe[:, None]
    kx = np.zeros((w.shape[0], 3, 3))
    kx[:, 0, 1], kx[:, 0, 2] = -k[:, 2], k[:, 1]
    kx[:, 1, 0], kx[:, 1, 2] = k[:, 2], -k[:, 0]
    kx[:, 2, 0], kx[:, 2, 1] = -k[:, 1], k[:, 0]
    s = np.where(small, 0.0, np.sin(theta))[:, None, None]
    c = np.where(small, 0.0, 1.0 - np.cos(theta))[:, None, None]
    return np.eye(3)[None] + s * kx + c * np.einsum("nij,njk->nik", kx, kx)


def solve_batched(a: Array, b: Array) -> tuple[Array, NDArray[np.bool_]]:
    """Solve ``a[n] · x[n] = b[n]`` for a batch, flagging singular systems instead of raising.

    Parameters
    ----------
    a : ndarray, shape (N, m, m)
    b : ndarray, shape (N, m) or (N, m, k)

    Returns
    -------
    x : ndarray, like ``b``
        NaN for singular or non-finite systems.
    ok : ndarray of bool, shape (N,)
    """
    finite = np.all(np.isfinite(a), axis=(1, 2)) & np.all(np.isfinite(b.reshape(b.shape[0], -1)), axis=1)
    scale = np.max(np.abs(np.where(np.isfinite(a), a, 0.0)), axis=(1, 2))
    det = np.linalg.det(np.where(finite[:, None, None], a, np.eye(a.shape[1])))
    m = a.shape[1]
    ok = finite & (np.abs(det) > (1e-13 * np.where(scale > 0, scale, 1.0)) ** m)
    a_safe = np.where(ok[:, None, None], a, np.eye(m))
    b_safe = np.where(ok.reshape((-1,) + (1,) * (b.ndim - 1)), b, 0.0)
    rhs = b_safe[..., None] if b.ndim == 2 else b_safe
    x = np.linalg.solve(a_safe, rhs)
    x = x[..., 0] if b.ndim == 2 else x
    x[~ok] = np.nan
    return x, ok

"""Poses, rotations and rigid transforms, batched.

Conventions (both papers, and LinuxCNC's genhexkins):

* A pose is ``(x, y, z, a, b, c)``: a position [mm] and the rotations a, b, c [rad] about the fixed
  machine X, Y and Z axes, applied in that order, so ``R = Rz(c) · Ry(b) · Rx(a)``.
* Transforms are named ``<from>2<to>``: ``platform2machine`` maps platform-frame coordinates to the
  machine frame, ``p_machine = R · p_platform + t``.
* Arrays are batch-first: poses ``(N, 6)``, rotations ``(N, 3, 3)``, transforms ``(N, 4, 4)``.

Notes
-----
Clinton et al. (1996) eq. 8 prints ``Rz·Ry·Rx`` with the yaw symbol where their text puts the roll
(first column ``cos α cos β, sin α cos β, −sin β``) and two sin/cos slips (as printed it is not
orthogonal). We use what their text and eqs. 7–10 describe, the product of the elementary rotations
about the fixed axes, which is also Masory & Wang's "roll, pitch, yaw about fixed X, Y, Z".
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]


def rotation_matrix(a: ArrayLike, b: ArrayLike, c: ArrayLike) -> Array:
    """Rotation matrices ``Rz(c) · Ry(b) · Rx(a)``.

    Parameters
    ----------
    a, b, c : array_like, shape (N,) or scalar
        Rotations about the fixed machine X, Y, Z axes [rad].

    Returns
    -------
    ndarray, shape (N, 3, 3) (or (3, 3) for scalars)
        Rotation matrices mapping platform-frame directions to the machine frame.
    """
    a, b, c = np.broadcast_arrays(np.asarray(a, float), np.asarray(b, float), np.asarray(c, float))
    ca, sa = np.cos(a), np.sin(a)
    cb, sb = np.cos(b), np.sin(b)
    cc, sc = np.cos(c), np.sin(c)
    r = np.empty((*a.shape, 3, 3))
    r[..., 0, 0] = cc * cb
    r[..., 0, 1] = cc * sb * sa - sc * ca
    r[..., 0, 2] = cc * sb * ca + sc * sa
    r[..., 1, 0] = sc * cb
    r[..., 1, 1] = sc * sb * sa + cc * ca
    r[..., 1, 2] = sc * sb * ca - cc * sa
    r[..., 2, 0] = -sb
    r[..., 2, 1] = cb * sa
    r[..., 2, 2] = cb * ca
    return r


def tool_axes(poses: ArrayLike, spindle_axis: ArrayLike = (0.0, 0.0, 1.0)) -> Array:
    """The tool axis of every pose, ``R(a, b, c)·s`` with ``R = Rz(c)·Ry(b)·Rx(a)``, without building the matrices
    (a third of the work of :func:`rotation_matrix`, none for poses without a tilt).

    Parameters
    ----------
    poses : array_like, shape (N, 6)
        Poses [mm, rad], in the frame the axes are wanted in (machine-frame poses from
        :func:`gcode_stiffness.work_offset.to_machine` give machine-frame axes).
    spindle_axis : array_like, shape (3,)
        Spindle axis in the platform frame, from the tip toward the spindle (``MachineSpec.spindle_axis``;
        default ẑ, the third column of :func:`rotation_matrix`).

    Returns
    -------
    ndarray, shape (N, 3)
        Unit tool axes (written out: a 3-axis program's yaw leaves a vertical spindle axis as it is).
    """
    p = np.asarray(poses, dtype=float)
    s = np.asarray(spindle_axis, dtype=float)
    s = s / np.linalg.norm(s)
    n = p.shape[0]
    out = np.empty((n, 3))
    a, b, c = p[:, 3], p[:, 4], p[:, 5]
    if not (np.any(a) or np.any(b)) and s[0] == 0.0 and s[1] == 0.0:
        out[:] = s  # a yaw about the spindle's own (vertical) axis does not move it
        return out
    ca, sa, cb, sb, cc, sc = np.cos(a), np.sin(a), np.cos(b), np.sin(b), np.cos(c), np.sin(c)
    # Rx(a)·s
    x1, y1, z1 = s[0], ca * s[1] - sa * s[2], sa * s[1] + ca * s[2]
    # Ry(b)·…
    x2, z2 = cb * x1 + sb * z1, -sb * x1 + cb * z1
    # Rz(c)·…
    out[:, 0] = cc * x2 - sc * y1
    out[:, 1] = sc * x2 + cc * y1
    out[:, 2] = z2
    return out


def angles_from_rotation(r: ArrayLike) -> Array:
    """Inverse of :func:`rotation_matrix`: the angles ``(a, b, c)`` [rad] of ``R = Rz(c)·Ry(b)·Rx(a)``.

    Parameters
    ----------
    r : array_like, shape (N, 3, 3)
        Rotation matrices.

    Returns
    -------
    ndarray, shape (N, 3)
        ``a, b`` in [-π, π], ``b`` in [-π/2, π/2] [rad]. At gimbal lock (``|b| = π/2``) ``a`` is set to 0.
    """
    r = np.asarray(r, float)
    b = np.arcsin(np.clip(-r[..., 2, 0], -1.0, 1.0))
    cb = np.cos(b)
    locked = np.abs(cb) < 1e-12
    a = np.where(locked, 0.0, np.arctan2(r[..., 2, 1], r[..., 2, 2]))
    c = np.where(locked, np.arctan2(-r[..., 0, 1], r[..., 1, 1]), np.arctan2(r[..., 1, 0], r[..., 0, 0]))
    return np.stack([a, b, c], axis=-1)


def as_poses(poses: ArrayLike) -> Array:
    """Validate and return poses as a float array of shape (N, 6).

    A single pose of shape (6,) or a position of shape (3,) / (N, 3) is accepted; missing angles are 0.

    Parameters
    ----------
    poses : array_like, shape (N, 6), (N, 3), (6,) or (3,)
        Positions [mm] and optionally rotations a, b, c [rad].

    Returns
    -------
    ndarray, shape (N, 6)
    """
    arr = np.asarray(poses, dtype=float)
    if arr.ndim == 1:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] not in (3, 6):
        raise ValueError(f"poses must have shape (N, 6) or (N, 3), got {arr.shape}")
    if arr.shape[1] == 3:
        arr = np.concatenate([arr, np.zeros((arr.shape[0], 3))], axis=1)
    return arr


def pose_to_transform(poses: ArrayLike) -> Array:
    """Homogeneous transforms of poses.

    Parameters
    ----------
    poses : array_like, shape (N, 6)
        Positions [mm] and rotations a, b, c [rad].

    Returns
    -------
    ndarray, shape (N, 4, 4)
    """
    p = as_poses(poses)
    t = np.zeros((p.shape[0], 4, 4))
    t[:, :3, :3] = rotation_matrix(p[:, 3], p[:, 4], p[:, 5])
    t[:, :3, 3] = p[:, :3]
    t[:, 3, 3] = 1.0
    return t


def transform_to_pose(transforms: ArrayLike) -> Array:
    """Inverse of :func:`pose_to_transform`.

    Parameters
    ----------
    transforms : array_like, shape (N, 4, 4)

    Returns
    -------
    ndarray, shape (N, 6)
        Positions [mm] and rotations a, b, c [rad].
    """
    t = np.asarray(transforms, float)
    return np.concatenate([t[..., :3, 3], angles_from_rotation(t[..., :3, :3])], axis=-1)


def compose(a2b: ArrayLike, b2c: ArrayLike) -> Array:
    """Compose transforms: ``a2c = b2c · a2b`` (broadcast over the batch).

    Parameters
    ----------
    a2b, b2c : array_like, shape (..., 4, 4)

    Returns
    -------
    ndarray, shape (..., 4, 4)
    """
    return np.matmul(np.asarray(b2c, float), np.asarray(a2b, float))


def invert(a2b: ArrayLike) -> Array:
    """Invert rigid transforms (``b2a``) without a general matrix inverse.

    Parameters
    ----------
    a2b : array_like, shape (..., 4, 4)

    Returns
    -------
    ndarray, shape (..., 4, 4)
    """
    t = np.asarray(a2b, float)
    r_t = np.swapaxes(t[..., :3, :3], -1, -2)
    out = np.zeros_like(t)
    out[..., :3, :3] = r_t
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", r_t, t[..., :3, 3])
    out[..., 3, 3] = 1.0
    return out


def transform_points(a2b: ArrayLike, points_in_a: ArrayLike) -> Array:
    """Apply transforms to points.

    Parameters
    ----------
    a2b : array_like, shape (N, 4, 4) or (4, 4)
    points_in_a : array_like, shape (N, 3), (N, M, 3) or (M, 3)

    Returns
    -------
    ndarray
        The points in frame b, broadcast over the batch.
    """
    t = np.asarray(a2b, float)
    p = np.asarray(points_in_a, float)
    r = t[..., :3, :3]
    if t.ndim == 3 and p.ndim == 3:
        return np.einsum("nij,nmj->nmi", r, p) + t[:, None, :3, 3]
    return np.einsum("...ij,...j->...i", r, p) + t[..., :3, 3]

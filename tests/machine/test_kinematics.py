"""Inverse and forward kinematics (Clinton et al. 1996 eqs. 7-12; Masory & Wang 1994 eqs. 2-3)."""

from __future__ import annotations

import numpy as np
import pytest

from gcode_stiffness.frames import rotation_matrix
from gcode_stiffness.machine.kinematics import (
    forward_kinematics,
    inverse_kinematics,
    solve_batched,
    strut_jacobian,
)


def random_poses(rng, n, z=(400.0, 1200.0), xy=250.0, angle_deg=10.0):
    return np.column_stack(
        [
            rng.uniform(-xy, xy, (n, 2)),
            rng.uniform(*z, n),
            np.deg2rad(rng.uniform(-angle_deg, angle_deg, (n, 3))),
        ]
    )


def test_inverse_kinematics_matches_scalar_formula(ingersoll):
    """L_i = |R p_i + q - b_i| with q = tip - R·tool_tip, per pose in a plain loop."""
    rng = np.random.default_rng(10)
    poses = random_poses(rng, 30)
    st = inverse_kinematics(ingersoll, poses)
    for n, pose in enumerate(poses):
        r = rotation_matrix(*pose[3:])
        q = pose[:3] - r @ ingersoll.tool_tip
        for i in range(6):
            l_vec = r @ ingersoll.platform_joints[i] + q - ingersoll.base_joints[i]
            assert st.lengths[n, i] == pytest.approx(np.linalg.norm(l_vec), rel=1e-13)
            assert np.allclose(st.strut_vectors_in_machine[n, i], l_vec)


def test_table1_plane_lengths_match_the_papers_reference_lengths(ingersoll):
    """Clinton et al. (1996) sec. 3.1: L1 = 2.5616 m and L2 = 3.2132 m are the strut lengths that reach the two
    measurement planes (z = 1268.225 and 353.225 mm); the machine file was reconstructed so the mean strut length at
    each plane's centre matches them (we find 2559.2 and 3213.2 mm: within 0.1 %)."""
    lengths = inverse_kinematics(ingersoll, [[0, 0, 1268.225], [0, 0, 353.225]]).lengths
    assert lengths[0].mean() == pytest.approx(2561.6, rel=1e-3)
    assert lengths[1].mean() == pytest.approx(3213.2, rel=1e-3)


def test_jacobian_equals_finite_differences_of_ik(ingersoll):
    """dL = J·[v; ω] with ω applied in the machine frame."""
    rng = np.random.default_rng(11)
    poses = random_poses(rng, 10)
    jac = strut_jacobian(ingersoll, poses)
    h = 1e-4

    def lengths_after(pose, j, step):
        tip = pose[:3].copy()
        r = rotation_matrix(*pose[3:])
        if j < 3:
            tip[j] += step
        else:
            w = np.zeros(3)
            w[j - 3] = step
            r = _rodrigues(w) @ r
        q = tip - r @ ingersoll.tool_tip
        return np.linalg.norm(ingersoll.platform_joints @ r.T + q - ingersoll.base_joints, axis=1)

    for n, pose in enumerate(poses):
        # central differences: truncation error O(h²)
        fd = np.column_stack([(lengths_after(pose, j, h) - lengths_after(pose, j, -h)) / (2 * h) for j in range(6)])
        assert np.allclose(jac[n], fd, rtol=1e-7, atol=1e-7), np.abs(jac[n] - fd).max()


def _rodrigues(w):
    theta = np.linalg.norm(w)
    k = w / theta
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(theta) * kx + (1 - np.cos(theta)) * kx @ kx


def test_forward_of_inverse_is_identity_on_seeded_random_poses(ingersoll):
    """FK(IK(pose)) = pose to 1e-9 mm in strut length, from the home pose as guess."""
    rng = np.random.default_rng(12)
    poses = random_poses(rng, 200)
    lengths = inverse_kinematics(ingersoll, poses).lengths
    fk = forward_kinematics(ingersoll, lengths)
    assert fk.converged.all()
    assert fk.residual.max() <= 1e-9
    assert np.allclose(fk.poses[:, :3], poses[:, :3], atol=1e-7)
    assert np.allclose(fk.poses[:, 3:], poses[:, 3:], atol=1e-9)


def test_forward_flags_unreachable_lengths_instead_of_raising(ingersoll):
    lengths = np.array([[10.0] * 6, [np.nan] * 6, inverse_kinematics(ingersoll, ingersoll.home).lengths[0]])
    fk = forward_kinematics(ingersoll, lengths, max_iterations=30)
    assert fk.converged.tolist() == [False, False, True]


def test_solve_batched_flags_singular_systems():
    a = np.stack([np.eye(3), np.zeros((3, 3)), np.full((3, 3), np.nan)])
    x, ok = solve_batched(a, np.ones((3, 3)))
    assert ok.tolist() == [True, False, False]
    assert np.allclose(x[0], 1.0) and np.isnan(x[1]).all()

"""Rotation convention R = Rz(c)·Ry(b)·Rx(a) (DESIGN.md; LinuxCNC genhexkins) and transform helpers."""

import numpy as np

from gcode_stiffness import frames


def _rx(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _ry(b):
    c, s = np.cos(b), np.sin(b)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rz(g):
    c, s = np.cos(g), np.sin(g)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def test_rotation_matrix_is_product_of_fixed_axis_rotations():
    rng = np.random.default_rng(1)
    angles = rng.uniform(-np.pi, np.pi, size=(50, 3))
    batched = frames.rotation_matrix(angles[:, 0], angles[:, 1], angles[:, 2])
    for (a, b, c), r in zip(angles, batched, strict=True):
        np.testing.assert_allclose(r, _rz(c) @ _ry(b) @ _rx(a), atol=1e-14)
        np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-14)


def test_angles_round_trip_and_transform_inverse():
    rng = np.random.default_rng(2)
    poses = np.column_stack([rng.uniform(-100, 100, (40, 3)), rng.uniform(-1.4, 1.4, (40, 3))])
    t = frames.pose_to_transform(poses)
    np.testing.assert_allclose(frames.transform_to_pose(t), poses, atol=1e-12)
    identity = frames.compose(t, frames.invert(t))
    np.testing.assert_allclose(identity, np.broadcast_to(np.eye(4), identity.shape), atol=1e-12)
    pts = rng.normal(size=(40, 5, 3))
    moved = frames.transform_points(t, pts)
    np.testing.assert_allclose(frames.transform_points(frames.invert(t), moved), pts, atol=1e-12)


def test_tool_axes_are_the_rotated_spindle_axis_without_the_matrices():
    """``tool_axes`` is ``R(a, b, c)·s`` (the third column of R for s = ẑ), for tilted poses and a tilted spindle, and
    exactly s for poses that only turn about Z (the shortcut taken when no pose tilts)."""
    rng = np.random.default_rng(3)
    poses = np.column_stack([rng.uniform(-100, 100, (60, 3)), rng.uniform(-1.4, 1.4, (60, 3))])
    r = frames.rotation_matrix(poses[:, 3], poses[:, 4], poses[:, 5])
    np.testing.assert_allclose(frames.tool_axes(poses), r[:, :, 2], rtol=0, atol=1e-15)
    spindle = np.array([0.1, -0.2, 1.0])
    np.testing.assert_allclose(frames.tool_axes(poses, spindle), r @ (spindle / np.linalg.norm(spindle)), atol=1e-15)
    yaw_only = poses.copy()
    yaw_only[:, 3:5] = 0.0
    assert np.array_equal(frames.tool_axes(yaw_only), np.tile([0.0, 0.0, 1.0], (60, 1)))

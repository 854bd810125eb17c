"""Workspace volume: the slice method (Masory & Wang 1994, section 3, eqs. 14-15) against analytic volumes and
against the voxel reference; reach box, dexterous volume, parameter variants."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gcode_stiffness.errors import MachineSpecError
from gcode_stiffness.machine.constraints import evaluate_constraints
from gcode_stiffness.machine.workspace import (
    PAPER_KINDS,
    reach_box,
    reachable_positions,
    volume_of,
    workspace_volume,
)
from gcode_stiffness.machine.workspace_sweep import machine_variant, sweep_values, workspace_sweep


def _shell(centre, r_in, r_out):
    centre = np.asarray(centre, dtype=float)

    def reach(p):
        r = np.linalg.norm(p - centre, axis=1)
        return (r >= r_in) & (r <= r_out), len(p)

    return reach


@pytest.mark.parametrize("method", ["slices", "voxels"])
def test_spherical_shell_volume(method):
    """A shell beside the Z axis: its middle slices are annuli that do not contain the rays' origin (not simply
    connected, Fig. 7 / eq. 15), so a ray crosses the boundary up to four times. Exact volume
    4/3 π (r_out³ − r_in³)."""
    centre, r_in, r_out = np.array([1.6, 0.3, 0.1]), 0.5, 1.2
    res = volume_of(_shell(centre, r_in, r_out), (np.full(3, -3.0), np.full(3, 3.0)), method=method, resolution=0.03)
    exact = 4.0 / 3.0 * math.pi * (r_out**3 - r_in**3)
    assert res.volume == pytest.approx(exact, rel=3e-3)
    assert res.z_min == pytest.approx(centre[2] - r_out, abs=0.03)
    assert res.z_max == pytest.approx(centre[2] + r_out, abs=0.03)
    if method == "slices":
        mid = min(res.slices, key=lambda s: abs(s.z - centre[2]))
        assert mid.centre == (0.0, 0.0)
        assert max(c.size for c in mid.crossings) == 4  # enter, into the hole, out of the hole, leave
        h = mid.z - centre[2]
        annulus = math.pi * ((r_out**2 - h**2) - (r_in**2 - h**2))
        assert mid.area == pytest.approx(annulus, rel=5e-3)
        pts = mid.boundary_points()
        radii = np.linalg.norm(np.column_stack([pts, np.full(len(pts), mid.z)]) - centre, axis=1)
        ok = np.isclose(radii, r_in, atol=1e-3) | np.isclose(radii, r_out, atol=1e-3)
        assert ok.all()


def test_slice_area_is_eq_14_for_a_star_shaped_section():
    """Eq. 14: a disc of radius ρ about the axis has area ½ Σ ρ² Δγ = π ρ² exactly (one crossing per ray)."""

    def cylinder(p):
        return (np.hypot(p[:, 0], p[:, 1]) <= 1.5) & (np.abs(p[:, 2]) <= 1.0), len(p)

    res = volume_of(cylinder, (np.full(3, -2.0), np.full(3, 2.0)), resolution=0.1, refine=30)
    for s in res.slices:
        assert all(c.size == 2 and c[0] == 0.0 for c in s.crossings)
        assert s.area == pytest.approx(math.pi * 1.5**2, rel=1e-8)
    assert res.volume == pytest.approx(math.pi * 1.5**2 * 2.0, rel=0.06)  # the flat ends fall between slices


def test_empty_set_has_zero_volume():
    res = volume_of(lambda p: (np.zeros(len(p), bool), len(p)), (np.zeros(3), np.ones(3)), resolution=0.1)
    assert res.volume == 0.0 and math.isnan(res.z_min)


def test_slices_agree_with_voxels_on_the_normalized_platform(masory):
    """Issue 3, must-show 3: slices within 1 % of a fine voxel volume (zero orientation, Masory & Wang's
    constraints). The benchmark shows finer resolutions and the times."""
    slices = workspace_volume(masory, resolution=0.1, kinds=PAPER_KINDS)
    voxels = workspace_volume(masory, method="voxels", resolution=0.05, kinds=PAPER_KINDS)
    assert slices.volume == pytest.approx(voxels.volume, rel=0.01)
    assert slices.z_min == pytest.approx(voxels.z_min, abs=0.1)
    assert slices.z_max == pytest.approx(voxels.z_max, abs=0.1)


def test_reach_box_contains_every_reachable_pose(masory, ingersoll):
    rng = np.random.default_rng(8)
    for machine, scale, z in ((masory, 8.0, (-8.0, 8.0)), (ingersoll, 2500.0, (-2500.0, 2500.0))):
        ori = np.radians([[5.0, -5.0, 10.0]])
        lo, hi = reach_box(machine, ori)
        pts = np.column_stack([rng.uniform(-scale, scale, (200_000, 2)), rng.uniform(*z, 200_000)])
        ok, _ = reachable_positions(machine, pts, ori, kinds=("strut_length",))
        assert ok.sum() > 100
        assert np.all(pts[ok] >= lo) and np.all(pts[ok] <= hi)


def test_dexterous_volume_is_the_intersection(masory):
    """All orientations of a set reachable: never more than at any one of them; one orientation = plain volume."""
    a = np.radians([5.0, 0.0, 0.0])
    b = np.radians([0.0, -5.0, 0.0])
    va = workspace_volume(masory, a, resolution=0.2, kinds=PAPER_KINDS).volume
    vb = workspace_volume(masory, b, resolution=0.2, kinds=PAPER_KINDS).volume
    vab = workspace_volume(masory, np.stack([a, b]), resolution=0.2, kinds=PAPER_KINDS).volume
    assert 0 < vab < min(va, vb)
    # voxel check of the same intersection
    pts = np.random.default_rng(9).uniform([-3, -3, 3.5], [3, 3, 7.5], (100_000, 3))
    both, _ = reachable_positions(masory, pts, np.stack([a, b]), PAPER_KINDS)
    each = [reachable_positions(masory, pts, o[None], PAPER_KINDS)[0] for o in (a, b)]
    np.testing.assert_array_equal(both, each[0] & each[1])


def test_workspace_points_are_reachable(masory):
    """Points just inside every slice boundary are reachable, just outside are not."""
    res = workspace_volume(masory, np.radians([5.0, 5.0, 5.0]), resolution=0.2, kinds=PAPER_KINDS)
    inside, outside = [], []
    for s in res.slices[1:-1:3]:
        for g, c in zip(s.gamma[::15], s.crossings[::15], strict=True):
            if c.size:
                d = np.array([math.cos(g), math.sin(g)])
                inside.append([*(d * (c[-1] - 2e-3)), s.z])
                outside.append([*(d * (c[-1] + 2e-3)), s.z])
    ori = np.radians([5.0, 5.0, 5.0])
    assert len(inside) > 20
    assert reachable_positions(masory, inside, ori[None], PAPER_KINDS)[0].all()
    assert not reachable_positions(masory, outside, ori[None], PAPER_KINDS)[0].any()


def test_nothing_reachable_gives_zero(masory):
    locked = machine_variant(masory, "joint_angle", 5.0)
    res = workspace_volume(locked, resolution=0.2, kinds=PAPER_KINDS)
    assert res.volume == 0.0 and math.isnan(res.z_max)
    with pytest.raises(ValueError, match="method"):
        workspace_volume(masory, method="cubes")
    with pytest.raises(ValueError, match="unknown constraint kind"):
        workspace_volume(masory, kinds=("reach",))


def test_machine_variants_rebuild_through_the_loader(masory, masory_nominal):
    """Each sweep key changes what it says and leaves the rest; the loader re-resolves the joint axes."""
    v = machine_variant(masory, "joint_angle", 30.0)
    np.testing.assert_allclose(np.degrees(v.base_max_angle), 30.0)
    np.testing.assert_allclose(np.degrees(v.platform_max_angle), 30.0)
    v = machine_variant(masory, "stroke", 2.0, stroke_constant=1.0)
    np.testing.assert_allclose(v.length_min, 3.0)  # eq. 16
    np.testing.assert_allclose(v.length_max, 5.0)  # eq. 17
    # α_p = 15° and R_b/R_p = 3 reproduce the file (eq. 1)
    np.testing.assert_allclose(
        machine_variant(masory, "alpha_p", 15.0).platform_joints, masory.platform_joints, atol=1e-8
    )
    np.testing.assert_allclose(machine_variant(masory, "rb_rp", 3.0).base_joints, masory.base_joints, atol=1e-8)
    # nominal mounting: the socket axes follow the legs at the new mid-stroke pose
    n = machine_variant(masory_nominal, "stroke", 4.0)
    mid = 0.5 * (n.length_min[0] + n.length_max[0])
    z = math.sqrt(mid**2 - np.sum((n.platform_joints - n.base_joints)[0, :2] ** 2))
    res = evaluate_constraints(n, np.array([[0.0, 0.0, z, 0, 0, 0]]))
    np.testing.assert_allclose(res.values["theta_base"], 0.0, atol=1e-6)
    with pytest.raises(MachineSpecError, match="alpha_p=0"):
        machine_variant(masory, "alpha_p", 0.0)  # joints 1 and 6 coincide
    with pytest.raises(ValueError, match="unknown sweep key"):
        machine_variant(masory, "radius", 1.0)


def test_sweep_values_and_sweep(masory):
    np.testing.assert_allclose(sweep_values(20, 30, 5), [20, 25, 30])
    np.testing.assert_allclose(sweep_values(1, 2, 0.1)[-1], 2.0)
    with pytest.raises(ValueError):
        sweep_values(1, 2, -1)
    rows = workspace_sweep(masory, "joint_angle", [30.0, 45.0], resolution=0.25, kinds=PAPER_KINDS)
    assert [r.value for r in rows] == [30.0, 45.0]
    assert rows[0].result.volume < rows[1].result.volume


def paper_boundary_search(machine, z, gammas, step, kinds):
    """Masory & Wang's boundary search (section 3, Fig. 6), one pose at a time, as printed: on the first ray
    increase ρ from the axis until a constraint is violated (A1); on each next ray start from the previous
    radius, increase ρ while the point is inside, or decrease it until it is (A2, A3)."""

    def inside(rho, g):
        pose = np.array([[rho * math.cos(g), rho * math.sin(g), z, 0.0, 0.0, 0.0]])
        return bool(evaluate_constraints(machine, pose, kinds=kinds).reachable[0])

    radii = []
    rho = 0.0
    for g in gammas:
        if inside(rho, g):
            while inside(rho + step, g):
                rho += step
        else:
            while rho > 0 and not inside(rho, g):
                rho -= step
        radii.append(rho)
    return np.array(radii)


def test_batched_search_matches_the_papers_tracking_search(masory):
    """Our all-rays-at-once boundary search finds the same boundary as the paper's sequential search (Fig. 6),
    and eq. 14 gives the same slice area, on three slices of the normalized platform."""
    dgamma = math.radians(6.0)
    res = workspace_volume(masory, resolution=0.1, dgamma=dgamma, kinds=PAPER_KINDS)
    step = 0.01
    for s in (res.slices[len(res.slices) // 4], res.slices[len(res.slices) // 2], res.slices[-4]):
        ours = np.array([c[-1] for c in s.crossings])
        paper = paper_boundary_search(masory, s.z, s.gamma, step, PAPER_KINDS)
        assert np.all(np.abs(ours - paper) <= step + 1e-9)
        area_paper = 0.5 * np.sum(paper**2) * dgamma  # eq. 14 without ΔZ
        assert s.area == pytest.approx(area_paper, rel=2 * step / paper.min())

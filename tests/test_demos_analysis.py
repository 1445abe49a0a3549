"""The paper's demonstration rules as geometry: thresholds, pseudo grasps, rigid transfer, M."""

from __future__ import annotations

import numpy as np
import pytest

from grasping.demos.analysis import (
    AnalysisConfig,
    ObjectView,
    adjust,
    pseudo_grasp_poses,
    similarity_index,
)
from grasping.demos.geometry import PlanarMotion, object_shape
from grasping.demos.registration import estimate_planar_motion
from teleograsp.core.errors import InvalidInputError
from teleograsp.core.transforms import make_T, rot_z, rotation_angle, topdown_R
from tests.demos_fixtures import demo_for, disc_cloud, initial_for, l_shape_cloud, rim_grasp

T_START = make_T(topdown_R(0.0), [0.30, 0.0, 0.35])


def _view(points, initial=True, oid=0):
    return ObjectView(oid, points, T_START, initial_for(points) if initial else None)


def _matches(demo, sim):
    return similarity_index(np.array([sim]), [demo])


@pytest.fixture(scope="module")
def l_demo():
    pts = l_shape_cloud(seed=0)
    sh = object_shape(pts)
    T = rim_grasp(sh.centre, 0.05, angle=0.3, z=0.016)
    return demo_for(pts, T, label="bracket", M=6)


def test_similarity_index_is_the_max_per_label(l_demo):
    pts = disc_cloud(0.1)
    plate_a = demo_for(pts, rim_grasp([0.35, 0, 0], 0.1), label="plate")
    plate_b = demo_for(pts, rim_grasp([0.35, 0, 0], 0.1, angle=1.0), label="plate")
    m = similarity_index(np.array([0.4, 0.8, 0.95]), [plate_a, plate_b, l_demo])
    assert m["plate"].similarity == pytest.approx(0.8)
    assert m["plate"].demo is plate_b
    assert m["bracket"].similarity == pytest.approx(0.95)
    with pytest.raises(InvalidInputError):
        similarity_index(np.array([0.1]), [plate_a, plate_b])


@pytest.mark.parametrize("sim", [-0.5, 0.3, 0.7])
def test_below_t_r_nothing_changes(l_demo, sim):
    pts = l_shape_cloud(seed=3, centre=(0.4, 0.1), yaw=0.7)
    view = _view(pts)
    out = adjust(view, _matches(l_demo, sim))
    assert out.rule == "initial" and out.grasp is not None
    assert view.initial_grasp is not None
    np.testing.assert_array_equal(out.grasp.T_world_tcp, view.initial_grasp.T_world_tcp)
    assert out.grasp.width == view.initial_grasp.width
    assert out.grasp.provenance == "initial"
    assert out.grasp.info["similarity"] == pytest.approx(sim)
    assert out.waypoints is not None and len(out.waypoints) == 3


def test_between_thresholds_orientation_from_demo_position_from_pseudo(l_demo):
    pts = l_shape_cloud(seed=4, centre=(0.38, -0.05), yaw=0.4)
    out = adjust(_view(pts), _matches(l_demo, 0.8))
    assert out.rule == "pseudo" and out.grasp is not None
    k = out.grasp.info["pseudo_index"]
    poses = pseudo_grasp_poses(l_demo, pts)
    np.testing.assert_allclose(out.grasp.T_world_tcp, poses[k], atol=1e-9)
    # orientation: the demonstrated one turned by k * 90 degrees about the vertical
    R_expected = rot_z(k * np.pi / 2) @ l_demo.T_world_tcp_grasp[:3, :3]
    assert rotation_angle(out.grasp.T_world_tcp[:3, :3], R_expected) < 1e-6
    # position: at the demonstrated distance from the new centre (same object size)
    old, new = object_shape(l_demo.points_world), object_shape(pts)
    d_demo = np.linalg.norm(l_demo.T_world_tcp_grasp[:2, 3] - old.centre[:2])
    d_new = [np.linalg.norm(T[:2, 3] - new.centre[:2]) for T in poses]
    np.testing.assert_allclose(d_new, d_demo * new.radius / old.radius, rtol=1e-9)
    assert out.grasp.info["similarity"] == pytest.approx(0.8)


@pytest.mark.parametrize("ratio", [0.7, 1.5])
def test_size_ratio_scales_the_pseudo_distance(ratio):
    small = disc_cloud(0.08, seed=1)
    demo = demo_for(small, rim_grasp([0.35, 0, 0], 0.075, z=0.012), label="plate")
    big = disc_cloud(0.08 * ratio, seed=2, centre=(0.33, 0.05))
    poses = pseudo_grasp_poses(demo, big)
    c = object_shape(big).centre[:2]
    dist = [np.linalg.norm(T[:2, 3] - c) for T in poses]
    np.testing.assert_allclose(dist, 0.075 * ratio, rtol=0.03)
    # four poses, 90 degrees apart around the centre
    ang = [np.arctan2(*(T[:2, 3] - c)[::-1]) for T in poses]
    np.testing.assert_allclose(np.diff(np.unwrap(ang)), np.pi / 2, atol=0.05)


@pytest.mark.parametrize("resample", [False, True])
@pytest.mark.parametrize("move", [(0.05, 0.08, 0.6), (-0.04, -0.1, -1.9), (0.0, 0.0, 2.8)])
def test_above_t_l_demonstrated_grasp_follows_the_object_rigidly(l_demo, move, resample):
    dx, dy, yaw = move
    src = l_demo.points_world
    c_old = object_shape(src).centre
    truth = PlanarMotion(c_old, c_old + [dx, dy, 0.0], yaw)
    pts = (l_shape_cloud(seed=11) if resample else src)
    pts = np.array([truth.apply_point(p) for p in pts])
    out = adjust(_view(pts), _matches(l_demo, 0.95))
    assert out.rule == "demonstrated" and out.grasp is not None
    T_true = truth.apply_T(l_demo.T_world_tcp_grasp)
    err = np.linalg.norm(out.grasp.T_world_tcp[:3, 3] - T_true[:3, 3])
    assert err < 0.002, f"grasp {err * 1000:.2f} mm from where the object took it"
    assert rotation_angle(out.grasp.T_world_tcp[:3, :3], T_true[:3, :3]) < np.radians(1.5)
    assert out.grasp.provenance == "demonstrated"
    assert out.grasp.info["similarity"] == pytest.approx(0.95)


def test_planar_motion_estimate_recovers_yaw_and_scale():
    a = l_shape_cloud(seed=0)
    b = l_shape_cloud(seed=5, centre=(0.30, 0.07), yaw=1.2, scale=1.3)
    m = estimate_planar_motion(a, b)
    assert abs(np.angle(np.exp(1j * (m.yaw - 1.2)))) < np.radians(1.5)
    assert m.scale == pytest.approx(1.3, rel=0.03)


def test_no_initial_grasp_learns_orientation_only(l_demo):
    pts = l_shape_cloud(seed=6, centre=(0.36, 0.02), yaw=0.2)
    out = adjust(_view(pts, initial=False), _matches(l_demo, 0.97))
    assert out.rule == "orientation-only" and out.grasp is not None
    assert out.grasp.provenance == "orientation-only"
    poses = pseudo_grasp_poses(l_demo, pts)
    np.testing.assert_allclose(out.grasp.T_world_tcp, poses[out.grasp.info["pseudo_index"]])
    nothing = adjust(_view(pts, initial=False), _matches(l_demo, 0.5))
    assert nothing.grasp is None and nothing.rule == "none"


@pytest.mark.parametrize("sim", [0.8, 0.95])
def test_waypoints_match_the_demonstration(l_demo, sim):
    pts = l_shape_cloud(seed=7, centre=(0.4, -0.02), yaw=-0.5)
    out = adjust(_view(pts), _matches(l_demo, sim))
    assert out.waypoints is not None and out.grasp is not None
    assert len(out.waypoints) == l_demo.num_waypoints == 6
    np.testing.assert_allclose(out.waypoints[0], T_START, atol=1e-9)
    np.testing.assert_allclose(out.waypoints[-1], out.grasp.T_world_tcp, atol=1e-12)
    # the approach shape: the second-to-last waypoint sits where the demonstration's did
    # relative to its grasp, 0.1 m back along the approach
    rel = np.linalg.inv(out.grasp.T_world_tcp) @ out.waypoints[-2]
    demo_rel = np.linalg.inv(l_demo.waypoints[-1]) @ l_demo.waypoints[-2]
    np.testing.assert_allclose(rel[:3, 3], demo_rel[:3, 3], atol=0.02)


def test_pseudo_choice_prefers_reachable_and_table_clear():
    pts = disc_cloud(0.1, seed=3)
    demo = demo_for(pts, rim_grasp([0.35, 0, 0], 0.095, z=0.014), label="plate")
    new = disc_cloud(0.1, seed=4, centre=(0.40, 0.0))
    # only grasps on the -y side of the plate are "reachable"
    out = adjust(_view(new), _matches(demo, 0.8), reachable=lambda T: T[1, 3] < -0.05)
    assert out.grasp is not None and out.grasp.info["pseudo_index"] == 3
    assert out.candidates[-1]["checks"]["reachable"]
    assert all(not c["checks"]["reachable"] for c in out.candidates[:-1])
    # when no pseudo grasp passes (here: none clears an absurd 0.5 m margin), the initial grasp
    # is kept, and without one the pseudo grasp that passes most checks is used
    low = adjust(_view(new), _matches(demo, 0.8), AnalysisConfig(table_clearance=0.5))
    assert not any(c["checks"]["clears_table"] for c in low.candidates)
    assert low.rule == "initial" and low.grasp is not None and "fallback" in low.grasp.info
    none = adjust(_view(new, initial=False), _matches(demo, 0.8),
                  AnalysisConfig(table_clearance=0.5))
    assert none.rule == "orientation-only" and none.grasp is not None


def _mask_of(points_world, frame_shape=(480, 640)):
    """The object's mask in the fixture camera: its points projected, gaps closed."""
    import cv2

    from teleograsp.core.frame import D435I_640x480
    from teleograsp.core.transforms import inv_T, transform_points
    from tests.demos_fixtures import T_WORLD_CAMERA

    k = D435I_640x480
    p = transform_points(inv_T(T_WORLD_CAMERA), points_world)
    u, v = np.round(k.project(p)).astype(int).T
    m = np.zeros(frame_shape, np.uint8)
    m[v, u] = 1
    return cv2.morphologyEx(m, cv2.MORPH_CLOSE, np.ones((5, 5), np.uint8)).astype(bool)


def test_pseudo_choice_prefers_a_pose_on_the_object_mask(l_demo):
    from teleograsp.core.frame import D435I_640x480, RGBDFrame
    from tests.demos_fixtures import T_WORLD_CAMERA

    # the L turned by 90 degrees: only the pseudo grasp turned with it (k = 1) lands on it
    src = l_demo.points_world
    c = object_shape(src).centre
    pts = np.array([PlanarMotion(c, c, np.pi / 2).apply_point(p) for p in src])
    mask = _mask_of(pts)
    frame = RGBDFrame(np.zeros((480, 640, 3), np.uint8), np.zeros((480, 640), np.float32),
                      D435I_640x480, T_WORLD_CAMERA)
    view = ObjectView(0, pts, T_START, initial_for(pts), mask, frame)
    out = adjust(view, _matches(l_demo, 0.8))
    assert out.grasp is not None and out.grasp.info["pseudo_index"] == 1
    on = [c["checks"]["on_mask"] for c in out.candidates]
    assert on[0] is False and on[1] is True


def test_a_learned_grasp_the_check_rejects_never_replaces_a_checked_initial_grasp():
    # A demonstration that closed to 5 mm in the middle of a slab: on this slab its pseudo
    # grasps put the pads through the observed points (geometric quality 0).
    pts = l_shape_cloud(seed=4, centre=(0.38, -0.05), yaw=0.4)
    c = pts.mean(axis=0)
    demo = demo_for(pts, make_T(topdown_R(0.0), [c[0], c[1], 0.012]), label="slab",
                    opening=0.005)
    paper = initial_for(pts)  # the paper's key-point grasp: unchecked
    checked = paper.with_(info={"candidate": "topdown"})  # one that passed the search's check
    learned = adjust(ObjectView(0, pts, T_START, paper), _matches(demo, 0.8))
    assert learned.rule == "pseudo" and learned.grasp is not None
    assert learned.grasp.info["geometric_quality"] == 0.0  # the paper's rules: it applies
    kept = adjust(ObjectView(0, pts, T_START, checked), _matches(demo, 0.8))
    assert kept.rule == "initial" and kept.grasp is not None
    np.testing.assert_array_equal(kept.grasp.T_world_tcp, checked.T_world_tcp)
    assert "geometric check" in kept.grasp.info["fallback"]

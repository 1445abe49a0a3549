"""Core value types: transforms (group axioms, round trips), RGBDFrame validation, Grasp."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robots.xarm6.safety import Workspace
from teleograsp.core.errors import (
    ArmError,
    InvalidInputError,
    TeleograspError,
    WorkspaceViolationError,
    import_extra,
)
from teleograsp.core.frame import CameraIntrinsics, D435I_640x480, RGBDFrame
from teleograsp.core.grasp import Grasp
from teleograsp.core.transforms import (
    R_to_quat_wxyz,
    check_transform,
    inv_T,
    make_T,
    orthonormalize,
    quat_wxyz_to_R,
    rotation_angle,
    topdown_R,
    transform_points,
)

quats = st.tuples(*[st.floats(-1, 1, allow_nan=False) for _ in range(4)]).filter(
    lambda q: np.linalg.norm(q) > 0.1)
vecs = st.tuples(*[st.floats(-2, 2, allow_nan=False) for _ in range(3)])


@settings(max_examples=60, deadline=None)
@given(quats, vecs)
def test_transform_inverse_and_quaternion_round_trip(q, t):
    R = quat_wxyz_to_R(q)
    assert np.allclose(R.T @ R, np.eye(3), atol=1e-9)
    assert np.isclose(np.linalg.det(R), 1.0)
    T = make_T(R, t)
    assert np.allclose(T @ inv_T(T), np.eye(4), atol=1e-9)
    q2 = R_to_quat_wxyz(R)
    assert np.allclose(quat_wxyz_to_R(q2), R, atol=1e-9)
    p = np.array([[0.1, -0.2, 0.3]])
    assert np.allclose(transform_points(inv_T(T), transform_points(T, p)), p, atol=1e-9)


def test_topdown_R_points_down_with_closing_axis_at_yaw():
    for yaw in np.linspace(-np.pi, np.pi, 9):
        R = topdown_R(yaw)
        assert np.allclose(R[:, 2], [0, 0, -1])
        assert np.isclose(np.arctan2(R[1, 0], R[0, 0]), np.arctan2(np.sin(yaw), np.cos(yaw)))
        assert np.isclose(np.linalg.det(R), 1.0)


def test_check_transform_rejects_bad_matrices():
    with pytest.raises(InvalidInputError, match="4x4"):
        check_transform(np.eye(3))
    T = np.eye(4)
    T[0, 0] = np.nan
    with pytest.raises(InvalidInputError, match="NaN"):
        check_transform(T)
    T = np.eye(4)
    T[:3, :3] *= 2
    with pytest.raises(InvalidInputError, match="orthonormal"):
        check_transform(T)
    R = orthonormalize(np.eye(3) + 0.01)
    assert rotation_angle(R, R) < 1e-6


def _frame(depth: np.ndarray, K: CameraIntrinsics = D435I_640x480) -> RGBDFrame:
    rgb = np.zeros((*depth.shape, 3), np.uint8)
    return RGBDFrame(rgb, depth, K, np.eye(4), 0.0)


def test_rgbd_frame_treats_nan_and_negative_depth_as_missing():
    d = np.full((480, 640), 0.5, np.float32)
    d[0, 0], d[1, 1], d[2, 2] = np.nan, -1.0, np.inf
    f = _frame(d)
    assert f.depth[0, 0] == 0 and f.depth[1, 1] == 0 and f.depth[2, 2] == 0
    assert f.valid.sum() == 480 * 640 - 3
    pts = f.points_camera()
    assert np.all(np.isfinite(pts)) and len(pts) == 480 * 640 - 3


def test_rgbd_frame_deprojection_matches_pinhole():
    d = np.full((480, 640), 0.45, np.float32)
    f = _frame(d)
    p = f.deproject(np.array([320.0 + 61.5]), np.array([240.0]), np.array([0.45]))
    assert np.allclose(p, [[0.045, 0.0, 0.45]])


@settings(max_examples=60, deadline=None)
@given(st.floats(-0.4, 0.4), st.floats(-0.3, 0.3), st.floats(0.05, 3.0))
def test_intrinsics_project_deproject_and_rays_agree(x, y, z):
    k = CameraIntrinsics(640, 480, 615.3, 612.1, 321.7, 238.4)
    uv = k.project(np.array([x, y, z]))
    np.testing.assert_allclose(k.deproject(uv[0], uv[1], z), [x, y, z], atol=1e-9)
    np.testing.assert_allclose(z * k.rays(uv[0], uv[1]), [x, y, z], atol=1e-9)
    pts = np.array([[x, y, z], [y, x, 2 * z]])
    assert k.project(pts).shape == (2, 2) and k.rays(uv[None, 0], uv[None, 1]).shape == (1, 3)
    assert np.all(np.isfinite(k.project(np.array([[0.1, 0.1, 0.0]]), z_min=1e-6)))


def test_intrinsics_scaled_keeps_pixel_centres():
    k = CameraIntrinsics(640, 480, 615.0, 615.0, 320.0, 240.0)
    half = k.scaled(0.5)
    assert (half.width, half.height, half.fx, half.fy) == (320, 240, 307.5, 307.5)
    # the 2x2 block of pixels 0 and 1 becomes pixel 0: centre 0.5 -> 0, so cx 320 -> 159.75
    assert (half.cx, half.cy) == (159.75, 119.75)
    p = np.array([0.03, -0.02, 0.7])
    np.testing.assert_allclose(half.project(p) + 0.5, 0.5 * (k.project(p) + 0.5))
    assert k.scaled(1.0) == k
    assert k.scaled(1.5, 960).width == 960 and k.scaled(1.5, 960).height == 720
    with pytest.raises(InvalidInputError, match="scale factor"):
        k.scaled(0.0)


def test_rgbd_frame_rejects_bad_input():
    with pytest.raises(InvalidInputError, match="intrinsics are for"):
        _frame(np.zeros((240, 320), np.float32))
    with pytest.raises(InvalidInputError, match="float"):
        _frame(np.zeros((480, 640), np.uint16))
    with pytest.raises(InvalidInputError, match="sizes differ"):
        RGBDFrame(np.zeros((480, 640, 3), np.uint8), np.zeros((480, 641), np.float32),
                  D435I_640x480, np.eye(4))
    with pytest.raises(InvalidInputError, match="finite"):
        CameraIntrinsics(640, 480, float("nan"), 615, 320, 240)
    assert issubclass(InvalidInputError, TeleograspError)


def test_rgbd_frame_npz_round_trip(tmp_path):
    rng = np.random.default_rng(0)
    d = rng.uniform(0.3, 0.6, (480, 640)).astype(np.float32)
    f = _frame(d)
    f.save_npz(tmp_path / "f.npz")
    g = RGBDFrame.load_npz(tmp_path / "f.npz")
    assert np.array_equal(g.depth, f.depth) and g.intrinsics == f.intrinsics
    (tmp_path / "bad.npz").write_bytes(b"not a zip")
    with pytest.raises(InvalidInputError, match="bad.npz"):
        RGBDFrame.load_npz(tmp_path / "bad.npz")


def test_grasp_round_trip_and_pregrasp():
    T = make_T(topdown_R(0.3), [0.4, 0.1, 0.02])
    g = Grasp(T, 0.04, 0.9, 2, "initial", {"why": "test"})
    h = Grasp.from_dict(g.to_dict())
    assert np.allclose(h.T_world_tcp, g.T_world_tcp) and h.width == g.width
    assert np.allclose(g.pregrasp(0.15)[:3, 3], [0.4, 0.1, 0.17])
    assert np.isclose(g.yaw, 0.3)


def test_workspace_refuses_below_table_and_outside_box():
    ws = Workspace()
    with pytest.raises(WorkspaceViolationError, match="below the table"):
        ws.check(make_T(t=[0.4, 0.0, -0.01]))
    with pytest.raises(WorkspaceViolationError, match="outside the workspace"):
        ws.check(make_T(t=[2.0, 0.0, 0.2]))
    ws.check(make_T(t=[0.4, 0.0, 0.2]))
    assert ws.contains(ws.clamp(np.array([5.0, 0.0, -1.0])))


def test_a_missing_extra_is_named_with_the_command_that_installs_it():
    import json

    assert import_extra("json", "x", "y", "z") is json
    with pytest.raises(ArmError, match=r"^the arm needs a SDK, which is not installed: pip "
                       r"install 'teleograsp\[arm\]'$"):
        import_extra("no_such_module_of_teleograsp", "the arm", "a SDK", "arm", ArmError)
    with pytest.raises(TeleograspError, match="teleograsp"):
        import_extra("no_such_module_of_teleograsp.sub", "it", "it", "x")

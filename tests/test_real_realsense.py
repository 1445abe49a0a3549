"""RealSense conversion on recorded-frame fixtures with the device's layout."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from robots.realsense import RealSenseCamera, frame_from_raw
from robots.realsense.convert import T_world_camera_from_tcp, intrinsics_from_realsense
from robots.xarm6 import constants as C
from teleograsp.core.errors import InvalidInputError, TeleograspError
from teleograsp.core.transforms import make_T, topdown_R

H, W = 48, 64  # the D435i layout at a small size (640x480 in use)
SCALE = 0.001  # D400 default: 1 mm per z16 unit
INTR = {"width": W, "height": H, "fx": 61.5, "fy": 61.7, "ppx": 32.4, "ppy": 23.6,
        "model": "distortion.inverse_brown_conrady", "coeffs": [0.0] * 5}


def record_fixture(path: Path, seed: int = 0) -> dict:
    """Write a frame the way a capture script records one: raw z16, bgr8, scale, intrinsics."""
    rng = np.random.default_rng(seed)
    depth = rng.integers(300, 900, size=(H, W)).astype(np.uint16)
    depth[:5, :5] = 0  # holes
    bgr = rng.integers(0, 256, size=(H, W, 3)).astype(np.uint8)
    np.savez(path, depth_z16=depth, color_bgr8=bgr, depth_scale=np.array(SCALE),
             intrinsics=np.array(json.dumps(INTR)), stamp=np.array(12.5))
    return {"depth": depth, "bgr": bgr}


def load_fixture(path: Path, T_world_camera: np.ndarray):
    with np.load(path) as z:
        return frame_from_raw(z["color_bgr8"], z["depth_z16"], float(z["depth_scale"]),
                              json.loads(str(z["intrinsics"])), T_world_camera,
                              float(z["stamp"]), color_format="bgr8")


def test_recorded_frame_converts_to_metres_rgb_and_device_intrinsics(tmp_path):
    raw = record_fixture(tmp_path / "frame.npz")
    frame = load_fixture(tmp_path / "frame.npz", np.eye(4))
    assert frame.depth.dtype == np.float32 and frame.depth.shape == (H, W)
    np.testing.assert_allclose(frame.depth, raw["depth"] * SCALE, rtol=1e-6)
    assert not frame.valid[:5, :5].any() and frame.valid[5:, 5:].all()
    np.testing.assert_array_equal(frame.rgb[..., 0], raw["bgr"][..., 2])
    np.testing.assert_array_equal(frame.rgb[..., 2], raw["bgr"][..., 0])
    k = frame.intrinsics
    assert (k.width, k.height, k.fx, k.fy, k.cx, k.cy) == (W, H, 61.5, 61.7, 32.4, 23.6)
    assert frame.stamp == 12.5
    # Deprojection of the principal pixel at depth z lies on the optical axis.
    p = frame.deproject(np.array([k.cx]), np.array([k.cy]), np.array([0.5]))
    np.testing.assert_allclose(p, [[0.0, 0.0, 0.5]])


def test_real_pyrealsense2_intrinsics_struct_is_read():
    rs = pytest.importorskip("pyrealsense2")
    intr = rs.intrinsics()
    intr.width, intr.height = 640, 480
    intr.fx, intr.fy, intr.ppx, intr.ppy = 615.2, 615.9, 321.1, 239.4
    k = intrinsics_from_realsense(intr)
    assert (k.width, k.height) == (640, 480)
    np.testing.assert_allclose([k.fx, k.fy, k.cx, k.cy], [615.2, 615.9, 321.1, 239.4], atol=1e-4)


def test_camera_pose_follows_the_arm_through_the_calibration():
    T_world_tcp = make_T(topdown_R(0.3), [0.4, -0.1, 0.45])
    T = T_world_camera_from_tcp(T_world_tcp)
    T_world_link6 = T_world_tcp @ np.linalg.inv(C.T_LINK6_TCP)
    np.testing.assert_allclose(T, T_world_link6 @ C.T_LINK6_CAMERA, atol=1e-12)
    # Camera looks along the approach (straight down) and sits above the TCP.
    np.testing.assert_allclose(T[:3, 2], [0, 0, -1], atol=1e-12)
    assert T[2, 3] > T_world_tcp[2, 3]


def test_bad_raw_buffers_raise_clear_errors():
    depth = np.zeros((H, W), np.uint16)
    rgb = np.zeros((H, W, 3), np.uint8)
    with pytest.raises(InvalidInputError, match="uint16"):
        frame_from_raw(rgb, depth.astype(np.float32), SCALE, INTR, np.eye(4), 0.0)
    with pytest.raises(InvalidInputError, match="depth_scale"):
        frame_from_raw(rgb, depth, 0.0, INTR, np.eye(4), 0.0)
    with pytest.raises(InvalidInputError, match="colour format"):
        frame_from_raw(rgb, depth, SCALE, INTR, np.eye(4), 0.0, color_format="yuyv")
    with pytest.raises(InvalidInputError, match="intrinsics are for"):
        frame_from_raw(rgb[:10], depth[:10], SCALE, INTR, np.eye(4), 0.0)
    with pytest.raises(InvalidInputError, match="lack fields"):
        frame_from_raw(rgb, depth, SCALE, {"width": W}, np.eye(4), 0.0)


def test_missing_pyrealsense2_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "pyrealsense2", None)
    with pytest.raises(TeleograspError, match=r"pip install 'teleograsp\[realsense\]'"):
        RealSenseCamera().connect()

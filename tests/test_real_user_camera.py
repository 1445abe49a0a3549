"""The real rig's user camera: a second RealSense (by serial) at the calibrated world pose, served
by the robot server as its ``user`` camera and chosen by the web app's remote wiring. Played
back from recorded frames in the device's layout through a stand-in ``pyrealsense2``."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from robots.cell_calibration import CellCalibration, UserCameraCalibration
from robots.realsense import RealSenseConfig, UserRealSenseCamera
from teleograsp.core.errors import InvalidInputError
from teleograsp.core.frame import CameraIntrinsics, D435I_640x480
from teleograsp.core.transforms import make_T, rot_x, rot_z
from tests.fakes.fake_pyrealsense2 import FakeRealSense

WRIST, USER = "111111111111", "222222222222"
H, W = 36, 64
INTR = {"width": W, "height": H, "fx": 40.1, "fy": 40.3, "ppx": 31.7, "ppy": 18.2,
        "model": "distortion.inverse_brown_conrady", "coeffs": [0.0] * 5}
T_WORLD_USER = make_T(rot_z(2.4) @ rot_x(-2.2), [0.95, 0.45, 0.55])


def _record(path: Path, seed: int, intr: dict) -> np.ndarray:
    """A frame as the capture script records one (raw z16, bgr8, scale, intrinsics)."""
    rng = np.random.default_rng(seed)
    depth = rng.integers(400, 1500, size=(intr["height"], intr["width"])).astype(np.uint16)
    bgr = rng.integers(0, 256, size=(intr["height"], intr["width"], 3)).astype(np.uint8)
    np.savez(path, depth_z16=depth, color_bgr8=bgr, depth_scale=np.array(0.001),
             intrinsics=np.array(json.dumps(intr)), stamp=np.array(3.25))
    return depth


@pytest.fixture
def rs(tmp_path, monkeypatch) -> FakeRealSense:
    wrist_intr = {**INTR, "width": 640, "height": 480, "fx": 615.0, "fy": 615.0, "ppx": 320.0,
                  "ppy": 240.0}  # the D435i at the size the wrist camera streams
    _record(tmp_path / "wrist.npz", 0, wrist_intr)
    _record(tmp_path / "user.npz", 1, INTR)
    fake = FakeRealSense({WRIST: tmp_path / "wrist.npz", USER: tmp_path / "user.npz"})
    monkeypatch.setitem(sys.modules, "pyrealsense2", fake)
    return fake


def _user_cal(size: tuple[int, int] = (W, H)) -> UserCameraCalibration:
    return UserCameraCalibration(T_WORLD_USER, CameraIntrinsics(size[0], size[1], 40.0, 40.0,
                                                                31.5, 18.0))


def test_user_camera_streams_from_its_serial_at_the_calibrated_pose(rs, tmp_path):
    depth = np.load(tmp_path / "user.npz")["depth_z16"]
    cam = UserRealSenseCamera(USER, _user_cal())
    with cam:
        f = cam.capture()
    assert rs.started[-1]["serial"] == USER
    assert rs.started[-1]["streams"]["color"][:2] == (W, H)  # the calibrated size
    np.testing.assert_allclose(f.T_world_camera, T_WORLD_USER)
    k = f.intrinsics  # the device's own intrinsics, not the calibration's copy
    assert (k.width, k.height, k.fx, k.cy) == (W, H, 40.1, 18.2)
    np.testing.assert_allclose(f.depth, depth * 0.001, rtol=1e-6)
    # Its points land in the world through the calibrated pose.
    p_cam = f.points_camera()[:1]
    np.testing.assert_allclose(f.points_world()[:1], p_cam @ T_WORLD_USER[:3, :3].T +
                               T_WORLD_USER[:3, 3], atol=1e-9)
    assert not cam.is_connected


def test_user_camera_refuses_a_size_it_was_not_calibrated_at(rs):
    cam = UserRealSenseCamera(USER, _user_cal((640, 360)), RealSenseConfig(width=W, height=H))
    with pytest.raises(InvalidInputError, match="calibrated at 640x360"):
        cam.connect()
    assert not cam.is_connected


def test_user_camera_needs_a_serial_and_a_calibration():
    with pytest.raises(InvalidInputError, match="serial"):
        UserRealSenseCamera("", _user_cal())
    with pytest.raises(InvalidInputError, match="'user_camera'"):
        UserRealSenseCamera(USER, None)


def test_robot_server_serves_the_second_realsense_as_its_user_camera(rs, tmp_path, capsys):
    from teleograsp.cli.robot_server import RobotServerCli, _real, main

    cal = CellCalibration(T_link6_camera=make_T(np.eye(3), [0.07, 0.0, 0.03]), table_z=-0.01,
                          camera=D435I_640x480, user_camera=_user_cal())
    path = cal.save(tmp_path / "cell.json")
    arm, cams = _real(RobotServerCli(real=True, calibration=path, user_camera_serial=USER,
                                     wrist_serial=WRIST, gripper_model="g2"))
    assert sorted(cams) == ["user", "wrist"]
    cams["wrist"].connect()  # type: ignore[attr-defined]
    assert rs.started[-1]["serial"] == WRIST
    cams["wrist"].disconnect()  # type: ignore[attr-defined]
    user = cams["user"]
    assert isinstance(user, UserRealSenseCamera)
    user.connect()
    np.testing.assert_allclose(user.capture().T_world_camera, T_WORLD_USER)
    user.disconnect()
    np.testing.assert_allclose(cams["wrist"].T_link6_camera, cal.T_link6_camera)  # type: ignore
    assert arm.config.workspace.table_z == -0.01  # type: ignore[attr-defined]
    assert arm.config.gripper_model == "g2"  # type: ignore[attr-defined]
    # A calibration without the user camera: a clear refusal, no traceback.
    cal.with_(user_camera=None).save(path)
    assert main(["--real", "--calibration", str(path), "--user-camera-serial", USER]) == 1
    assert "field 'user_camera'" in capsys.readouterr().err


def test_remote_wiring_selects_the_scene_camera(monkeypatch):
    from webteleop import remote

    opened: list[str] = []

    class Arm:
        def __init__(self, *a, **k) -> None: ...

        def connect(self) -> None: ...

    class Camera:
        def __init__(self, endpoint: str, camera: str, timeout: float) -> None:
            self.camera = camera

        def connect(self) -> None:
            opened.append(self.camera)

        def capture(self) -> None:
            if self.camera == "zed":
                raise RuntimeError("no such camera on the server")

        def disconnect(self) -> None: ...

    monkeypatch.setattr(remote, "RemoteArm", Arm)
    monkeypatch.setattr(remote, "RemoteCamera", Camera)
    rig = remote.build_remote_rig("tcp/127.0.0.1:1")
    assert rig.user_camera is not None and rig.user_camera.camera == "user"
    opened.clear()
    rig = remote.build_remote_rig("tcp/127.0.0.1:1", user_camera=None)
    assert rig.user_camera is None and opened == ["wrist"]
    rig = remote.build_remote_rig("tcp/127.0.0.1:1", user_camera="zed")
    assert rig.user_camera is None  # the server has no such camera: wrist cloud only

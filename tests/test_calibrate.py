"""The cell calibration workflow: ``teleograsp-calibrate`` on a twin whose camera mount and table
are not where the constants say, the calibration file, and its consumers."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from robots.cell_calibration import CellCalibration, UserCameraCalibration, load_calibration
from robots.charuco import BoardSpec, detect_board
from robots.xarm6 import constants as C
from teleograsp.cli.calibrate import mount_error_T
from teleograsp.core.errors import InvalidInputError, WorkspaceViolationError
from teleograsp.core.frame import D435I_640x480, RGBDFrame
from teleograsp.core.transforms import inv_T, make_T, quat_wxyz_to_R, rotation_angle

REPO = Path(__file__).resolve().parents[1]
MOUNT_ERROR = (0.004, -0.003, 0.002, 1.0, -0.8, 1.5)  # m, m, m, deg, deg, deg
TABLE_Z = -0.012


def _run_cli(args: list[str]) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(REPO), "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    return subprocess.run([sys.executable, "-m", "teleograsp.cli.calibrate", *args], check=False,
                          env=env, capture_output=True, text=True, timeout=300, cwd=REPO)


@pytest.mark.slow
def test_cli_recovers_a_perturbed_mount_table_and_user_camera(tmp_path):
    out = tmp_path / "cell.json"
    r = _run_cli(["--out", str(out), "--twin-table-z", str(TABLE_Z), "--poses", "8",
                  "--twin-mount-error", *map(str, MOUNT_ERROR)])
    assert r.returncode == 0, r.stderr
    cal = CellCalibration.load(out)
    T_true = C.T_LINK6_CAMERA @ mount_error_T(MOUNT_ERROR)
    # The perturbation is well above the tolerance, so recovering it is not the default.
    assert np.linalg.norm(T_true[:3, 3] - C.T_LINK6_CAMERA[:3, 3]) > 0.005
    assert np.linalg.norm(cal.T_link6_camera[:3, 3] - T_true[:3, 3]) < 0.003
    assert np.rad2deg(rotation_angle(cal.T_link6_camera[:3, :3], T_true[:3, :3])) < 1.0
    # The board's face is 0.5 mm above the table (visual lift): within 2 mm of the table.
    assert abs(cal.table_z - TABLE_Z) < 0.002
    assert cal.num_captures >= 6 and cal.source == "twin"
    assert cal.residuals["hand_eye_translation_m"] < 0.003
    # The fixed user camera, placed from the board seen by both cameras.
    from scenes.calibration_board import R_MJCAM_CV, USER_CAMERA_POS
    from scenes.stage import look_at_quat

    eye = np.asarray(USER_CAMERA_POS)
    target = np.array([*C.DETECTION_CAMERA_XY, TABLE_Z])
    T_world_user = make_T(quat_wxyz_to_R(look_at_quat(eye, target)) @ R_MJCAM_CV, eye)
    assert cal.user_camera is not None
    U = cal.user_camera.T_world_camera
    assert np.linalg.norm(U[:3, 3] - T_world_user[:3, 3]) < 0.005
    assert np.rad2deg(rotation_angle(U[:3, :3], T_world_user[:3, :3])) < 1.0
    meta = json.loads(out.read_text())
    assert meta["format"] == "teleograsp-calibration" and meta["version"] == 1
    assert meta["created"] and meta["camera"]["fx"] == pytest.approx(D435I_640x480.fx)


def test_cli_reports_a_board_it_cannot_see(tmp_path):
    out = tmp_path / "cell.json"
    r = _run_cli(["--out", str(out), "--poses", "5", "--board-xy", "0.4", "0.6",
                  "--no-user-camera"])
    assert r.returncode == 1
    assert "saw the board" in r.stderr and "Traceback" not in r.stderr
    assert not out.exists()


def test_cli_writes_the_board_to_print(tmp_path):
    import cv2

    out = tmp_path / "board.png"
    from teleograsp.cli.calibrate import main

    assert main(["--write-board", str(out), "--board.square", "0.03", "--board.marker",
                 "0.022"]) == 0
    img = cv2.imread(str(out), cv2.IMREAD_GRAYSCALE)
    assert img.shape == (600, 840)  # 5 x 7 squares of 30 mm at 4000 px/m
    K = D435I_640x480
    # The printed image, seen head-on, is the board it describes.
    spec = BoardSpec(square=0.03, marker=0.022)
    view = cv2.resize(img, (560, 400))
    canvas = np.full((K.height, K.width), 255, np.uint8)
    canvas[40:440, 40:600] = view
    obs = detect_board(np.repeat(canvas[..., None], 3, axis=2), K, spec)
    assert obs is not None and obs.num_corners == 24
    assert not (tmp_path / "calibration.json").exists()


def _cal() -> CellCalibration:
    T = C.T_LINK6_CAMERA @ mount_error_T((0.002, 0.0, -0.001, 0.5, 0.0, -0.3))
    user = UserCameraCalibration(make_T(np.eye(3), [1.0, 0.5, 0.6]), D435I_640x480)
    return CellCalibration(T_link6_camera=T, table_z=-0.015, user_camera=user,
                           residuals={"hand_eye_translation_m": 0.0004}, source="twin")


def test_file_round_trip(tmp_path):
    cal = _cal()
    back = CellCalibration.load(cal.save(tmp_path / "sub" / "cell.json"))
    np.testing.assert_allclose(back.T_link6_camera, cal.T_link6_camera, atol=1e-12)
    assert back.table_z == cal.table_z and back.camera == cal.camera
    assert back.user_camera is not None and back.user_camera.intrinsics == D435I_640x480
    np.testing.assert_allclose(back.user_camera.T_world_camera, cal.user_camera.T_world_camera)
    assert back.residuals == cal.residuals
    assert load_calibration(None).table_z == C.TABLE_Z  # no file: the twin's constants


@pytest.mark.parametrize(("edit", "match"), [
    (lambda d: d.update(format="teleograsp-demo"), "'format'"),
    (lambda d: d.update(version=99), "'version'"),
    (lambda d: d.pop("table_z"), "'table_z' is missing"),
    (lambda d: d.update(table_z="low"), "'table_z' has the wrong type"),
    (lambda d: d.update(T_link6_camera=[[1, 0], [0, 1]]), "'T_link6_camera' must be 4 x 4"),
    (lambda d: d.update(T_link6_camera=(2 * np.eye(4)).tolist()), "T_link6_camera"),
    (lambda d: d["camera"].pop("fx"), "'camera' lacks 'fx'"),
    (lambda d: d["user_camera"].update(T_world_camera="x"), "'T_world_camera'"),
])
def test_bad_fields_name_the_file_and_the_field(tmp_path, edit, match):
    d = _cal().to_dict()
    edit(d)
    p = tmp_path / "cell.json"
    p.write_text(json.dumps(d))
    with pytest.raises(InvalidInputError, match=match) as e:
        CellCalibration.load(p)
    assert str(p) in str(e.value)


def test_unreadable_files(tmp_path):
    with pytest.raises(InvalidInputError, match="cannot read"):
        CellCalibration.load(tmp_path / "missing.json")
    (tmp_path / "x.json").write_text("{not json")
    with pytest.raises(InvalidInputError, match="is not JSON"):
        CellCalibration.load(tmp_path / "x.json")


def test_safety_layer_takes_the_measured_table():
    ws = _cal().workspace()
    assert ws.table_z == -0.015 and ws.lower[2] == pytest.approx(C.TABLE_Z - 0.02 - 0.015)
    ws.check(np.array([0.4, 0.0, -0.010]))  # below z = 0 but above the measured table
    with pytest.raises(WorkspaceViolationError, match="below the table plane"):
        ws.check(np.array([0.4, 0.0, -0.0145]))


def test_engine_uses_the_calibrated_mount_and_table():
    from grasping.demos import DemoLibrary
    from grasping.demos.engine import GraspEngine, start_pose_from_frame

    cal = _cal()
    T_world_tcp = make_T(np.diag([1.0, -1.0, -1.0]), [0.4, 0.0, 0.3])
    T_world_camera = T_world_tcp @ inv_T(C.T_LINK6_TCP) @ cal.T_link6_camera
    frame = RGBDFrame(np.zeros((480, 640, 3), np.uint8), np.zeros((480, 640), np.float32),
                      D435I_640x480, T_world_camera, 0.0)
    np.testing.assert_allclose(start_pose_from_frame(frame, cal.T_link6_camera), T_world_tcp,
                               atol=1e-12)
    # The constant would put the start pose off by the mount error.
    assert np.linalg.norm(start_pose_from_frame(frame)[:3, 3] - T_world_tcp[:3, 3]) > 1e-3
    engine = GraspEngine(DemoLibrary(None), calibration=cal)
    assert engine.config.analysis.table_z == -0.015
    np.testing.assert_allclose(engine.T_link6_camera, cal.T_link6_camera)
    assert GraspEngine(DemoLibrary(None)).config.analysis.table_z == C.TABLE_Z
    with pytest.raises(InvalidInputError, match="CellCalibration"):
        GraspEngine(DemoLibrary(None), calibration="cell.json")  # type: ignore[arg-type]


def test_board_detection_needs_the_board():
    blank = np.full((480, 640, 3), 128, np.uint8)
    assert detect_board(blank, D435I_640x480, BoardSpec()) is None
    with pytest.raises(InvalidInputError, match="does not match the intrinsics"):
        detect_board(np.zeros((10, 10, 3), np.uint8), D435I_640x480, BoardSpec())
    with pytest.raises(InvalidInputError, match="smaller than the square"):
        BoardSpec(square=0.02, marker=0.03)


def test_robot_server_refuses_a_bad_calibration_file(tmp_path, capsys):
    from teleograsp.cli.robot_server import main

    bad = tmp_path / "cell.json"
    bad.write_text(json.dumps({"format": "teleograsp-calibration", "version": 1}))
    assert main(["--twin", "--calibration", str(bad), "--listen", "tcp/127.0.0.1:0"]) == 1
    err = capsys.readouterr().err
    assert str(bad) in err and "'T_link6_camera' is missing" in err


def test_webteleop_takes_the_table_plane_from_the_calibration(tmp_path, monkeypatch):
    from webteleop import wiring
    from webteleop.cli import main

    bad = tmp_path / "bad.json"
    bad.write_text("[]")
    with pytest.raises(SystemExit, match="expected a JSON object") as e:
        main(["--calibration", str(bad), "--port", "0"])
    assert str(bad) in str(e.value)
    seen = {}

    class Stop(Exception):
        pass

    def session_for(rig, token=None, config=None):
        seen["config"] = config
        raise Stop

    monkeypatch.setattr(wiring, "build_twin_rig", lambda *a, **k: object())
    monkeypatch.setattr(wiring, "session_for", session_for)
    path = _cal().save(tmp_path / "cell.json")
    with pytest.raises(Stop):
        main(["--calibration", str(path), "--port", "0"])
    assert seen["config"].workspace.table_z == -0.015

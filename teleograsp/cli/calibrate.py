"""``teleograsp-calibrate``: calibrate a cell with a printed ChArUco board lying on the table.

The arm (the twin by default, ``--real --ip ...`` for the xArm6) visits ``--poses`` wrist-camera
poses around the board, each looking at its centre from a different tilt and roll. At each
pose the wrist camera's image gives the board pose ``T_camera_board`` and the arm gives
``T_world_link6``; the hand-eye solver (:mod:`robots.calibration`, AX = XB) gives
``T_link6_camera``, and the board's corners mapped into the world give the table plane (the
board lies on it). A fixed user camera that sees the board too is placed in the world from the
same board pose. The result is a versioned calibration file (:mod:`robots.cell_calibration`).

    teleograsp-calibrate --out cell.json                          # rehearse on the twin
    teleograsp-calibrate --real --ip 192.168.1.222 --out cell.json
    teleograsp-calibrate --real --user-camera-serial 123456789012 --out cell.json
    teleograsp-calibrate --twin-table-z -0.01 --twin-mount-error 0.004 0 0 0 1 0   # a twin
                                                         # with a known error, to check it

Print the board (``teleograsp-calibrate --write-board board.png`` writes it and exits) at
100 %, glue it flat on the table, measure one square and pass it as ``--board.square`` (m).
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import tyro
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from robots.arm import Arm
from robots.calibration import calibrate_hand_eye, hand_eye_residuals
from robots.camera import Camera
from robots.cell_calibration import CellCalibration, UserCameraCalibration
from robots.charuco import BoardObservation, BoardSpec, detect_board
from robots.xarm6 import constants as C
from teleograsp.core.errors import InvalidInputError, TeleograspError
from teleograsp.core.transforms import inv_T, make_T, rotation_angle

MIN_CAPTURES = 5


@dataclass(frozen=True)
class CalibrateConfig:
    """Calibrate the wrist camera, the table plane (and a user camera) with a ChArUco board."""

    out: Path = Path("calibration.json")
    """Where to write the calibration file."""
    real: bool = False
    """Drive the real xArm6 (extra 'xarm') and the wrist RealSense (extra 'realsense')."""
    ip: str = "192.168.1.222"
    """The xArm controller's address (with --real)."""
    wrist_serial: str | None = None
    """Real: the wrist RealSense's serial (None = the first one found)."""
    user_camera_serial: str | None = None
    """Real: a second RealSense looking at the workspace, calibrated in the world too."""
    user_camera: bool = True
    """Twin: also calibrate the scene's fixed user camera."""
    board: BoardSpec = field(default_factory=BoardSpec)
    """The printed board (measure the squares)."""
    board_xy: tuple[float, float] = C.DETECTION_CAMERA_XY
    """Where the board's centre roughly lies on the table (world x, y, m): the poses aim there."""
    board_thickness: float = 0.0
    """Thickness (m) of the board's backing: the table is that far below the board's face."""
    poses: int = 12
    """Capture poses (at least 5 that see the board)."""
    distance: float = 0.42
    """Camera distance (m) from the board centre."""
    tilt_deg: float = 22.0
    """Largest tilt of the viewing direction from vertical (deg)."""
    roll_deg: float = 20.0
    """Largest roll of the camera about its viewing axis (deg)."""
    speed: float = 0.6
    """Joint speed of the moves between poses (rad/s)."""
    settle_s: float = 0.3
    """Real arm: wait after each move before the capture (s)."""
    method: str = "park"
    """Hand-eye method: tsai, park, horaud, andreff, daniilidis."""
    write_board: Path | None = None
    """Only write the board image (PNG, 4000 px/m, print at 100 %) and exit."""
    twin_table_z: float = C.TABLE_Z
    """Twin: the table top's height (m), to rehearse a table that is not at z = 0."""
    twin_mount_error: tuple[float, float, float, float, float, float] = (0.0, 0.0, 0.0, 0.0, 0.0,
                                                                         0.0)
    """Twin: the wrist camera's true mount relative to the nominal one, in the camera frame:
    dx, dy, dz (m), then rx, ry, rz (deg, extrinsic xyz)."""
    seed: int = 0
    """Twin: camera noise seed."""


def mount_error_T(error: Sequence[float]) -> NDArray[np.float64]:
    """(4, 4) ``T_nominal_true`` from (dx, dy, dz m, rx, ry, rz deg)."""
    e = np.asarray(error, dtype=np.float64).reshape(6)
    return make_T(Rotation.from_euler("xyz", e[3:], degrees=True).as_matrix(), e[:3])


def view_poses(cfg: CalibrateConfig, table_z: float = C.TABLE_Z) -> list[NDArray[np.float64]]:
    """``T_world_camera`` (4, 4) of the capture poses: on a cone around the vertical through
    the board centre, each looking at it, tilt and roll varied so every flange axis turns."""
    centre = np.array([cfg.board_xy[0], cfg.board_xy[1], table_z])
    # Nominal orientation: looking straight down, image x along world -y (the detection pose).
    R0 = Rotation.from_matrix(np.array([[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]]))
    out = []
    n = max(int(cfg.poses), 1)
    for i in range(n):
        phi = 2.0 * np.pi * i / n
        tilt = np.deg2rad(cfg.tilt_deg) * (1.0 if i % 2 == 0 else 0.55)
        roll = np.deg2rad(cfg.roll_deg) * np.sin(2.0 * phi + 0.7)
        axis = np.array([-np.sin(phi), np.cos(phi), 0.0])  # tilt about a horizontal axis
        R = Rotation.from_rotvec(axis * tilt) * R0 * Rotation.from_rotvec([0.0, 0.0, roll])
        Rm = R.as_matrix()
        pos = centre - cfg.distance * Rm[:, 2]  # optical axis through the board centre
        out.append(make_T(Rm, pos))
    return out


@dataclass(frozen=True)
class Capture:
    T_world_link6: NDArray[np.float64]
    wrist: BoardObservation
    user: BoardObservation | None


def _board_world_points(caps: Sequence[Capture], X: NDArray) -> NDArray[np.float64]:
    pts = []
    for c in caps:
        T = c.T_world_link6 @ X @ c.wrist.T_camera_board
        pts.append(c.wrist.corners_board @ T[:3, :3].T + T[:3, 3])
    return np.concatenate(pts)


def fit_table(points_world: NDArray, centre_xy: Sequence[float], thickness: float
              ) -> tuple[float, NDArray[np.float64], float]:
    """Plane through (N, 3) world points: (table height at ``centre_xy``, unit normal (up),
    RMS distance to the plane)."""
    c = points_world.mean(axis=0)
    _, _, vt = np.linalg.svd(points_world - c)
    nrm = vt[2] if vt[2][2] > 0 else -vt[2]
    rms = float(np.sqrt(np.mean(((points_world - c) @ nrm) ** 2)))
    # z of the plane above centre_xy: n . (p - c) = 0.
    z = c[2] - (nrm[0] * (centre_xy[0] - c[0]) + nrm[1] * (centre_xy[1] - c[1])) / nrm[2]
    return float(z - thickness), nrm, rms


def calibrate_cell(arm: Arm, wrist: Camera, cfg: CalibrateConfig,
                   kinematics: Any = None, user: Camera | None = None,
                   log: Any = print) -> CellCalibration:
    """Run the capture poses and solve. The arm must be connected and clear to move.

    Raises:
        InvalidInputError: too few poses saw the board (the message says how many did).
        TeleograspError: the arm refused or failed a move.
    """
    from robots.xarm6.kinematics import XArm6Kinematics

    kin = kinematics or XArm6Kinematics()
    q = np.asarray(arm.get_state().q, dtype=np.float64)
    caps: list[Capture] = []
    intr = None
    user_intr = None
    for i, T_world_camera in enumerate(view_poses(cfg)):
        T_world_tcp = C.T_world_tcp_from_camera(T_world_camera)
        res = kin.ik(T_world_tcp, q)
        if not res.converged:
            log(f"pose {i + 1}/{cfg.poses}: out of reach, skipped")
            continue
        arm.move_to_joints(res.q, cfg.speed)
        if cfg.real and cfg.settle_s > 0:
            time.sleep(cfg.settle_s)
        q = np.asarray(arm.get_state().q, dtype=np.float64)
        T_world_link6 = arm.get_state().T_world_tcp @ inv_T(C.T_LINK6_TCP)
        frame = wrist.capture()
        intr = frame.intrinsics
        obs = detect_board(frame.rgb, frame.intrinsics, cfg.board)
        uobs = None
        if user is not None:
            uf = user.capture()
            user_intr = uf.intrinsics
            uobs = detect_board(uf.rgb, uf.intrinsics, cfg.board)
        if obs is None:
            log(f"pose {i + 1}/{cfg.poses}: board not seen, skipped")
            continue
        log(f"pose {i + 1}/{cfg.poses}: {obs.num_corners} corners, "
            f"{obs.reprojection_rms:.2f} px rms" + ("" if user is None else
                                                  f"; user camera {'sees' if uobs else 'misses'}"
                                                  " the board"))
        caps.append(Capture(T_world_link6, obs, uobs))
    if len(caps) < MIN_CAPTURES or intr is None:
        raise InvalidInputError(
            f"only {len(caps)} of {cfg.poses} poses saw the board (need {MIN_CAPTURES}): check "
            f"that it lies near --board-xy {list(cfg.board_xy)} and matches --board.*")
    A = [c.T_world_link6 for c in caps]
    B = [c.wrist.T_camera_board for c in caps]
    X = calibrate_hand_eye(A, B, cfg.method)
    he = hand_eye_residuals(X, A, B)
    table_z, normal, table_rms = fit_table(_board_world_points(caps, X), cfg.board_xy,
                                           cfg.board_thickness)
    residuals = {"hand_eye_translation_m": he.max_translation,
                 "hand_eye_rotation_deg": float(np.rad2deg(he.max_rotation)),
                 "reprojection_rms_px": float(np.mean([c.wrist.reprojection_rms for c in caps])),
                 "table_rms_m": table_rms,
                 "table_tilt_deg": float(np.rad2deg(np.arccos(np.clip(normal[2], -1, 1))))}
    user_cal = None
    seen = [c.user for c in caps if c.user is not None]
    if user is not None:
        if not seen or user_intr is None:
            log("the user camera never saw the board: it is left uncalibrated")
        else:
            user_cal, spread = _user_camera(he.T_world_target, seen, user_intr)
            residuals["user_camera_reprojection_rms_px"] = float(
                np.mean([o.reprojection_rms for o in seen]))
            residuals["user_camera_spread_m"] = spread
    source = f"real {cfg.ip}" if cfg.real else "twin"
    return CellCalibration(T_link6_camera=X, table_z=table_z, camera=intr, user_camera=user_cal,
                           residuals=residuals, created=datetime.now(timezone.utc).isoformat(),
                           source=source, board=cfg.board.to_dict(),
                           table_normal=(float(normal[0]), float(normal[1]), float(normal[2])),
                           num_captures=len(caps))


def _user_camera(T_world_board: NDArray, seen: Sequence[BoardObservation], intr: Any
                 ) -> tuple[UserCameraCalibration, float]:
    """The fixed camera's world pose from its views of the (fixed) board: the mean over views,
    and the largest distance of a view from it (m)."""
    Ts = [T_world_board @ inv_T(o.T_camera_board) for o in seen]
    t = np.mean([T[:3, 3] for T in Ts], axis=0)
    R = Rotation.from_matrix(np.stack([T[:3, :3] for T in Ts])).mean().as_matrix()
    spread = max(float(np.linalg.norm(T[:3, 3] - t)) for T in Ts)
    return UserCameraCalibration(make_T(R, t), intr, "user"), spread


def _twin(cfg: CalibrateConfig) -> tuple[Arm, Camera, Camera | None, Any]:
    from robots.xarm6.twin import MujocoArm, TwinConfig
    from scenes.calibration_board import build_calibration_scene
    from scenes.cameras import UserCamera, WristCamera

    T_true = C.T_LINK6_CAMERA @ mount_error_T(cfg.twin_mount_error)
    model, data = build_calibration_scene(cfg.board, cfg.board_xy, cfg.twin_table_z, T_true,
                                          with_user_camera=cfg.user_camera)
    arm = MujocoArm(model, data, TwinConfig(realtime=False))
    arm.connect()
    wrist = WristCamera(model, data, seed=cfg.seed)
    user = (UserCamera(model, data, width=1280, height=720, seed=cfg.seed + 1)
            if cfg.user_camera else None)
    return arm, wrist, user, lambda: [c.close() for c in (wrist, user) if c is not None]


def _real(cfg: CalibrateConfig) -> tuple[Arm, Camera, Camera | None, Any]:
    from robots.realsense import RealSenseCamera, RealSenseConfig
    from robots.xarm6.real import XArm6Real, XArm6RealConfig

    arm = XArm6Real(XArm6RealConfig(ip=cfg.ip))
    arm.connect()
    wrist = RealSenseCamera(RealSenseConfig(serial=cfg.wrist_serial), pose_source=arm.get_tcp_pose)
    wrist.connect()
    user = None
    if cfg.user_camera_serial:
        user = RealSenseCamera(RealSenseConfig(serial=cfg.user_camera_serial))
        user.connect()

    def close() -> None:
        for cam in (wrist, user):
            if cam is not None:
                cam.disconnect()
        arm.disconnect()
    return arm, wrist, user, close


def run(cfg: CalibrateConfig) -> CellCalibration:
    """Build the arm and cameras, calibrate, write the file; return the calibration."""
    arm, wrist, user, close = _real(cfg) if cfg.real else _twin(cfg)
    try:
        cal = calibrate_cell(arm, wrist, cfg, user=user if (cfg.real or cfg.user_camera) else None)
    finally:
        try:
            arm.stop()
        finally:
            close()
    cal.save(cfg.out)
    r = cal.residuals
    moved_mm = np.linalg.norm(cal.T_link6_camera[:3, 3] - C.T_LINK6_CAMERA[:3, 3]) * 1000
    turned_deg = np.rad2deg(rotation_angle(cal.T_link6_camera[:3, :3], C.T_LINK6_CAMERA[:3, :3]))
    print(f"teleograsp-calibrate: {cal.num_captures} captures; hand-eye spread "
          f"{r['hand_eye_translation_m'] * 1000:.2f} mm / {r['hand_eye_rotation_deg']:.2f} deg; "
          f"table z = {cal.table_z * 1000:.2f} mm (tilt {r['table_tilt_deg']:.2f} deg); "
          f"mount {moved_mm:.1f} mm / {turned_deg:.2f} deg from nominal; written to {cfg.out}",
          flush=True)
    return cal


def write_board_image(board: BoardSpec, path: Path, px_per_m: float = 4000.0) -> Path:
    """The board as a PNG to print at 100 % (4000 px/m = 101.6 dpi)."""
    import cv2

    if not cv2.imwrite(str(path), board.image(px_per_m)):
        raise InvalidInputError(f"cannot write the board image to {path}")
    sx, sy = board.size
    print(f"teleograsp-calibrate: board image written to {path} ({sx * 1000:.0f} x "
          f"{sy * 1000:.0f} mm at {px_per_m * 0.0254:.1f} dpi); measure a square after printing")
    return path


def main(argv: Sequence[str] | None = None) -> int:
    cfg = tyro.cli(CalibrateConfig, args=argv)
    try:
        if cfg.write_board is not None:
            write_board_image(cfg.board, cfg.write_board)
            return 0
        run(cfg)
    except TeleograspError as e:
        print(f"teleograsp-calibrate: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())

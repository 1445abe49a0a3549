"""``teleograsp-robot-server``: run the robot server for the twin or the real arm.

    teleograsp-robot-server --twin                              # twin, bare robot scene
    teleograsp-robot-server --twin --scene-objects 5 --seed 3   # twin on a tabletop, cameras
    teleograsp-robot-server --twin --frames rec/*.npz           # twin + recorded frames
    teleograsp-robot-server --real --ip 192.168.1.222           # xArm6 + wrist RealSense
    teleograsp-robot-server --real --calibration cell.json --user-camera-serial 123456789012
    teleograsp-robot-server --real --listen tcp/0.0.0.0:7447 --key-file ~/.teleograsp.key
"""

from __future__ import annotations

import logging
import signal
import sys
from dataclasses import dataclass
from pathlib import Path

import tyro

from robots.arm import Arm
from robots.camera import Camera
from robots.cell_calibration import CellCalibration, load_calibration
from robots.server.server import RobotServer, RobotServerConfig
from teleograsp.core.errors import InvalidInputError, TeleograspError


@dataclass
class RobotServerCli:
    """Serve an arm and its camera over Zenoh."""

    listen: str = "tcp/127.0.0.1:7447"
    """Zenoh endpoint to listen on (use the robot computer's address to serve a network)."""
    twin: bool = False
    """Drive the MuJoCo twin (the default when --real is not given)."""
    real: bool = False
    """Drive the real xArm6 (needs the 'xarm' extra) with the wrist RealSense ('realsense')."""
    ip: str = "192.168.1.222"
    """The xArm controller's address (with --real)."""
    frames: tuple[Path, ...] = ()
    """Recorded RGBDFrame .npz files to serve as the camera (replayed in a loop)."""
    scene_objects: int = 0
    """Twin: objects on a tabletop scene (0 = the bare robot scene)."""
    seed: int = 0
    """Twin: the tabletop scene's seed."""
    realtime: bool = True
    """Twin: motions take wall-clock time like the real arm."""
    name: str = "xarm6"
    """The robot's name in the key expressions."""
    frame_hz: float = 5.0
    """RGB-D frames published per second per camera (0 = on request only)."""
    state_hz: float = 20.0
    """Arm states published per second."""
    depth_codec: str = "u16"
    """Depth on the wire: u16 (0.1 mm units), f16 or f32."""
    compress: str = "none"
    """Frame compression: none or zlib (for slow links)."""
    calibration: Path | None = None
    """A cell calibration file (teleograsp-calibrate): the wrist camera's mount, the table plane
    of the safety workspace and the user camera's pose. None = the twin's constants."""
    user_camera_serial: str | None = None
    """--real: a second RealSense (by serial) serving the 'user' camera, placed in the world by
    the calibration's user_camera (required with it)."""
    wrist_serial: str | None = None
    """--real: the wrist RealSense's serial (None = the first found; name it with two)."""
    gripper_model: str = "g1"
    """--real: g1 (the xArm Gripper) or g2 (the xArm Gripper G2, whose force the SDK sets)."""
    key_file: str | None = None
    """Shared-key file (one line, e.g. `openssl rand -hex 32`); required to listen beyond
    loopback. Clients find it through $TELEOGRASP_ZENOH_KEY_FILE."""


def _twin(cli: RobotServerCli) -> tuple[Arm, dict[str, Camera]]:
    import mujoco

    from robots.xarm6.twin import MujocoArm, TwinConfig
    from scenes.cameras import SnapshotCamera, UserCamera, WristCamera

    twin = TwinConfig(realtime=cli.realtime, workspace=_calibration(cli).workspace())
    if cli.scene_objects > 0:
        from scenes.config import TabletopConfig
        from scenes.rig import TwinCell

        cell = TwinCell.build(TabletopConfig(n_objects=cli.scene_objects, seed=cli.seed),
                              twin=twin)
        if cli.frames:
            return cell.arm, {}
        wrist, user = cell.snapshot_cameras()  # each renders on its own thread: physics runs on
        return cell.arm, {"wrist": wrist, "user": user}
    from robots.xarm6.model import load_scene_model

    model = load_scene_model()  # the bare robot scene
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.keyframe("home").id)
    mujoco.mj_forward(model, data)
    arm = MujocoArm(model, data, twin)
    if cli.frames:
        return arm, {}
    cams: dict[str, Camera] = {"wrist": SnapshotCamera(
        lambda m, d: WristCamera(m, d, seed=cli.seed), model, data, arm.lock)}
    if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, "user_camera") >= 0:
        cams["user"] = SnapshotCamera(lambda m, d: UserCamera(m, d, seed=cli.seed + 1), model,
                                      data, arm.lock)
    return arm, cams


def _real(cli: RobotServerCli) -> tuple[Arm, dict[str, Camera]]:
    from robots.realsense import RealSenseCamera, RealSenseConfig, UserRealSenseCamera
    from robots.xarm6.real import XArm6Real, XArm6RealConfig

    cal = _calibration(cli)
    arm = XArm6Real(XArm6RealConfig(ip=cli.ip, workspace=cal.workspace(),
                                    gripper_model=cli.gripper_model))
    if cli.frames:
        return arm, {}
    cams: dict[str, Camera] = {
        "wrist": RealSenseCamera(RealSenseConfig(serial=cli.wrist_serial),
                                 pose_source=arm.get_tcp_pose, T_link6_camera=cal.T_link6_camera)}
    if cli.user_camera_serial:
        cams["user"] = UserRealSenseCamera(cli.user_camera_serial, cal.user_camera)
    return arm, cams


def _calibration(cli: RobotServerCli) -> CellCalibration:
    return load_calibration(cli.calibration)


def main(argv: list[str] | None = None) -> int:
    cli = tyro.cli(RobotServerCli, args=argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(message)s")
    if cli.twin and cli.real:
        raise InvalidInputError("choose one of --twin and --real")
    try:
        arm, cameras = _real(cli) if cli.real else _twin(cli)
    except InvalidInputError as e:  # a bad calibration file or flag: say which, no traceback
        print(f"robot server: {e}", file=sys.stderr)
        return 1
    if cli.frames:
        from robots.server.replay_camera import ReplayCamera

        cameras = {"wrist": ReplayCamera(list(cli.frames))}
    server = RobotServer(arm, cameras, RobotServerConfig(
        listen=cli.listen, name=cli.name, frame_hz=cli.frame_hz, state_hz=cli.state_hz,
        depth_codec=cli.depth_codec, compress=cli.compress, key_file=cli.key_file))
    try:
        server.start()
    except TeleograspError as e:
        print(f"robot server: {e}", file=sys.stderr)
        return 1
    signal.signal(signal.SIGTERM, lambda *_: server._stop.set())
    print(f"robot server ready on {cli.listen} ({type(arm).__name__}, cameras "
          f"{sorted(cameras) or 'none'})", flush=True)
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        pass
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

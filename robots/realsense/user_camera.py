"""The real rig's user camera: a second RealSense, fixed beside the workspace, standing where
the cell calibration put it (``teleograsp-calibrate --real --user-camera-serial SERIAL``).

It is the same :class:`~robots.camera.Camera` as the wrist one (:class:`RealSenseCamera` with no
pose source), so the robot server serves it as its ``user`` camera and the web app shows it as the
scene cloud exactly like the twin's ``scenes.cameras.UserCamera``.

    cal = CellCalibration.load("cell.json")
    camera = UserRealSenseCamera("123456789012", cal.user_camera)
    frame = camera.capture()      # frame.T_world_camera == cal.user_camera.T_world_camera
"""

from __future__ import annotations

import dataclasses

from robots.cell_calibration import UserCameraCalibration
from robots.realsense.camera import RealSenseCamera
from robots.realsense.config_realsense import RealSenseConfig
from teleograsp.core.errors import InvalidInputError


class UserRealSenseCamera(RealSenseCamera):
    """A fixed RealSense at a calibrated world pose.

    Args:
        serial: the device's serial number (the wrist camera is another device).
        calibration: its pose and intrinsics from the cell calibration.
        config: stream settings; the colour/depth size defaults to the calibrated one.

    Raises:
        InvalidInputError: no serial, or no calibration (at construction); at ``connect``, a
            device streaming at another size than the one calibrated.
    """

    def __init__(self, serial: str, calibration: UserCameraCalibration | None,
                 config: RealSenseConfig | None = None) -> None:
        if not serial:
            raise InvalidInputError("the user camera needs the RealSense's serial number")
        if calibration is None:
            raise InvalidInputError(
                "the user camera has no calibration: run teleograsp-calibrate --real "
                "--user-camera-serial ... and pass its file (field 'user_camera')")
        K = calibration.intrinsics
        cfg = config or RealSenseConfig(width=K.width, height=K.height)
        super().__init__(dataclasses.replace(cfg, serial=serial), pose_source=None,
                         T_world_camera=calibration.T_world_camera)
        self.calibration = calibration

    def connect(self) -> None:
        super().connect()
        K, C = self.intrinsics, self.calibration.intrinsics
        if (K.width, K.height) != (C.width, C.height):
            self.disconnect()
            raise InvalidInputError(
                f"user camera {self.config.serial} streams {K.width}x{K.height} but was "
                f"calibrated at {C.width}x{C.height}: stream at the calibrated size or "
                "calibrate again")

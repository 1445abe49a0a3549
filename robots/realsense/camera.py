"""``RealSenseCamera``: the wrist D435i through ``pyrealsense2`` (optional extra).

Colour and depth streams at the configured size, depth aligned to colour (``rs.align``),
intrinsics read from the device's colour profile, depth scale from the depth sensor. The pose of
each frame comes from a callable (usually the arm's TCP pose at capture, composed with the
eye-in-hand calibration ``T_LINK6_CAMERA``).
"""

from __future__ import annotations

from typing import Any, Callable

import numpy as np
from numpy.typing import NDArray

from robots.camera import Camera
from robots.realsense.config_realsense import RealSenseConfig
from robots.realsense.convert import (
    T_world_camera_from_tcp,
    frame_from_raw,
    intrinsics_from_realsense,
)
from robots.xarm6 import constants as C
from teleograsp.core.errors import NotConnectedError, import_extra
from teleograsp.core.frame import CameraIntrinsics, RGBDFrame


def load_pyrealsense2() -> Any:
    return import_extra("pyrealsense2", "the RealSense camera", "Intel's pyrealsense2",
                        "realsense")


class RealSenseCamera(Camera):
    """A RealSense D400 camera.

    Args:
        config: stream settings.
        pose_source: returns the arm's ``T_world_tcp`` (4, 4) at capture; the camera's pose is
            that composed with ``T_link6_camera``. None = a fixed camera at ``T_world_camera``.
        T_link6_camera: the eye-in-hand calibration.
        T_world_camera: pose of a fixed camera (used when ``pose_source`` is None).
    """

    def __init__(self, config: RealSenseConfig | None = None,
                 pose_source: Callable[[], NDArray] | None = None,
                 T_link6_camera: NDArray = C.T_LINK6_CAMERA,
                 T_world_camera: NDArray | None = None) -> None:
        self.config = config or RealSenseConfig()
        self.pose_source = pose_source
        self.T_link6_camera = np.asarray(T_link6_camera, dtype=np.float64)
        self.T_world_camera = np.eye(4) if T_world_camera is None else np.asarray(T_world_camera)
        self._rs: Any = None
        self._pipeline: Any = None
        self._align: Any = None
        self._depth_scale = 0.001
        self._intrinsics_raw: Any = None

    @property
    def is_connected(self) -> bool:
        return self._pipeline is not None

    @property
    def intrinsics(self) -> CameraIntrinsics:
        if self._intrinsics_raw is None:
            raise NotConnectedError("RealSense intrinsics are read from the device: connect first")
        return intrinsics_from_realsense(self._intrinsics_raw)

    def connect(self) -> None:
        rs = load_pyrealsense2()
        cfg = self.config
        pipeline, rs_config = rs.pipeline(), rs.config()
        if cfg.serial:
            rs_config.enable_device(cfg.serial)
        fmt = rs.format.rgb8 if cfg.color_format == "rgb8" else rs.format.bgr8
        rs_config.enable_stream(rs.stream.color, cfg.width, cfg.height, fmt, cfg.fps)
        rs_config.enable_stream(rs.stream.depth, cfg.width, cfg.height, rs.format.z16, cfg.fps)
        try:
            profile = pipeline.start(rs_config)
        except RuntimeError as e:
            raise NotConnectedError(f"cannot start the RealSense (serial {cfg.serial}): {e}") from e
        depth_sensor = profile.get_device().first_depth_sensor()
        self._depth_scale = float(depth_sensor.get_depth_scale())
        color_profile = profile.get_stream(rs.stream.color).as_video_stream_profile()
        self._intrinsics_raw = color_profile.get_intrinsics()
        self._rs, self._pipeline, self._align = rs, pipeline, rs.align(rs.stream.color)
        for _ in range(cfg.warmup_frames):
            pipeline.wait_for_frames(cfg.timeout_ms)

    def disconnect(self) -> None:
        if self._pipeline is not None:
            try:
                self._pipeline.stop()
            finally:
                self._pipeline = None

    def _pose(self) -> NDArray[np.float64]:
        if self.pose_source is None:
            return self.T_world_camera
        return T_world_camera_from_tcp(self.pose_source(), self.T_link6_camera)

    def capture(self) -> RGBDFrame:
        if self._pipeline is None:
            raise NotConnectedError("RealSense not connected: call connect() first")
        T_world_camera = self._pose()
        try:
            frames = self._pipeline.wait_for_frames(self.config.timeout_ms)
        except RuntimeError as e:
            raise NotConnectedError(f"RealSense gave no frame within "
                                    f"{self.config.timeout_ms} ms: {e}") from e
        aligned = self._align.process(frames)
        color, depth = aligned.get_color_frame(), aligned.get_depth_frame()
        if not color or not depth:
            raise NotConnectedError("RealSense frameset lacks colour or depth")
        return frame_from_raw(np.asanyarray(color.get_data()), np.asanyarray(depth.get_data()),
                              self._depth_scale, self._intrinsics_raw, T_world_camera,
                              float(color.get_timestamp()) / 1000.0, self.config.color_format)

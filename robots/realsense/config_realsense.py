"""Configuration of the RealSense wrist camera."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class RealSenseConfig:
    """Settings of :class:`~robots.realsense.camera.RealSenseCamera`.

    Attributes:
        width, height, fps: colour and depth stream format (the design uses 640x480).
        serial: the device's serial number; None = the first device found.
        warmup_frames: frames dropped after start (auto exposure settles).
        timeout_ms: wait for a frameset at most this long.
        color_format: ``"rgb8"`` or ``"bgr8"`` stream format requested from the device.
    """

    width: int = 640
    height: int = 480
    fps: int = 30
    serial: str | None = None
    warmup_frames: int = 10
    timeout_ms: int = 2000
    color_format: str = "rgb8"

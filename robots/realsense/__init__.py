"""The RealSense D435i wrist camera (optional extra ``teleograsp[realsense]``)."""

from robots.realsense.camera import RealSenseCamera as RealSenseCamera
from robots.realsense.config_realsense import RealSenseConfig as RealSenseConfig
from robots.realsense.convert import frame_from_raw as frame_from_raw

__all__ = ["RealSenseCamera", "RealSenseConfig", "frame_from_raw"]

"""The RealSense D435i wrist camera and the real rig's fixed user camera (optional extra
``teleograsp[realsense]``)."""

from robots.realsense.camera import RealSenseCamera as RealSenseCamera
from robots.realsense.config_realsense import RealSenseConfig as RealSenseConfig
from robots.realsense.convert import frame_from_raw as frame_from_raw
from robots.realsense.user_camera import UserRealSenseCamera as UserRealSenseCamera

__all__ = ["RealSenseCamera", "RealSenseConfig", "UserRealSenseCamera", "frame_from_raw"]

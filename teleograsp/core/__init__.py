"""The core layer: value types, errors, transforms and file I/O that every package shares.

Imports nothing of ours (``lint-imports`` checks it) and nothing heavy (numpy only).
"""

from teleograsp.core.errors import TeleograspError as TeleograspError
from teleograsp.core.frame import CameraIntrinsics as CameraIntrinsics
from teleograsp.core.frame import RGBDFrame as RGBDFrame
from teleograsp.core.grasp import Grasp as Grasp

__all__ = ["CameraIntrinsics", "Grasp", "RGBDFrame", "TeleograspError"]

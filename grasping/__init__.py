"""teleograsp grasping: perception, the initial grasp, the contrastive encoder, demonstrations,
the 6-DoF adjustment, planning, search and the grasp service (the benchmark is
:mod:`teleograsp.bench`, a layer above).

Importing this package is cheap: heavy parts (torch, MuJoCo) load from their own modules.
"""

from teleograsp.core.errors import TeleograspError as TeleograspError
from teleograsp.core.frame import CameraIntrinsics as CameraIntrinsics
from teleograsp.core.frame import RGBDFrame as RGBDFrame
from teleograsp.core.grasp import Grasp as Grasp

__all__ = ["CameraIntrinsics", "Grasp", "RGBDFrame", "TeleograspError"]

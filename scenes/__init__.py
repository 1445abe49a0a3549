"""The MuJoCo twin's world: the object library, tabletop scenes and simulated RGB-D cameras.

- :mod:`scenes.library`: :class:`ObjectSpec`, :class:`ObjectLibrary` (``default()``,
  ``from_folder(dir)``), :data:`CATEGORIES`; ``ObjectSpec.trimesh()`` / ``sample_surface()`` give
  an object's surface in its body frame (the encoder's shape set uses them).
- :mod:`scenes.tabletop`: :class:`TabletopScene` / :class:`TabletopConfig`.
- :mod:`scenes.cameras`: :class:`WristCamera`, :class:`UserCamera` (noise model in
  :mod:`scenes.depth_noise`).
"""

from scenes.cameras import UserCamera as UserCamera
from scenes.cameras import WristCamera as WristCamera
from scenes.depth_noise import DepthNoiseConfig as DepthNoiseConfig
from scenes.library import CATEGORIES as CATEGORIES
from scenes.library import ObjectLibrary as ObjectLibrary
from scenes.library import ObjectSpec as ObjectSpec
from scenes.tabletop import TabletopConfig as TabletopConfig
from scenes.tabletop import TabletopScene as TabletopScene

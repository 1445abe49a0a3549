"""One object type: :class:`ObjectSpec` (name, category, mass, friction, colour, how to build
its geoms, its stable resting orientations) and the five categories. The built-in types are in
:mod:`scenes.objects.catalog`; :class:`scenes.library.ObjectLibrary` holds a set of them.

Geometry is built lazily (a pybullet mesh is read, a CoACD decomposition computed or taken from
its cache, on first use). ``ObjectSpec.trimesh()`` returns the object's surface in its body frame;
the encoder's shape set samples it (``ObjectSpec.sample_surface``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import mujoco
import numpy as np
import trimesh
from numpy.typing import NDArray

from robots.xarm6 import constants as C
from scenes.objects.parts import IDENTITY_QUAT, RGBA, Part, Quat, Vec3, add_parts, parts_to_trimesh
from teleograsp.core.errors import InvalidInputError, MeshLoadError
from teleograsp.core.transforms import quat_wxyz_to_R

CATEGORIES: tuple[str, ...] = ("hardware", "ragdoll", "toy", "food", "household")
_FIT_MARGIN = 0.005  # m of clearance the open fingers need around the object
MESH_SUFFIXES = (".obj", ".stl", ".ply", ".off", ".glb", ".gltf")


@dataclass(frozen=True, eq=False)
class ObjectSpec:
    """One object type.

    Attributes:
        name: unique name (lower case, ``[a-z0-9_]``).
        category: one of :data:`CATEGORIES`.
        mass: kg, shared by the collision geoms in proportion to their volume.
        friction: MuJoCo (sliding, torsional, rolling) friction coefficients.
        rgba: main colour (parts may carry their own).
        builder: returns the parts (geoms) in the body frame, base on z = 0 when upright.
        rest_quats: stable resting orientations (``wxyz``, body in world before a random yaw);
            a scene picks one of them at random.
        soft: a soft toy (compliant contacts).
        source: where the geometry comes from (``procedural``, ``pybullet_data/...``, a path).
    """

    name: str
    category: str
    mass: float
    friction: Vec3
    rgba: RGBA
    builder: Callable[[], Sequence[Part]] = field(repr=False)
    rest_quats: tuple[Quat, ...] = (IDENTITY_QUAT,)
    soft: bool = False
    source: str = "procedural"
    _cache: dict[str, Any] = field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.category not in CATEGORIES:
            raise InvalidInputError(
                f"object {self.name!r}: category {self.category!r} is not one of {CATEGORIES}")
        if not (np.isfinite(self.mass) and self.mass > 0):
            raise InvalidInputError(f"object {self.name!r}: mass must be > 0 kg, got {self.mass}")
        if len(self.friction) != 3 or not all(np.isfinite(f) and f >= 0 for f in self.friction):
            raise InvalidInputError(f"object {self.name!r}: bad friction {self.friction}")
        if not self.rest_quats:
            raise InvalidInputError(f"object {self.name!r}: needs at least one rest orientation")

    # --- geometry ----------------------------------------------------------------------
    def parts(self) -> tuple[Part, ...]:
        """The object's geoms (built once, then cached).

        Raises:
            MeshLoadError: a mesh the object needs does not load.
        """
        if "parts" not in self._cache:
            parts = tuple(self.builder())
            if not parts or not any(p.collides for p in parts):
                raise MeshLoadError(
                    f"object {self.name!r} ({self.source}) has no collision geometry")
            self._cache["parts"] = parts
        return self._cache["parts"]

    def trimesh(self, visible_only: bool = True) -> trimesh.Trimesh:
        """The object's surface in its body frame (a copy; metres).

        This is the contract for the encoder's shape set: the union of the visible parts (what a
        camera sees), not boolean-merged, base on z = 0 in the upright pose.

        Args:
            visible_only: True = visible surface; False = the collision geometry.
        """
        key = f"trimesh_{visible_only}"
        if key not in self._cache:
            self._cache[key] = parts_to_trimesh(self.parts(), visible_only)
        return self._cache[key].copy()

    def sample_surface(self, n: int, seed: int = 0) -> NDArray[np.float64]:
        """``n`` points (n, 3) sampled uniformly (by area) on the visible surface, body frame."""
        m = self.trimesh()
        out = trimesh.sample.sample_surface(m, int(n), seed=int(seed))
        return np.asarray(out[0], dtype=np.float64)

    @property
    def size(self) -> Vec3:
        """Extents (x, y, z) in metres of the visible surface, upright body frame."""
        e = self.trimesh().extents
        return (float(e[0]), float(e[1]), float(e[2]))

    def rest_extents(self, rest_index: int = 0) -> NDArray[np.float64]:
        """(3,) world-axis extents when resting in ``rest_quats[rest_index]`` (yaw 0)."""
        R = quat_wxyz_to_R(self.rest_quats[rest_index])
        v = self.trimesh().vertices @ R.T
        return v.max(axis=0) - v.min(axis=0)

    @property
    def fits_gripper(self) -> bool:
        """Whether a top-down grasp can close across it: in some resting pose its narrower
        horizontal extent is below the 85 mm opening (minus a 5 mm margin)."""
        if "fits" not in self._cache:
            widths = [float(np.min(self.rest_extents(i)[:2])) for i in range(len(self.rest_quats))]
            self._cache["fits"] = min(widths) <= C.GRIPPER_STROKE - _FIT_MARGIN
        return self._cache["fits"]

    @property
    def footprint_radius(self) -> float:
        """Radius (m) of a vertical cylinder about the body origin holding the object in any
        resting pose and yaw (for non-overlapping placement)."""
        if "radius" not in self._cache:
            v = self.trimesh().vertices
            r = 0.0
            for q in self.rest_quats:
                w = v @ quat_wxyz_to_R(q).T
                r = max(r, float(np.max(np.hypot(w[:, 0], w[:, 1]))))
            self._cache["radius"] = r
        return self._cache["radius"]

    def scaled(self, factor: float) -> ObjectSpec:
        """Another instance of this type: uniformly scaled by ``factor`` (mass by its cube),
        named ``<name>_x<percent>`` (e.g. ``bowl_small_x080``)."""
        f = float(factor)
        if not (np.isfinite(f) and 0.2 <= f <= 5.0):
            raise InvalidInputError(f"object {self.name!r}: scale must be in [0.2, 5], got {f}")
        parts = self.parts
        return ObjectSpec(f"{self.name}_x{int(round(100 * f)):03d}", self.category,
                          self.mass * f**3, self.friction, self.rgba,
                          lambda: [p.scaled(f) for p in parts()], self.rest_quats, self.soft,
                          f"{self.source} x{f:g}")

    # --- MuJoCo ------------------------------------------------------------------------
    def add_to(self, spec: mujoco.MjSpec, body: mujoco._specs.MjsBody) -> None:
        """Add this object's geoms (visual + collision) to ``body`` of ``spec``.

        Mesh assets are named ``obj_<name>_<k>`` and shared by every instance in the spec.
        """
        solref = (0.03, 1.0) if self.soft else None
        add_parts(spec, body, self.parts(), f"obj_{self.name}", self.rgba, self.mass,
                  self.friction, solref)

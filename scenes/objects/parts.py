"""Geometry parts: the one description every library object is made of.

A :class:`Part` is one MuJoCo geom (a primitive or a mesh) placed in the object's body frame.
The same list of parts gives the MjSpec geoms (:func:`add_parts`) and the object's surface as a
trimesh (:func:`parts_to_trimesh`), so what the camera sees and what the encoder's shape set
samples are the same shape.

Sizes follow MuJoCo's conventions: box = half extents (3,), cylinder = (radius, half height),
capsule = (radius, half length of the segment), ellipsoid = radii (3,), sphere = (radius,).
Quaternions are ``wxyz``. Roles: ``"both"`` (visible and colliding), ``"visual"`` (rendered only),
``"collision"`` (contacts only, hidden in group 3).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import mujoco
import numpy as np
import trimesh
from numpy.typing import NDArray

from teleograsp.core.transforms import make_T, quat_wxyz_to_R

Kind = Literal["box", "cylinder", "capsule", "ellipsoid", "sphere", "mesh"]
Role = Literal["both", "visual", "collision"]
Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]
RGBA = tuple[float, float, float, float]

IDENTITY_QUAT: Quat = (1.0, 0.0, 0.0, 0.0)
VISUAL_GROUP = 2
COLLISION_GROUP = 3

_GEOM_TYPES = {
    "box": mujoco.mjtGeom.mjGEOM_BOX,
    "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER,
    "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE,
    "ellipsoid": mujoco.mjtGeom.mjGEOM_ELLIPSOID,
    "sphere": mujoco.mjtGeom.mjGEOM_SPHERE,
    "mesh": mujoco.mjtGeom.mjGEOM_MESH,
}


@dataclass(frozen=True)
class Part:
    """One geom of an object, in the object's body frame.

    Attributes:
        kind: primitive type or ``"mesh"``.
        size: MuJoCo size of the primitive (unused for meshes).
        pos: (3,) position in the body frame, metres.
        quat: (4,) ``wxyz`` orientation in the body frame.
        rgba: colour; None = the object's colour.
        role: ``"both"``, ``"visual"`` or ``"collision"``.
        vertices: (V, 3) float64 mesh vertices in the part frame (meshes only).
        faces: (F, 3) int32 triangles (meshes only).
    """

    kind: Kind
    size: tuple[float, ...] = ()
    pos: Vec3 = (0.0, 0.0, 0.0)
    quat: Quat = IDENTITY_QUAT
    rgba: RGBA | None = None
    role: Role = "both"
    vertices: NDArray[np.float64] | None = None
    faces: NDArray[np.int32] | None = None

    @property
    def collides(self) -> bool:
        return self.role in ("both", "collision")

    @property
    def visible(self) -> bool:
        return self.role in ("both", "visual")

    def local_trimesh(self) -> trimesh.Trimesh:
        """This part's surface as a trimesh in the part frame."""
        s = self.size
        if self.kind == "box":
            return trimesh.creation.box(extents=2.0 * np.asarray(s[:3]))
        if self.kind == "cylinder":
            return trimesh.creation.cylinder(radius=s[0], height=2.0 * s[1], sections=24)
        if self.kind == "capsule":
            return trimesh.creation.capsule(radius=s[0], height=2.0 * s[1], count=[12, 12])
        if self.kind == "sphere":
            return trimesh.creation.icosphere(subdivisions=2, radius=s[0])
        if self.kind == "ellipsoid":
            m = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
            m.apply_scale(np.asarray(s[:3]))
            return m
        assert self.vertices is not None and self.faces is not None
        return trimesh.Trimesh(self.vertices.copy(), self.faces.copy(), process=False)

    def volume(self) -> float:
        """Solid volume (m^3) MuJoCo will see (a mesh counts as its convex hull)."""
        s = self.size
        if self.kind == "box":
            return 8.0 * s[0] * s[1] * s[2]
        if self.kind == "cylinder":
            return np.pi * s[0] ** 2 * 2.0 * s[1]
        if self.kind == "capsule":
            return np.pi * s[0] ** 2 * 2.0 * s[1] + 4.0 / 3.0 * np.pi * s[0] ** 3
        if self.kind == "sphere":
            return 4.0 / 3.0 * np.pi * s[0] ** 3
        if self.kind == "ellipsoid":
            return 4.0 / 3.0 * np.pi * s[0] * s[1] * s[2]
        return float(self.local_trimesh().convex_hull.volume)

    def scaled(self, factor: float) -> Part:
        """The part scaled uniformly by ``factor`` about the body origin."""
        f = float(factor)
        verts = None if self.vertices is None else self.vertices * f
        return Part(self.kind, tuple(f * x for x in self.size),
                    (f * self.pos[0], f * self.pos[1], f * self.pos[2]), self.quat, self.rgba,
                    self.role, verts, self.faces)

    def transform(self) -> NDArray[np.float64]:
        """(4, 4) pose of the part in the body frame."""
        return make_T(quat_wxyz_to_R(self.quat), self.pos)


def box(half: Sequence[float], pos: Sequence[float] = (0, 0, 0), quat: Quat = IDENTITY_QUAT,
        rgba: RGBA | None = None, role: Role = "both") -> Part:
    """A box with half extents ``half`` (3,)."""
    return Part("box", tuple(float(h) for h in half), _v3(pos), quat, rgba, role)


def cylinder(radius: float, half_height: float, pos: Sequence[float] = (0, 0, 0),
             quat: Quat = IDENTITY_QUAT, rgba: RGBA | None = None, role: Role = "both") -> Part:
    """A cylinder along its local z."""
    return Part("cylinder", (radius, half_height), _v3(pos), quat, rgba, role)


def capsule(radius: float, half_length: float, pos: Sequence[float] = (0, 0, 0),
            quat: Quat = IDENTITY_QUAT, rgba: RGBA | None = None, role: Role = "both") -> Part:
    """A capsule along its local z (``half_length`` excludes the end caps)."""
    return Part("capsule", (radius, half_length), _v3(pos), quat, rgba, role)


def sphere(radius: float, pos: Sequence[float] = (0, 0, 0), rgba: RGBA | None = None,
           role: Role = "both") -> Part:
    return Part("sphere", (radius,), _v3(pos), IDENTITY_QUAT, rgba, role)


def ellipsoid(radii: Sequence[float], pos: Sequence[float] = (0, 0, 0),
              quat: Quat = IDENTITY_QUAT, rgba: RGBA | None = None, role: Role = "both") -> Part:
    return Part("ellipsoid", tuple(float(r) for r in radii), _v3(pos), quat, rgba, role)


def mesh(mesh_: trimesh.Trimesh, rgba: RGBA | None = None, role: Role = "both") -> Part:
    """A mesh part; vertices are taken as given, in the body frame."""
    v = np.asarray(mesh_.vertices, dtype=np.float64)
    f = np.asarray(mesh_.faces, dtype=np.int32)
    return Part("mesh", (), (0.0, 0.0, 0.0), IDENTITY_QUAT, rgba, role, v, f)


def quat_axis_angle(axis: Sequence[float], angle: float) -> Quat:
    """``wxyz`` quaternion of a rotation by ``angle`` (rad) about ``axis``."""
    a = np.asarray(axis, dtype=np.float64)
    a = a / np.linalg.norm(a)
    s = np.sin(angle / 2.0)
    return (float(np.cos(angle / 2.0)), float(a[0] * s), float(a[1] * s), float(a[2] * s))


def quat_mul(a: Quat, b: Quat) -> Quat:
    """Hamilton product ``a * b`` of two ``wxyz`` quaternions."""
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return (w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2)


def parts_to_trimesh(parts: Sequence[Part], visible_only: bool = True) -> trimesh.Trimesh:
    """The union of the parts' surfaces (not boolean-merged) in the body frame.

    Args:
        parts: the object's parts.
        visible_only: use the visible parts (what a camera sees); False = the collision parts.
    """
    meshes = []
    for p in parts:
        if (p.visible if visible_only else p.collides):
            m = p.local_trimesh()
            m.apply_transform(p.transform())
            meshes.append(m)
    out = trimesh.util.concatenate(meshes)
    assert isinstance(out, trimesh.Trimesh)
    return out


def add_parts(spec: mujoco.MjSpec, body: mujoco._specs.MjsBody, parts: Sequence[Part],
              mesh_prefix: str, rgba: RGBA, mass: float, friction: Vec3,
              solref: tuple[float, float] | None = None) -> None:
    """Add the parts as geoms of ``body``; collision geoms share ``mass`` by volume.

    Meshes are added to ``spec`` once per ``mesh_prefix`` (so several instances of one object
    type share their mesh assets).
    """
    coll_volume = sum(p.volume() for p in parts if p.collides)
    density = mass / max(coll_volume, 1e-12)
    for k, p in enumerate(parts):
        g = body.add_geom()
        g.type = _GEOM_TYPES[p.kind]
        if p.kind == "mesh":
            name = f"{mesh_prefix}_{k}"
            if spec.mesh(name) is None:
                m = spec.add_mesh()
                m.name = name
                assert p.vertices is not None and p.faces is not None
                m.uservert = p.vertices.reshape(-1).tolist()
                m.userface = p.faces.reshape(-1).tolist()
                if not p.collides:
                    m.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL
                else:
                    m.maxhullvert = 64
            g.meshname = name
        else:
            g.size[: len(p.size)] = p.size
        g.pos = p.pos
        g.quat = p.quat
        g.rgba = p.rgba if p.rgba is not None else rgba
        if p.collides:
            g.density = density
            g.friction = friction
            g.condim = 6
            if solref is not None:
                g.solref = solref
            g.group = VISUAL_GROUP if p.visible else COLLISION_GROUP
        else:
            g.contype = 0
            g.conaffinity = 0
            g.density = 0.0
            g.group = VISUAL_GROUP


def _v3(p: Sequence[float]) -> Vec3:
    return (float(p[0]), float(p[1]), float(p[2]))

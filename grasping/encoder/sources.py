"""Object types for the shape set: procedural generators, pybullet_data meshes, the scene library.

An :class:`ObjectType` makes seeded *instances* (``make(rng) -> trimesh.Trimesh``, metres, z up,
resting on z = 0). Meshes are read from ``pybullet_data.getDataPath()`` in place (never copied);
the project's object library (``scenes.library``) adds its objects when it is importable.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
import trimesh

from grasping.encoder import procedural
from teleograsp.core.errors import MeshLoadError

# name: (path relative to pybullet_data, category, rotation about x in rad to stand it up,
#        (min, max) of its largest extent in metres)
PYBULLET_MESHES: dict[str, tuple[str, str, float, tuple[float, float]]] = {
    "duck": ("duck.obj", "toy", 0.0, (.06, .12)),
    "teddy": ("teddy2_VHACD_CHs.obj", "toy", 0.0, (.08, .15)),
    "bunny": ("bunny.obj", "toy", np.pi / 2, (.06, .12)),
    "lego": ("lego/lego.obj", "toy", np.pi / 2, (.03, .06)),
    "soccerball": ("soccerball.obj", "round", 0.0, (.05, .1)),
    "pb_mug": ("objects/mug.obj", "container", 0.0, (.09, .13)),
    "jenga": ("jenga/jenga.obj", "box", 0.0, (.07, .12)),
    "domino": ("domino/domino.obj", "box", 0.0, (.04, .06)),
    "prism": ("toys/prism.obj", "box", 0.0, (.05, .1)),
    "toy_cylinder": ("toys/cylinder.obj", "cylinder", 0.0, (.05, .1)),
    "shape_sorter": ("toys/shape_sorter.obj", "toy", 0.0, (.08, .14)),
    "tray": ("tray/tray_textured.obj", "container", 0.0, (.14, .2)),
}
JENGA_SCALE = (0.15, 0.05, 0.03)  # jenga.obj is a unit cube; its URDF scales it to a block


@dataclass(frozen=True)
class ObjectType:
    """One kind of object; instances differ in proportions and size."""

    name: str
    category: str
    source: str  # "procedural" | "pybullet" | "library"
    make: Callable[[np.random.Generator], trimesh.Trimesh]


def pybullet_data_path() -> Path:
    import pybullet_data

    return Path(pybullet_data.getDataPath())


@lru_cache(maxsize=256)
def _load_mesh(path: str) -> trimesh.Trimesh:
    try:
        mesh = trimesh.load(path, force="mesh", process=True)
    except Exception as exc:  # trimesh raises many types for a bad file
        raise MeshLoadError(f"cannot load mesh {path}: {exc}") from exc
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise MeshLoadError(f"mesh {path} is empty or not a triangle mesh")
    return mesh


def _rest(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    lo, hi = mesh.bounds
    mesh.apply_translation([-(lo[0] + hi[0]) / 2, -(lo[1] + hi[1]) / 2, -lo[2]])
    return mesh


def _mesh_instance(base: trimesh.Trimesh, size: tuple[float, float], rng: np.random.Generator,
                   aniso: float = 0.15) -> trimesh.Trimesh:
    """A copy of ``base`` scaled to a random largest extent with mild per-axis stretch."""
    mesh = base.copy()
    mesh.apply_scale(rng.uniform(size[0], size[1]) / float(np.max(mesh.extents)))
    mesh.apply_scale(rng.uniform(1 - aniso, 1 + aniso, size=3))
    return _rest(mesh)


def _pybullet_type(name: str, rel: str, category: str, rx: float,
                   size: tuple[float, float]) -> ObjectType:
    def make(rng: np.random.Generator) -> trimesh.Trimesh:
        base = _load_mesh(str(pybullet_data_path() / rel)).copy()
        if name == "jenga":
            base.apply_scale(JENGA_SCALE)
        if rx:
            base.apply_transform(trimesh.transformations.rotation_matrix(rx, [1, 0, 0]))
        return _mesh_instance(base, size, rng)

    return ObjectType(name, category, "pybullet", make)


def _flat_down(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """Align the oriented bounding box with the axes, shortest side vertical (a stable rest)."""
    mesh = mesh.copy()
    to_origin, extents = trimesh.bounds.oriented_bounds(mesh)
    mesh.apply_transform(to_origin)
    order = np.argsort(extents)[::-1]  # longest -> x, shortest -> z
    perm = np.eye(4)
    perm[:3, :3] = np.eye(3)[order]
    if np.linalg.det(perm[:3, :3]) < 0:
        perm[1, :3] *= -1
    mesh.apply_transform(perm)
    return mesh


def _random_urdf_type(index: int) -> ObjectType:
    rel = f"random_urdfs/{index:03d}/{index:03d}.obj"

    def make(rng: np.random.Generator) -> trimesh.Trimesh:
        base = _flat_down(_load_mesh(str(pybullet_data_path() / rel)))
        return _mesh_instance(base, (.05, .12), rng)

    return ObjectType(f"random_{index:03d}", "irregular", "pybullet", make)


def procedural_types() -> list[ObjectType]:
    return [ObjectType(n, c, "procedural", g) for n, (c, g) in procedural.GENERATORS.items()]


def pybullet_types(n_random: int, seed: int) -> list[ObjectType]:
    """The named pybullet_data meshes plus ``n_random`` of the 1000 random_urdfs (seeded pick)."""
    types = [_pybullet_type(n, *spec) for n, spec in PYBULLET_MESHES.items()]
    root = pybullet_data_path() / "random_urdfs"
    available = sorted(int(p.name) for p in root.iterdir() if p.name.isdigit()) if root.is_dir() \
        else []
    pick = np.random.default_rng(seed).permutation(available)[:n_random]
    return types + [_random_urdf_type(int(i)) for i in sorted(pick)]


# Library objects that are the same kind of object as one of ours share its type (their
# instances mix), so that the train / held-out split by type never puts one kind on both sides.
KIND_OF: dict[str, str] = {
    "rubber_duck": "duck", "teddy_bear": "teddy", "teddy_bear_small": "teddy",
    "plush_bunny": "bunny", "soccer_ball_mini": "sphere", "plush_ball": "sphere",
    "apple": "sphere", "orange": "sphere", "soccerball": "sphere", "mug_classic": "mug",
    "pb_mug": "mug", "screw_m3_15mm": "screw", "screw_m4_25mm": "screw", "bolt_m8_40mm": "screw",
    "screwdriver_small": "screwdriver", "screwdriver_precision": "screwdriver",
    "plate_large": "plate", "plate_small": "plate", "bowl_large": "bowl", "bowl_small": "bowl",
    "soda_can": "can", "soup_can": "can", "chips_can": "can", "paper_cup": "cup",
    "water_bottle": "bottle", "mustard_bottle": "squeeze_bottle", "wrench_13mm": "wrench",
    "donut": "torus", "egg": "ellipsoid", "steel_cube_15mm": "cube", "dice_15mm": "cube",
    "cracker_box": "tall_box", "sugar_box": "tall_box", "storage_box": "tall_box",
    "chocolate_bar": "flat_box", "remote_control": "flat_box", "jenga_block": "jenga",
    "toy_cylinder_block": "toy_cylinder", "lego_brick_2x4": "lego", "lego_brick_2x2": "lego",
    "sponge": "box", "toy_wedge": "prism",
}
# Shape family of a library-only object, by a keyword of its name (else its library category).
FAMILY_KEYWORDS: tuple[tuple[str, str], ...] = (
    ("blob", "irregular"), ("screw", "elongated"), ("bolt", "elongated"), ("key", "elongated"),
    ("battery", "elongated"), ("caterpillar", "elongated"), ("nut", "cylinder"),
    ("tape", "cylinder"), ("candy", "round"), ("star", "box"), ("car", "toy"), ("doll", "toy"),
    ("octopus", "toy"),
)


def kind_of(name: str) -> str:
    """The shape-set type an object belongs to (random_blob_017 -> random_017)."""
    if name.startswith("random_blob_"):
        return "random_" + name.removeprefix("random_blob_")
    return KIND_OF.get(name, name)


def _family(name: str, category: str) -> str:
    for key, fam in FAMILY_KEYWORDS:
        if key in name:
            return fam
    return category


def library_types() -> list[ObjectType]:
    """The scene object library's objects as types (empty when ``scenes.library`` is absent).

    Each instance takes one of the object's stable rest orientations.
    """
    try:
        from scenes.library import ObjectLibrary
    except ImportError:
        return []
    try:
        specs = list(ObjectLibrary.default())
    except Exception:  # the library is another part's; never break the shape set on it
        return []
    types = []
    for spec in specs:
        if not hasattr(spec, "trimesh"):
            continue

        def make(rng: np.random.Generator, spec=spec) -> trimesh.Trimesh:
            from teleograsp.core.transforms import quat_wxyz_to_R

            mesh = spec.trimesh()
            quats = list(getattr(spec, "rest_quats", [(1.0, 0.0, 0.0, 0.0)]))
            T = np.eye(4)
            T[:3, :3] = quat_wxyz_to_R(quats[int(rng.integers(len(quats)))])
            mesh.apply_transform(T)
            s = float(np.max(mesh.extents))  # the library fixes the real size; vary it mildly
            return _mesh_instance(mesh, (0.85 * s, 1.15 * s), rng, aniso=0.1)

        types.append(ObjectType(spec.name, _family(spec.name, str(spec.category)), "library",
                                make))
    return types


def merge_kinds(types: list[ObjectType]) -> list[ObjectType]:
    """Merge types of one kind (see KIND_OF): each instance draws one member's maker."""
    groups: dict[str, list[ObjectType]] = {}
    for t in types:
        groups.setdefault(kind_of(t.name), []).append(t)
    merged = []
    for kind, members in groups.items():
        if len(members) == 1 and members[0].name == kind:
            merged.append(members[0])
            continue

        def make(rng: np.random.Generator, members=members) -> trimesh.Trimesh:
            return members[int(rng.integers(len(members)))].make(rng)

        merged.append(ObjectType(kind, members[0].category,
                                 "+".join(sorted({m.source for m in members})), make))
    return merged


def all_types(n_random: int, seed: int, use_library: bool = True) -> list[ObjectType]:
    """Procedural + pybullet_data (+ library) types, kinds merged, in a fixed order."""
    types = procedural_types() + pybullet_types(n_random, seed)
    if use_library:
        types += library_types()
    return merge_kinds(types)

"""The built-in object catalog (56 types, five categories) and the user-mesh spec factory.

Sizes are real-world: from a 1.5 cm cube and 15 mm screws up to a 19.5 x 14.5 x 25 cm box.
Procedural objects come from :mod:`scenes.objects.shapes`; mesh objects from pybullet_data
(duck, teddy, soccer ball, mug, tray, bunny, random_urdfs), loaded at run time.
"""

from __future__ import annotations

import re
import zlib
from collections.abc import Callable, Sequence
from dataclasses import replace
from functools import partial
from pathlib import Path

import numpy as np

from scenes.objects import shapes as sh
from scenes.objects.meshes import (
    convex_pieces,
    is_nearly_convex,
    load_mesh,
    mesh_parts,
    pybullet_data_path,
)
from scenes.objects.parts import IDENTITY_QUAT, RGBA, Part, Quat, box, cylinder, quat_axis_angle
from scenes.objects.spec import ObjectSpec
from teleograsp.core.transforms import rot_x

UP: Quat = IDENTITY_QUAT
ON_SIDE_X: Quat = quat_axis_angle((1, 0, 0), np.pi / 2)  # object z axis -> world -y
ON_SIDE_Y: Quat = quat_axis_angle((0, 1, 0), np.pi / 2)  # object z axis -> world x
UPSIDE_DOWN: Quat = quat_axis_angle((1, 0, 0), np.pi)
BOX_RESTS = (UP, ON_SIDE_X, ON_SIDE_Y)

# Friction (sliding, torsional, rolling) by material.
WOOD = (0.8, 0.01, 0.0005)
PLASTIC = (0.7, 0.01, 0.0005)
METALF = (0.6, 0.008, 0.0005)
RUBBER = (1.1, 0.02, 0.001)
FABRIC = (1.2, 0.02, 0.001)
CARD = (0.75, 0.01, 0.0005)
CERAMIC = (0.65, 0.008, 0.0005)

RED: RGBA = (0.85, 0.12, 0.1, 1.0)
ORANGE: RGBA = (0.95, 0.5, 0.08, 1.0)
YELLOW: RGBA = (0.96, 0.82, 0.1, 1.0)
GREEN: RGBA = (0.15, 0.65, 0.2, 1.0)
TEAL: RGBA = (0.05, 0.6, 0.6, 1.0)
BLUE: RGBA = (0.1, 0.3, 0.85, 1.0)
PURPLE: RGBA = (0.55, 0.2, 0.7, 1.0)
PINK: RGBA = (0.95, 0.45, 0.65, 1.0)
BROWN: RGBA = (0.55, 0.33, 0.15, 1.0)
TAN: RGBA = (0.85, 0.7, 0.48, 1.0)
WHITE: RGBA = (0.93, 0.93, 0.9, 1.0)
GREY: RGBA = (0.5, 0.52, 0.55, 1.0)
STEEL: RGBA = (0.66, 0.68, 0.72, 1.0)
BRASS: RGBA = (0.78, 0.62, 0.25, 1.0)
CREAM: RGBA = (0.95, 0.88, 0.7, 1.0)
LIME: RGBA = (0.6, 0.85, 0.15, 1.0)
NAVY: RGBA = (0.1, 0.15, 0.45, 1.0)
PALETTE = (RED, ORANGE, YELLOW, GREEN, TEAL, BLUE, PURPLE, PINK, BROWN, TAN, LIME, NAVY)

_YUP_TO_ZUP = rot_x(np.pi / 2)


def _pybullet_mesh(visual: str | None, collision: str, size: float, R_fix: np.ndarray | None,
                   method: str = "split", max_hulls: int = 16) -> list[Part]:
    cpath = pybullet_data_path(collision)
    coll = load_mesh(cpath, size=size, R_fix=R_fix)
    pieces = convex_pieces(coll, method, max_hulls)  # type: ignore[arg-type]
    vis = None
    if visual is not None:
        vis = load_mesh(pybullet_data_path(visual), size=size, R_fix=R_fix, like=cpath)
    return mesh_parts(vis, pieces)


def _soccer_ball(diameter: float) -> list[Part]:
    vis = load_mesh(pybullet_data_path("soccerball.obj"), size=diameter)
    return mesh_parts(vis, []) + [Part("sphere", (0.5 * diameter,), (0, 0, 0.5 * diameter),
                                       role="collision")]


def _tray(width: float) -> list[Part]:
    k = width / 0.6
    vis = load_mesh(pybullet_data_path("tray/tray_textured.obj"), scale=0.5 * k)
    return mesh_parts(vis, []) + sh.tray_walls(width)


def _mug_classic() -> list[Part]:
    """pybullet's ``objects/mug.obj`` as the visual (it is open, not watertight); collision from
    primitives fitted to it: base, ring wall and a three-box handle on +y."""
    vis = load_mesh(pybullet_data_path("objects/mug.obj"), scale=1.0)
    lo, hi = vis.bounds
    r = 0.041
    cy = lo[1] + r  # the cup's axis (the bbox also holds the handle on +y)
    coll = [replace(q, pos=(q.pos[0], q.pos[1] + cy, q.pos[2]), role="collision")
            for q in sh.cup(2 * r, 2 * r, float(hi[2]), False)]
    y0, y1 = cy + r, float(hi[1])
    coll += [box((0.006, 0.5 * (y1 - y0), 0.004), (0, 0.5 * (y0 + y1), 0.08), role="collision"),
             box((0.006, 0.5 * (y1 - y0), 0.004), (0, 0.5 * (y0 + y1), 0.02), role="collision"),
             box((0.006, 0.004, 0.034), (0, y1 - 0.004, 0.05), role="collision")]
    return mesh_parts(vis, []) + coll


def _boxy(x: float, y: float, z: float, rgba: RGBA | None = None) -> list[Part]:
    return [box((0.5 * x, 0.5 * y, 0.5 * z), (0, 0, 0.5 * z), rgba=rgba)]


def _can(radius: float, height: float, rim: RGBA = STEEL) -> list[Part]:
    return [cylinder(radius, 0.5 * height - 0.002, (0, 0, 0.5 * height)),
            cylinder(0.93 * radius, 0.002, (0, 0, 0.002), rgba=rim),
            cylinder(0.93 * radius, 0.002, (0, 0, height - 0.002), rgba=rim)]


def _spec(name: str, category: str, mass: float, friction: tuple[float, float, float], rgba: RGBA,
          builder: Callable[[], Sequence[Part]], rests: tuple[Quat, ...] = (UP,),
          soft: bool = False, source: str = "procedural") -> ObjectSpec:
    return ObjectSpec(name, category, mass, friction, rgba, builder, rests, soft, source)


def _hardware() -> list[ObjectSpec]:
    p = partial
    return [
        _spec("screw_m3_15mm", "hardware", 0.0015, METALF, STEEL,
              p(sh.screw, 0.015, 0.0015, 0.003, 0.002), (ON_SIDE_X,)),
        _spec("screw_m4_25mm", "hardware", 0.003, METALF, BRASS,
              p(sh.screw, 0.025, 0.002, 0.0038, 0.0025), (ON_SIDE_X,)),
        _spec("bolt_m8_40mm", "hardware", 0.022, METALF, STEEL,
              p(sh.bolt, 0.040, 0.004, 0.013, 0.0055), (ON_SIDE_X, UP)),
        _spec("hex_nut_m10", "hardware", 0.011, METALF, STEEL, p(sh.hex_nut, 0.017, 0.008, 0.010)),
        _spec("screwdriver_small", "hardware", 0.045, PLASTIC, RED,
              p(sh.screwdriver, 0.15, 0.011, 0.55, 0.0025, RED), (ON_SIDE_X,)),
        _spec("screwdriver_precision", "hardware", 0.018, PLASTIC, BLUE,
              p(sh.screwdriver, 0.10, 0.0065, 0.5, 0.0015, BLUE), (ON_SIDE_X,)),
        _spec("wrench_13mm", "hardware", 0.08, METALF, STEEL, p(sh.wrench, 0.14, 0.024, 0.006)),
        _spec("hex_key_5mm", "hardware", 0.012, METALF, GREY, p(sh.hex_key, 0.09, 0.03, 0.0028)),
        _spec("battery_aa", "hardware", 0.023, PLASTIC, ORANGE, p(sh.battery, 0.05, 0.007),
              (ON_SIDE_X, UP)),
        _spec("tape_measure", "hardware", 0.15, PLASTIC, YELLOW, p(_boxy, 0.065, 0.035, 0.065),
              (UP, ON_SIDE_Y)),
        _spec("steel_cube_15mm", "hardware", 0.026, METALF, STEEL, p(_boxy, 0.015, 0.015, 0.015)),
    ]


def _ragdoll() -> list[ObjectSpec]:
    p = partial
    return [
        _spec("teddy_bear", "ragdoll", 0.12, FABRIC, BROWN,
              p(_pybullet_mesh, None, "teddy2_VHACD_CHs.obj", 0.15, _YUP_TO_ZUP), (UP,), True,
              "pybullet_data/teddy2_VHACD_CHs.obj"),
        _spec("teddy_bear_small", "ragdoll", 0.05, FABRIC, TAN,
              p(_pybullet_mesh, None, "teddy2_VHACD_CHs.obj", 0.09, _YUP_TO_ZUP), (UP,), True,
              "pybullet_data/teddy2_VHACD_CHs.obj"),
        _spec("plush_bunny", "ragdoll", 0.08, FABRIC, PINK,
              p(_pybullet_mesh, None, "bunny.obj", 0.12, None, "coacd", 12), (UP,), True,
              "pybullet_data/bunny.obj (CoACD)"),
        _spec("rag_doll", "ragdoll", 0.09, FABRIC, PURPLE, p(sh.rag_doll, 0.2, PURPLE, CREAM),
              (UP,), True),
        _spec("plush_octopus", "ragdoll", 0.07, FABRIC, TEAL, p(sh.octopus, 0.16), (UP,), True),
        _spec("plush_caterpillar", "ragdoll", 0.05, FABRIC, LIME,
              p(sh.caterpillar, 0.16, 0.017, 6, [LIME, GREEN]), (UP,), True),
        _spec("plush_ball", "ragdoll", 0.04, FABRIC, ORANGE,
              p(sh.fruit, 0.038, False), (UP,), True),
    ]


def _toy() -> list[ObjectSpec]:
    p = partial
    specs = [
        _spec("rubber_duck", "toy", 0.04, RUBBER, YELLOW,
              p(_pybullet_mesh, "duck.obj", "duck_vhacd.obj", 0.085, _YUP_TO_ZUP), (UP,),
              source="pybullet_data/duck.obj + duck_vhacd.obj"),
        _spec("lego_brick_2x4", "toy", 0.0025, PLASTIC, RED, p(sh.lego_brick, 4, 2, RED)),
        _spec("lego_brick_2x2", "toy", 0.0012, PLASTIC, BLUE, p(sh.lego_brick, 2, 2, BLUE)),
        _spec("jenga_block", "toy", 0.015, WOOD, TAN, p(_boxy, 0.075, 0.025, 0.015),
              (UP, ON_SIDE_Y)),
        _spec("soccer_ball_mini", "toy", 0.05, RUBBER, WHITE, p(_soccer_ball, 0.07),
              source="pybullet_data/soccerball.obj"),
        _spec("toy_car", "toy", 0.09, PLASTIC, RED, p(sh.toy_car, 0.11, 0.05, 0.045, RED)),
        _spec("toy_star", "toy", 0.02, PLASTIC, PURPLE, p(sh.star_prism, 0.045, 0.02, 0.012)),
        _spec("toy_wedge", "toy", 0.03, WOOD, GREEN, p(sh.wedge, 0.07, 0.04, 0.035)),
        _spec("dice_15mm", "toy", 0.004, PLASTIC, WHITE, p(_boxy, 0.015, 0.015, 0.015)),
        _spec("toy_cylinder_block", "toy", 0.03, WOOD, BLUE, p(cylinder_block, 0.02, 0.06),
              (UP, ON_SIDE_X)),
    ]
    for i, idx in enumerate(("000", "017", "123", "256", "512", "777")):
        specs.append(_spec(f"random_blob_{idx}", "toy", 0.05, PLASTIC, PALETTE[(2 * i + 3) % 12],
                           p(_pybullet_mesh, None, f"random_urdfs/{idx}/{idx}.obj",
                             0.06 + 0.005 * i, None), (UP,),
                           source=f"pybullet_data/random_urdfs/{idx}/{idx}.obj"))
    return specs


def cylinder_block(radius: float, height: float) -> list[Part]:
    return [cylinder(radius, 0.5 * height, (0, 0, 0.5 * height))]


def _food() -> list[ObjectSpec]:
    p = partial
    return [
        _spec("mustard_bottle", "food", 0.25, PLASTIC, YELLOW, sh.mustard_bottle,
              (UP, ON_SIDE_X)),
        _spec("soda_can", "food", 0.35, METALF, RED, p(_can, 0.033, 0.122), (UP, ON_SIDE_X)),
        _spec("soup_can", "food", 0.35, METALF, ORANGE, p(_can, 0.034, 0.102), (UP, ON_SIDE_X)),
        _spec("chips_can", "food", 0.2, CARD, GREEN, p(_can, 0.038, 0.24, RED)),
        _spec("cracker_box", "food", 0.41, CARD, RED, p(_boxy, 0.16, 0.06, 0.21),
              (UP, ON_SIDE_X, ON_SIDE_Y)),
        _spec("sugar_box", "food", 0.5, CARD, WHITE, p(_boxy, 0.09, 0.04, 0.175), BOX_RESTS),
        _spec("banana", "food", 0.12, PLASTIC, YELLOW, p(sh.banana, 0.18, 0.018)),
        _spec("apple", "food", 0.18, PLASTIC, RED, p(sh.fruit, 0.038, True)),
        _spec("orange", "food", 0.16, PLASTIC, ORANGE, p(sh.fruit, 0.037, False)),
        _spec("donut", "food", 0.06, FABRIC, BROWN, p(sh.donut, 0.09, 0.015)),
        _spec("chocolate_bar", "food", 0.1, CARD, NAVY, p(_boxy, 0.15, 0.07, 0.012)),
        _spec("egg", "food", 0.06, CERAMIC, CREAM, p(sh.lying_capsule, 0.028, 0.02)),
        _spec("candy", "food", 0.01, PLASTIC, PINK, p(sh.lying_capsule, 0.016, 0.01)),
    ]


def _household() -> list[ObjectSpec]:
    p = partial
    return [
        _spec("plate_large", "household", 0.45, CERAMIC, WHITE, p(sh.plate, 0.19, 0.02, 0.03)),
        _spec("plate_small", "household", 0.25, CERAMIC, TEAL, p(sh.plate, 0.15, 0.017, 0.025)),
        _spec("bowl_large", "household", 0.35, CERAMIC, BLUE, p(sh.bowl, 0.16, 0.065)),
        _spec("bowl_small", "household", 0.2, CERAMIC, ORANGE, p(sh.bowl, 0.12, 0.05)),
        _spec("mug", "household", 0.3, CERAMIC, GREEN, p(sh.cup, 0.075, 0.08, 0.095, True)),
        _spec("mug_classic", "household", 0.3, CERAMIC, CREAM,
              _mug_classic, source="pybullet_data/objects/mug.obj"),
        _spec("paper_cup", "household", 0.01, CARD, WHITE, p(sh.cup, 0.055, 0.08, 0.1, False)),
        _spec("tray", "household", 0.4, PLASTIC, GREY, p(_tray, 0.19),
              source="pybullet_data/tray/tray_textured.obj + traybox.urdf walls"),
        _spec("sponge", "household", 0.015, FABRIC, LIME, p(_boxy, 0.09, 0.06, 0.03),
              (UP, ON_SIDE_X), True),
        _spec("water_bottle", "household", 0.3, PLASTIC, TEAL, p(sh.water_bottle, 0.032, 0.2),
              (UP, ON_SIDE_X)),
        _spec("remote_control", "household", 0.12, PLASTIC, NAVY, p(_boxy, 0.16, 0.045, 0.02)),
        _spec("storage_box", "household", 0.6, CARD, BROWN, p(_boxy, 0.195, 0.145, 0.25)),
    ]


def default_specs() -> list[ObjectSpec]:
    """All built-in object specs, by category."""
    return _hardware() + _ragdoll() + _toy() + _food() + _household()


def mesh_name(path: Path) -> str:
    """An object name (``[a-z0-9_]``) from a mesh file's name."""
    return re.sub(r"[^a-z0-9_]+", "_", path.stem.lower()).strip("_") or "mesh"


def user_mesh_spec(path: Path, category: str, scale: float, density: float,
                   decompose: str, name: str | None = None) -> ObjectSpec:
    """An :class:`ObjectSpec` for a user mesh file (loaded now to size its mass), named after
    the file (``name`` overrides it).

    Raises:
        MeshLoadError: the file does not load.
    """
    m = load_mesh(path, scale=scale)
    hull_volume = float(m.convex_hull.volume)
    mass = float(np.clip(density * hull_volume, 0.005, 2.0))
    name = name or mesh_name(path)
    colour = PALETTE[zlib.crc32(name.encode()) % len(PALETTE)]

    def build() -> list[Part]:
        mm = load_mesh(path, scale=scale)
        method = "hull" if decompose == "hull" or is_nearly_convex(mm) else "coacd"
        return mesh_parts(mm, convex_pieces(mm, method))  # type: ignore[arg-type]

    return ObjectSpec(name, category, mass, PLASTIC, colour, build, (UP,), False, str(path))

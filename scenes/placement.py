"""Choosing and placing a tabletop scene's objects: random types, stable resting orientation,
random yaw and non-overlapping footprints in front of the arm (seeded), none of them in the way
of the arm between its home and detection poses."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from scenes.library import ObjectLibrary, ObjectSpec
from scenes.objects.parts import quat_axis_angle, quat_mul
from teleograsp.core.errors import InvalidInputError
from teleograsp.core.transforms import quat_wxyz_to_R

if TYPE_CHECKING:
    from scenes.config import TabletopConfig




@dataclass
class Placement:
    """Where one object was released: type, body position (3,), quaternion (4,) wxyz, and its
    footprint (a disc of ``radius`` about ``centre`` (2,) on the table)."""

    spec: ObjectSpec
    pos: NDArray[np.float64]
    quat: NDArray[np.float64]
    radius: float
    centre: NDArray[np.float64]


def choose_objects(cfg: TabletopConfig, lib: ObjectLibrary,
                   rng: np.random.Generator) -> list[ObjectSpec]:
    """The object types of a scene: ``cfg.objects``, or ``cfg.n_objects`` drawn at random
    (without repeats while the pool lasts) from the allowed categories."""
    if cfg.objects is not None:
        return [lib.get(n) for n in cfg.objects]
    if cfg.n_objects < 0:
        raise InvalidInputError(f"n_objects must be >= 0, got {cfg.n_objects}")
    pool = []
    for c in cfg.categories or lib.categories:
        pool += lib.names(c)
    if cfg.graspable_only:
        pool = [n for n in pool if lib.get(n).fits_gripper]
    if not pool and cfg.n_objects > 0:
        raise InvalidInputError(f"no objects match categories={cfg.categories} "
                                f"graspable_only={cfg.graspable_only}")
    replace = cfg.n_objects > len(pool)
    idx = rng.choice(len(pool), size=cfg.n_objects, replace=replace) if cfg.n_objects else []
    return [lib.get(pool[int(i)]) for i in idx]


def _disc_meets_rect(xy: NDArray[np.float64], radius: float,
                     rect: tuple[float, float, float, float]) -> bool:
    x0, x1, y0, y1 = rect
    dx = max(x0 - xy[0], 0.0, xy[0] - x1)
    dy = max(y0 - xy[1], 0.0, xy[1] - y1)
    return bool(np.hypot(dx, dy) < radius)


def place_objects(cfg: TabletopConfig, specs: list[ObjectSpec], rng: np.random.Generator,
                  allow_fewer: bool = False) -> list[Placement]:
    """Release poses: a random resting orientation and yaw per object, footprint centres
    uniform in the ranges, footprints ``cfg.gap`` apart (rejection sampling, largest first).
    With ``cfg.with_arm`` an object taller than ``cfg.arm_clearance`` keeps its footprint out of
    ``cfg.arm_keep_out`` (the arm's path to the detection pose).

    Args:
        cfg: ranges, gap, keep-out.
        specs: the object types, in scene order.
        rng: the scene's generator.
        allow_fewer: return the largest subset that could be placed (in ``specs`` order)
            instead of raising.

    Raises:
        InvalidInputError: the objects cannot fit (area bound or failed sampling) and
            ``allow_fewer`` is False.
    """
    (x0, x1), (y0, y1) = cfg.x_range, cfg.y_range
    if not (x1 > x0 and y1 > y0):
        raise InvalidInputError(f"empty placement area x_range={cfg.x_range} y_range={cfg.y_range}")
    poses = []
    for s in specs:
        k = int(rng.integers(len(s.rest_quats))) if cfg.random_rest else 0
        yaw = float(rng.uniform(-np.pi, np.pi))
        q = quat_mul(quat_axis_angle((0, 0, 1), yaw), s.rest_quats[k])
        R = quat_wxyz_to_R(q)
        v = s.trimesh(visible_only=False).vertices @ R.T
        c = 0.5 * (v[:, :2].min(axis=0) + v[:, :2].max(axis=0))  # footprint centre
        radius = float(np.max(np.hypot(v[:, 0] - c[0], v[:, 1] - c[1])))
        tall = cfg.with_arm and float(np.ptp(v[:, 2])) > cfg.arm_clearance
        poses.append((s, np.array(q), float(-v[:, 2].min()), radius, c, tall))
    # Quick bound: discs (radius r + gap/2) whose centres lie in the ranges cannot cover more
    # than ~0.9 of the ranges grown by a mean radius (densest disc packing 0.907).
    radii = np.array([p[3] + 0.5 * cfg.gap for p in poses])
    r_mean = float(radii.mean()) if len(radii) else 0.0
    area = (x1 - x0 + 2 * r_mean) * (y1 - y0 + 2 * r_mean)
    need = float(np.sum(np.pi * radii**2))
    if need > 0.9 * area and not allow_fewer:
        raise InvalidInputError(
            f"{len(specs)} objects need about {need:.3f} m^2 but the placement area "
            f"x{cfg.x_range} y{cfg.y_range} offers {area:.3f} m^2: too many for the table")
    best: dict[int, Placement] = {}
    order = np.argsort([-p[3] for p in poses], kind="stable")  # largest first
    for _attempt in range(8):
        placed: dict[int, Placement] = {}
        for i in order:
            s, q, z, r, c, tall = poses[i]
            for _ in range(300):
                xy = np.array([rng.uniform(x0, x1), rng.uniform(y0, y1)])  # footprint centre
                if tall and _disc_meets_rect(xy, r, cfg.arm_keep_out):
                    continue
                if all(np.hypot(*(xy - p.centre)) >= r + p.radius + cfg.gap
                       for p in placed.values()):
                    pos = np.array([xy[0] - c[0], xy[1] - c[1], z + cfg.drop_height])
                    placed[int(i)] = Placement(s, pos, q, r, xy)
                    break
            else:
                if not allow_fewer:
                    break
        if len(placed) == len(specs):
            return [placed[j] for j in range(len(specs))]
        if len(placed) > len(best):
            best = placed
    if allow_fewer:
        return [best[j] for j in sorted(best)]
    raise InvalidInputError(
        f"could not place {len(specs)} objects without overlap in x{cfg.x_range} y{cfg.y_range} "
        f"(best attempt placed {len(best)}): too many or too large objects for the table")

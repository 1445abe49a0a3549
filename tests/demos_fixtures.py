"""Synthetic objects and demonstrations shared by the demonstration tests (pure geometry)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from grasping.demos import Demonstration
from teleograsp.core.grasp import Grasp
from teleograsp.core.transforms import (
    interp_pose,
    inv_T,
    make_T,
    rot_y,
    rot_z,
    topdown_R,
    transform_points,
)

# Camera straight down 0.45 m above the table at (0.35, 0): OpenCV optical frame, z down.
T_WORLD_CAMERA = make_T(np.diag([1.0, -1.0, -1.0]), [0.35, 0.0, 0.45])


def l_shape_cloud(n: int = 3000, seed: int = 0, centre=(0.35, 0.0), yaw: float = 0.0,
                  scale: float = 1.0, height: float = 0.02) -> NDArray[np.float64]:
    """Top surface of an asymmetric L-shaped slab (world frame), sampled uniformly.

    The L: a 0.12 x 0.04 m bar along x plus a 0.04 x 0.06 m leg at its +x end; ``scale`` scales
    it horizontally, ``yaw`` turns it about its own centroid, which is put at ``centre``.
    """
    rng = np.random.default_rng(seed)
    a = rng.uniform([-0.06, -0.02], [0.06, 0.02], size=(n, 2))
    b = rng.uniform([0.02, 0.02], [0.06, 0.08], size=(n // 2, 2))
    xy = np.concatenate([a, b]) * scale
    xy -= xy.mean(axis=0)
    c, s = np.cos(yaw), np.sin(yaw)
    xy = xy @ np.array([[c, -s], [s, c]]).T + np.asarray(centre)
    z = np.full((len(xy), 1), height)
    return np.concatenate([xy, z], axis=1)


def disc_cloud(radius: float, n: int = 3000, seed: int = 0, centre=(0.35, 0.0),
               height: float = 0.015) -> NDArray[np.float64]:
    """Top of a flat disc (a plate seen from above), world frame."""
    rng = np.random.default_rng(seed)
    r = radius * np.sqrt(rng.uniform(0, 1, n))
    t = rng.uniform(0, 2 * np.pi, n)
    return np.stack([centre[0] + r * np.cos(t), centre[1] + r * np.sin(t),
                     np.full(n, height)], axis=1)


def rim_grasp(centre, radius: float, angle: float = 0.0, z: float = 0.015,
              tilt: float = 0.2) -> NDArray[np.float64]:
    """A tilted grasp at the edge of an object: closing axis radial, approach tilted inwards."""
    R = rot_z(angle) @ topdown_R(0.0) @ rot_y(-tilt)
    p = [centre[0] + radius * np.cos(angle), centre[1] + radius * np.sin(angle), z]
    return make_T(R, p)


def demo_for(points_world: NDArray, T_grasp: NDArray, label: str = "plate", M: int = 5,
             initial: Grasp | None = None, fine_tune: bool = False,
             opening: float = 0.04) -> Demonstration:
    """A demonstration from the detection pose down to ``T_grasp`` in ``M`` waypoints: straight
    down to 0.1 m above the grasp, then along the approach to it (the approach shape)."""
    T_start = make_T(topdown_R(0.0), [0.35, 0.0, 0.30])
    above = T_grasp.copy()
    above[:3, 3] -= 0.10 * T_grasp[:3, 2]
    W = [T_start] + [interp_pose(T_start, above, i / (M - 2)) for i in range(1, M - 1)]
    W.append(T_grasp)
    pts_cam = transform_points(inv_T(T_WORLD_CAMERA), points_world)
    return Demonstration.record(label, pts_cam, T_WORLD_CAMERA, np.stack(W),
                                gripper=np.full(len(W), opening), initial_grasp=initial,
                                fine_tune=fine_tune)


def initial_for(points_world: NDArray) -> Grasp:
    """A top-down 4-DoF grasp at the cloud's centroid (what perception would give)."""
    c = points_world.mean(axis=0)
    return Grasp(make_T(topdown_R(0.0), c), 0.085, 0.8, 0, "initial")

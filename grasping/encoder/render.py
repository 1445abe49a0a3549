"""Partial single views as the wrist camera sees them: ray casting a pinhole camera on a mesh.

The camera is the wrist D435i (640x480, fx = fy = 615) placed 0.3-0.6 m from the object, around
and above it, looking at it. Each pixel of the object's image box casts one ray (with a stride
that caps the ray count); the first hits are the object's points in the OpenCV camera frame
(x right, y down, z forward), with optional range-dependent depth noise and edge dropout
(grazing returns vanish, as the D435's holes at edges).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh
from numpy.typing import NDArray

from teleograsp.core.frame import CameraIntrinsics, D435I_640x480
from teleograsp.core.transforms import inv_T, make_T, transform_points


@dataclass(frozen=True)
class ViewConfig:
    """Where the wrist camera may be, and how its depth behaves."""

    distance: tuple[float, float] = (0.3, 0.6)  # m, camera to object centre
    elevation_deg: tuple[float, float] = (25.0, 89.0)  # above the table plane
    look_jitter: float = 0.02  # m, the camera aims near (not at) the centre
    max_rays: int = 6000
    noise: bool = True
    edge_cos: float = 0.15  # returns with |cos(incidence)| below this are dropped when noise
    min_points: int = 24


def look_at_T_world_camera(eye: NDArray, target: NDArray) -> NDArray[np.float64]:
    """OpenCV camera pose at ``eye`` looking at ``target`` (z forward, y roughly down)."""
    z = np.asarray(target, float) - np.asarray(eye, float)
    z /= np.linalg.norm(z)
    up = np.array([0.0, 0.0, 1.0])
    if abs(z @ up) > 0.999:
        up = np.array([1.0, 0.0, 0.0])
    x = np.cross(z, up)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return make_T(np.stack([x, y, z], axis=1), eye)


def random_camera(center: NDArray, rng: np.random.Generator, cfg: ViewConfig) -> NDArray:
    """A seeded camera pose around and above ``center`` (world, z up): T_world_camera (4, 4)."""
    d = rng.uniform(*cfg.distance)
    el = np.deg2rad(rng.uniform(*cfg.elevation_deg))
    az = rng.uniform(0, 2 * np.pi)
    eye = center + d * np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    target = center + rng.normal(0, cfg.look_jitter, 3)
    T = look_at_T_world_camera(eye, target)
    # Roll about the optical axis: the wrist camera's yaw follows the arm's last joint.
    roll = rng.uniform(0, 2 * np.pi)
    c, s = np.cos(roll), np.sin(roll)
    T[:3, :3] = T[:3, :3] @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    return T


def depth_sigma(z: NDArray) -> NDArray:
    """D435-like depth noise (m): about 1 mm at 0.3 m growing with the square of range."""
    return 0.0005 + 0.0025 * (z / 0.6) ** 2


def render_view(mesh: trimesh.Trimesh, T_world_camera: NDArray, rng: np.random.Generator,
                cfg: ViewConfig, K: CameraIntrinsics = D435I_640x480) -> NDArray[np.float32]:
    """Ray-cast one view; returns the object's visible points (M, 3) in the camera frame.

    Args:
        mesh: object surface in the world frame.
        T_world_camera: (4, 4) OpenCV camera pose.
        rng: for the stride offset, noise and dropout.
        cfg: view settings; ``cfg.noise`` turns depth noise and edge dropout on.
        K: pinhole intrinsics (pixel grid of the rays).
    """
    T_camera_world = inv_T(T_world_camera)
    corners = transform_points(T_camera_world, trimesh.bounds.corners(mesh.bounds))
    if np.any(corners[:, 2] <= 1e-3):
        return np.zeros((0, 3), np.float32)
    uv = K.project(corners)
    u, v = uv[:, 0], uv[:, 1]
    u0, u1 = np.clip([np.floor(u.min()), np.ceil(u.max())], 0, K.width - 1)
    v0, v1 = np.clip([np.floor(v.min()), np.ceil(v.max())], 0, K.height - 1)
    area = max((u1 - u0 + 1) * (v1 - v0 + 1), 1.0)
    stride = max(1.0, float(np.sqrt(area / cfg.max_rays)))
    uu = np.arange(u0 + rng.uniform(0, stride), u1 + 1, stride)
    vv = np.arange(v0 + rng.uniform(0, stride), v1 + 1, stride)
    if len(uu) == 0 or len(vv) == 0:
        return np.zeros((0, 3), np.float32)
    gu, gv = np.meshgrid(uu, vv)
    dirs_cam = K.rays(gu.ravel(), gv.ravel())
    R = T_world_camera[:3, :3]
    dirs_world = dirs_cam @ R.T
    dirs_world /= np.linalg.norm(dirs_world, axis=1, keepdims=True)
    origins = np.repeat(T_world_camera[:3, 3][None], len(dirs_world), axis=0)
    locs, ray_idx, tri_idx = mesh.ray.intersects_location(origins, dirs_world,
                                                          multiple_hits=False)
    if len(locs) == 0:
        return np.zeros((0, 3), np.float32)
    pts = transform_points(T_camera_world, locs)
    if cfg.noise:
        cos_inc = np.abs(np.sum(mesh.face_normals[tri_idx] * dirs_world[ray_idx], axis=1))
        keep = cos_inc >= cfg.edge_cos
        pts = pts[keep]
        if len(pts) == 0:
            return np.zeros((0, 3), np.float32)
        # Noise along the ray, as a stereo depth error is.
        z = pts[:, 2]
        z_noisy = z + rng.normal(0, 1, len(z)) * depth_sigma(z)
        pts = pts * (z_noisy / z)[:, None]
    return pts.astype(np.float32)


def resample_indices(m: int, n: int, rng: np.random.Generator) -> NDArray[np.intp]:
    """The (n,) row indices :func:`resample` takes of ``m`` points (the same draws of ``rng``)."""
    if m >= n:
        return rng.choice(m, n, replace=False)
    return np.concatenate([rng.permutation(m), rng.choice(m, n - m, replace=True)])


def resample(points: NDArray, n: int, rng: np.random.Generator) -> NDArray[np.float32]:
    """Exactly ``n`` points: a random subset, or all of them plus random repeats."""
    return np.asarray(points[resample_indices(len(points), n, rng)], np.float32)

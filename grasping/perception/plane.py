"""Robust table-plane fit from a depth image (RANSAC on a downsampled point cloud).

The plane is measured from the frame alone: no table height is read from a simulator.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from teleograsp.core.frame import CameraIntrinsics


@dataclass(frozen=True)
class PlaneFitConfig:
    """RANSAC settings.

    Attributes:
        stride: take every ``stride``-th pixel in each direction for the fit.
        hypotheses: plane hypotheses drawn from random point triplets.
        eval_points: random subset of points each hypothesis is scored on.
        inlier_threshold: distance (m) within which a point supports a plane.
        below_threshold: points more than this (m) *below* a hypothesis (farther from the
            camera) count against it: the table is the plane everything else stands on.
        min_inlier_fraction: the best plane must hold this share of the valid points.
        min_points: fewer valid points than this and no plane is fitted.
        max_tilt_deg: the plane's normal must be within this angle of the optical axis.
        seed: RNG seed (the fit is deterministic).
    """

    stride: int = 8
    hypotheses: int = 48
    eval_points: int = 800
    inlier_threshold: float = 0.004
    below_threshold: float = 0.015
    min_inlier_fraction: float = 0.2
    min_points: int = 200
    max_tilt_deg: float = 60.0
    seed: int = 0


@dataclass(frozen=True)
class Plane:
    """A plane in the camera frame: ``height(p) = normal . p + offset``.

    ``normal`` (3,) is a unit vector pointing toward the camera, so heights above the table are
    positive and the camera itself sits at height ``offset`` > 0.
    """

    normal: NDArray[np.float64]
    offset: float
    inlier_fraction: float

    def height(self, points: NDArray) -> NDArray[np.float64]:
        """Signed heights (N,) of camera-frame points (N, 3) above the plane."""
        return np.asarray(points, dtype=np.float64) @ self.normal + self.offset


@lru_cache(maxsize=8)
def pixel_rays(intrinsics: CameraIntrinsics) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    """Normalised ray components: ``(u - cx) / fx`` as a (1, W) row and ``(v - cy) / fy`` as an
    (H, 1) column (broadcast them for the (H, W) grid)."""
    k = intrinsics
    rx = ((np.arange(k.width, dtype=np.float32) - k.cx) / k.fx)[None, :]
    ry = ((np.arange(k.height, dtype=np.float32) - k.cy) / k.fy)[:, None]
    rx.setflags(write=False)
    ry.setflags(write=False)
    return rx, ry


def height_map(depth: NDArray[np.float32], intrinsics: CameraIntrinsics,
               plane: Plane, step: int = 1) -> NDArray[np.float32]:
    """Height (m) of every pixel above ``plane``, (H, W) float32 (meaningless where depth = 0);
    with ``step`` > 1 of every ``step``-th pixel only, (ceil(H / step), ceil(W / step)), the
    same values as ``height_map(depth, intrinsics, plane)[::step, ::step]``."""
    rx, ry = pixel_rays(intrinsics)
    if step > 1:
        return _heights(depth[::step, ::step], rx[:, ::step], ry[::step, :], plane)
    return _heights(depth, rx, ry, plane)


def heights_crop(depth: NDArray[np.float32], rx: NDArray[np.float32], ry: NDArray[np.float32],
                 plane: Plane) -> NDArray[np.float32]:
    """Heights (m) above ``plane`` of a crop of the image: ``depth`` (h, w) and the crop's
    rays (``pixel_rays`` sliced: rx (1, w), ry (h, 1)); the same float32 arithmetic as
    :func:`height_map`, so each value equals the map's at that pixel."""
    return _heights(depth, rx, ry, plane)


def _heights(depth: NDArray[np.float32], rx: NDArray[np.float32], ry: NDArray[np.float32],
             plane: Plane) -> NDArray[np.float32]:
    """``(n . ray) * depth + offset`` in float32 for broadcastable rays and depths."""
    n = plane.normal.astype(np.float32)
    a = (n[0] * rx) + (n[1] * ry + n[2])  # normal . ray
    a *= depth
    a += np.float32(plane.offset)
    return a


def fit_table_plane(depth: NDArray[np.float32], intrinsics: CameraIntrinsics,
                    config: PlaneFitConfig | None = None) -> Plane | None:
    """Fit the supporting plane of a depth image.

    Args:
        depth: (H, W) float32 metres, 0 = missing.
        intrinsics: the camera's intrinsics.
        config: RANSAC settings.

    Returns:
        The plane, or None when there are too few valid points or no plane holds enough.
    """
    cfg = config or PlaneFitConfig()
    s = cfg.stride
    d = depth[::s, ::s]
    rx, ry = pixel_rays(intrinsics)
    sel = d > 0
    if int(sel.sum()) < cfg.min_points:
        return None
    z = d[sel].astype(np.float64)
    rxs = np.broadcast_to(rx[:, ::s], d.shape)[sel]
    rys = np.broadcast_to(ry[::s, :], d.shape)[sel]
    pts = np.stack([rxs * z, rys * z, z], axis=1)
    rng = np.random.default_rng(cfg.seed)
    n_pts = pts.shape[0]
    idx = rng.integers(0, n_pts, size=(cfg.hypotheses, 3))
    a, b, c = pts[idx[:, 0]], pts[idx[:, 1]], pts[idx[:, 2]]
    normals = np.cross(b - a, c - a)
    norms = np.linalg.norm(normals, axis=1)
    ok = norms > 1e-9
    normals = normals[ok] / norms[ok, None]
    a = a[ok]
    # Orient toward the camera (the origin): height of the origin = -n . a > 0.
    flip = np.einsum("ij,ij->i", normals, a) > 0
    normals[flip] *= -1
    cos_tilt = -normals[:, 2]  # optical axis is +z; a facing plane has n_z < 0
    ok = cos_tilt >= np.cos(np.deg2rad(cfg.max_tilt_deg))
    normals, a = normals[ok], a[ok]
    if normals.shape[0] == 0:
        return None
    offsets = -np.einsum("ij,ij->i", normals, a)
    ev = pts[rng.integers(0, n_pts, size=min(cfg.eval_points, n_pts))]
    h = ev @ normals.T + offsets[None, :]  # (E, P)
    score = (np.count_nonzero(np.abs(h) < cfg.inlier_threshold, axis=0)
             - np.count_nonzero(h < -cfg.below_threshold, axis=0))
    best = int(np.argmax(score))
    n, off = normals[best], offsets[best]
    # Refine: least squares (SVD) on all inliers, twice, with a shrinking band.
    for band in (2.0 * cfg.inlier_threshold, cfg.inlier_threshold):
        inl = np.abs(pts @ n + off) < band
        if inl.sum() < 3:
            return None
        q = np.compress(inl, pts, axis=0)  # = pts[inl], faster
        centre = q.mean(0)
        qc = q - centre
        _, vecs = np.linalg.eigh(qc.T @ qc)  # smallest eigenvector = normal
        n = vecs[:, 0]
        if n @ centre > 0:
            n = -n
        off = -float(n @ centre)
    frac = float((np.abs(pts @ n + off) < cfg.inlier_threshold).mean())
    if frac < cfg.min_inlier_fraction or off <= 0:
        return None
    return Plane(n, float(off), frac)

"""Object geometry the demonstration rules rest on: centre, size, height, planar motions, and
the fine-tuning of a demonstrated grasp.

All functions work on an object's point cloud in the **world** frame (metres, z up, the table top
at ``table_z``), the cloud a wrist camera sees of one segmented object. Every quantity is chosen to
move with the object: the centre is the cloud's horizontal centroid (translates with the object),
the size is a percentile of the horizontal distance from that centre (invariant to a planar
motion), the height a percentile of the height above the table.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from teleograsp.core.errors import InvalidInputError
from teleograsp.core.reductions import column_means, percentile, row_norms

Array = NDArray[np.float64]

MIN_POINTS = 8  # fewer points than this do not describe an object's outline


def check_cloud(points: NDArray, name: str = "points", min_points: int = MIN_POINTS) -> Array:
    """Validate a point cloud (N, 3): finite, at least ``min_points`` points.

    Raises:
        InvalidInputError: naming ``name`` and what was wrong.
    """
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise InvalidInputError(f"{name} must be (N, 3), got shape {p.shape}")
    if p.shape[0] < min_points:
        raise InvalidInputError(
            f"{name} has {p.shape[0]} points; at least {min_points} are needed to describe an "
            "object")
    if not np.all(np.isfinite(p)):
        raise InvalidInputError(f"{name} contains NaN or inf")
    return p


def normalize_cloud(points: NDArray) -> tuple[Array, Array, float]:
    """Centre a cloud on its centroid and scale it into the unit sphere.

    Args:
        points: (N, 3) any frame.

    Returns:
        (normalised (N, 3), centre (3,), scale): ``normalised = (points - centre) / scale``.
    """
    p = check_cloud(points)
    centre = p.mean(axis=0)
    scale = float(np.linalg.norm(p - centre, axis=1).max())
    if scale <= 1e-9:
        raise InvalidInputError("points are all at one place; the cloud has no extent")
    return (p - centre) / scale, centre, scale


@dataclass(frozen=True)
class ObjectShape:
    """The planar description of one object's cloud (world frame).

    Attributes:
        centre: (3,) horizontal centroid (x, y) and the table height z = ``table_z``.
        radius: size: 95th percentile of the horizontal distance of points from the centre (m).
        height: 98th percentile of the points' height above the table (m).
        yaw: direction of the cloud's principal horizontal axis (rad, modulo pi).
        anisotropy: 1 - minor/major principal spread (0 for a disc, near 1 for a stick).
    """

    centre: Array
    radius: float
    height: float
    yaw: float
    anisotropy: float


def object_shape(points_world: NDArray, table_z: float = 0.0) -> ObjectShape:
    """Centre, size, height and principal axis of an object's cloud (N, 3), world frame."""
    p = subsample(check_cloud(points_world, "object cloud"), 2000, 0)
    # numpy's mean, norm and percentile to the bit (teleograsp.core.reductions), faster;
    # column_means needs p's rows one after another in memory (C order), as numpy sums them.
    c = column_means(p[:, :2]) if p.flags.c_contiguous else p[:, :2].mean(axis=0)
    d = p[:, :2] - c
    r = row_norms(d)
    cov = d.T @ d / len(d)
    evals, evecs = np.linalg.eigh(cov)  # ascending
    major = evecs[:, 1]
    anis = 1.0 - float(np.sqrt(max(evals[0], 0.0) / max(evals[1], 1e-18)))
    return ObjectShape(
        centre=np.array([c[0], c[1], table_z]),
        radius=max(percentile(r, 95), 1e-4),
        height=max(percentile(p[:, 2] - table_z, 98), 1e-4),
        yaw=float(np.arctan2(major[1], major[0])),
        anisotropy=anis,
    )


def subsample(p: Array, n: int, seed: int = 0) -> Array:
    """At most ``n`` points of ``p``, evenly strided from a seeded offset (deterministic)."""
    if len(p) <= n:
        return p
    step = len(p) / n
    start = (seed * 0.618034 % 1.0) * step
    return p[(start + step * np.arange(n)).astype(np.intp)]


@dataclass(frozen=True)
class PlanarMotion:
    """A rigid motion of an object on the table, with a scale about its centre.

    ``apply(p) = centre_new + scale * Rz(yaw) (p - centre_old)`` horizontally; heights above the
    table are multiplied by ``height_ratio``.
    """

    centre_old: Array
    centre_new: Array
    yaw: float
    scale: float = 1.0
    height_ratio: float = 1.0
    rms: float = 0.0

    @property
    def R(self) -> Array:
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

    def apply_point(self, p: NDArray) -> Array:
        p = np.asarray(p, dtype=np.float64).reshape(3)
        d = p - self.centre_old
        out = self.centre_new + self.R @ np.array([self.scale * d[0], self.scale * d[1], 0.0])
        out[2] = self.centre_new[2] + self.height_ratio * d[2]
        return out

    def apply_T(self, T: NDArray) -> Array:
        """Move a pose (4, 4): position by :meth:`apply_point`, orientation turned by ``yaw``."""
        T = np.asarray(T, dtype=np.float64)
        out = np.eye(4)
        out[:3, :3] = self.R @ T[:3, :3]
        out[:3, 3] = self.apply_point(T[:3, 3])
        return out


@dataclass(frozen=True)
class FineTune:
    """What :func:`fine_tune_grasp` changed: the corrected pose and the shift applied (m)."""

    T_world_tcp: Array
    shift: Array
    pulled_to_outline: bool
    clipped_height: bool


def fine_tune_grasp(T_world_tcp_raw: NDArray, points_world: NDArray, table_z: float = 0.0,
                    min_clearance: float = 0.004, sector_deg: float = 20.0,
                    local_radius: float = 0.015) -> FineTune:
    """Fine-tune a demonstrated grasp position against the object's centre (AR display error).

    The operator's last waypoint can sit a few millimetres off the object because the AR (or
    browser) view of the cloud and the gripper disagree. The correction works along the line
    from the object's centre through the grasp point, as the paper does, and only removes what is
    physically impossible; the orientation is kept:

    1. Horizontally: let ``u`` be the direction from the object's horizontal centre to the grasp
       point and ``r_out`` the object's outline radius in that direction (98th percentile of the
       horizontal distance of the cloud points within ``sector_deg`` of ``u``). A grasp point
       beyond the outline (``r > r_out``) is pulled back along ``u`` onto it.
    2. Vertically: a grasp point above the object's local top (98th percentile height of the
       points within ``local_radius`` of the new horizontal position) is lowered onto it, and a
       point closer than ``min_clearance`` to the table is raised to it.

    Args:
        T_world_tcp_raw: (4, 4) the raw demonstrated grasp.
        points_world: (N, 3) the demonstrated object's cloud, world frame.

    Returns:
        The fine-tuned pose and the shift (3,) that was applied.
    """
    T = np.asarray(T_world_tcp_raw, dtype=np.float64).copy()
    p = check_cloud(points_world, "object cloud")
    c = p[:, :2].mean(axis=0)
    pos = T[:3, 3].copy()
    d = pos[:2] - c
    r = float(np.linalg.norm(d))
    pulled = False
    if r > 1e-3:
        u = d / r
        rel = p[:, :2] - c
        rad = np.linalg.norm(rel, axis=1)
        cosang = (rel @ u) / np.maximum(rad, 1e-12)
        sector = rad[cosang >= np.cos(np.deg2rad(sector_deg))]
        if len(sector) >= 3:
            r_out = float(np.percentile(sector, 98))
            if r > r_out:
                pos[:2] = c + u * r_out
                pulled = True
    clipped = False
    near = np.linalg.norm(p[:, :2] - pos[:2], axis=1) <= local_radius
    if np.count_nonzero(near) >= 3:
        z_top = float(np.percentile(p[near, 2], 98))
        if pos[2] > z_top:
            pos[2] = z_top
            clipped = True
    if pos[2] < table_z + min_clearance:
        pos[2] = table_z + min_clearance
        clipped = True
    shift = pos - T[:3, 3]
    T[:3, 3] = pos
    return FineTune(T_world_tcp=T, shift=shift, pulled_to_outline=pulled, clipped_height=clipped)

"""Normalisation and the SimCLR augmentations of point clouds.

The paper's augmentations, each drawn at random: jitter, resize (anisotropic scale) and flip.
Added so that partial views match: a random rotation about the optical axis (the wrist camera's
roll follows the arm), random crop (a half-space cut), point dropout, and resampling to the fixed
count. Every cloud is normalised (centre, unit scale) before the encoder sees it; the scale is
returned so size ratios stay available to the grasp engine.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from grasping.encoder.render import resample, resample_indices
from teleograsp.core.errors import InvalidInputError
from teleograsp.core.reductions import column_means, max_distance, squared_row_norms

MIN_POINTS = 8
MAX_ABS_COORD = 1e4  # metres; beyond this a cloud is garbage, not an object
MIN_SCALE = 1e-6  # metres; a cloud smaller than a micrometre is a single point


def validate_cloud(points: ArrayLike, what: str = "cloud") -> NDArray[np.float64]:
    """Check a cloud and return it as (N, 3) float64; raise InvalidInputError naming the fault.

    Non-finite points (NaN/inf rows) are dropped first, as a depth camera's holes are; what is
    left must have at least ``MIN_POINTS`` points, finite coordinates below ``MAX_ABS_COORD``
    and a spread above ``MIN_SCALE``.
    """
    try:
        pts = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"{what}: not a numeric array ({exc})") from exc
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise InvalidInputError(f"{what}: expected shape (N, 3), got {pts.shape}")
    finite = np.all(np.isfinite(pts), axis=1)
    pts = pts[finite]
    if len(pts) < MIN_POINTS:
        raise InvalidInputError(f"{what}: {len(pts)} finite points (of {len(finite)}), need at "
                                f"least {MIN_POINTS}")
    if np.max(np.abs(pts)) > MAX_ABS_COORD:
        raise InvalidInputError(f"{what}: coordinates up to {np.max(np.abs(pts)):.3g} m exceed "
                                f"{MAX_ABS_COORD:g} m")
    return pts


def normalize_cloud(points: ArrayLike) -> tuple[NDArray[np.float32], NDArray[np.float64], float]:
    """Centre a cloud on its centroid and scale it to unit radius.

    Args:
        points: (N, 3) in any frame (metres).

    Returns:
        (normalised (N', 3) float32 with max norm 1, centre (3,) in the input frame, scale in
        metres = the max distance from the centre). ``points = normalised * scale + centre``.
        N' = N minus any non-finite rows.

    Raises:
        InvalidInputError: too few finite points, enormous coordinates, or all points equal.
    """
    pts = validate_cloud(points)
    centre = column_means(pts)  # pts.mean(axis=0) (a C-ordered copy: the same sums)
    rel = pts - centre
    scale = float(np.sqrt(squared_row_norms(rel).max()))  # max |rel|: the largest root
    if not np.isfinite(scale) or scale < MIN_SCALE:
        raise InvalidInputError(f"cloud: all {len(pts)} points (nearly) equal (radius "
                                f"{scale:.3g} m); no shape to encode")
    return (rel / scale).astype(np.float32), centre, scale


def canonicalize(points: NDArray) -> NDArray[np.float32]:
    """Rotate a centred cloud into its principal axes (largest variance -> x), each axis signed
    so the cloud's third moment along it is positive. Views of one object from different
    directions then agree up to the residual ambiguities (near-equal variances, near-zero
    skew) that the random rotation and flip augmentations teach the encoder to ignore.

    Args:
        points: (N, 3), centred (as from :func:`normalize_cloud`).

    Returns:
        (N, 3) float32, same norms (an orthogonal map, possibly a reflection).
    """
    c = np.asarray(points, np.float64)
    c = c - (column_means(c) if c.flags.c_contiguous else c.mean(axis=0))
    _, V = np.linalg.eigh(c.T @ c / len(c))
    y = c @ V[:, ::-1]
    return (y * _skew_signs(y)).astype(np.float32)


_EPS = float(np.finfo(np.float64).eps)
_TINY = float(np.finfo(np.float64).smallest_subnormal)


def _skew_signs(y: NDArray[np.float64]) -> NDArray[np.float64]:
    """``np.where(np.sum(y**3, axis=0) < 0, -1.0, 1.0)`` for (N, 3) ``y``: the same signs.

    ``y**3`` is ``pow`` per element (slow); ``y * y * y`` differs from it by at most about
    4 u |y^3| per element (u = eps / 2: two roundings against pow's one ulp), and the two sums
    by at most (2 N + 2) u sum |y^3| however each is summed. Where the cheap sum is farther
    from zero than 4 (N + 2) eps sum |y^3| (four times that bound, plus underflow slack) the
    pow sum has its sign; otherwise (near-symmetric skew, NaN) the pow sum is taken.
    """
    cube = y * y * y
    s = cube.sum(axis=0)
    n = y.shape[0]
    bound = 4.0 * (n + 2) * _EPS * np.abs(cube).sum(axis=0) + 8.0 * n * _TINY
    if bool(np.all(np.abs(s) > bound)):
        return np.where(s < 0, -1.0, 1.0)
    return np.where(np.sum(y**3, axis=0) < 0, -1.0, 1.0)


@dataclass(frozen=True)
class AugmentConfig:
    """Probabilities and ranges of the random augmentations."""

    p_jitter: float = 0.8  # chance of Gaussian point jitter
    jitter_sigma: float = 0.01  # in normalised units (the cloud radius is 1)
    jitter_clip: float = 0.04  # largest jitter per coordinate (normalised units)
    p_resize: float = 0.8  # chance of a per-axis resize
    resize: tuple[float, float] = (0.85, 1.15)  # per-axis factor
    p_flip: float = 0.5  # per axis
    p_rotate: float = 1.0  # rotation about the optical axis (z), uniform angle
    tilt_deg: float = 10.0  # small random tilt of the view axis
    p_crop: float = 0.3  # chance of a half-space cut (a partial view of the partial view)
    crop_keep: tuple[float, float] = (0.6, 0.9)  # fraction kept by the half-space cut
    p_dropout: float = 0.5  # chance of dropping points
    dropout: tuple[float, float] = (0.0, 0.3)  # fraction of points dropped


def _rot(axis: NDArray, angle: float) -> NDArray:
    axis = axis / np.linalg.norm(axis)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def augment(points: NDArray, n_out: int, rng: np.random.Generator,
            cfg: AugmentConfig = AugmentConfig(), canonical: bool = False) -> NDArray[np.float32]:
    """One random augmentation of a cloud, normalised, with exactly ``n_out`` points.

    Args:
        points: (N, 3) in a camera frame (metres) or already normalised.
        n_out: output point count.
        rng: the randomness (seeded by the caller).
        cfg: which augmentations may fire and how strongly.
        canonical: end with :func:`canonicalize` (as the encoder's input then is).

    Returns:
        (n_out, 3) float32, centred with unit radius.
    """
    pts, _, _ = normalize_cloud(points)
    pts = pts.astype(np.float64)
    if rng.random() < cfg.p_crop:
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        proj = pts @ d
        keep = rng.uniform(*cfg.crop_keep)
        pts = pts[proj <= np.quantile(proj, keep)]
    if rng.random() < cfg.p_dropout:
        frac = rng.uniform(*cfg.dropout)
        mask = rng.random(len(pts)) >= frac
        if mask.sum() >= MIN_POINTS:
            pts = pts[mask]
    pts = resample(pts, n_out, rng).astype(np.float64)
    if rng.random() < cfg.p_rotate:
        R = _rot(np.array([0.0, 0.0, 1.0]), rng.uniform(0, 2 * np.pi))
        tilt = np.deg2rad(cfg.tilt_deg) * rng.random()
        R = _rot(np.array([*rng.normal(size=2), 0.0]) + 1e-9, tilt) @ R
        pts = pts @ R.T
    if rng.random() < cfg.p_resize:
        pts = pts * rng.uniform(*cfg.resize, size=3)
    flips = np.where(rng.random(3) < cfg.p_flip, -1.0, 1.0)
    pts = pts * flips
    if rng.random() < cfg.p_jitter:
        pts = pts + np.clip(rng.normal(0, cfg.jitter_sigma, pts.shape), -cfg.jitter_clip,
                            cfg.jitter_clip)
    out, _, _ = normalize_cloud(pts)
    return canonicalize(out) if canonical else out


def prepare(points: ArrayLike, n_out: int, seed: int = 0,
            canonical: bool = False) -> tuple[NDArray[np.float32], float]:
    """Deterministic encoder input: normalise, resample to ``n_out`` (and canonicalise);
    returns (cloud (n_out, 3), scale in metres)."""
    pts, centre, scale = _normalize_parts(points)
    # normalize_cloud's output is only resampled: normalise just the rows the resampling
    # takes (elementwise, so the same values as normalising every row first).
    idx = resample_indices(len(pts), n_out, np.random.default_rng(seed))
    rows = ((pts[idx] - centre) / scale).astype(np.float32)
    out, _, _ = normalize_cloud(rows)
    return (canonicalize(out) if canonical else out), scale


def _normalize_parts(points: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64],
                                                   float]:
    """:func:`normalize_cloud`'s checks, centre and scale without the normalised copy:
    (the finite points (N', 3) float64, centre (3,), scale)."""
    pts = _validated(points)  # C-ordered: column_means gives pts.mean(axis=0) to the bit
    centre = column_means(pts)
    scale = max_distance(pts, centre)
    if not np.isfinite(scale) or scale < MIN_SCALE:
        raise InvalidInputError(f"cloud: all {len(pts)} points (nearly) equal (radius "
                                f"{scale:.3g} m); no shape to encode")
    return pts, centre, scale


def _validated(points: ArrayLike) -> NDArray[np.float64]:
    """:func:`validate_cloud` without copying a cloud that is already clean: C-contiguous
    float64 (the layout of ``pts[finite]``, so every reduction sees the same array)."""
    try:
        pts = np.ascontiguousarray(points, dtype=np.float64)
    except (TypeError, ValueError):
        return validate_cloud(points)
    if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < MIN_POINTS:
        return validate_cloud(points)
    if not np.isfinite(pts).all() or pts.max() > MAX_ABS_COORD or -pts.min() > MAX_ABS_COORD:
        return validate_cloud(points)  # drops non-finite rows / raises naming the fault
    return pts

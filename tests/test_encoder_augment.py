"""Normalisation keeps the scale; augmentations are random, seeded and well formed."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from grasping.encoder.augment import AugmentConfig, augment, normalize_cloud, prepare
from teleograsp.core.errors import InvalidInputError


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(8, 300),
       scale=st.floats(1e-3, 1e2), offset=st.floats(-50, 50))
def test_normalize_round_trip(seed: int, n: int, scale: float, offset: float) -> None:
    rng = np.random.default_rng(seed)
    pts = rng.normal(size=(n, 3)) * scale + offset
    normed, centre, s = normalize_cloud(pts)
    assert normed.shape == (n, 3)
    assert np.max(np.linalg.norm(normed, axis=1)) == pytest.approx(1.0, abs=1e-5)
    np.testing.assert_allclose(centre, pts.mean(axis=0), atol=1e-9 * max(1, abs(offset)))
    np.testing.assert_allclose(normed.astype(np.float64) * s + centre, pts,
                               atol=1e-5 * s + 1e-9 * abs(offset))


def test_scale_ratio_kept() -> None:
    rng = np.random.default_rng(0)
    pts = rng.normal(size=(100, 3))
    _, _, s1 = normalize_cloud(pts)
    n2, _, s2 = normalize_cloud(2.5 * pts + 1.0)
    assert s2 / s1 == pytest.approx(2.5)
    np.testing.assert_allclose(n2, normalize_cloud(pts)[0], atol=1e-6)


def test_bad_clouds_raise() -> None:
    rng = np.random.default_rng(1)
    with pytest.raises(InvalidInputError, match="need at least"):
        normalize_cloud(rng.normal(size=(5, 3)))
    with pytest.raises(InvalidInputError, match="finite points"):
        normalize_cloud(np.full((50, 3), np.nan))
    with pytest.raises(InvalidInputError, match="equal"):
        normalize_cloud(np.ones((50, 3)))
    with pytest.raises(InvalidInputError, match="exceed"):
        normalize_cloud(rng.normal(size=(50, 3)) * 1e9)
    with pytest.raises(InvalidInputError, match="shape"):
        normalize_cloud(rng.normal(size=(50, 2)))
    # NaN rows are holes: dropped, the rest normalised.
    pts = rng.normal(size=(50, 3))
    pts[::5] = np.nan
    normed, _, _ = normalize_cloud(pts)
    assert normed.shape == (40, 3) and np.all(np.isfinite(normed))


def test_augment_shape_norm_and_determinism() -> None:
    rng = np.random.default_rng(2)
    pts = rng.normal(size=(700, 3)) * [0.05, 0.02, 0.01] + [0.0, 0.0, 0.45]
    a = augment(pts, 512, np.random.default_rng(7))
    b = augment(pts, 512, np.random.default_rng(7))
    c = augment(pts, 512, np.random.default_rng(8))
    assert a.shape == (512, 3) and a.dtype == np.float32
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)
    assert np.max(np.linalg.norm(a, axis=1)) == pytest.approx(1.0, abs=1e-5)
    assert np.abs(a.mean(axis=0)).max() < 1e-5


def test_each_augmentation_acts() -> None:
    """With all probabilities 0 the output is the normalised input; each switch changes it."""
    rng = np.random.default_rng(3)
    pts = rng.normal(size=(512, 3)) * [3.0, 2.0, 1.0]
    off = AugmentConfig(p_jitter=0, p_resize=0, p_flip=0, p_rotate=0, p_crop=0, p_dropout=0)
    base = augment(pts, 512, np.random.default_rng(0), off)
    ref = normalize_cloud(pts)[0]
    # Resampling a 512-point cloud to 512 is a permutation: same set of points.
    np.testing.assert_allclose(np.sort(base, axis=0), np.sort(ref, axis=0), atol=1e-5)
    for field in ("p_jitter", "p_resize", "p_flip", "p_rotate", "p_crop"):
        cfg = AugmentConfig(**{**off.__dict__, field: 1.0})
        out = augment(pts, 512, np.random.default_rng(0), cfg)
        assert not np.allclose(np.sort(out, axis=0), np.sort(ref, axis=0), atol=1e-3), field


def test_prepare_resamples_small_and_large() -> None:
    rng = np.random.default_rng(4)
    for n in (20, 512, 3000):
        out, scale = prepare(rng.normal(size=(n, 3)), 512, seed=1)
        assert out.shape == (512, 3) and scale > 0 and np.all(np.isfinite(out))


def test_canonicalize_undoes_rotations_and_keeps_norms() -> None:
    from grasping.encoder.augment import canonicalize

    rng = np.random.default_rng(5)
    pts = rng.gamma(2.0, size=(400, 3)) * [3.0, 2.0, 1.0]  # skewed, distinct variances
    pts -= pts.mean(axis=0)
    ref = canonicalize(pts)
    np.testing.assert_allclose(np.linalg.norm(ref, axis=1), np.linalg.norm(pts, axis=1),
                               rtol=1e-5)
    var = ref.var(axis=0)
    assert var[0] > var[1] > var[2]
    assert np.all(np.sum(ref.astype(np.float64) ** 3, axis=0) > 0)
    for _ in range(5):
        R = np.linalg.qr(rng.normal(size=(3, 3)))[0]
        np.testing.assert_allclose(canonicalize(pts @ R.T), ref, atol=1e-4)
    out = augment(pts, 256, np.random.default_rng(0), canonical=True)
    assert out.shape == (256, 3)

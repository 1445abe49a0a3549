"""``prepare`` normalises only the rows it resamples: the same encoder input, to the bit, as
normalising the whole cloud first; ``normalize_cloud`` and ``canonicalize`` (their sums per
column, teleograsp.core.reductions) give what their plain numpy forms give."""

from __future__ import annotations

import numpy as np
import pytest

from grasping.encoder.augment import canonicalize, normalize_cloud, prepare
from grasping.encoder.render import resample
from teleograsp.core.errors import InvalidInputError


def _plain(points, n_out: int, seed: int, canonical: bool):
    pts, _, scale = normalize_cloud(points)
    out, _, _ = normalize_cloud(resample(pts, n_out, np.random.default_rng(seed)))
    return (canonicalize(out) if canonical else out), scale


def _numpy_normalize(points):
    """normalize_cloud's numpy form: mean over the rows, the largest row norm."""
    pts = np.asarray(points, dtype=np.float64)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    centre = pts.mean(axis=0)
    rel = pts - centre
    scale = float(np.max(np.linalg.norm(rel, axis=1)))
    return (rel / scale).astype(np.float32), centre, scale


def _numpy_canonicalize(points):
    c = np.asarray(points, np.float64)
    c = c - c.mean(axis=0)
    _, V = np.linalg.eigh(c.T @ c / len(c))
    y = c @ V[:, ::-1]
    sign = np.where(np.sum(y**3, axis=0) < 0, -1.0, 1.0)
    return (y * sign).astype(np.float32)


def _clouds() -> list[np.ndarray]:
    rng = np.random.default_rng(3)
    out = [rng.normal(0.4, 0.05, size=(n, 3)) for n in (8, 100, 511, 512, 513, 4000)]
    holes = rng.normal(size=(700, 3))
    holes[[5, 80]] = [np.nan, np.inf, 0.0]
    out.append(holes)
    out.append(np.asfortranarray(rng.normal(size=(900, 3))))  # not C-contiguous
    out.append(rng.normal(size=(600, 3)).astype(np.float32))
    return out


@pytest.mark.parametrize("canonical", [False, True])
@pytest.mark.parametrize("seed", [0, 5])
def test_prepare_matches_normalise_then_resample(canonical: bool, seed: int) -> None:
    for i, c in enumerate(_clouds()):
        a, sa = prepare(c, 512, seed, canonical)
        b, sb = _plain(c, 512, seed, canonical)
        assert a.dtype == b.dtype and a.tobytes() == b.tobytes(), i
        assert sa == sb, i


@pytest.mark.parametrize("bad", [np.zeros((20, 3)), np.full((20, 3), 2e4),
                                 np.ones((5, 3)), np.ones((10, 2))])
def test_prepare_rejects_what_normalize_cloud_rejects(bad: np.ndarray) -> None:
    with pytest.raises(InvalidInputError) as fast:
        prepare(bad, 64)
    with pytest.raises(InvalidInputError) as plain:
        normalize_cloud(bad)
    assert str(fast.value) == str(plain.value)


def test_normalize_and_canonicalize_match_their_numpy_forms() -> None:
    rng = np.random.default_rng(8)
    clouds = _clouds() + [rng.normal(size=(int(n), 3)) * 10.0 ** rng.uniform(-3, 1)
                          for n in rng.integers(8, 30000, 40)]
    for i, c in enumerate(clouds):
        fast, plain = normalize_cloud(c), _numpy_normalize(c)
        assert fast[0].tobytes() == plain[0].tobytes(), i
        assert fast[1].tobytes() == plain[1].tobytes() and fast[2] == plain[2], i
        assert canonicalize(fast[0]).tobytes() == _numpy_canonicalize(fast[0]).tobytes(), i
        a, sa = prepare(c, 512, 0, True)
        b = _numpy_normalize(resample(plain[0], 512, np.random.default_rng(0)))[0]
        assert a.tobytes() == _numpy_canonicalize(b).tobytes() and sa == plain[2], i


def test_skew_signs_are_those_of_the_pow_sums() -> None:
    from grasping.encoder.augment import _skew_signs

    rng = np.random.default_rng(9)
    ys = []
    for n in (1, 2, 8, 512, 2048):
        for _ in range(30):
            y = rng.normal(size=(n, 3))
            ys.append(y / max(np.abs(y).max(), 1e-300))
    half = rng.normal(size=(256, 3))
    ys.append(np.concatenate([half, -half]))  # exactly symmetric: every sum is zero
    sym = np.concatenate([half, -half])
    sym[0, 1] += 1e-14  # a skew of ~1e-42: the cheap sum cannot tell its sign, pow's can
    ys.append(sym)
    ys.append(np.concatenate([half, -half]) * 1e-110)  # cubes underflow
    nan = half.copy()
    nan[3, 2] = np.nan
    ys += [nan, np.zeros((16, 3))]
    for y in ys:
        plain = np.where(np.sum(y**3, axis=0) < 0, -1.0, 1.0)
        assert _skew_signs(y).tobytes() == plain.tobytes()

"""The per-column forms of numpy's mean, norm and percentile (teleograsp.core.reductions) give
numpy's values to the bit, on clouds of many sizes, scales and layouts."""

from __future__ import annotations

import numpy as np
import pytest

from teleograsp.core.reductions import (
    column_means,
    max_distance,
    percentile,
    row_norms,
    squared_row_norms,
)


def _clouds(k: int) -> list[np.ndarray]:
    rng = np.random.default_rng(11 + k)
    out = []
    for n in (1, 2, 7, 8, 9, 100, 1000, 8191, 8192, 8193, 20000, 70000):
        scale = 10.0 ** rng.uniform(-4, 3, size=k)
        out.append(rng.normal(size=(n, k)) * scale + rng.normal(size=k) * 10 * scale)
    out.append(np.round(rng.normal(size=(3000, k)), 2))  # many ties
    out.append(np.zeros((50, k)))
    return out


@pytest.mark.parametrize("k", [2, 3])
def test_column_means_are_numpys_mean_over_rows(k: int) -> None:
    for p in _clouds(k):
        assert column_means(p).tobytes() == p.mean(axis=0).tobytes()
        wide = np.concatenate([p, p[:, :1]], axis=1)  # a row-major view of k columns
        assert column_means(wide[:, :k]).tobytes() == wide[:, :k].mean(axis=0).tobytes()


@pytest.mark.parametrize("k", [2, 3])
def test_row_norms_and_max_distance_are_numpys(k: int) -> None:
    for p in _clouds(k):
        ref = np.linalg.norm(p, axis=1)
        assert row_norms(p).tobytes() == ref.tobytes()
        assert np.sqrt(squared_row_norms(p)).tobytes() == ref.tobytes()
        c = p.mean(axis=0)
        assert max_distance(p, c) == float(np.max(np.linalg.norm(p - c, axis=1)))


@pytest.mark.parametrize("q", [0, 5, 50, 80, 95, 98, 99.5, 100])
def test_percentile_is_numpys_linear_percentile(q: float) -> None:
    rng = np.random.default_rng(int(q * 10))
    arrays = [c[:, 0].copy() for c in _clouds(2)]
    arrays += [rng.normal(size=int(n)) for n in rng.integers(1, 5000, 200)]
    for a in arrays:
        before = a.copy()
        assert percentile(a, q) == float(np.percentile(a, q)), (len(a), q)
        assert a.tobytes() == before.tobytes()  # the input is not reordered


def test_cloud_model_centre_is_numpys_mean() -> None:
    from grasping.perception.quality import build_model

    rng = np.random.default_rng(6)
    plane = np.array([0.0, 0.0, 1.0, -0.01])
    for n in (8, 500, 5000, 20000):
        pts = rng.normal([0.4, 0.0, 0.04], [0.03, 0.05, 0.02], size=(n, 3))
        kept = pts[pts @ plane[:3] + plane[3] > 0.0]
        for p in (pts, np.asfortranarray(pts)):
            assert build_model(p, plane).centre.tobytes() == kept.mean(axis=0).tobytes()

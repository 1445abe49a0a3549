"""The registration's fast paths against their plain forms: OpenCV's morphology for the
outline, the demonstration's cached signature spectrum for the yaw search."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

from grasping.demos.geometry import MIN_POINTS
from grasping.demos.registration import (
    _erode,
    _polar_signature,
    outline_points,
    planar_model,
    yaw_candidates,
)
from tests.demos_fixtures import disc_cloud, l_shape_cloud


def _plain_outline(xy: np.ndarray, cell: float) -> np.ndarray:
    lo = xy.min(axis=0) - 2 * cell
    ij = np.floor((xy - lo) / cell).astype(np.intp)
    occ = np.zeros(tuple(int(v) for v in ij.max(axis=0) + 3), bool)
    occ[ij[:, 0], ij[:, 1]] = True
    k = np.ones((3, 3), bool)
    occ = ndimage.binary_closing(occ, k)
    sel = (occ & ~ndimage.binary_erosion(occ, k))[ij[:, 0], ij[:, 1]]
    return xy[sel] if np.count_nonzero(sel) >= MIN_POINTS else xy


def test_erosion_matches_scipy_with_an_empty_outside() -> None:
    rng = np.random.default_rng(0)
    k = np.ones((3, 3), bool)
    for p in (0.3, 0.7, 0.95, 1.0):  # up to full grids: the border decides
        occ = rng.random((23, 31)) < p
        fast = _erode(occ.astype(np.uint8)).astype(bool)
        assert np.array_equal(fast, ndimage.binary_erosion(occ, k))


@pytest.mark.parametrize("seed", range(4))
def test_outline_points_match_the_scipy_form(seed: int) -> None:
    rng = np.random.default_rng(seed)
    clouds = [disc_cloud(0.05, seed=seed)[:, :2], l_shape_cloud(seed=seed)[:, :2],
              rng.uniform(-0.04, 0.04, (int(rng.integers(9, 400)), 2))]
    for xy in clouds:
        for cell in (0.001, 0.002, 0.005):
            assert np.array_equal(outline_points(xy, cell), _plain_outline(xy, cell))


def test_cached_spectrum_gives_the_same_yaws() -> None:
    a = planar_model(l_shape_cloud(seed=1))
    b = planar_model(l_shape_cloud(seed=2, yaw=0.7))
    assert a.spectrum.tobytes() == np.conj(np.fft.fft(_polar_signature(a.fill, 180))).tobytes()
    assert yaw_candidates(a.fill, b.fill, src_spectrum=a.spectrum) == yaw_candidates(a.fill,
                                                                                    b.fill)

"""The registration's fast paths against their plain forms: OpenCV's morphology for the
outline, the demonstration's cached signature spectrum for the yaw search, the ICP's
residual and least squares."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

from grasping.demos.geometry import MIN_POINTS
from grasping.demos.registration import (
    _erode,
    _icp_point_to_line,
    _lstsq,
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


def _plain_icp(src, dst, normals, tree, yaw0, t0, iterations):
    """The ICP as first written: the rms per iteration, numpy's lstsq, numpy scalar tests."""
    yaw, t = float(yaw0), np.asarray(t0, dtype=np.float64).copy()
    rms = np.inf
    k = max(int(0.9 * len(src)) - 1, 0)
    for _ in range(iterations):
        c, s = np.cos(yaw), np.sin(yaw)
        moved = src @ np.array([[c, s], [-s, c]]) + t
        dist, idx = tree.query(moved)
        dist, idx = np.asarray(dist, dtype=np.float64), np.asarray(idx, dtype=np.intp)
        keep = dist <= np.partition(dist, k)[k] + 1e-12
        near = idx[keep]
        m, q, n = moved[keep], dst[near], normals[near]
        r = np.einsum("ij,ij->i", n, m - q)
        new_rms = float(np.sqrt(np.mean(r**2)))
        A = np.empty((len(n), 3))
        np.subtract(n[:, 1] * m[:, 0], n[:, 0] * m[:, 1], out=A[:, 0])
        A[:, 1:] = n
        x = np.linalg.lstsq(A, -r, rcond=None)[0]
        yaw += float(x[0])
        c2, s2 = np.cos(x[0]), np.sin(x[0])
        t = np.array([[c2, -s2], [s2, c2]]) @ t + x[1:]
        rms = new_rms
        if abs(x[0]) < 2e-4 and float(np.abs(x[1:]).max()) < 2e-5:
            break
    return yaw, t, rms


@pytest.mark.parametrize("seed", range(3))
def test_icp_matches_its_plain_form(seed: int) -> None:
    dst = planar_model(l_shape_cloud(seed=seed))
    for yaw, scale in ((0.3, 1.0), (2.0, 0.8), (-1.2, 1.3)):
        src = planar_model(l_shape_cloud(seed=seed + 10, yaw=yaw, scale=scale)).outline
        for yaw0 in (0.0, -yaw, 1.0):
            for iterations in (0, 1, 2, 6, 30):
                args = (src, dst.outline, dst.normals, dst.tree, yaw0, np.array([0.001, 0.0]),
                        iterations)
                fast, plain = _icp_point_to_line(*args), _plain_icp(*args)
                assert fast[0] == plain[0] and fast[2] == plain[2]
                assert fast[1].tobytes() == plain[1].tobytes()


def test_lstsq_is_numpys() -> None:
    rng = np.random.default_rng(4)
    for m in (3, 4, 50, 135, 400):
        A = rng.normal(size=(m, 3)) * [1e-2, 1.0, 1.0]
        b = rng.normal(size=m)
        assert _lstsq(A, b).tobytes() == np.linalg.lstsq(A, b, rcond=None)[0].tobytes()
    A = np.ones((5, 3))  # rank 1: the same minimum-norm solution
    b = np.arange(5.0)
    assert _lstsq(A, b).tobytes() == np.linalg.lstsq(A, b, rcond=None)[0].tobytes()


def test_polar_signature_matches_its_numpy_form() -> None:
    rng = np.random.default_rng(7)
    for n in (8, 300, 2000):
        xy = rng.normal(size=(n, 2)) * 0.05
        for pts in (xy, xy[::-1], np.asfortranarray(xy)):
            ang = np.arctan2(pts[:, 1], pts[:, 0])
            idx = ((ang + np.pi) / (2 * np.pi) * 180).astype(np.intp) % 180
            h = np.bincount(idx, weights=np.linalg.norm(pts, axis=1), minlength=180)
            plain = h / max(h.sum(), 1e-12)
            assert _polar_signature(pts, 180).tobytes() == plain.tobytes()

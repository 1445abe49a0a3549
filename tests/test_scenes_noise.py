"""The depth noise model on synthetic depth images: range-dependent sigma, quantisation, missing
returns (occlusion shadow, edges, dark and grazing surfaces, range), seeding."""

from __future__ import annotations

import numpy as np
import pytest

from scenes.depth_noise import D435I_NOISE, DepthNoiseConfig, apply_depth_noise, depth_sigma
from teleograsp.core.frame import D435I_640x480

K = D435I_640x480
H, W = K.height, K.width
GREY = np.full((H, W, 3), 150, dtype=np.uint8)


def _noisy(depth: np.ndarray, rgb: np.ndarray = GREY, cfg: DepthNoiseConfig = D435I_NOISE,
           seed: int = 0) -> np.ndarray:
    return apply_depth_noise(depth.astype(np.float32), rgb, K, cfg, np.random.default_rng(seed))


def test_sigma_grows_with_range_squared() -> None:
    stds = {}
    for z in (1.0, 2.0):
        n = _noisy(np.full((H, W), z))
        ok = n > 0
        assert ok.mean() > 0.98
        err = n[ok] - z
        assert abs(err.mean()) < 0.1 * depth_sigma(np.array(z), K.fx, D435I_NOISE) + 2e-4
        stds[z] = err.std()
        expected = float(depth_sigma(np.array(z), K.fx, D435I_NOISE))
        assert 0.8 * expected < stds[z] < 1.25 * np.hypot(expected, 0.001 / np.sqrt(12))
    assert 3.3 < stds[2.0] / stds[1.0] < 4.7  # ~ z^2
    # At the detection range the noise stays sub-millimetre.
    assert depth_sigma(np.array(0.45), K.fx, D435I_NOISE) < 1e-3


def test_quantised_to_depth_unit() -> None:
    n = _noisy(np.full((H, W), 0.4567))
    v = n[n > 0] / D435I_NOISE.quantum
    np.testing.assert_allclose(v, np.round(v), atol=1e-3)


def test_occlusion_shadow_left_of_near_objects() -> None:
    z = np.full((H, W), 0.5)
    z[200:280, 300:380] = 0.4  # a box 10 cm proud of the table
    cfg = DepthNoiseConfig(subpixel=0.0, speckle=0.0, edge_dropout=0.0)
    n = _noisy(z, cfg=cfg)
    width = K.fx * cfg.baseline * (1 / 0.4 - 1 / 0.5)  # ~15 px
    band = n[205:275, 300 - int(width) + 1:300]
    assert (band == 0).mean() > 0.95
    assert (n[205:275, 300 - int(width) - 6:300 - int(width) - 1] > 0).all()
    assert (n[205:275, 381:395] > 0).all()  # no shadow on the other side
    assert (n[205:275, 305:375] > 0).all()  # the box itself is seen


def test_edges_dark_and_grazing_surfaces_lose_returns() -> None:
    z = np.full((H, W), 0.45)
    z[100:200, 100:200] = 0.35
    rgb = GREY.copy()
    rgb[300:400, 400:500] = 5  # a black patch
    cfg = DepthNoiseConfig(shadow=False)
    n = _noisy(z, rgb, cfg)
    edge = np.zeros((H, W), bool)
    edge[99:101, 100:200] = True
    assert (n[edge] == 0).mean() > 0.4
    assert (n[300:400, 400:500] == 0).mean() > 0.7
    assert (n[0:80, 300:600] == 0).mean() < 0.02  # plain grey, fronto-parallel: returns
    # A plane at 84 degrees incidence: mostly missing.
    v = (np.arange(H) - K.cy) / K.fy
    tilt = np.deg2rad(84.0)
    zt = 1.0 / (np.cos(tilt) + v * np.sin(tilt))  # plane through (0, 0, 1) tilted about x
    zt = np.where(zt > 0, zt, 0.0)[:, None].repeat(W, axis=1) * 0.5
    nt = _noisy(zt, cfg=cfg)
    assert (nt[200:280] == 0).mean() > 0.5


def test_range_limits_and_no_surface() -> None:
    z = np.full((H, W), 0.45)
    z[:, :100] = 0.1  # closer than the minimum range
    z[:, -100:] = 0.0  # nothing there
    n = _noisy(z)
    assert np.all(n[:, :100] == 0) and np.all(n[:, -100:] == 0)
    assert (n[:, 200:400] > 0).mean() > 0.98


@pytest.mark.parametrize("seed", [0, 1])
def test_seeded(seed: int) -> None:
    z = np.full((H, W), 0.8)
    np.testing.assert_array_equal(_noisy(z, seed=seed), _noisy(z, seed=seed))
    assert not np.array_equal(_noisy(z, seed=seed), _noisy(z, seed=seed + 10))

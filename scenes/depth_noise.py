"""A stereo depth-camera noise model (RealSense D435i-like, or ZED-like with other constants).

Applied to an exact depth image (float32 metres along the optical axis) it reproduces what an
active/passive stereo camera returns:

- range-dependent noise: Gaussian noise of ``subpixel`` pixels on the disparity
  ``d = f b / z``, so the depth error grows as ``sigma_z ~ z^2 subpixel / (f b)``, larger on
  surfaces seen at a slant;
- quantisation to the depth unit (1 mm on the D435i);
- missing returns (0): the occlusion shadow beside near objects (pixels the second imager cannot
  see), a band at depth edges, dark (low-albedo) surfaces, grazing surfaces, out-of-range
  pixels, and a little random speckle.

The model is a simulator of the sensor: it may use the exact depth and the rendered colour.
All randomness comes from the ``numpy.random.Generator`` passed in (seeded by the camera).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from teleograsp.core.frame import CameraIntrinsics


@dataclass(frozen=True)
class DepthNoiseConfig:
    """Constants of the noise model.

    Attributes:
        baseline: stereo baseline (m); the second imager sits at +x of the reference one.
        subpixel: disparity noise, RMS pixels.
        quantum: depth unit (m) the output is rounded to.
        min_range: nearest valid depth (m).
        max_range: farthest valid depth (m).
        edge_jump: relative depth jump between neighbours that counts as an edge.
        edge_dropout: probability that a pixel in the 1-pixel band at an edge is missing.
        dark_luminance: surfaces darker than this (0..1 luminance) start losing returns ...
        dark_dropout: ... up to this probability for black.
        grazing_deg: returns fade out between this angle of incidence and 88 degrees.
        slant_gain: noise multiplier 1 + slant_gain (1/cos - 1) for slanted surfaces.
        speckle: probability of a random missing pixel.
        shadow: model the occlusion shadow.
    """

    baseline: float = 0.050
    subpixel: float = 0.08
    quantum: float = 0.001
    min_range: float = 0.16
    max_range: float = 6.0
    edge_jump: float = 0.03
    edge_dropout: float = 0.6
    dark_luminance: float = 0.12
    dark_dropout: float = 0.9
    grazing_deg: float = 72.0
    slant_gain: float = 0.5
    speckle: float = 0.002
    shadow: bool = True


D435I_NOISE = DepthNoiseConfig()
ZED2_NOISE = DepthNoiseConfig(baseline=0.12, subpixel=0.12, quantum=0.001, min_range=0.3,
                              max_range=15.0, dark_luminance=0.08, speckle=0.004)


def depth_sigma(z: NDArray[np.floating], fx: float, cfg: DepthNoiseConfig) -> NDArray[np.float64]:
    """Depth noise standard deviation (m) of a fronto-parallel surface at depth ``z`` (m)."""
    z = np.asarray(z, dtype=np.float64)
    return z * z * cfg.subpixel / (fx * cfg.baseline)


def apply_depth_noise(depth: NDArray[np.float32], rgb: NDArray[np.uint8], K: CameraIntrinsics,
                      cfg: DepthNoiseConfig, rng: np.random.Generator) -> NDArray[np.float32]:
    """Noisy depth from exact depth.

    Args:
        depth: (H, W) float32 exact depth (m); 0 or >= ``max_range`` = no surface.
        rgb: (H, W, 3) uint8 rendered colour (for dark surfaces).
        K: the camera's intrinsics.
        cfg: noise constants.
        rng: the random generator (seeded by the caller).

    Returns:
        (H, W) float32 depth in metres, 0 = no return.
    """
    z = depth.astype(np.float32)
    valid = (z > 0) & np.isfinite(z) & (z < cfg.max_range)
    zs = np.where(valid, z, np.float32(1.0))
    fb = K.fx * cfg.baseline

    cos_inc = _incidence_cos(zs, K)
    slant = 1.0 + cfg.slant_gain * (1.0 / np.maximum(cos_inc, 0.05) - 1.0)
    disp = fb / zs + rng.standard_normal(z.shape, dtype=np.float32) * cfg.subpixel * slant
    out = fb / np.maximum(disp, 1e-6)
    out = np.round(out / cfg.quantum) * cfg.quantum

    drop = ~valid
    drop |= (out < cfg.min_range) | (out > cfg.max_range)
    if cfg.shadow:
        drop |= _occlusion_shadow(np.where(valid, fb / zs, np.float32(0.0)))
    edges = _edge_band(zs, valid, cfg.edge_jump)
    drop |= edges & (rng.random(z.shape, dtype=np.float32) < cfg.edge_dropout)
    lum = (rgb.astype(np.float32) @ np.array([0.299, 0.587, 0.114], np.float32)) / 255.0
    p_dark = cfg.dark_dropout * np.clip((cfg.dark_luminance - lum) / cfg.dark_luminance, 0, 1)
    c0, c1 = np.cos(np.deg2rad(cfg.grazing_deg)), np.cos(np.deg2rad(88.0))
    p_graze = np.clip((c0 - cos_inc) / (c0 - c1), 0.0, 1.0)
    p = 1.0 - (1.0 - p_dark) * (1.0 - p_graze) * (1.0 - cfg.speckle)
    drop |= rng.random(z.shape, dtype=np.float32) < p
    out[drop] = 0.0
    return out.astype(np.float32)


def _incidence_cos(z: NDArray[np.floating], K: CameraIntrinsics) -> NDArray[np.floating]:
    """|cos| of the angle between each pixel's viewing ray and the surface normal (from depth).

    With ``P = z (a, b, 1)``, ``a = (u - cx) / fx``, ``b = (v - cy) / fy``, the normal
    ``dP/du x dP/dv`` is ``z (-z_u / fy, -z_v / fx, a z_u / fy + b z_v / fx + z / (fx fy))``,
    whose dot product with the ray ``(a, b, 1)`` is ``z^2 / (fx fy)``.
    """
    h, w = z.shape
    a = ((np.arange(w) - K.cx) / K.fx).astype(z.dtype)[None, :]
    b = ((np.arange(h) - K.cy) / K.fy).astype(z.dtype)[:, None]
    zu = np.gradient(z, axis=1)
    zv = np.gradient(z, axis=0)
    g, hh = 1.0 / K.fy, 1.0 / K.fx
    nx, ny = -g * zu, -hh * zv
    nz = g * a * zu + hh * b * zv + hh * g * z
    nn = np.sqrt(nx * nx + ny * ny + nz * nz) * np.sqrt(a * a + b * b + 1.0)
    return np.abs(hh * g * z) / np.maximum(nn, 1e-30)


def _occlusion_shadow(disp: NDArray[np.floating]) -> NDArray[np.bool_]:
    """Pixels the second imager (at +x) cannot see: a nearer pixel k columns to the right hides
    pixel u when ``disp[u + k] - k >= disp[u]`` (k >= 1). One reverse running max per row."""
    h, w = disp.shape
    cols = np.arange(w, dtype=disp.dtype)
    F = np.ascontiguousarray((disp - cols[None, :])[:, ::-1])  # disp[j] - j, reversed
    # G[u] = max_{j > u} F[j]  (reverse cumulative max, shifted by one)
    rev = np.maximum.accumulate(F, axis=1)[:, ::-1]
    G = np.full_like(F, -np.inf)
    G[:, :-1] = rev[:, 1:]
    return (G + cols[None, :]) > disp + 0.5  # hidden by at least half a pixel


def _edge_band(z: NDArray[np.floating], valid: NDArray[np.bool_], jump: float) -> NDArray[np.bool_]:
    """Pixels on either side of a relative depth jump larger than ``jump`` between 4-neighbours
    (a jump to "no surface" counts too)."""
    zz = np.where(valid, z, np.inf)
    band = np.zeros(z.shape, dtype=bool)
    for axis in (0, 1):
        lo = [slice(None), slice(None)]
        hi = [slice(None), slice(None)]
        lo[axis], hi[axis] = slice(None, -1), slice(1, None)
        a, b = zz[tuple(lo)], zz[tuple(hi)]
        with np.errstate(invalid="ignore"):
            e = ~(np.abs(a - b) <= jump * np.minimum(a, b))
        band[tuple(lo)] |= e
        band[tuple(hi)] |= e
    return band & valid

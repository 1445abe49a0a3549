"""Table III's image encoders: the same SimCLR training (NT-Xent, temperature 0.1, two random
augmentations per sample) on object crops instead of point clouds, with RGB (3 channels) or
RGB-D (4) input; each an encoder the grasp engine takes (:class:`ImageEncoder`, a
:class:`grasping.demos.engine.ObjectEncoder`), so the rows run ``GraspEngine`` itself.

Training data: crops rendered from the object library (each type at several random poses,
seen by the wrist camera from the detection pose; the crop box comes from the renderer's
segmentation, as the shape set's views come from the meshes). Small: a 4-layer CNN on 64 x 64
crops, about a minute on two CPU cores; ``python -m teleograsp.bench.ablation`` rebuilds the
shipped weights in ``teleograsp/bench/weights``.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import cv2
import numpy as np
import torch
from numpy.typing import NDArray
from torch import nn

from grasping.encoder.calibration import Calibration, fit_calibration
from grasping.encoder.loss import nt_xent
from grasping.encoder.weights import load_weights, save_weights
from teleograsp.core.errors import DemoFormatError, InvalidInputError
from teleograsp.core.frame import RGBDFrame

if TYPE_CHECKING:
    from grasping.demos.demonstration import Demonstration
    from grasping.perception.detect import Detection

CROP = 64
FEATURES = 128  # the pooled feature h the similarity compares
WEIGHTS_DIR = Path(__file__).resolve().parent / "weights"
CHANNELS = {"rgb": 3, "rgbd": 4}


class CropEncoder(nn.Module):
    """(B, C, 64, 64) crops -> (h: (B, 128) features, z: (B, 64) projections)."""

    def __init__(self, channels: int) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        c = channels
        for out in (32, 64, 96, 128):
            layers += [nn.Conv2d(c, out, 3, stride=2, padding=1), nn.BatchNorm2d(out), nn.ReLU()]
            c = out
        self.f = nn.Sequential(*layers, nn.AdaptiveAvgPool2d(1), nn.Flatten())
        self.g = nn.Sequential(nn.Linear(128, 128), nn.ReLU(), nn.Linear(128, 64))

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        h = self.f(x)
        return h, self.g(h)


def crop_from(frame: RGBDFrame, box: NDArray, channels: int) -> NDArray[np.float32]:
    """(C, 64, 64) float32 crop of ``frame`` around ``box`` (x0, y0, x1, y1 pixels), square,
    with a 15 % margin. RGB in [0, 1]; depth relative to its median, in decimetres."""
    x0, y0, x1, y1 = [float(v) for v in box]
    cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
    half = 0.5 * 1.15 * max(x1 - x0, y1 - y0, 8.0)
    H, W = frame.depth.shape
    a0, a1 = int(max(0, cx - half)), int(min(W, cx + half + 1))
    b0, b1 = int(max(0, cy - half)), int(min(H, cy + half + 1))
    if a1 - a0 < 2 or b1 - b0 < 2:
        raise InvalidInputError(f"crop box {box} lies outside the {W}x{H} image")
    rgb = cv2.resize(frame.rgb[b0:b1, a0:a1], (CROP, CROP), interpolation=cv2.INTER_AREA)
    out = [rgb.astype(np.float32).transpose(2, 0, 1) / 255.0]
    if channels == 4:
        d = cv2.resize(frame.depth[b0:b1, a0:a1], (CROP, CROP), interpolation=cv2.INTER_NEAREST)
        valid = d > 0
        med = float(np.median(d[valid])) if valid.any() else 0.0
        rel = np.where(valid, (d - med) * 10.0, 0.0).astype(np.float32)
        out.append(np.clip(rel, -2.0, 2.0)[None])
    return np.concatenate(out, axis=0).astype(np.float32)


def box_of_points(frame: RGBDFrame, points_camera: NDArray) -> NDArray[np.float64]:
    """Pixel box (4,) of camera-frame points (a demonstration keeps its cloud, not its mask)."""
    p = np.asarray(points_camera, dtype=np.float64)
    p = p[p[:, 2] > 1e-6]
    uv = frame.intrinsics.project(p)
    u, v = uv[:, 0], uv[:, 1]
    return np.array([u.min(), v.min(), u.max() + 1, v.max() + 1])


def augment(x: torch.Tensor, gen: torch.Generator) -> torch.Tensor:
    """SimCLR-style views of a batch (B, C, 64, 64), vectorised: a random resized crop per
    sample (affine grid), flips, 90-degree turns, colour jitter on RGB, noise on depth."""
    B, C, S, _ = x.shape
    scale = 0.7 + 0.3 * torch.rand(B, generator=gen)
    shift = (1.0 - scale)[:, None] * (2.0 * torch.rand(B, 2, generator=gen) - 1.0)
    k = torch.randint(0, 4, (B,), generator=gen).float() * (np.pi / 2)
    flip = torch.where(torch.rand(B, generator=gen) < 0.5, -1.0, 1.0)
    cos, sin = torch.cos(k), torch.sin(k)
    theta = torch.zeros(B, 2, 3)
    theta[:, 0, 0] = scale * cos * flip
    theta[:, 0, 1] = -scale * sin
    theta[:, 1, 0] = scale * sin * flip
    theta[:, 1, 1] = scale * cos
    theta[:, :, 2] = shift
    grid = nn.functional.affine_grid(theta, [B, C, S, S], align_corners=False)
    v = nn.functional.grid_sample(x, grid, mode="bilinear", padding_mode="border",
                                  align_corners=False)
    gain = 0.75 + 0.5 * torch.rand(B, 1, 1, 1, generator=gen)
    bias = 0.1 * (torch.rand(B, 3, 1, 1, generator=gen) - 0.5)
    rgb = (v[:, :3] * gain + bias).clamp(0, 1)
    depth = v[:, 3:] + 0.05 * torch.randn(v[:, 3:].shape, generator=gen)
    return torch.cat([rgb, depth], dim=1)


@dataclass
class ImageEncoder:
    """A trained :class:`CropEncoder` with its calibration (raw cosine -> similarity index).

    A :class:`grasping.demos.engine.ObjectEncoder`: the grasp engine embeds each detection by
    its crop of the frame (the detection's box) and each demonstration by its crop of the
    demonstration's own frame (the box of its cloud)."""

    model: CropEncoder
    channels: int
    calibration: Calibration

    @torch.no_grad()
    def embed(self, crops: NDArray) -> NDArray[np.float32]:
        """(B, 128) unit embeddings of crops (B, C, 64, 64) from :func:`crop_from`."""
        self.model.eval()
        h, _ = self.model(torch.from_numpy(np.asarray(crops, dtype=np.float32)))
        return nn.functional.normalize(h, dim=1).numpy()

    def embed_detections(self, frame: RGBDFrame, detections: Sequence[Detection]
                         ) -> NDArray[np.float32]:
        """(B, 128) embeddings of the detections' crops of ``frame`` (each around its box)."""
        if not detections:
            return np.zeros((0, FEATURES), np.float32)
        return self.embed(np.stack([crop_from(frame, d.box, self.channels) for d in detections]))

    def embed_demonstrations(self, demos: Sequence[Demonstration]) -> NDArray[np.float32]:
        """(L, 128) embeddings of each demonstration's crop of its own frame.

        Raises:
            DemoFormatError: a demonstration kept no RGB-D frame (naming it).
        """
        crops = []
        for d in demos:
            if d.frame is None:
                raise DemoFormatError(f"demonstration {d.demo_id}: no RGB-D frame kept; the "
                                      "image ablation needs it")
            crops.append(crop_from(d.frame, box_of_points(d.frame, d.points_camera),
                                   self.channels))
        return self.embed(np.stack(crops)) if crops else np.zeros((0, FEATURES), np.float32)

    def similarity_matrix(self, query: NDArray, library: NDArray) -> NDArray[np.float64]:
        """(B, L) calibrated similarity index of (B, 128) and (L, 128) embeddings."""
        raw = np.clip(query.astype(np.float64) @ library.astype(np.float64).T, -1.0, 1.0)
        return self.calibration.apply(raw)


def render_crops(objects_dir: str | None, views: int = 3, seed: int = 0, width: int = 320,
                 quiet: bool = True) -> tuple[NDArray[np.float32], list[str], list[str]]:
    """Crops (N, 4, 64, 64) of every library type at ``views`` random poses, their type and
    category names. Each view: the type alone on the table under the stand-in wrist camera."""
    from scenes.cameras import WristCamera
    from scenes.tabletop import TabletopConfig, TabletopScene
    from teleograsp.bench.world import library_for
    from teleograsp.core.frame import D435I_640x480

    lib = library_for(objects_dir)
    K0 = D435I_640x480
    K = K0 if width == K0.width else K0.scaled(width / K0.width, width)
    crops, types, cats = [], [], []
    for t, name in enumerate(lib.names()):
        for v in range(views):
            cfg = TabletopConfig(objects=(name,), seed=seed * 100003 + t * 101 + v,
                                 with_arm=False, x_range=(0.33, 0.47), y_range=(-0.07, 0.07))
            scene = TabletopScene.build(cfg, lib)
            with WristCamera(scene.model, scene.data, noise=True, seed=v,
                             geom_object=scene.geom_object, intrinsics=K) as cam:
                frame = cam.capture()
                seg = cam.segmentation()
            ys, xs = np.nonzero(seg == 0)
            if len(xs) < 10:
                continue
            box = np.array([xs.min(), ys.min(), xs.max() + 1, ys.max() + 1], dtype=np.float64)
            crops.append(crop_from(frame, box, 4))
            types.append(name)
            cats.append(lib.get(name).category)
        if not quiet:
            print(f"[ablation] rendered {name}", file=sys.stderr, flush=True)
    return np.stack(crops), types, cats


def train_image_encoder(crops: NDArray, types: list[str], cats: list[str], channels: int,
                        steps: int = 150, batch: int = 64, seed: int = 0,
                        quiet: bool = True) -> ImageEncoder:
    """SimCLR on the crops (first ``channels`` channels), then a calibration on them."""
    torch.manual_seed(seed)
    gen = torch.Generator().manual_seed(seed)
    x = torch.from_numpy(crops[:, :channels].copy())
    model = CropEncoder(channels)
    opt = torch.optim.Adam(model.parameters(), lr=2e-3)
    for step in range(steps):
        idx = torch.randint(0, len(x), (min(batch, len(x)),), generator=gen)
        xb = x[idx]
        _, za = model(augment(xb, gen))
        _, zb = model(augment(xb, gen))
        loss = nt_xent(za, zb, 0.1)
        opt.zero_grad()
        loss.backward()
        opt.step()
        if not quiet and step % 50 == 0:
            print(f"[ablation] {channels}-channel step {step} loss {loss.item():.3f}",
                  file=sys.stderr, flush=True)
    enc = ImageEncoder(model, channels, Calibration())
    e = enc.embed(crops[:, :channels])
    sim = e @ e.T
    t = np.array(types)
    c = np.array(cats)
    off = ~np.eye(len(t), dtype=bool)
    enc.calibration = fit_calibration(sim[off], (t[:, None] == t[None])[off],
                                      (c[:, None] == c[None])[off])
    return enc


def save_encoder(enc: ImageEncoder, path: Path, meta: dict) -> None:
    save_weights(enc.model, path, {"channels": enc.channels,
                                   "calibration": enc.calibration.to_dict(), **meta})


def load_image_encoder(path: Path) -> ImageEncoder:
    """A trained image encoder from ``path`` (.pt) and its ``.json`` (channels, calibration),
    through the one weights loader (:func:`grasping.encoder.weights.load_weights`).

    Raises:
        ModelWeightsError: a file missing or wrong, naming it.
    """
    def build(meta: dict) -> ImageEncoder:
        channels = int(meta["channels"])
        if channels not in CHANNELS.values():
            raise ValueError(f"channels {channels} is none of {sorted(CHANNELS.values())}")
        return ImageEncoder(CropEncoder(channels), channels,
                            Calibration.from_dict(meta["calibration"]))

    return load_weights(path, build, what="image encoder",
                        remedy="build it with `python -m teleograsp.bench.ablation`")


def encoder_path(name: str, cache: Path | None = None) -> Path:
    """The shipped weights, or (for a user's own objects) the run's cache."""
    return (cache if cache is not None else WEIGHTS_DIR) / f"crop_encoder_{name}.pt"


def ensure_image_encoder(cache: Path, objects_dir: Path | None, quiet: bool = True) -> None:
    """Shipped weights serve the built-in library; a user's objects get encoders trained into
    the run's cache (once)."""
    if objects_dir is None and all(encoder_path(n).is_file() for n in CHANNELS):
        return
    where = None if objects_dir is None else Path(cache)
    if all(encoder_path(n, where).is_file() for n in CHANNELS):
        return
    build(where or WEIGHTS_DIR, None if objects_dir is None else str(objects_dir), quiet,
          Path(cache) / "crops.npz")


def build(out: Path, objects_dir: str | None = None, quiet: bool = False,
          crops_cache: Path | None = None) -> None:
    """Render the crops (or load them from ``crops_cache``), train both encoders into ``out``."""
    torch.set_num_threads(1)  # small convolutions: threads only contend on a busy machine
    t0 = time.perf_counter()
    if crops_cache is not None and crops_cache.is_file():
        z = np.load(crops_cache)
        crops, types, cats = z["crops"], list(z["types"]), list(z["cats"])
    else:
        crops, types, cats = render_crops(objects_dir, quiet=quiet)
        if crops_cache is not None:
            crops_cache.parent.mkdir(parents=True, exist_ok=True)
            np.savez_compressed(crops_cache, crops=crops, types=np.array(types),
                                cats=np.array(cats))
    t1 = time.perf_counter()
    for name, ch in CHANNELS.items():
        enc = train_image_encoder(crops, types, cats, ch, quiet=quiet)
        save_encoder(enc, Path(out) / f"crop_encoder_{name}.pt",
                     {"crops": len(crops), "types": len(set(types)),
                      "render_s": t1 - t0, "train_s": time.perf_counter() - t1})
    if not quiet:
        print(f"[ablation] crops {len(crops)} rendered in {t1 - t0:.1f} s, trained in "
              f"{time.perf_counter() - t1:.1f} s -> {out}", file=sys.stderr)


if __name__ == "__main__":
    dest = Path(sys.argv[1]) if len(sys.argv) > 1 else WEIGHTS_DIR
    build(dest, crops_cache=Path(sys.argv[2]) if len(sys.argv) > 2 else None)

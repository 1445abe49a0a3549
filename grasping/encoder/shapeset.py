"""The contrastive pre-training shape set: ``grasping build-shapes``.

Per object type (see ``sources.py``) ``instances`` seeded instances; per instance one complete
surface sample and ``views`` partial single views ray-cast from the wrist camera's range
(``render.py``), every cloud resampled to ``points`` points in its camera frame (metres, not
normalised). Types are split into train and held-out *by type*, stratified by category, so the
held-out evaluation sees kinds of objects that training never saw.

Why 512 points: a 2 cm screw seen from 0.45 m covers a few hundred D435 pixels, so 512 is about
what the smallest objects give; 1024 would double the encoder's cost for no new information on
them (``scripts/bench_encoder.py`` measures the encoder at both).

Cached as one ``.npz`` (float32 centroids + float16 offsets) under
``~/.cache/teleograsp/shapeset`` or ``--out``, with the build command and config in its metadata;
the build is deterministic given the seed.
"""

from __future__ import annotations

import hashlib
import json
import shlex
import sys
import time
import zlib
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Literal

import numpy as np
import trimesh
import tyro
from numpy.typing import NDArray
from tqdm import tqdm

from grasping.encoder.render import ViewConfig, random_camera, render_view, resample
from grasping.encoder.sources import ObjectType, all_types
from teleograsp.core.errors import DemoFormatError, InvalidInputError
from teleograsp.core.transforms import inv_T, transform_points

DEFAULT_CACHE = Path.home() / ".cache" / "teleograsp" / "shapeset"
FORMAT_VERSION = 2


@dataclass(frozen=True)
class ShapeSetConfig:
    """What goes into the shape set."""

    seed: int = 0
    instances: int = 8
    views: int = 10
    points: int = 512
    n_random: int = 24  # how many of pybullet_data's random_urdfs become types
    heldout_fraction: float = 0.25
    use_library: bool = True  # add scenes.library objects when that module exists
    max_types: int | None = None  # keep only the first N types (smoke builds)
    view: ViewConfig = field(default_factory=ViewConfig)

    @staticmethod
    def smoke() -> ShapeSetConfig:
        return ShapeSetConfig(instances=3, views=3, n_random=4, max_types=16, use_library=False)


@dataclass
class ShapeSet:
    """Clouds (M, P, 3) float32 in their camera frames with their labels."""

    points: NDArray[np.float32]
    type_idx: NDArray[np.int64]  # (M,) into type_names
    instance_idx: NDArray[np.int64]  # (M,) global instance id
    view_idx: NDArray[np.int64]  # (M,) -1 = complete surface sample, else the view number
    type_names: list[str]
    type_categories: list[str]
    type_heldout: NDArray[np.bool_]  # (T,)
    meta: dict

    @property
    def category_idx(self) -> NDArray[np.int64]:
        cats = sorted(set(self.type_categories))
        per_type = np.array([cats.index(c) for c in self.type_categories])
        return per_type[self.type_idx]

    @property
    def heldout(self) -> NDArray[np.bool_]:
        """(M,) True where the cloud's type is held out."""
        return self.type_heldout[self.type_idx]

    def subset(self, mask: NDArray[np.bool_]) -> ShapeSet:
        return replace(self, points=self.points[mask], type_idx=self.type_idx[mask],
                       instance_idx=self.instance_idx[mask], view_idx=self.view_idx[mask])

    def save(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp.npz")
        centre = self.points.mean(axis=1, keepdims=True)  # float16 offsets keep ~0.05 mm
        np.savez(tmp, offsets=(self.points - centre).astype(np.float16),
                 centres=centre.astype(np.float32), type_idx=self.type_idx,
                 instance_idx=self.instance_idx, view_idx=self.view_idx,
                 type_names=np.array(self.type_names), type_categories=np.array(
                     self.type_categories), type_heldout=self.type_heldout,
                 meta=np.array(json.dumps(self.meta)))
        tmp.replace(path)

    @classmethod
    def load(cls, path: Path) -> ShapeSet:
        try:
            with np.load(path, allow_pickle=False) as z:
                meta = json.loads(str(z["meta"]))
                if meta.get("format_version") != FORMAT_VERSION:
                    raise DemoFormatError(f"shape set {path} has format "
                                          f"{meta.get('format_version')}, need {FORMAT_VERSION}")
                points = z["offsets"].astype(np.float32) + z["centres"]
                return cls(points, z["type_idx"], z["instance_idx"],
                           z["view_idx"], [str(s) for s in z["type_names"]],
                           [str(s) for s in z["type_categories"]], z["type_heldout"], meta)
        except (OSError, KeyError, ValueError) as exc:
            raise DemoFormatError(f"cannot read shape set {path}: {exc}") from exc


def split_types(categories: list[str], fraction: float, seed: int) -> NDArray[np.bool_]:
    """Held-out mask over types: about ``fraction`` of each category (>= 1 if it has >= 3)."""
    if not 0.0 < fraction < 1.0:
        raise InvalidInputError(f"heldout_fraction must be in (0, 1), got {fraction}")
    rng = np.random.default_rng(seed + 7919)
    held = np.zeros(len(categories), bool)
    for cat in sorted(set(categories)):
        idx = np.array([i for i, c in enumerate(categories) if c == cat])
        n = int(round(fraction * len(idx)))
        if len(idx) >= 3:
            n = max(n, 1)
        held[rng.permutation(idx)[:n]] = True
    return held


def _types(cfg: ShapeSetConfig) -> list[ObjectType]:
    types = all_types(cfg.n_random, cfg.seed, cfg.use_library)
    return types[: cfg.max_types] if cfg.max_types else types


def _instance_clouds(mesh: trimesh.Trimesh, cfg: ShapeSetConfig,
                     rng: np.random.Generator) -> list[NDArray[np.float32]]:
    """[complete, view_0, ..., view_{V-1}], each (P, 3) in its own camera frame."""
    center = mesh.bounds.mean(axis=0)
    T_ref = random_camera(center, rng, cfg.view)
    surface = np.asarray(trimesh.sample.sample_surface(mesh, cfg.points, seed=rng)[0])
    clouds = [transform_points(inv_T(T_ref), surface).astype(np.float32)]
    for _ in range(cfg.views):
        for _attempt in range(20):
            pts = render_view(mesh, random_camera(center, rng, cfg.view), rng, cfg.view)
            if len(pts) >= cfg.view.min_points:
                break
        else:
            raise InvalidInputError(f"no view of a mesh (extents {mesh.extents}) gave "
                                    f"{cfg.view.min_points} points in 20 tries")
        clouds.append(resample(pts, cfg.points, rng))
    return clouds


def build_shapeset(cfg: ShapeSetConfig, progress: bool = True,
                   types: list[ObjectType] | None = None,
                   heldout: NDArray[np.bool_] | None = None) -> ShapeSet:
    """Build the shape set in memory (deterministic in ``cfg``).

    Args:
        cfg: what to build.
        progress: show a progress bar.
        types: build these types instead of ``cfg``'s (tests, small held-out sets).
        heldout: (T,) held-out mask for ``types`` instead of the stratified split.
    """
    types = _types(cfg) if types is None else types
    if len(types) < 2:
        raise InvalidInputError(f"need at least 2 object types, got {len(types)}")
    points, t_idx, i_idx, v_idx = [], [], [], []
    inst = 0
    for ti, ot in enumerate(tqdm(types, desc="shapes", disable=not progress)):
        rng = np.random.default_rng([cfg.seed, zlib.crc32(ot.name.encode())])
        for _ in range(cfg.instances):
            clouds = _instance_clouds(ot.make(rng), cfg, rng)
            points += clouds
            t_idx += [ti] * len(clouds)
            i_idx += [inst] * len(clouds)
            v_idx += list(range(-1, len(clouds) - 1))
            inst += 1
    cats = [t.category for t in types]
    meta = {"format_version": FORMAT_VERSION, "config": asdict(cfg),
            "command": "grasping build-shapes" + (" --size smoke" if cfg.max_types else ""),
            "invoked_by": shlex.join(sys.argv), "sources": sorted({t.source for t in types})}
    if heldout is None:
        heldout = split_types(cats, cfg.heldout_fraction, cfg.seed)
    return ShapeSet(np.stack(points), np.array(t_idx), np.array(i_idx), np.array(v_idx),
                    [t.name for t in types], cats, np.asarray(heldout, bool), meta)


def cache_path(cfg: ShapeSetConfig, cache_dir: Path = DEFAULT_CACHE) -> Path:
    """Cache file named by a hash of the config and the type list (library changes rebuild)."""
    key = json.dumps({"cfg": asdict(cfg), "types": [t.name for t in _types(cfg)],
                      "v": FORMAT_VERSION}, sort_keys=True)
    return cache_dir / f"shapeset_{hashlib.sha1(key.encode()).hexdigest()[:12]}.npz"


def ensure_shapeset(cfg: ShapeSetConfig, out: Path | None = None, rebuild: bool = False,
                    progress: bool = True) -> tuple[ShapeSet, Path]:
    """Load the cached shape set for ``cfg`` or build and cache it."""
    path = out if out is not None else cache_path(cfg)
    if path.exists() and not rebuild:
        return ShapeSet.load(path), path
    t0 = time.perf_counter()
    ss = build_shapeset(cfg, progress=progress)
    ss.meta["build_seconds"] = round(time.perf_counter() - t0, 1)
    ss.save(path)
    return ss, path


@dataclass
class BuildArgs:
    """Build (or load from cache) the contrastive pre-training shape set."""

    size: Literal["full", "smoke"] = "full"  # smoke: 16 types x 3 instances x 3 views
    seed: int = 0  # seeds the shapes, the views and the held-out split
    out: Path | None = None  # default: ~/.cache/teleograsp/shapeset/shapeset_<hash>.npz
    rebuild: bool = False  # build again even when the cached file exists
    use_library: bool = True  # include the object library's meshes (full size only)


def config_for(size: str, seed: int = 0, use_library: bool = True) -> ShapeSetConfig:
    base = ShapeSetConfig.smoke() if size == "smoke" else ShapeSetConfig()
    return replace(base, seed=seed, use_library=use_library and base.use_library)


def main(argv: list[str] | None = None) -> int:
    return execute(tyro.cli(BuildArgs, args=argv, prog="grasping build-shapes"))


def execute(args: BuildArgs) -> int:
    """Run ``grasping build-shapes`` on parsed arguments (build or reuse, then describe)."""
    cfg = config_for(args.size, args.seed, args.use_library)
    ss, path = ensure_shapeset(cfg, args.out, args.rebuild)
    held = ss.type_heldout
    print(f"shape set: {path}")
    print(f"  {len(ss.points)} clouds x {ss.points.shape[1]} points, {len(ss.type_names)} types "
          f"({int((~held).sum())} train / {int(held.sum())} held-out), "
          f"categories {sorted(set(ss.type_categories))}")
    print(f"  held-out types: {[n for n, h in zip(ss.type_names, held) if h]}")
    print(f"  built by: {ss.meta['command']}  ({ss.meta.get('build_seconds', '?')} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

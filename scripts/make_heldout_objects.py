"""Make a folder of objects the method was never tuned or trained on, for
``grasping bench normal --objects DIR``: meshes from pybullet_data's 1000 ``random_urdfs`` that
neither the built-in library nor the encoder's shape set uses, scaled to 5-10 cm and written as
``DIR/toy/heldout_XXX.obj`` (the folder layout of ``ObjectLibrary.from_folder``: subfolder =
category; these irregular shapes are the library's "toy" kind).

    python scripts/make_heldout_objects.py /tmp/heldout --count 20
    grasping bench normal --size full --seed 11 --objects /tmp/heldout --methods ours oracle-topdown
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh
import tyro

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from grasping.encoder.shapeset import ShapeSetConfig  # noqa: E402
from grasping.encoder.sources import pybullet_types  # noqa: E402
from robots.xarm6.constants import pybullet_data_dir  # noqa: E402
from scenes.library import ObjectLibrary  # noqa: E402


@dataclass(frozen=True)
class Args:
    out: tyro.conf.Positional[Path]
    """The folder to write (created; existing files are replaced)."""
    count: int = 20
    """How many meshes."""
    seed: int = 0
    """Which unused meshes (a seeded pick) and their sizes."""


def used_indices() -> set[int]:
    """random_urdfs indices the library or the encoder's shape set already use."""
    used = set()
    for name in ObjectLibrary.default().names():
        spec = ObjectLibrary.default().get(name)
        src = getattr(spec, "source", "") or ""
        if "random_urdfs/" in src:
            used.add(int(src.split("random_urdfs/")[1].split("/")[0]))
    cfg = ShapeSetConfig()
    for t in pybullet_types(cfg.n_random, cfg.seed):
        if t.name.startswith("random_"):
            used.add(int(t.name.split("_")[1]))
    return used


def main(args: Args) -> None:
    root = pybullet_data_dir() / "random_urdfs"
    available = sorted(int(p.name) for p in root.iterdir() if p.name.isdigit())
    free = [i for i in available if i not in used_indices()]
    rng = np.random.default_rng(args.seed)
    pick = sorted(int(i) for i in rng.permutation(free)[:args.count])
    out = args.out / "toy"
    out.mkdir(parents=True, exist_ok=True)
    for i in pick:
        mesh = trimesh.load(root / f"{i:03d}" / f"{i:03d}.obj", force="mesh")
        size = float(rng.uniform(0.05, 0.10))  # longest side, m
        mesh.apply_scale(size / float(np.max(mesh.extents)))
        mesh.apply_translation(-mesh.bounds.mean(axis=0))
        mesh.export(out / f"heldout_{i:03d}.obj")
    print(f"wrote {len(pick)} meshes to {out} (random_urdfs {', '.join(f'{i:03d}' for i in pick)})")


if __name__ == "__main__":
    main(tyro.cli(Args))

"""Encoder architecture benchmark: held-out retrieval vs encoding speed for a few networks.

Each candidate (PointNet at two widths, a one-EdgeConv DGCNN) trains the same number of SimCLR
steps on the same shape set with the same seed, then is scored by top-1 same-type retrieval on
held-out types (partial-view queries, own instance excluded) and timed in objects/s on one CPU
thread at 512 and 1024 points (normalise + resample + forward). The PointNet baseline's speed is
the reference for the ratios.

    python scripts/bench_encoder.py --size smoke   # seconds
    python scripts/bench_encoder.py                # a few minutes per candidate
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
import torch
import tyro

from grasping.encoder.api import PointCloudEncoder
from grasping.encoder.evaluate import encoder_raw_sim, encoding_speed, retrieval_sets, top1_accuracy
from grasping.encoder.model import ModelConfig, count_parameters
from grasping.encoder.shapeset import DEFAULT_CACHE, config_for, ensure_shapeset
from grasping.encoder.train import TrainConfig, train

CANDIDATES = {
    "pointnet-w32": ModelConfig("pointnet", 32),
    "pointnet-w64": ModelConfig("pointnet", 64),
    "dgcnn-w32-k16": ModelConfig("dgcnn", 32, k=16),
}


@dataclass
class BenchArgs:
    size: Literal["full", "smoke"] = "full"
    steps: int | None = None  # default: 8 (smoke) / 150 (full)
    batch_size: int = 64
    threads: int = 1
    out_dir: Path = DEFAULT_CACHE.parent / "bench_encoder"
    only: tuple[str, ...] = ()  # candidate names; default all


def main() -> None:
    args = tyro.cli(BenchArgs)
    steps = args.steps or (8 if args.size == "smoke" else 300)
    rows = []
    header = False
    for name, mcfg in CANDIDATES.items():
        if args.only and name not in args.only:
            continue
        cfg = TrainConfig(epochs=1, steps_per_epoch=steps, batch_size=args.batch_size,
                          threads=args.threads, shapes=args.size, evaluate=False,
                          progress=False, out_dir=args.out_dir / name, model=mcfg)
        t0 = time.perf_counter()
        enc, _ = train(cfg)
        t_train = time.perf_counter() - t0
        ss, _ = ensure_shapeset(config_for(args.size), progress=False)
        q, lib = retrieval_sets(ss, ss.type_heldout, 3, 2)
        acc = top1_accuracy(encoder_raw_sim(enc, ss, q, lib), ss, q, lib)
        clouds = ss.points[q[:128]]
        speed512 = encoding_speed(enc, clouds)
        enc1024 = PointCloudEncoder(enc.model, 1024, "h")
        speed1024 = encoding_speed(enc1024, np.concatenate([clouds, clouds], axis=1))
        rows.append((name, count_parameters(enc.model), t_train / steps, acc["top1_type"],
                     acc["top1_category"], speed512, speed1024))
        torch.set_num_threads(args.threads)
        if not header:
            print(f"{steps} SimCLR steps of batch {args.batch_size} each, {args.threads} thread(s);"
                  f" held-out retrieval ({len(q)} partial-view queries x {len(lib)} library)")
            print(f"{'model':<15} {'params':>8} {'s/step':>7} {'top1 type':>10} {'top1 cat':>9} "
                  f"{'obj/s@512':>10} {'obj/s@1024':>11} {'speed vs first':>15}", flush=True)
            header = True
        r = rows[-1]
        print(f"{r[0]:<15} {r[1]:>8} {r[2]:>7.2f} {r[3]:>10.3f} {r[4]:>9.3f} {r[5]:>10.0f} "
              f"{r[6]:>11.0f} {r[5] / rows[0][5]:>15.2f}", flush=True)

if __name__ == "__main__":
    main()

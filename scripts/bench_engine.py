"""Timing of the grasp engine per frame and of the planner per grasp.

For 10 objects on a rendered table (``scenes.synthetic``) and demonstration
libraries of 3, 30 and 300 demonstrations (clouds of other rendered objects, rim grasps), the
whole :meth:`GraspEngine.propose` (detection, one batched encoder call, similarity, the rules with
IK checks) is timed per frame, median and p95, with the stage breakdown; then the planner
(:meth:`GraspPlanner.plan_pick`, the whole pick that Execute runs) on every final grasp from
the detection pose. The paper:
under 1 s per trial after demonstrations and 2.9 s average planning.

    python scripts/bench_engine.py --size smoke
    python scripts/bench_engine.py --size full --threads 1
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from typing import Literal

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import torch
import tyro

from grasping.demos import DemoLibrary, Demonstration, GraspEngine
from grasping.perception.detect import detect
from grasping.planning.planner import GraspPlanner
from scenes.synthetic import make_scene
from teleograsp.core.errors import TeleograspError
from teleograsp.core.frame import RGBDFrame
from teleograsp.core.transforms import make_T, rot_y, rot_z, topdown_R


@dataclass(frozen=True)
class Config:
    """Benchmark settings."""

    size: Literal["smoke", "full"] = "smoke"
    threads: int = 1  # torch threads (the target: one CPU core)
    seed: int = 0


def _frame(seed: int, n: int) -> RGBDFrame:
    f = make_scene(seed, n).frame
    T = make_T(t=[0.38, 0.0, 0.0]) @ f.T_world_camera  # the table in front of the arm
    return RGBDFrame(f.rgb, f.depth, f.intrinsics, T, f.stamp)


def _library(size: int, frames: list[RGBDFrame]) -> DemoLibrary:
    lib = DemoLibrary()
    k = 0
    while len(lib) < size:
        frame = frames[k % len(frames)]
        det = detect(frame).detections
        for d in det:
            if len(lib) >= size:
                break
            pw = frame.points_world(d.mask)
            c = pw.mean(axis=0)
            r = float(np.percentile(np.linalg.norm(pw[:, :2] - c[:2], axis=1), 80))
            a = 0.7 * len(lib)
            T = make_T(rot_z(a) @ topdown_R(0.0) @ rot_y(-0.2),
                       [c[0] + r * np.cos(a), c[1] + r * np.sin(a), max(0.5 * c[2], 0.012)])
            start = make_T(topdown_R(0.0), [0.38, 0.0, 0.3])
            W = np.stack([start, T @ make_T(t=[0, 0, -0.1]), T])
            lib.add(Demonstration.record(f"kind{len(lib) % 7}", d.points_camera,
                                         frame.T_world_camera, W, np.full(3, 0.05)))
        k += 1
    return lib


def _pct(x: list[float]) -> str:
    a = 1000.0 * np.asarray(x)
    return f"median {np.median(a):7.1f} ms  p95 {np.percentile(a, 95):7.1f} ms"


def _timed(fn, *args, **kwargs):
    """(result, wall seconds, CPU seconds of this process) of one call. On a shared machine
    the CPU time is the honest figure for 'one core'."""
    w, c = time.perf_counter(), time.process_time()
    out = fn(*args, **kwargs)
    return out, time.perf_counter() - w, time.process_time() - c


def main(argv: list[str] | None = None) -> None:
    cfg = tyro.cli(Config, args=argv)
    torch.set_num_threads(cfg.threads)
    n_frames = 5 if cfg.size == "smoke" else 30
    sizes = (3, 30) if cfg.size == "smoke" else (3, 30, 300)
    frames = [_frame(cfg.seed + i, 10) for i in range(n_frames)]
    lib_frames = [_frame(1000 + cfg.seed + i, 10) for i in range(4 if cfg.size == "smoke" else 30)]
    try:
        from grasping.encoder.api import load_default_encoder

        encoder = load_default_encoder()
        enc_name = "shipped weights"
    except TeleograspError as e:
        from grasping.encoder.api import PointCloudEncoder
        from grasping.encoder.model import ContrastiveModel, ModelConfig

        torch.manual_seed(0)
        encoder = PointCloudEncoder(ContrastiveModel(ModelConfig()), points=512)
        enc_name = f"untrained network of the default shape ({e})"
    print(f"encoder: {enc_name}; torch threads {cfg.threads}; {n_frames} frames of 10 objects")
    planner = GraspPlanner()
    base = GraspEngine(DemoLibrary(), encoder=encoder)
    t_det, c_det = [], []
    for f in frames:
        _, w, c = _timed(base.propose, f)
        t_det.append(w)
        c_det.append(c)
    print(f"engine, empty library (detection only): wall {_pct(t_det)} | CPU {_pct(c_det)}")
    for size in sizes:
        lib = _library(size, lib_frames)
        engine = GraspEngine(lib, encoder=encoder, kinematics=planner.kin)
        engine.propose(frames[0])  # library embeddings (cached from here on)
        totals, cpus, stages, rules, plans, plan_cpu, fails = [], [], {}, {}, [], [], 0
        for f in frames:
            res, w, c = _timed(engine.propose, f)
            totals.append(w)
            cpus.append(c)
            for k, v in res.timings.items():
                stages.setdefault(k, []).append(v)
            for o in res.objects:
                rules[o.rule] = rules.get(o.rule, 0) + 1
                if o.grasp is None:
                    continue
                q0 = planner.kin.ik(res.T_world_tcp_start).q
                try:  # the whole pick that Execute runs: approach, descent, lift, retreat
                    _, w, c = _timed(planner.plan_pick, o.grasp, q0)
                    plans.append(w)
                    plan_cpu.append(c)
                except TeleograspError:
                    fails += 1
        n_obj = sum(rules.values()) / len(frames)
        print(f"library {size:4d}: engine per frame wall {_pct(totals)} | CPU {_pct(cpus)}  "
              f"({n_obj:.1f} objects/frame)")
        print("    stages: " + ", ".join(
            f"{k} {1000 * np.median(v):.1f}" for k, v in stages.items()
            if not k.startswith("detection_")) + " ms (median)")
        print(f"    rules: {rules}")
        if plans:
            print(f"    planner per grasp: wall {_pct(plans)} | CPU {_pct(plan_cpu)}  "
                  f"({len(plans)} planned, {fails} refused)")


if __name__ == "__main__":
    main()

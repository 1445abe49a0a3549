"""Benchmark the MuJoCo twin's scenes: scene build time (incl. settling), render time per camera
frame, and simulation speed, each beside a baseline measured in the same run.

    python scripts/bench_scenes.py --size smoke     # a few seconds
    python scripts/bench_scenes.py --size full

Baselines: build = compiling the bare robot scene (``load_scene_model``); render = the same
camera rendering RGB only; sim speed = the bare robot scene stepping.
"""

from __future__ import annotations

import os
import statistics
import time
from dataclasses import dataclass
from typing import Literal

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco
import tyro

from robots.xarm6 import model as M
from robots.xarm6.twin import detection_pose_joints
from scenes.cameras import UserCamera, WristCamera
from scenes.library import ObjectLibrary
from scenes.tabletop import TabletopConfig, TabletopScene


@dataclass(frozen=True)
class BenchConfig:
    """Scene benchmark settings.

    Attributes:
        size: ``smoke`` (3 scenes, 5 frames) or ``full`` (20 scenes, 30 frames).
        n_objects: objects per scene.
    """

    size: Literal["smoke", "full"] = "smoke"
    n_objects: int = 5


def _ms(fn, n: int) -> float:
    fn()  # warm-up
    t = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - t) / n * 1e3


def main(cfg: BenchConfig) -> None:
    n_scenes, n_frames = (3, 5) if cfg.size == "smoke" else (20, 30)
    lib = ObjectLibrary.default()
    t = time.perf_counter()
    for s in lib:
        s.parts()
    print(f"library: {len(lib)} objects, geometry ready in {time.perf_counter() - t:.2f} s "
          "(CoACD results cached on disk)")
    for c in lib.categories:
        print(f"  {c:9s} ({len(lib.names(c))}): {', '.join(lib.names(c))}")

    base = [_ms(M.load_scene_model, 1) for _ in range(3)]
    builds, steps, settled = [], [], 0
    scene = None
    for seed in range(n_scenes):
        t = time.perf_counter()
        scene = TabletopScene.build(TabletopConfig(n_objects=cfg.n_objects, seed=seed), lib)
        builds.append((time.perf_counter() - t) * 1e3)
        steps.append(scene.settle_steps)
        settled += scene.settled
    assert scene is not None
    b_med, base_med = statistics.median(builds), statistics.median(base)
    print(f"scene build ({cfg.n_objects} objects, incl. settle): median {b_med:.0f} ms, "
          f"max {max(builds):.0f} ms over {n_scenes} scenes; settled {settled}/{n_scenes}, "
          f"median {statistics.median(steps):.0f} settle steps")
    print(f"  baseline bare robot scene compile: {base_med:.0f} ms (ratio {b_med / base_med:.1f}x)")

    m, d = scene.model, scene.data
    d.qpos[M.arm_qpos_indices(m)] = detection_pose_joints()
    d.ctrl[:6] = d.qpos[M.arm_qpos_indices(m)]
    mujoco.mj_forward(m, d)
    for name, cam in (("wrist 640x480", WristCamera(m, d, seed=0, geom_object=scene.geom_object)),
                      ("user 640x360", UserCamera(m, d, geom_object=scene.geom_object))):
        rgb = _ms(cam.render_rgb, n_frames)
        depth = _ms(cam.render_depth, n_frames)
        cap = _ms(cam.capture, n_frames)
        seg = _ms(cam.segmentation, n_frames)
        print(f"{name}: capture (rgb + depth + noise) {cap:.0f} ms/frame; rgb {rgb:.0f}, "
              f"depth {depth:.0f}, segmentation {seg:.0f} ms; capture/rgb {cap / rgb:.1f}x")
        cam.close()

    n_steps = 500 if cfg.size == "smoke" else 5000
    bare = M.load_scene_model()
    bd = mujoco.MjData(bare)
    mujoco.mj_resetDataKeyframe(bare, bd, 0)
    t = time.perf_counter()
    mujoco.mj_step(bare, bd, nstep=n_steps)
    bare_rt = n_steps * bare.opt.timestep / (time.perf_counter() - t)
    t = time.perf_counter()
    mujoco.mj_step(m, d, nstep=n_steps)
    rt = n_steps * m.opt.timestep / (time.perf_counter() - t)
    print(f"sim speed, arm holding over {cfg.n_objects} resting objects: {rt:.1f} sim s / wall s "
          f"(bare robot scene {bare_rt:.1f}, ratio {rt / bare_rt:.2f})")
    print(f"load average now: {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs")


if __name__ == "__main__":
    main(tyro.cli(BenchConfig))

"""Benchmark the MuJoCo twin: simulated seconds per wall second during scripted top-down
grasps in a tabletop scene with N library objects, and the sim-time length of one pick.

Each trial builds ``scenes.tabletop`` with ``--objects`` objects (seeded), drives the arm to the
detection pose, then picks the object nearest the table centre with a top-down grasp at its
ground-truth centre (an oracle grasp: this measures the simulator, not perception) through the
product's pick (``grasping.planning.pick.execute_pick``: pre-grasp, descend, close, lift, hold
2 s, retreat) and releases. It prints, per trial and overall, the stepping speed (sim s / wall s),
the pick's simulated duration (-> picks per sim hour), and whether it held.

    python scripts/bench_twin.py --size smoke     # 2 trials
    python scripts/bench_twin.py --size full      # 10 trials
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Literal

import numpy as np
import tyro

from grasping.planning.pick import execute_pick
from grasping.planning.planner import GraspPlanner
from robots.xarm6 import constants as C
from robots.xarm6.kinematics import XArm6Kinematics
from robots.xarm6.twin import MujocoArm, detection_pose_joints
from teleograsp.core.grasp import Grasp
from teleograsp.core.transforms import make_T, topdown_R


@dataclass
class BenchConfig:
    size: Literal["smoke", "full"] = "smoke"
    """smoke: 2 trials; full: 10 trials."""
    objects: int = 5
    """Objects per scene."""
    seed: int = 0
    """First scene seed (trial i uses seed + i)."""


@dataclass(frozen=True)
class TwinPick:
    sim_s: float
    wall_s: float
    cpu_s: float
    held: bool
    build_s: float
    object: str

    @property
    def speed(self) -> float:
        return self.sim_s / self.wall_s


def _pick(arm: MujocoArm, kin: XArm6Kinematics, T_grasp, width: float, on_stage) -> None:  # noqa: ANN001
    """The product's pick (plan + :func:`execute_pick`: pre-grasp, descend, close, lift, hold 2 s,
    retreat)."""
    plan = GraspPlanner(kin).plan_pick(Grasp(T_grasp, width), arm.get_state().q)
    execute_pick(arm, plan, on_stage=on_stage)


def pick_once(seed: int, n_objects: int, kin: XArm6Kinematics) -> TwinPick:
    from scenes.tabletop import TabletopConfig, TabletopScene

    t_build = time.perf_counter()
    scene = TabletopScene.build(TabletopConfig(n_objects=n_objects, seed=seed,
                                               graspable_only=True))
    t_build = time.perf_counter() - t_build
    arm = MujocoArm(scene.model, scene.data, kinematics=kin)
    arm.connect()
    arm.move_to_joints(detection_pose_joints(kin))
    boxes = scene.object_aabbs()  # ground truth: an oracle grasp
    centres = boxes.mean(axis=1)
    i = int(np.argmin(np.linalg.norm(centres[:, :2] - np.array(C.DETECTION_CAMERA_XY), axis=1)))
    body = scene.data.body(int(scene.object_body_ids[i]))
    z0 = float(body.xpos[2])
    ext = boxes[i, 1] - boxes[i, 0]
    yaw = 0.0 if ext[0] <= ext[1] else np.pi / 2  # close across the shorter side
    sim0, wall0, cpu0 = arm.sim_time, arm.wall_time, time.process_time()
    T_grasp = make_T(topdown_R(yaw), [centres[i, 0], centres[i, 1], max(centres[i, 2], 0.004)])
    rise: dict[str, float] = {}
    _pick(arm, kin, T_grasp, float(min(ext[:2])),
          lambda s: rise.setdefault(s, float(body.xpos[2]) - z0) if s == "held" else None)
    held = rise.get("held", 0.0) > 0.095
    arm.open_gripper()
    sim = arm.sim_time - sim0
    wall = arm.wall_time - wall0
    return TwinPick(sim, wall, time.process_time() - cpu0, held, t_build,
                      scene.object_types[i])


def bare_pick_speed(kin: XArm6Kinematics) -> tuple[float, float]:
    """Baseline: the same motion sequence in the bare robot scene (no objects):
    (sim s / wall s of stepping, sim s / CPU s incl. planning)."""
    import mujoco

    from robots.xarm6.model import load_scene_model

    model = load_scene_model()
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)  # qpos0 is inside the table
    arm = MujocoArm(model, data, kinematics=kin)
    arm.connect()
    arm.move_to_joints(detection_pose_joints(kin))
    sim0, wall0, cpu0 = arm.sim_time, arm.wall_time, time.process_time()
    _pick(arm, kin, make_T(topdown_R(0.0), [0.4, 0.0, 0.02]), 0.04, None)
    arm.open_gripper()
    sim = arm.sim_time - sim0
    return sim / (arm.wall_time - wall0), sim / (time.process_time() - cpu0)


def main() -> None:
    cfg = tyro.cli(BenchConfig)
    n = 2 if cfg.size == "smoke" else 10
    kin = XArm6Kinematics()
    rows = []
    for k in range(n):
        r = pick_once(cfg.seed + k, cfg.objects, kin)
        rows.append(r)
        print(f"trial {k} ({r.object}): {r.speed:.1f} sim s / wall s, pick {r.sim_s:.2f} sim s "
              f"(with 2 s hold), held={r.held}, scene build {r.build_s:.2f} s")
    sim = sum(r.sim_s for r in rows)
    wall = sum(r.wall_s for r in rows)
    cpu = sum(r.cpu_s for r in rows)
    base, base_cpu = bare_pick_speed(kin)
    print(f"baseline (bare robot scene, same motions): {base:.1f} sim s per wall s, "
          f"{base_cpu:.1f} sim s per CPU s")
    print(f"overall: {sim / wall:.1f} sim s per wall s with {cfg.objects} objects "
          f"({sim / wall / base:.2f}x the bare-scene baseline; {sim / cpu:.1f} sim s per CPU s "
          f"incl. planning, robust to a shared machine); "
          f"mean pick {sim / n:.2f} sim s -> {3600 * n / sim:.0f} picks per sim hour "
          f"(incl. the 2 s hold); held {sum(r.held for r in rows)}/{n}")


if __name__ == "__main__":
    main()

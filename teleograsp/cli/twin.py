"""``teleograsp-twin``: run the MuJoCo twin headless and render it to PNG files.

Loads the bare robot scene plus a few seeded primitive objects, moves home -> detection pose,
renders the wrist camera and a free camera, picks the first object with a top-down grasp through
the product's pick (:func:`grasping.planning.pick.execute_pick`: pre-grasp, descend, close, lift,
hold, retreat), says whether it held, and prints the simulation speed (simulated s per wall s).

    teleograsp-twin --out twin_out --objects 5
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import time  # noqa: E402
from dataclasses import dataclass  # noqa: E402
from pathlib import Path  # noqa: E402

import cv2  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import tyro  # noqa: E402

from robots.xarm6 import model as M  # noqa: E402
from robots.xarm6.twin import MujocoArm, detection_pose_joints  # noqa: E402
from teleograsp.core.transforms import make_T, topdown_R  # noqa: E402


@dataclass
class TwinCliConfig:
    """Settings of the twin demo."""

    out: Path = Path("twin_out")
    """Folder for the PNG files (created)."""
    objects: int = 5
    """Number of primitive objects scattered on the table."""
    seed: int = 0
    """Seed of the object layout."""
    width: int = 640
    """Free-camera image width (the wrist camera is always 640x480)."""
    height: int = 480
    """Free-camera image height."""
    grasp: bool = True
    """Run one scripted top-down grasp and report whether it held."""


def build_demo_model(n_objects: int, seed: int) -> mujoco.MjModel:
    """The robot scene with ``n_objects`` seeded boxes and cylinders 0.3-0.5 m in front."""
    spec = M.load_scene_spec()
    rng = np.random.default_rng(seed)
    colours = rng.uniform(0.2, 0.9, (n_objects, 3))
    for i in range(n_objects):
        body = spec.worldbody.add_body(name=f"obj{i}")
        body.add_freejoint()
        g = body.add_geom(name=f"obj{i}")
        half = float(rng.uniform(0.012, 0.025))
        if i % 2 == 0:
            g.type, g.size = mujoco.mjtGeom.mjGEOM_BOX, [half, half * 0.8, half]
        else:
            g.type, g.size = mujoco.mjtGeom.mjGEOM_CYLINDER, [half, half * 1.5, 0]
        g.mass, g.friction = 0.08, [0.8, 0.01, 0.0001]
        g.rgba = [*colours[i], 1.0]
        xy = (0.40, 0.0) if i == 0 else (rng.uniform(0.28, 0.52), rng.uniform(-0.18, 0.18))
        body.pos = [xy[0], xy[1], 0.06 + 0.07 * i]
        body.quat = [np.cos(a := rng.uniform(0, np.pi)), 0.0, 0.0, np.sin(a)]
    spec.visual.global_.offwidth = 1280
    spec.visual.global_.offheight = 960
    return spec.compile()


def main(config: TwinCliConfig | None = None) -> None:
    cfg = config or tyro.cli(TwinCliConfig)
    cfg.out.mkdir(parents=True, exist_ok=True)
    model = build_demo_model(cfg.objects, cfg.seed)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key(M.HOME_KEY).id)
    arm = MujocoArm(model, data)
    arm.connect()
    t0 = time.perf_counter()
    arm.step(500)  # objects fall and settle
    arm.move_to_joints(M.home_joints())
    arm.move_to_joints(detection_pose_joints(arm.kin))
    wrist = mujoco.Renderer(model, 480, 640)
    wrist.update_scene(data, camera=M.WRIST_CAMERA)
    wrist.render()  # the first frame pays for GL context and texture upload
    t_render = time.perf_counter()
    wrist.update_scene(data, camera=M.WRIST_CAMERA)
    rgb = wrist.render()
    t_render = time.perf_counter() - t_render
    cv2.imwrite(str(cfg.out / "wrist_rgb.png"), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    free = mujoco.Renderer(model, cfg.height, cfg.width)
    cam = mujoco.MjvCamera()
    cam.lookat[:] = (0.3, 0.0, 0.2)
    cam.distance, cam.azimuth, cam.elevation = 1.3, 145.0, -25.0
    free.update_scene(data, camera=cam)
    cv2.imwrite(str(cfg.out / "free_camera.png"), cv2.cvtColor(free.render(), cv2.COLOR_RGB2BGR))
    print(f"wrist camera render: {t_render * 1000:.1f} ms; images in {cfg.out}")
    if cfg.grasp and cfg.objects > 0:
        from grasping.planning.pick import execute_pick
        from grasping.planning.planner import GraspPlanner
        from teleograsp.core.grasp import Grasp

        obj = data.body("obj0")
        z0 = float(obj.xpos[2])
        sim0, wall0 = arm.sim_time, arm.wall_time
        # Across the object's short side: its body x axis (boxes are 0.8x narrower along y).
        R = obj.xmat.reshape(3, 3)
        yaw = float(np.arctan2(R[1, 1], R[0, 1]))
        T_grasp = make_T(topdown_R(yaw), [obj.xpos[0], obj.xpos[1], max(z0, 0.004)])
        size = model.geom("obj0").size
        width = 2.0 * float(min(size[0], size[1]))  # the short side (a box's y)
        grasp = Grasp(T_grasp, width, provenance="manual")
        plan = GraspPlanner(arm.kin).plan_pick(grasp, arm.get_state().q)
        held_at = {}

        def at_stage(stage: str) -> None:  # where the object is once the hold is over
            if stage == "held":
                held_at["rise"] = float(obj.xpos[2]) - z0

        result = execute_pick(arm, plan, on_stage=at_stage)
        free.update_scene(data, camera=cam)
        cv2.imwrite(str(cfg.out / "free_camera_grasp.png"),
                    cv2.cvtColor(free.render(), cv2.COLOR_RGB2BGR))
        g_speed = (arm.sim_time - sim0) / (arm.wall_time - wall0)
        print(f"grasp of obj0: {result.describe()}; the object rose "
              f"{held_at.get('rise', 0.0) * 1000:.0f} mm by the end of the 2 s hold; "
              f"{g_speed:.1f} sim s / wall s with {cfg.objects} objects")
    wall = time.perf_counter() - t0
    print(f"simulated {arm.sim_time:.2f} s in {wall:.2f} s wall: {arm.sim_time / wall:.1f}x "
          f"real time overall ({arm.sim_speed:.1f}x while stepping)")
    wrist.close()
    free.close()


if __name__ == "__main__":
    main()

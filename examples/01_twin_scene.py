"""01: a tabletop scene on the MuJoCo twin, seen by the wrist camera at the detection pose.

Builds a seeded scene of library objects, drives the arm (real physics) to the detection pose
0.45 m above the table and saves the wrist camera's colour and depth images.

    python examples/01_twin_scene.py --seed 3 --num-objects 6 --out out/01
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import cv2  # noqa: E402
import numpy as np  # noqa: E402
import tyro  # noqa: E402

from grasping.perception.scene_capture import capture_at_detection_pose  # noqa: E402


@dataclass(frozen=True)
class Config:
    seed: int = 0
    num_objects: int = 5
    out: Path = Path("out/01_twin_scene")


def main(cfg: Config) -> None:
    cap = capture_at_detection_pose(cfg.seed, cfg.num_objects)
    try:
        cfg.out.mkdir(parents=True, exist_ok=True)
        frame = cap.frame
        cv2.imwrite(str(cfg.out / "wrist_rgb.png"), cv2.cvtColor(frame.rgb, cv2.COLOR_RGB2BGR))
        depth_mm = np.clip(frame.depth * 1000.0, 0, 65535).astype(np.uint16)
        cv2.imwrite(str(cfg.out / "wrist_depth_mm.png"), depth_mm)
        scene = cap.scene
        print("objects:", ", ".join(scene.object_types))  # type: ignore[attr-defined]
        print(f"camera at {np.round(frame.T_world_camera[:3, 3], 3)} m; "
              f"{frame.valid.mean():.0%} of pixels have depth; images in {cfg.out}")
    finally:
        cap.close()


if __name__ == "__main__":
    main(tyro.cli(Config))

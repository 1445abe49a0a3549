"""02: segment, propose 4-DoF initial grasps, and execute one on the twin by contact physics.

No grasp labels anywhere: geometric RGB-D segmentation, the paper's five key points and the
minimum-area rectangle give (x, y, z, yaw). The grasp that is executed is scored with the
simulator's ground truth (how far the object rose), which the pipeline never sees.

    python examples/02_detect_and_grasp.py --seed 1
"""

from __future__ import annotations

import os
from dataclasses import dataclass

os.environ.setdefault("MUJOCO_GL", "egl")

import tyro  # noqa: E402

from grasping.perception import detect  # noqa: E402
from grasping.perception.scene_capture import (  # noqa: E402
    capture_at_detection_pose,
    execute_topdown,
)


@dataclass(frozen=True)
class Config:
    seed: int = 1
    num_objects: int = 4


def main(cfg: Config) -> None:
    cap = capture_at_detection_pose(cfg.seed, cfg.num_objects, graspable_only=True)
    try:
        result = detect(cap.frame)
        print(f"{len(result.detections)} objects detected; timings (ms): "
              + ", ".join(f"{k} {1000 * v:.1f}" for k, v in result.timings.items()))
        grasps = [d.initial_grasp for d in result.detections if d.initial_grasp is not None]
        for d in result.detections:
            g = d.initial_grasp
            what = (f"grasp at {g.position.round(3)} yaw {g.yaw:+.2f} width "
                    f"{1000 * g.width:.0f} mm" if g else f"no grasp: {d.rejection}")
            print(f"  object {d.object_id}: {what}")
        if not grasps:
            print("nothing to grasp:", result.reason)
            return
        best = max(grasps, key=lambda g: g.score)
        rise = execute_topdown(cap, best)
        print(f"executed the best grasp: the object rose {100 * rise:.1f} cm "
              f"({'success' if rise > 0.10 else 'failure'})")
    finally:
        cap.close()


if __name__ == "__main__":
    main(tyro.cli(Config))

"""Accuracy of the cell calibration on the twin: ``teleograsp-calibrate``'s workflow against
cells whose wrist-camera mount and table height are off by known, seeded amounts.

For every trial it prints the recovered mount's translation and rotation error, the table height
error and the user camera's position error, then the median and the worst.

    python scripts/bench_calibration.py --trials 3
    python scripts/bench_calibration.py --trials 10 --poses 8
"""

from __future__ import annotations

import os
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np
import tyro

from robots.xarm6 import constants as C
from scenes.calibration_board import R_MJCAM_CV, USER_CAMERA_POS
from scenes.stage import look_at_quat
from teleograsp.cli.calibrate import CalibrateConfig, mount_error_T, run
from teleograsp.core.transforms import make_T, quat_wxyz_to_R, rotation_angle


@dataclass(frozen=True)
class Args:
    trials: int = 3
    """Perturbed cells to calibrate."""
    poses: int = 12
    """Capture poses per calibration."""
    seed: int = 0
    """Seeds the perturbations (up to 6 mm, 2 deg per axis; table within +-15 mm)."""


def main() -> None:
    args = tyro.cli(Args)
    rng = np.random.default_rng(args.seed)
    rows = []
    for i in range(args.trials):
        err = np.concatenate([rng.uniform(-0.006, 0.006, 3), rng.uniform(-2.0, 2.0, 3)])
        table_z = float(rng.uniform(-0.015, 0.0))
        with tempfile.TemporaryDirectory() as tmp:
            cfg = CalibrateConfig(out=Path(tmp) / "cell.json", poses=args.poses,
                                  twin_table_z=table_z, seed=i,
                                  twin_mount_error=tuple(float(x) for x in err))  # type: ignore[arg-type]
            t0 = time.perf_counter()
            cal = run(cfg)
            wall = time.perf_counter() - t0
        T_true = C.T_LINK6_CAMERA @ mount_error_T(err)
        dt = np.linalg.norm(cal.T_link6_camera[:3, 3] - T_true[:3, 3]) * 1000
        dr = np.rad2deg(rotation_angle(cal.T_link6_camera[:3, :3], T_true[:3, :3]))
        dz = abs(cal.table_z - table_z) * 1000
        eye = np.asarray(USER_CAMERA_POS)
        target = np.array([*C.DETECTION_CAMERA_XY, table_z])
        T_user = make_T(quat_wxyz_to_R(look_at_quat(eye, target)) @ R_MJCAM_CV, eye)
        du = (np.linalg.norm(cal.user_camera.T_world_camera[:3, 3] - T_user[:3, 3]) * 1000
              if cal.user_camera is not None else float("nan"))
        rows.append((dt, dr, dz, du, wall))
        print(f"trial {i}: mount {dt:.2f} mm / {dr:.3f} deg, table {dz:.2f} mm, user camera "
              f"{du:.2f} mm, {wall:.1f} s", flush=True)
    a = np.array(rows)
    for name, f in (("median", np.median), ("worst", np.max)):
        v = f(a, axis=0)
        print(f"{name}: mount {v[0]:.2f} mm / {v[1]:.3f} deg, table {v[2]:.2f} mm, user camera "
              f"{v[3]:.2f} mm ({args.trials} trials, {args.poses} poses)")


if __name__ == "__main__":
    main()

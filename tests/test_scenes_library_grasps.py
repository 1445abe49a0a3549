"""Scripted top-down grasps of library objects on the twin, by contact physics (issue 2).

The grasp is chosen from each object's true geometry (the benchmark's scripted
``oracle-topdown``, the way a person's eyes would choose it) and executed by
``teleograsp.bench.execute.execute_and_score`` (the product's pick): pre-grasp, descend, close,
lift, hold 2 s.
Success is scored from ground truth: the object's lowest point at least 10 cm above the table
after the 2 s hold, with the fingers still on it. Release is tested on primitives in
``tests/test_robot_twin.py``.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import pytest  # noqa: E402

from scenes.tabletop import TabletopConfig  # noqa: E402
from teleograsp.bench.execute import execute_and_score  # noqa: E402
from teleograsp.bench.oracle import best_topdown  # noqa: E402
from teleograsp.bench.scoring import surface_world  # noqa: E402
from teleograsp.bench.world import HARD_AREA, World, library_for  # noqa: E402

# At least 10 objects that fit the gripper, from every category, small screws included.
OBJECTS = ("screw_m3_15mm", "screw_m4_25mm", "hex_nut_m10", "screwdriver_small", "battery_aa",
           "lego_brick_2x4", "dice_15mm", "rubber_duck", "apple", "banana", "plush_ball",
           "sponge")


@pytest.mark.parametrize("index, name", list(enumerate(OBJECTS)))
def test_scripted_topdown_grasp_lifts_and_holds_library_object(index: int, name: str) -> None:
    world = World.build(TabletopConfig(objects=(name,), seed=11 + index, x_range=HARD_AREA[0],
                                       y_range=HARD_AREA[1]), library_for(None), noise=False,
                        width=160)
    try:
        choice = best_topdown(surface_world(world, 0))
        assert choice is not None, f"{name}: no top-down grasp fits the 85 mm stroke"
        out = execute_and_score(world, choice.grasp("oracle-topdown", 0), 0)
        assert out.success, f"{name}: {out.failure} (lift {out.lift_height:.3f} m)"
        assert out.lift_height >= 0.10
        assert world.scene.warnings() == {}, f"{name}: MuJoCo warnings {world.scene.warnings()}"
    finally:
        world.close()

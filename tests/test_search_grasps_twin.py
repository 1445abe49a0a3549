"""The label-free candidate search's grasps executed on the twin, by contact physics (issue 14):
what the product proposes from one picture (``ours``), executed with the product's pick."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from grasping.planning.clearance import table_margin  # noqa: E402
from grasping.search import detect_searcher  # noqa: E402
from robots.xarm6 import constants as C  # noqa: E402
from scenes.tabletop import TabletopConfig  # noqa: E402
from teleograsp.bench.execute import execute_and_score  # noqa: E402
from teleograsp.bench.world import SCENE_AREA, World, library_for  # noqa: E402

pytestmark = pytest.mark.slow


@pytest.mark.parametrize("x, y", [(0.40, 0.0), (0.33, -0.10)])
def test_a_donut_wider_than_the_stroke_is_held_by_a_chord_across_its_tube(x: float,
                                                                           y: float) -> None:
    # 87 mm across, 30 mm high: no grasp across it fits the 85 mm stroke; a chord through the
    # ring does, with the pads below its rounded crown (10 mm under the top they slid off).
    cfg = TabletopConfig(objects=("donut",), seed=3, x_range=(x, x + 0.001),
                         y_range=(y, y + 0.001), random_rest=False)
    w = World.build(cfg, library_for(None))
    try:
        frame, _ = w.capture()
        res = detect_searcher()(frame, w.arm.get_state().q)
        g = res.ranked()[0]
        top = float(g.info["object_height"])
        assert g.info["candidate"] == "chord", g.info
        assert top - g.position[2] >= 0.015 - 1e-6 and np.isclose(g.approach[2], -1.0)
        out = execute_and_score(w, g, 0)
        assert out.success, out
    finally:
        w.close()


@pytest.mark.parametrize("seed, replaced", [(5000, False), (5009, True)])
def test_a_box_lying_flat_wider_than_the_stroke_is_held_by_an_edge_pinch(seed: int,
                                                                         replaced: bool) -> None:
    # A sugar box lying flat: 90 x 175 mm on top, 40 mm high. No top-down grasp fits the
    # stroke; a 45 deg pinch of its long edge does, raised so that the lower finger, opened
    # as the pick opens it, clears the table as the planner requires (before, the planner
    # refused it: 0.3 mm from the table). At seed 5009 the best pinch's pre-grasp lies by the
    # arm's base (no joint solution): the search offers the next reachable one instead.
    cfg = TabletopConfig(objects=("sugar_box",), seed=seed, x_range=SCENE_AREA[0],
                         y_range=SCENE_AREA[1])
    w = World.build(cfg, library_for(None))
    try:
        frame, _ = w.capture()
        res = detect_searcher()(frame, w.arm.get_state().q)
        g = res.ranked()[0]
        assert abs(float(g.info["object_height"]) - 0.04) < 0.004, g.info  # lying flat
        assert g.info["candidate"] == "pinch" and g.approach[2] > -0.9, g.info
        assert ("replaces_unreachable" in g.info) is replaced, g.info
        assert table_margin(g.T_world_tcp, min(C.GRIPPER_STROKE, g.width + 0.02)) >= 0.002
        out = execute_and_score(w, g, 0)
        assert out.success, out
    finally:
        w.close()

"""Scoring of an attempt and the grasps that hold by contact: a picked object parked in the
drop-off must not make a later miss read as "slipped"; a ball is gripped at its equator and
held through the 2 s hold (no creep along the pads)."""

from __future__ import annotations

import os

import numpy as np

from teleograsp.bench.execute import execute_and_score
from teleograsp.bench.oracle import PAD_CENTRE_ABOVE_TCP, centre_grasp
from teleograsp.bench.scoring import (
    LIFT_SUCCESS,
    gripper_geoms,
    lowest_points,
    surface_world,
    touching,
)
from teleograsp.bench.world import library_for
from teleograsp.core.grasp import Grasp
from teleograsp.core.transforms import make_T, topdown_R

os.environ.setdefault("MUJOCO_GL", "egl")


def _world(objects: tuple[str, ...], seed: int):
    from scenes.tabletop import TabletopConfig
    from teleograsp.bench.world import HARD_AREA, SCENE_AREA, World

    area = HARD_AREA if len(objects) == 1 else SCENE_AREA
    cfg = TabletopConfig(objects=objects, seed=seed, x_range=area[0], y_range=area[1])
    return World.build(cfg, library_for(None), noise=False, width=320)


def test_oracle_grasps_a_ball_across_its_equator() -> None:
    rng = np.random.default_rng(3)
    d = rng.normal(size=(5000, 3))
    ball = 0.038 * d / np.linalg.norm(d, axis=1, keepdims=True) + [0.42, 0.05, 0.038]
    g = centre_grasp(ball)
    assert g is not None
    assert np.linalg.norm(g.position[:2] - [0.42, 0.05]) < 0.006  # no chord off the centre
    # The pads (40 mm, centred PAD_CENTRE_ABOVE_TCP above the TCP) cover the equator.
    pad_lo = g.position[2] + PAD_CENTRE_ABOVE_TCP - 0.02
    assert pad_lo + 0.002 < 0.038 < pad_lo + 0.04 - 0.002


def test_plush_ball_is_held_through_the_hold() -> None:
    w = _world(("plush_ball",), 2)
    try:
        gg = centre_grasp(surface_world(w, 0))
        assert gg is not None
        out = execute_and_score(w, gg.grasp("oracle-topdown", 0), 0)
        assert out.success and out.failure == "none", out
        assert out.lift_height >= LIFT_SUCCESS
    finally:
        w.close()


def test_parked_object_does_not_turn_a_miss_into_a_slip() -> None:
    w = _world(("steel_cube_15mm", "dice_15mm"), 5)
    try:
        gg = centre_grasp(surface_world(w, 0))
        assert gg is not None
        first = execute_and_score(w, gg.grasp("oracle-topdown", 0), 0)
        assert first.success, first
        assert lowest_points(w.scene)[0] >= LIFT_SUCCESS  # parked off the table
        # A grasp on empty table far from the second object: a miss, whatever is parked.
        p = w.scene.object_positions()[1]
        xy = [0.30 if p[0] > 0.40 else 0.50, -0.10 if p[1] > 0.0 else 0.10]
        miss = Grasp(make_T(topdown_R(0.0), [xy[0], xy[1], 0.01]), 0.03, 1.0, 1, "test", {})
        out = execute_and_score(w, miss, 1)
        assert not out.success and out.failure == "missed", out
    finally:
        w.close()


def test_ball_pinched_above_its_equator_does_not_creep() -> None:
    """Pads 12 mm above a ball's equator: each squeeze pushes it down (normals tilted ~25 deg,
    tan 25 deg < mu = 1.2), so it must hold without creeping down the pads (noslip)."""
    w = _world(("plush_ball",), 2)
    try:
        sc = w.scene
        c = sc.object_aabbs()[0].mean(axis=0)
        tcp = sc.model.site("tcp").id
        rel: list[float] = []

        def record(m, d) -> None:  # noqa: ANN001 - MuJoCo model, data
            if 0 in touching(sc, grip):
                rel.append(float(sc.object_positions()[0][2] - d.site_xpos[tcp][2]))

        grip = gripper_geoms(sc.model)
        w.arm.step_callback = record
        g = Grasp(make_T(topdown_R(0.0), [c[0], c[1], c[2] + 0.012]), 0.085, 1.0, 0, "test", {})
        out = execute_and_score(w, g, 0)
        w.arm.step_callback = None
        assert out.success, out
        settled = rel[len(rel) // 4:]  # after the close has settled
        creep = max(settled) - min(settled)
        assert creep < 0.002, f"crept {1000 * creep:.1f} mm down the pads"
    finally:
        w.close()

"""Executing and scoring one grasp on the twin (real contact physics), and the oracle's grasp
choice from true geometry."""

from __future__ import annotations

import os

import numpy as np
import pytest

from teleograsp.bench.execute import execute_and_score
from teleograsp.bench.oracle import best_topdown, centre_grasp, rim_grasp
from teleograsp.bench.scoring import on_table, surface_world
from teleograsp.bench.world import library_for
from teleograsp.core.grasp import Grasp
from teleograsp.core.transforms import make_T, topdown_R

os.environ.setdefault("MUJOCO_GL", "egl")


@pytest.fixture(scope="module")
def cube_world():
    from scenes.tabletop import TabletopConfig
    from teleograsp.bench.world import HARD_AREA, World

    cfg = TabletopConfig(objects=("steel_cube_15mm",), seed=4, x_range=HARD_AREA[0],
                         y_range=HARD_AREA[1])
    world = World.build(cfg, library_for(None), noise=False, width=320)
    yield world
    world.close()


def test_centre_grasp_closes_across_the_short_side() -> None:
    rng = np.random.default_rng(0)
    # a 2 x 6 x 3 cm box, long side along world y: the fingers must close along x
    box = rng.uniform([-0.01, -0.03, 0.0], [0.01, 0.03, 0.03], (4000, 3)) + [0.4, 0.0, 0.0]
    g = centre_grasp(box)
    assert g is not None
    assert abs(np.cos(g.yaw)) > 0.98  # closing axis along x
    assert g.width == pytest.approx(0.02, abs=0.003)
    assert np.allclose(g.position[:2], [0.4, 0.0], atol=0.01)
    # a 20 cm disc does not fit: the rim grasp takes over, on the side facing the base
    disc = rng.uniform(-0.1, 0.1, (6000, 3))
    disc = disc[np.hypot(disc[:, 0], disc[:, 1]) < 0.1]
    disc[:, 2] = np.abs(disc[:, 2]) * 0.1
    disc += [0.45, 0.0, 0.0]
    assert centre_grasp(disc) is None
    r = rim_grasp(disc)
    assert r is not None and r.kind == "rim" and r.position[0] < 0.38
    b = best_topdown(disc)
    assert b is not None and b.kind == "rim" and np.allclose(b.position, r.position)


def test_oracle_grasp_lifts_the_cube_by_contact(cube_world) -> None:
    w = cube_world
    gg = best_topdown(surface_world(w, 0))
    assert gg is not None
    out = execute_and_score(w, gg.grasp("oracle-topdown", 0), 0)
    assert out.success and out.failure == "none", out
    assert out.picked == 0 and out.lift_height >= 0.10
    assert 0.005 < out.width_closed < 0.02  # the fingers stopped on the 15 mm cube
    assert out.sim_time > 2.0 and out.planning > 0
    assert not on_table(w, 0)  # a picked object leaves the workspace


def test_grasp_beside_the_object_misses_and_far_grasp_is_unreachable() -> None:
    from scenes.tabletop import TabletopConfig
    from teleograsp.bench.world import HARD_AREA, World

    cfg = TabletopConfig(objects=("jenga_block",), seed=5, x_range=HARD_AREA[0],
                         y_range=HARD_AREA[1])
    w = World.build(cfg, library_for(None), noise=False, width=320)
    try:
        p = w.scene.object_positions()[0]
        beside = Grasp(make_T(topdown_R(0.0), [p[0], p[1] + 0.12, 0.01]), 0.05)
        out = execute_and_score(w, beside, 0)
        assert out.failure == "missed" and not out.success
        far = Grasp(make_T(topdown_R(0.0), [1.4, 0.0, 0.02]), 0.05)
        out = execute_and_score(w, far, 0)
        assert out.failure == "unreachable" and out.sim_time == 0.0 and "error" in out.info
    finally:
        w.close()

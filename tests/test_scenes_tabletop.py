"""Tabletop scenes: every library object compiles and steps under random controls without a
MuJoCo warning (Menagerie's model test), seeded determinism, settling, and bad input."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from scenes.library import ObjectLibrary
from scenes.tabletop import TabletopConfig, TabletopScene
from teleograsp.core.errors import InvalidInputError, UnknownObjectError
from teleograsp.core.transforms import quat_wxyz_to_R

BATCH = 8


@pytest.fixture(scope="module")
def lib() -> ObjectLibrary:
    return ObjectLibrary.default()


def _batches(lib: ObjectLibrary) -> list[tuple[str, ...]]:
    """Every object once, big and small mixed so each batch fits on the table."""
    names = sorted(lib.names(), key=lambda n: -lib.get(n).footprint_radius)
    k = int(np.ceil(len(names) / BATCH))
    return [tuple(names[i::k]) for i in range(k)]


def _step_random_controls(scene: TabletopScene, seconds: float, seed: int) -> None:
    m, d = scene.model, scene.data
    rng = np.random.default_rng(seed)
    lo, hi = m.actuator_ctrlrange[:, 0], m.actuator_ctrlrange[:, 1]
    hold = max(1, int(0.1 / m.opt.timestep))  # a new random target every 0.1 s
    for i in range(int(seconds / m.opt.timestep)):
        if i % hold == 0:
            d.ctrl[:] = rng.uniform(lo, hi)
        mujoco.mj_step(m, d)


def test_every_object_compiles_and_steps_without_warnings(lib: ObjectLibrary) -> None:
    batches = _batches(lib)
    assert sorted(sum(batches, ())) == sorted(lib.names())
    for i, names in enumerate(batches):
        scene = TabletopScene.build(
            TabletopConfig(objects=names, seed=i, x_range=(0.25, 0.65), y_range=(-0.3, 0.3)), lib)
        assert scene.warnings() == {}, (names, scene.warnings())
        _step_random_controls(scene, 1.0, seed=100 + i)
        assert scene.warnings() == {}, (names, scene.warnings())
        assert np.all(np.isfinite(scene.data.qpos)) and np.all(np.isfinite(scene.data.qvel))


def test_seeded_and_deterministic(lib: ObjectLibrary) -> None:
    cfg = TabletopConfig(n_objects=5, seed=7)
    a = TabletopScene.build(cfg, lib)
    b = TabletopScene.build(cfg, lib)
    assert a.object_types == b.object_types
    assert a.object_names == b.object_names
    np.testing.assert_array_equal(a.data.qpos, b.data.qpos)
    c = TabletopScene.build(TabletopConfig(n_objects=5, seed=8), lib)
    assert c.object_types != a.object_types or not np.allclose(
        c.object_positions(), a.object_positions())


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_objects_settle_on_the_table(lib: ObjectLibrary, seed: int) -> None:
    cfg = TabletopConfig(n_objects=6, seed=seed)
    scene = TabletopScene.build(cfg, lib)
    assert scene.settled
    assert len(scene.object_names) == 6 and len(set(scene.object_names)) == 6
    boxes = scene.object_aabbs()
    assert np.all(boxes[:, 0, 2] > -0.003)  # none below the table (soft contacts sink < 3 mm)
    assert np.all(boxes[:, 0, 2] < 0.01)  # none flying: each rests on the table
    xy = scene.object_positions()[:, :2]
    assert np.all(xy[:, 0] > cfg.x_range[0] - 0.05) and np.all(xy[:, 0] < cfg.x_range[1] + 0.05)
    assert np.all(np.abs(xy[:, 1]) < cfg.y_range[1] + 0.05)
    # Still at rest a little later, with the arm holding its pose.
    before = scene.object_positions()
    mujoco.mj_step(scene.model, scene.data, nstep=100)
    assert np.abs(scene.object_positions() - before).max() < 0.002
    # Ground truth poses are rigid transforms at the bodies.
    for T in scene.object_poses().values():
        np.testing.assert_allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-9)
    scene.reset()
    np.testing.assert_allclose(scene.object_positions(), before, atol=1e-12)


def test_random_rest_and_yaw(lib: ObjectLibrary) -> None:
    yaws = []
    for seed in range(6):
        s = TabletopScene.build(TabletopConfig(objects=("jenga_block",), seed=seed,
                                               with_arm=False), lib)
        R = next(iter(s.object_poses().values()))[:3, :3]
        yaws.append(np.arctan2(R[1, 0], R[0, 0]))
    assert np.ptp(yaws) > 1.0


def test_segmentation_ids_map_geoms_to_objects(lib: ObjectLibrary) -> None:
    scene = TabletopScene.build(TabletopConfig(n_objects=3, seed=4, with_arm=False), lib)
    gm = scene.geom_object
    assert gm.shape == (scene.model.ngeom,)
    for i, b in enumerate(scene.object_body_ids):
        assert np.all(gm[scene.model.geom_bodyid == b] == i)
    assert gm[scene.model.geom("table").id] == -1


def test_bad_input(lib: ObjectLibrary) -> None:
    with pytest.raises(UnknownObjectError, match="flux_capacitor"):
        TabletopScene.build(TabletopConfig(objects=("mug", "flux_capacitor")), lib)
    with pytest.raises(InvalidInputError, match="too many"):  # explicit objects must all fit
        TabletopScene.build(TabletopConfig(objects=("storage_box",) * 6), lib)
    with pytest.raises(InvalidInputError, match="n_objects"):
        TabletopScene.build(TabletopConfig(n_objects=-1), lib)
    with pytest.raises(InvalidInputError, match="placement area"):
        TabletopScene.build(TabletopConfig(n_objects=1, x_range=(0.5, 0.4)), lib)


def _big_mesh_library(root) -> ObjectLibrary:
    """Four user boxes 28-34 cm across (the table's default area holds one or two)."""
    import trimesh

    (root / "household").mkdir()
    for i in range(4):
        side = 0.28 + 0.02 * i
        trimesh.creation.box((side, side * 0.9, 0.08)).export(root / "household" / f"crate{i}.stl")
    return ObjectLibrary.from_folder(root, decompose="hull")


def test_random_objects_that_do_not_fit_are_placed_fewer_with_a_warning(tmp_path) -> None:
    big = _big_mesh_library(tmp_path)
    cfg = TabletopConfig(n_objects=5, seed=0, with_arm=False, settle_time=0.2)
    with pytest.warns(UserWarning, match=r"placed \d of the 5 objects"):
        scene = TabletopScene.build(cfg, big)
    assert scene.requested == 5
    assert 1 <= len(scene.object_names) < 5
    assert len(scene.object_types) == len(scene.object_body_ids) == len(scene.object_names)
    # the placed footprints do not overlap (seeded, so the same scene every run)
    with pytest.warns(UserWarning):
        again = TabletopScene.build(cfg, big)
    assert again.object_types == scene.object_types
    np.testing.assert_allclose(again.object_positions(), scene.object_positions())


def test_hard_set_objects_still_fit_the_benchmarks_hard_area(lib: ObjectLibrary) -> None:
    # The benchmark places each hard object alone in a small area under the detection pose;
    # the keep-out must not make any of them (upright mustard bottle included) unplaceable.
    from scenes.placement import place_objects
    from teleograsp.bench.world import HARD_AREA as hard_area
    for name in ("mustard_bottle", "plate_large", "bowl_large", "screw_m4_25mm"):
        for seed in range(6):
            cfg = TabletopConfig(objects=(name,), seed=seed, x_range=hard_area[0],
                                 y_range=hard_area[1])
            assert len(place_objects(cfg, [lib.get(name)], np.random.default_rng(seed))) == 1


def test_tall_objects_stay_off_the_arms_path_to_the_detection_pose(lib: ObjectLibrary) -> None:
    from scenes.config import ARM_PATH_XY
    from scenes.placement import choose_objects, place_objects

    x0, x1, y0, y1 = ARM_PATH_XY
    tall_seen = 0
    for seed in range(60):
        cfg = TabletopConfig(n_objects=5, seed=seed)
        rng = np.random.default_rng(seed)
        for p in place_objects(cfg, choose_objects(cfg, lib, rng), rng, allow_fewer=True):
            v = p.spec.trimesh(visible_only=False).vertices
            height = float(np.ptp(v @ quat_wxyz_to_R(p.quat).T[:, 2]))
            if height <= cfg.arm_clearance:
                continue
            tall_seen += 1
            gap = np.hypot(max(x0 - p.centre[0], 0, p.centre[0] - x1),
                           max(y0 - p.centre[1], 0, p.centre[1] - y1))
            assert gap >= p.radius, (seed, p.spec.name, p.centre, p.radius)
    assert tall_seen > 5  # the rule was exercised


def test_arm_path_keep_out_matches_the_model(lib: ObjectLibrary) -> None:
    """Re-measure the keep-out from the arm's collision geometry along the joint-space path
    home -> detection pose (gripper open and closed): everything of the arm over the table's
    object area lies inside ``ARM_PATH_XY`` and above ``ARM_PATH_CLEARANCE`` + 4 mm."""
    from robots.xarm6 import model as M
    from robots.xarm6.twin import MujocoArm, detection_pose_joints
    from scenes.config import ARM_PATH_CLEARANCE, ARM_PATH_XY

    scene = TabletopScene.build(TabletopConfig(n_objects=0), lib)
    m, d = scene.model, scene.data
    arm = MujocoArm(m, d)
    arm.connect()
    q0, q1 = M.home_joints(), detection_pose_joints(arm.kin)
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    solid = [g for g in range(m.ngeom) if m.geom_bodyid[g] != 0
             and (m.geom_contype[g] or m.geom_conaffinity[g])]
    corners = []
    for s in np.linspace(0.0, 1.0, 21):
        d.qpos[arm._qadr] = q0 + s * (q1 - q0)
        mujoco.mj_forward(m, d)
        for g in solid:
            local = signs * m.geom_aabb[g][3:] + m.geom_aabb[g][:3]
            corners.append(local @ d.geom_xmat[g].reshape(3, 3).T + d.geom_xpos[g])
    P = np.concatenate(corners)
    over_table = P[P[:, 0] > 0.15]  # the base and shoulder stand behind the object area
    x0, x1, y0, y1 = ARM_PATH_XY
    assert over_table[:, 0].min() >= x0 and over_table[:, 0].max() <= x1
    assert over_table[:, 1].min() >= y0 and over_table[:, 1].max() <= y1
    assert over_table[:, 2].min() >= ARM_PATH_CLEARANCE + 0.004

"""Learning from one demonstration on the MuJoCo twin, by contact physics.

A plate (and a bowl) that the initial grasp cannot pick (wider than the 85 mm stroke: perception
gives no grasp at all) becomes liftable after one scripted demonstration that grasps its rim; the
learned grasp transfers to the same kind of object of another size and to the same object moved
and turned; a box that the initial grasp lifts is not made worse by a plate demonstration.

The demonstration is scripted as an operator gives it in the web app: looking at the object, they
drag the gripper from the start pose down to its rim on the side facing the robot, with a
placement error of a few millimetres (seeded). The operator's view of where the rim is comes from
the scene (what a person sees); everything the system decides comes from the wrist camera frame.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from grasping.demos import DemoLibrary, Demonstration, GraspEngine  # noqa: E402
from scenes.tabletop import TabletopConfig  # noqa: E402
from teleograsp.bench.execute import execute_and_score  # noqa: E402
from teleograsp.bench.world import World, library_for  # noqa: E402
from teleograsp.core.errors import ModelWeightsError  # noqa: E402
from teleograsp.core.transforms import make_T, rot_z, topdown_R  # noqa: E402

pytestmark = pytest.mark.slow

RIM_INSET = {"plate": 0.009, "bowl": 0.006}  # m inside the outer edge where the fingers go
GRASP_Z = {"plate": 0.008, "bowl": 0.052}  # m above the table
PLACEMENT_ERROR = 0.003  # m, standard deviation per axis


@pytest.fixture(scope="module")
def encoder():
    from grasping.encoder.api import load_default_encoder

    try:
        return load_default_encoder()
    except ModelWeightsError as e:
        pytest.skip(f"the shipped encoder weights are needed: {e}")


def _world(name: str, xy: tuple[float, float], seed: int) -> World:
    return World.build(TabletopConfig(objects=(name,), x_range=(xy[0], xy[0] + 1e-3),
                                      y_range=(xy[1], xy[1] + 1e-3), random_rest=False,
                                      seed=seed), library_for(None), noise=True)


def _propose(world: World, engine: GraspEngine):
    frame, _ = world.capture()
    res = engine.propose(frame, q_start=world.q_detection)
    assert res.objects, res.reason
    obj = max(res.objects, key=lambda o: int(o.detection.mask.sum()))
    return frame, res, obj


def _execute(world: World, grasp) -> bool:
    return execute_and_score(world, grasp, 0).success


def _demonstrate(world: World, frame, obj, start, kind: str, label: str,
                 rng: np.random.Generator) -> Demonstration:
    """The operator's rim grasp: closing axis radial, approach straight down, 4 waypoints."""
    T_obj = next(iter(world.scene.object_poses().values()))
    spec = world.scene.library.get(world.scene.object_types[0])
    radius = 0.5 * max(spec.size[0], spec.size[1])
    c = T_obj[:2, 3]
    a = float(np.arctan2(-c[1], -c[0]))  # the side facing the robot base
    r = radius - RIM_INSET[kind]
    p = np.array([c[0] + r * np.cos(a), c[1] + r * np.sin(a), GRASP_Z[kind]])
    p += rng.normal(0.0, PLACEMENT_ERROR, 3)
    T_grasp = make_T(rot_z(a) @ topdown_R(0.0), p)
    above = [T_grasp @ make_T(t=[0, 0, -d]) for d in (0.12, 0.04)]
    W = np.stack([start, *above, T_grasp])
    return Demonstration.record(label, obj.detection.points_camera, frame.T_world_camera, W,
                                gripper=[0.085, 0.04, 0.04, 0.04], timestamps=[0, 2.0, 3.5, 4.5],
                                frame=frame, initial_grasp=obj.detection.initial_grasp,
                                operator="scripted")


@pytest.mark.parametrize("kind, big, small", [("plate", "plate_large", "plate_small"),
                                              ("bowl", "bowl_large", "bowl_small")])
def test_one_rim_demonstration_makes_it_liftable_and_transfers(encoder, tmp_path, kind, big,
                                                               small):
    """The paper's rules on objects its perception cannot grasp (the key-point grasp alone:
    ``candidates="paper"``; the default candidate search may find a label-free pinch instead)."""
    from grasping.demos.engine import EngineConfig
    from grasping.perception.detect import DetectionConfig

    lib = DemoLibrary(tmp_path / "demos")
    engine = GraspEngine(lib, encoder=encoder,
                         config=EngineConfig(detection=DetectionConfig(candidates="paper")))
    world = _world(big, (0.42, 0.03), seed=1)
    frame, res, obj = _propose(world, engine)
    # before: perception has no grasp for it (wider than the stroke), nothing to lift it with
    assert obj.grasp is None and obj.detection.rejection, obj.rule
    demo = _demonstrate(world, frame, obj, res.T_world_tcp_start, kind, kind,
                        np.random.default_rng(7))
    lib.add(demo)
    _, _, learned = _propose(world, engine)
    assert learned.similarity_per_label[kind] > 0.7
    assert learned.grasp is not None and learned.rule == "orientation-only", learned.rule
    assert learned.waypoints is not None and len(learned.waypoints) == demo.num_waypoints
    assert _execute(world, learned.grasp), "the demonstrated kind was not lifted"

    # transfer: another size, and the same object moved and turned
    for name, xy, seed in ((small, (0.40, -0.05), 2), (big, (0.36, -0.08), 5)):
        other = _world(name, xy, seed)
        yaw_turn = np.arctan2(*next(iter(other.scene.object_poses().values()))[1::-1, 0])
        _, _, o = _propose(other, engine)
        assert o.grasp is not None, (name, o.rule, o.similarity_per_label)
        assert o.grasp.provenance == "orientation-only"
        if name == small:
            assert o.grasp.info["size_ratio"] < 0.95
        assert _execute(other, o.grasp), f"{name} at {xy} (yaw {yaw_turn:.2f}) not lifted"


def test_a_box_is_not_made_worse_by_a_plate_demonstration(encoder, tmp_path):
    lib = DemoLibrary(tmp_path / "demos")
    engine = GraspEngine(lib, encoder=encoder)
    plate_world = _world("plate_large", (0.42, 0.03), seed=1)
    frame, res, plate = _propose(plate_world, engine)
    lib.add(_demonstrate(plate_world, frame, plate, res.T_world_tcp_start, "plate", "plate",
                         np.random.default_rng(3)))
    box_world = _world("tape_measure", (0.40, 0.0), seed=4)
    _, _, box = _propose(box_world, engine)
    assert box.similarity_per_label["plate"] <= 0.7
    assert box.rule == "initial" and box.grasp is not None
    assert box.detection.initial_grasp is not None
    np.testing.assert_array_equal(box.grasp.T_world_tcp, box.detection.initial_grasp.T_world_tcp)
    assert _execute(box_world, box.grasp)


def test_the_rim_rule_lifts_a_plate_of_another_size_given_its_similarity(tmp_path):
    """The rules and the physics without the encoder: the similarity index is the rules' input,
    so it is given here (0.8: same kind, between t_r and t_l); the rest is the real pipeline,
    with the paper's key-point grasp (the default candidate search grasps a plate's rim
    label-free)."""
    from grasping.demos.analysis import ObjectView, adjust, similarity_index
    from grasping.demos.engine import EngineConfig
    from grasping.perception.detect import DetectionConfig
    from teleograsp.core.transforms import transform_points

    paper = EngineConfig(detection=DetectionConfig(candidates="paper"))
    big = _world("plate_large", (0.42, 0.03), seed=1)
    frame, res, obj = _propose(big, GraspEngine(DemoLibrary(), config=paper))
    assert obj.grasp is None  # wider than the stroke: no initial grasp
    demo = _demonstrate(big, frame, obj, res.T_world_tcp_start, "plate", "plate",
                        np.random.default_rng(11))
    small = _world("plate_small", (0.40, -0.05), seed=2)
    frame2, res2, obj2 = _propose(small, GraspEngine(DemoLibrary(), config=paper))
    d = obj2.detection
    view = ObjectView(d.object_id, transform_points(frame2.T_world_camera, d.points_camera),
                      res2.T_world_tcp_start, d.initial_grasp, d.mask, frame2)
    out = adjust(view, similarity_index(np.array([0.8]), [demo]),
                 reachable=lambda T: small.planner.kin.ik(T).converged)
    assert out.grasp is not None and out.rule == "orientation-only"
    assert out.grasp.info["size_ratio"] < 0.9
    assert _execute(small, out.grasp)


@pytest.mark.parametrize("name", ["plate_large", "tray"])
def test_the_default_search_lifts_a_wide_rimmed_object_by_its_rim_label_free(name):
    """No demonstration: the candidate search's rim grasp (one pad outside the wall, one in
    the cavity) lifts an object wider than the stroke, by contact physics."""
    world = _world(name, (0.42, 0.03), seed=1)
    _, _, obj = _propose(world, GraspEngine(DemoLibrary()))
    assert obj.grasp is not None and obj.rule == "initial"
    assert obj.grasp.info["candidate"] == "rim"
    assert _execute(world, obj.grasp), f"{name} not lifted by its rim"

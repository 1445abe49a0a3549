"""The grasp engine end to end on a rendered tabletop: detection, one batched encoder call,
cached library embeddings, the rules, waypoints."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import pytest
import torch

from grasping.demos import DemoLibrary, Demonstration, GraspEngine
from grasping.demos.engine import EngineConfig
from grasping.encoder.api import PointCloudEncoder
from grasping.encoder.model import ContrastiveModel, ModelConfig
from scenes.synthetic import make_scene
from teleograsp.core.frame import RGBDFrame
from teleograsp.core.grasp import PROVENANCES
from teleograsp.core.transforms import make_T, rot_z
from tests.demos_fixtures import rim_grasp


class CountingEncoder(PointCloudEncoder):
    """A real (seeded, untrained) encoder that counts its embed calls and batch sizes."""

    def __init__(self) -> None:
        torch.manual_seed(0)
        super().__init__(ContrastiveModel(ModelConfig()), points=256)
        self.calls: list[int] = []

    def embed(self, clouds, invalid="raise", batch_size=256):
        self.calls.append(len(clouds))
        return super().embed(clouds, invalid, batch_size)


@pytest.fixture(scope="module")
def scene_frame():
    scene = make_scene(3, 4, kinds=("box", "disc", "cylinder"))
    f = scene.frame
    # the synthetic camera looks down at the world origin; move the table in front of the arm
    T = make_T(rot_z(0.0), [0.38, 0.0, 0.0]) @ f.T_world_camera
    return RGBDFrame(f.rgb, f.depth, f.intrinsics, T, f.stamp)


def test_empty_library_gives_the_initial_grasps_without_loading_an_encoder(scene_frame):
    engine = GraspEngine(DemoLibrary(), config=EngineConfig(check_reachability=False))
    res = engine.propose(scene_frame)
    assert engine._encoder is None
    assert len(res.objects) == 4 and res.grasps
    for o in res.objects:
        assert o.rule == "initial" and o.grasp is not None
        assert o.detection.initial_grasp is not None
        np.testing.assert_array_equal(o.grasp.T_world_tcp, o.detection.initial_grasp.T_world_tcp)
        assert o.waypoints is not None and len(o.waypoints) == 3
        assert o.grasp.info["rule"] == "initial" and o.grasp.info["similarity"] is None
    assert res.timings["total"] >= res.timings["detection"] > 0


def test_a_demonstrated_object_gets_its_demonstrated_grasp(scene_frame):
    # The paper's key-point grasp (unchecked): the made-up demonstrated grasp replaces it as
    # the paper's rule says (the candidate search's checked grasp would stand against a
    # learned grasp its check rejects: test_demos_analysis).
    from grasping.demos.engine import EngineConfig
    from grasping.perception.detect import DetectionConfig

    enc = CountingEncoder()
    lib = DemoLibrary()
    engine = GraspEngine(lib, encoder=enc,
                         config=EngineConfig(detection=DetectionConfig(candidates="paper")))
    first = engine.propose(scene_frame)
    assert enc.calls == []  # empty library: no encoder work at all
    target = first.objects[1].detection
    pts_world = scene_frame.points_world(target.mask)
    c = pts_world.mean(axis=0)
    r = float(np.percentile(np.linalg.norm(pts_world[:, :2] - c[:2], axis=1), 80))
    T_grasp = rim_grasp([c[0], c[1], 0.0], r, angle=0.5, z=max(0.6 * c[2], 0.012))
    W = np.stack([first.T_world_tcp_start, T_grasp @ make_T(t=[0, 0, -0.1]), T_grasp])
    lib.add(Demonstration.record("thing", target.points_camera, scene_frame.T_world_camera, W,
                                 gripper=np.full(3, 0.05), frame=scene_frame, fine_tune=False))
    res = engine.propose(scene_frame)
    assert enc.calls == [1, 4]  # the library once, then every object in one batch
    engine.propose(scene_frame)
    assert enc.calls == [1, 4, 4]  # library embeddings cached
    obj = res.objects[1]
    assert obj.similarity_per_label["thing"] > 0.9
    assert obj.rule == "demonstrated", obj.candidates
    assert obj.grasp is not None and obj.waypoints is not None
    assert np.linalg.norm(obj.grasp.position - T_grasp[:3, 3]) < 0.002
    assert len(obj.waypoints) == 3
    np.testing.assert_allclose(obj.waypoints[0], res.T_world_tcp_start, atol=1e-9)
    for o in res.objects:
        if o.grasp is not None:
            assert o.grasp.provenance in PROVENANCES
            assert "similarity" in o.grasp.info and o.grasp.info["rule"] == o.rule
    assert res.to_dict()["objects"][1]["rule"] == "demonstrated"
    lib.remove(lib.list()[0].demo_id or "")
    again = engine.propose(scene_frame)
    assert enc.calls[-1] == 4 and all(o.rule == "initial" for o in again.objects)


def test_an_image_encoder_plugs_into_the_engine(scene_frame):
    """Table III's image encoder is an ObjectEncoder: the engine hands it the frame and the
    detections (it crops each box) and each demonstration with its own frame."""
    from teleograsp.bench.ablation import (
        box_of_points,
        crop_from,
        encoder_path,
        load_image_encoder,
    )
    from teleograsp.core.errors import DemoFormatError

    enc = load_image_encoder(encoder_path("rgbd"))
    lib = DemoLibrary()
    engine = GraspEngine(lib, encoder=enc, config=EngineConfig(check_reachability=False))
    first = engine.propose(scene_frame)
    target = first.objects[1].detection
    W = np.stack([first.T_world_tcp_start, first.T_world_tcp_start])
    demo = Demonstration.record("thing", target.points_camera, scene_frame.T_world_camera, W,
                                gripper=np.full(2, 0.05), frame=scene_frame, fine_tune=False)
    lib.add(demo)
    res = engine.propose(scene_frame)
    dets = [o.detection for o in res.objects]
    crops = np.stack([crop_from(scene_frame, d.box, 4) for d in dets])
    lib_crop = crop_from(scene_frame, box_of_points(scene_frame, demo.points_camera), 4)
    want = enc.similarity_matrix(enc.embed(crops), enc.embed(lib_crop[None]))[:, 0]
    got = [o.similarity_per_label["thing"] for o in res.objects]
    np.testing.assert_allclose(got, want, atol=1e-6)
    assert got[1] == max(got)  # the demonstrated object's own crop is the most similar

    lib.add(Demonstration.record("bare", target.points_camera, scene_frame.T_world_camera, W,
                                 gripper=np.full(2, 0.05), fine_tune=False))
    with pytest.raises(DemoFormatError, match="no RGB-D frame"):
        engine.propose(scene_frame)

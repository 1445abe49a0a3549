"""The wire format of the robot server and the grasp service, and their in-process round trip."""

from __future__ import annotations

import json
from contextlib import contextmanager
from typing import Any, Iterator

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

pytest.importorskip("zenoh", reason="needs the 'distributed' extra (eclipse-zenoh)")

from grasping.service import GraspService, GraspServiceConfig, RemoteGraspService
from grasping.service.handlers import load_handler, normalize_result
from robots.arm import ArmState, GripperState
from robots.server import codec
from robots.server.transport import check_endpoint
from teleograsp.core.errors import (
    InvalidInputError,
    ServiceUnavailableError,
    TeleograspError,
    UnreachableError,
    WorkspaceViolationError,
)
from teleograsp.core.frame import CameraIntrinsics, D435I_640x480, RGBDFrame
from teleograsp.core.grasp import Grasp
from teleograsp.core.transforms import make_T, topdown_R
from tests.distributed_helpers import endpoint
from tests.helpers import free_port


def random_frame(seed: int = 0, k: CameraIntrinsics = D435I_640x480) -> RGBDFrame:
    rng = np.random.default_rng(seed)
    rgb = rng.integers(0, 256, (k.height, k.width, 3)).astype(np.uint8)
    depth = rng.uniform(0.2, 1.5, (k.height, k.width)).astype(np.float32)
    depth[:10] = 0.0
    return RGBDFrame(rgb, depth, k, make_T(topdown_R(0.2), [0.4, 0.0, 0.5]), 123.25)


@pytest.mark.parametrize("depth_codec,tol", [("u16", 0.5e-4 + 1e-7), ("f16", 1.5e-3), ("f32", 0)])
@pytest.mark.parametrize("compress", ["none", "zlib"])
def test_frame_round_trip_within_codec_precision(depth_codec, tol, compress):
    f = random_frame()
    g = codec.decode_frame(codec.encode_frame(f, depth_codec, compress))
    np.testing.assert_array_equal(g.rgb, f.rgb)
    assert np.abs(g.depth - f.depth).max() <= tol
    assert (g.depth[:10] == 0).all()
    np.testing.assert_array_equal(g.T_world_camera, f.T_world_camera)
    assert g.intrinsics == f.intrinsics and g.stamp == f.stamp


def test_u16_message_is_about_five_bytes_per_pixel():
    size = len(codec.encode_frame(random_frame(), "u16"))
    assert 640 * 480 * 5 <= size < 640 * 480 * 5 + 2000


@settings(max_examples=30, deadline=None)
@given(st.dictionaries(st.text(min_size=1, max_size=8).filter(lambda s: not s.startswith("_")),
                       st.integers(-1000, 1000), max_size=4),
       st.lists(st.integers(1, 5), min_size=0, max_size=3))
def test_pack_unpack_round_trip(header, shape):
    a = np.arange(int(np.prod(shape)) if shape else 1, dtype=np.float32).reshape(shape or [1])
    h, arrays = codec.unpack(codec.pack(header, {"a": a, "b": a.astype(np.uint16)}))
    assert h == header
    np.testing.assert_array_equal(arrays["a"], a)
    assert arrays["b"].dtype == np.uint16


def test_foreign_or_cut_messages_raise():
    msg = codec.pack({"x": 1}, {"a": np.zeros(100)})
    with pytest.raises(InvalidInputError, match="magic"):
        codec.unpack(b"HTTP/1.1 200 OK")
    with pytest.raises(InvalidInputError, match="truncated"):
        codec.unpack(msg[:-10])
    with pytest.raises(InvalidInputError, match="depth codec"):
        codec.encode_frame(random_frame(), "png")
    with pytest.raises(InvalidInputError, match="Zenoh endpoint"):
        check_endpoint("127.0.0.1:7447")


def test_remote_errors_keep_their_class():
    for err in (WorkspaceViolationError("below the table"), UnreachableError("no IK")):
        h, _ = codec.unpack(codec.error_reply(err))
        with pytest.raises(type(err), match="robot server at X: "):
            codec.raise_if_error(h, "robot server at X")
    h, _ = codec.unpack(codec.error_reply(RuntimeError("boom")))
    with pytest.raises(TeleograspError, match="boom"):
        codec.raise_if_error(h, "somewhere")


def test_state_and_grasp_round_trip():
    s = ArmState(np.arange(6.0), np.ones(6), make_T(topdown_R(0.1), [0.3, 0.1, 0.2]),
                 GripperState(0.03, 12.0, True), 5.0)
    s2 = codec.state_from_dict(codec.state_to_dict(s))
    np.testing.assert_array_equal(s2.q, s.q)
    np.testing.assert_array_equal(s2.T_world_tcp, s.T_world_tcp)
    assert s2.gripper == s.gripper
    g = Grasp(make_T(topdown_R(0.7), [0.4, -0.1, 0.02]), 0.04, 0.8, 2, "initial", {"k": 1})
    g2 = codec.grasp_from_dict(codec.grasp_to_dict(g))
    np.testing.assert_array_equal(g2.T_world_tcp, g.T_world_tcp)
    assert (g2.width, g2.score, g2.object_id, g2.provenance, g2.info) == (0.04, 0.8, 2, "initial",
                                                                         {"k": 1})
    assert g2.waypoints is None
    # a learned grasp keeps its demonstrated approach over the wire (Execute runs it)
    W = np.stack([make_T(topdown_R(0.1 * i), [0.4, -0.1, 0.3 - 0.05 * i]) for i in range(3)])
    g3 = codec.grasp_from_dict(json.loads(json.dumps(codec.grasp_to_dict(g.with_(waypoints=W)))))
    assert g3.waypoints is not None
    np.testing.assert_array_equal(g3.waypoints, W)
    np.testing.assert_array_equal(g3.T_world_tcp, g.T_world_tcp)


def test_handler_results_of_every_shape_are_accepted():
    g = Grasp(np.eye(4), 0.03)

    class Result:
        grasps = [g]

        def to_dict(self):
            return {"reason": None, "grasps": "dropped"}

    assert normalize_result([g]) == ([g], {})
    assert normalize_result({"grasps": [g], "n": 1}) == ([g], {"n": 1})
    assert normalize_result(Result()) == ([g], {"reason": None})
    with pytest.raises(InvalidInputError, match="non-Grasp"):
        normalize_result([1])
    with pytest.raises(InvalidInputError, match="expected a list"):
        normalize_result(3.0)
    with pytest.raises(InvalidInputError, match="cannot load"):
        load_handler("no_such_module:f")


@contextmanager
def served(handler: Any, timeout: float) -> Iterator[tuple[str, GraspService, RemoteGraspService]]:
    """A grasp service of ``handler`` on a free loopback port and a client of it (request
    ``timeout`` s): (endpoint, service, client), both closed on the way out."""
    ep = endpoint(free_port())
    service = GraspService(handler, GraspServiceConfig(listen=ep))
    service.start()
    client = RemoteGraspService(ep, timeout=timeout)
    try:
        yield ep, service, client
    finally:
        client.close()
        service.close()


def centroid_of_valid_pixels(frame: RGBDFrame) -> list[Grasp]:
    p = frame.points_world().mean(axis=0)
    return [Grasp(make_T(topdown_R(0.0), p), 0.05, 1.0, 0, "centroid")]


def test_grasp_service_in_process_round_trip_and_unavailable():
    with served(centroid_of_valid_pixels, timeout=3.0) as (ep, service, client):
        assert client.connect(timeout=5.0)["handler"] == "centroid_of_valid_pixels"
        f = random_frame(1)
        reply = client.request(f)
        np.testing.assert_allclose(reply.grasps[0].position,
                                   centroid_of_valid_pixels(f)[0].position, atol=1e-4)
        assert service.requests_served == 1
        service.close()
        with pytest.raises(ServiceUnavailableError, match=f"grasp service at {ep}"):
            client.request(f)


def test_engine_handler_gets_the_joints_and_ships_detections():
    import os

    os.environ.setdefault("MUJOCO_GL", "egl")
    from grasping.service.handlers import EngineHandler
    from scenes.synthetic import make_scene

    with served(EngineHandler(None), timeout=20.0) as (ep, service, client):
        client.connect(timeout=5.0)
        scene = make_scene(0, 3)
        reply = client.request(scene.frame, q=np.zeros(6))
        assert len(reply.detections) == 3 and len(reply.grasps) == 3
        assert {g.provenance for g in reply.grasps} == {"initial"}  # no demonstrations yet
        for det in reply.detections:
            overlap = [(det.mask & gt).sum() / det.mask.sum() for gt in scene.gt_masks]
            assert max(overlap) > 0.9  # masks arrive intact (scored against ground truth)


def test_slow_service_times_out_with_its_own_message():
    import time

    def slow(frame: RGBDFrame) -> list[Grasp]:
        time.sleep(1.5)
        return []

    with served(slow, timeout=0.5) as (ep, service, client):
        client.connect(timeout=5.0)
        t0 = time.perf_counter()
        with pytest.raises(ServiceUnavailableError, match=r"did not answer .* within 0.5 s"):
            client.request(random_frame(2))
        assert time.perf_counter() - t0 < 1.4


def small_demo(seed: int = 0):
    from grasping.demos import Demonstration
    from teleograsp.core.transforms import make_T, topdown_R

    rng = np.random.default_rng(seed)
    pts = rng.normal(0.0, 0.02, (400, 3)) + [0.0, 0.0, 0.45]
    W = np.stack([make_T(topdown_R(0.3), [0.4, 0.0, z]) for z in (0.2, 0.05, 0.05)])
    return Demonstration.record("cup", pts, make_T(topdown_R(0.0), [0.4, 0.0, 0.45]), W,
                                gripper=np.array([0.085, 0.085, 0.0]),
                                timestamps=np.array([0.0, 1.0, 2.0]))


def test_demonstrations_reach_the_service_checked_like_files(tmp_path):
    from grasping.demos import DemoLibrary
    from grasping.demos.storage import demo_to_message
    from robots.server.transport import grasp_key, open_session, request
    from teleograsp.core.errors import DemoFormatError

    class Keeper:  # a handler with a library, as the engine's
        def __init__(self) -> None:
            self.library = DemoLibrary(tmp_path / "service-demos")

        def __call__(self, frame: RGBDFrame) -> list[Grasp]:
            return []

    handler = Keeper()
    with served(handler, timeout=5.0) as (ep, service, client):
        client.connect(timeout=5.0)
        demo = DemoLibrary(tmp_path / "operator").add(small_demo())
        assert client.add_demo(demo) is True
        assert client.add_demo(demo) is False  # already there: nothing doubled
        assert client.demo_ids() == [demo.demo_id]
        kept = DemoLibrary(tmp_path / "service-demos").get(str(demo.demo_id))  # on disk there
        np.testing.assert_array_equal(kept.points_camera, demo.points_camera)
        # altered on the way: refused, naming the checksum; the library is unchanged
        meta, data = demo_to_message(DemoLibrary(None).add(small_demo(1)))
        bad = bytearray(data)
        bad[len(bad) // 2] ^= 0xFF
        session = open_session(connect=[ep])
        key = grasp_key("default").replace("/request", "/demos/add")
        with pytest.raises(DemoFormatError, match="checksum mismatch"):
            request(session, key, codec.pack({"meta": meta}, {"arrays": np.frombuffer(
                bytes(bad), np.uint8)}), 5.0, "grasp service", ep)
        with pytest.raises(DemoFormatError, match="not a library id"):
            request(session, key, codec.pack({"meta": {**meta, "demo_id": "../x"}}, {
                "arrays": np.frombuffer(data, np.uint8)}), 5.0, "grasp service", ep)
        session.close()
        assert client.demo_ids() == [demo.demo_id]
        assert client.remove_demo(str(demo.demo_id)) and client.demo_ids() == []


def test_a_service_without_a_library_says_so():
    with served(centroid_of_valid_pixels, timeout=3.0) as (ep, service, client):
        client.connect(timeout=5.0)
        with pytest.raises(InvalidInputError, match="keeps no demonstrations"):
            client.demo_ids()


def test_the_operators_library_catches_up_with_a_service_that_was_down(tmp_path):
    from grasping.demos import DemoLibrary
    from webteleop.remote import ServiceDemoStore

    class Keeper:
        def __init__(self) -> None:
            self.library = DemoLibrary(None)

        def __call__(self, frame: RGBDFrame) -> list[Grasp]:
            return []

    ep = endpoint(free_port())
    store = ServiceDemoStore(tmp_path / "operator", RemoteGraspService(ep, timeout=0.5))
    first = store.library.add(small_demo(0))
    assert store.sync() is False and "grasp service" in str(store.last_sync_error)
    assert [d.demo_id for d in store.library.list()] == [first.demo_id]  # nothing lost here
    handler = Keeper()
    service = GraspService(handler, GraspServiceConfig(listen=ep))
    service.start()
    try:
        store.service.connect(timeout=5.0)
        assert store.sync() and handler.library.list()[0].demo_id == first.demo_id
        store.remove(str(first.demo_id))  # deleted by the operator: deleted there too
        assert len(handler.library) == 0
    finally:
        store.service.close()
        service.close()

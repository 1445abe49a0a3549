"""Fuzzing every door of the system (hypothesis, derandomised, no example database).

The property everywhere: no crash, no traceback (only the project's own error for bad input),
nothing lost (good data next to bad data still loads), and the arm does not move unless an
authorised, in-limits command asked. About 12,000 cases in all (see ``CASES``).
"""

from __future__ import annotations

import io
import json
import struct
import zlib
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from grasping.perception.frame_io import load_camera_json
from robots.server import codec
from robots.xarm6 import constants as C
from robots.xarm6.kinematics import check_joint_limits
from robots.xarm6.safety import DEFAULT_WORKSPACE
from teleograsp.core.errors import DemoFormatError, InvalidInputError, TeleograspError
from teleograsp.core.frame import D435I_640x480, RGBDFrame
from webteleop.client import ClientHandle
from webteleop.control import ControlArbiter
from webteleop.xr import protocol

CASES = {"camera_json": 800, "npz": 600, "demo_meta": 300, "demo_arrays": 250,
         "protocol_text": 2600, "protocol_json": 1200, "codec_bytes": 2500,
         "codec_mutated": 800, "handlers": 1000, "control": 500}


def fuzz(name: str):
    return settings(derandomize=True, database=None, max_examples=CASES[name], deadline=None,
                    suppress_health_check=[HealthCheck.too_slow,
                                           HealthCheck.function_scoped_fixture,
                                           HealthCheck.data_too_large])


json_leaf = st.one_of(st.none(), st.booleans(), st.integers(-(10 ** 6), 10 ** 6),
                      st.sampled_from([10 ** 400, -(10 ** 30), 2 ** 63, 0.5, -1.0, 1e308]),
                      st.floats(allow_nan=False, width=32),
                      st.text(st.sampled_from("ab\x1b\udcff\u202e/."), max_size=6))
json_value = st.recursive(json_leaf, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(st.sampled_from("abcxyz"), inner, max_size=3)),
    max_leaves=6)


# --- detect inputs ------------------------------------------------------------------------
GOOD_CAMERA = {"intrinsics": {"width": 640, "height": 480, "fx": 615.0, "fy": 615.0,
                              "cx": 320.0, "cy": 240.0},
               "T_world_camera": np.eye(4).tolist(), "depth_scale": 0.001, "stamp": 0.0}


@fuzz("camera_json")
@given(where=st.sampled_from(["intrinsics", "intrinsics.fx", "intrinsics.width",
                              "T_world_camera", "depth_scale", "stamp", "root"]),
       value=json_value)
def test_camera_json_only_invalid_input(tmp_path_factory, where, value):
    d = json.loads(json.dumps(GOOD_CAMERA))
    if where == "root":
        d = value
    elif "." in where:
        a, b = where.split(".")
        d[a][b] = value
    else:
        d[where] = value
    path = tmp_path_factory.getbasetemp() / "cam.json"
    path.write_text(json.dumps(d))
    try:
        intr, T, scale, stamp = load_camera_json(path)
    except InvalidInputError as e:
        assert "cam.json" in str(e)
        return
    assert T.shape == (4, 4) and scale > 0 and np.isfinite(stamp) and intr.width > 0


small_array = st.one_of(
    st.just(np.zeros((4, 4))), st.just(np.array(7)), st.just(np.array(["a", "b"])),
    st.just(np.zeros((2, 3, 3), np.uint8)), st.just(np.full((2, 2), np.nan)),
    st.just(np.zeros(0)), st.just(np.array([640, 480])), st.just(np.array([-1, 10 ** 9])),
    st.just(np.eye(3)), st.just(np.zeros((3, 2), np.float32)))


@fuzz("npz")
@given(fields=st.dictionaries(st.sampled_from(["rgb", "depth", "K", "size", "T_world_camera",
                                               "stamp", "other"]), small_array, max_size=7),
       cut=st.one_of(st.none(), st.integers(0, 2000)))
def test_frame_npz_only_invalid_input(tmp_path_factory, fields, cut):
    buf = io.BytesIO()
    np.savez(buf, **fields)
    data = buf.getvalue() if cut is None else buf.getvalue()[:cut]
    path = tmp_path_factory.getbasetemp() / "f.npz"
    path.write_bytes(data)
    try:
        frame = RGBDFrame.load_npz(path)
    except InvalidInputError as e:
        assert "f.npz" in str(e)
        return
    assert isinstance(frame, RGBDFrame)


# --- library files --------------------------------------------------------------------------
@pytest.fixture(scope="module")
def demo_library(tmp_path_factory):
    from grasping.demos import DemoLibrary
    from tests.test_demos_library import _demo

    root = tmp_path_factory.mktemp("fuzzlib") / "lib"
    lib = DemoLibrary(root)
    ids = [lib.add(_demo(i)).demo_id for i in range(2)]
    return root, ids


def _restore(folder: Path, meta: bytes, arrays: bytes) -> None:
    (folder / "meta.json").write_bytes(meta)
    (folder / "arrays.npz").write_bytes(arrays)


@fuzz("demo_meta")
@given(key=st.sampled_from(["label", "gripper", "timestamps", "created", "operator",
                            "initial_grasp", "info", "has_frame", "demo_id", "version",
                            "format", "arrays_sha256", "num_waypoints"]),
       value=json_value, drop=st.booleans())
def test_demo_meta_fuzz_is_named_and_skipped(demo_library, key, value, drop):
    from grasping.demos import DemoLibrary
    from grasping.demos.storage import read_demo_folder

    root, ids = demo_library
    folder = root / "demos" / ids[0]
    meta_b, arrays_b = (folder / "meta.json").read_bytes(), (folder / "arrays.npz").read_bytes()
    meta = json.loads(meta_b)
    if drop:
        meta.pop(key, None)
    else:
        meta[key] = value
    try:
        (folder / "meta.json").write_text(json.dumps(meta))
        try:
            read_demo_folder(folder)
        except DemoFormatError as e:
            assert ids[0] in str(e)
        lib = DemoLibrary(root, read_only=True)
        assert ids[1] in lib  # nothing lost: the good one still loads
    finally:
        _restore(folder, meta_b, arrays_b)


@fuzz("demo_arrays")
@given(pos=st.integers(0, 10 ** 6), junk=st.binary(min_size=1, max_size=64),
       truncate=st.booleans())
def test_demo_arrays_fuzz_is_named_and_skipped(demo_library, pos, junk, truncate):
    import hashlib

    from grasping.demos.storage import read_demo_folder

    root, ids = demo_library
    folder = root / "demos" / ids[0]
    meta_b, arrays_b = (folder / "meta.json").read_bytes(), (folder / "arrays.npz").read_bytes()
    p = pos % len(arrays_b)
    data = arrays_b[:p] if truncate else arrays_b[:p] + junk + arrays_b[p + len(junk):]
    meta = json.loads(meta_b)
    meta["arrays_sha256"] = hashlib.sha256(data).hexdigest()  # forged, consistent
    try:
        (folder / "arrays.npz").write_bytes(data)
        (folder / "meta.json").write_text(json.dumps(meta))
        try:
            read_demo_folder(folder)
        except DemoFormatError as e:
            assert ids[0] in str(e)
    finally:
        _restore(folder, meta_b, arrays_b)


# --- the headset protocol -------------------------------------------------------------------
@fuzz("protocol_text")
@given(raw=st.one_of(st.text(max_size=300), st.binary(max_size=100)))
def test_protocol_text_only_invalid_input(raw):
    try:
        msg = protocol.parse(raw)
    except InvalidInputError:
        return
    assert msg.type in protocol.CLIENT_SCHEMA


@fuzz("protocol_json")
@given(kind=st.sampled_from(sorted(protocol.CLIENT_SCHEMA) + ["x"]),
       fields=st.dictionaries(st.sampled_from(["seq", "position", "wxyz", "closed", "mode",
                                               "name", "index", "label", "t", "token",
                                               "protocol", "client", "extra"]),
                              json_value, max_size=4))
def test_protocol_messages_only_invalid_input(kind, fields):
    raw = json.dumps({"type": kind, **fields})
    try:
        msg = protocol.parse(raw)
    except InvalidInputError:
        return
    for name, v in msg.fields.items():  # what passes is what the schema promises
        if name in ("position", "wxyz"):
            assert all(np.isfinite(v))
        if isinstance(v, str):
            v.encode("utf-8")


# --- the Zenoh codec and the robot server's handlers ----------------------------------------
@fuzz("codec_bytes")
@given(data=st.binary(max_size=400))
def test_codec_random_bytes_only_invalid_input(data):
    try:
        codec.unpack(codec.MAGIC + data, max_bytes=1 << 16)
    except InvalidInputError:
        pass


VALID = codec.pack({"q": [0.0] * 6, "speed": 1.0},
                   {"waypoints": np.tile(np.eye(4), (3, 1, 1))}, "zlib")


@fuzz("codec_mutated")
@given(pos=st.integers(0, len(VALID) - 1), byte=st.integers(0, 255),
       head=st.one_of(st.none(), json_value))
def test_codec_mutated_messages_only_invalid_input(pos, byte, head):
    if head is None:
        data = VALID[:pos] + bytes([byte]) + VALID[pos + 1:]
    else:
        h = json.dumps(head).encode()
        data = codec.MAGIC + struct.pack("<I", len(h)) + h + zlib.compress(b"\0" * 64)
    try:
        header, arrays = codec.unpack(data, max_bytes=1 << 16)
    except InvalidInputError:
        return
    assert isinstance(header, dict) and all(isinstance(a, np.ndarray) for a in arrays.values())


class RecordingArm:
    """Validates like the drivers (joint limits, the speed floor and caps, finite widths)
    and records only commands it accepted: those are the only ones that would move."""

    def __init__(self) -> None:
        self.moves: list[tuple[str, Any]] = []
        self.is_connected = True
        self.servo_running = False

    def get_state(self):
        from robots.arm import ArmState, GripperState

        return ArmState(np.zeros(6), np.zeros(6), np.eye(4), GripperState(0.08, 0.0, False),
                        0.0)

    def move_to_joints(self, q, speed=None):
        q = np.asarray(q, dtype=np.float64)
        check_joint_limits(q)
        v = DEFAULT_WORKSPACE.cap_joint_speed(speed)
        self.moves.append(("joints", (q.copy(), v)))

    def move_cartesian(self, waypoints, speed=None):
        v = DEFAULT_WORKSPACE.cap_tcp_speed(speed)
        for i, T in enumerate(waypoints):
            DEFAULT_WORKSPACE.check(T, f"waypoint {i}")
        self.moves.append(("cartesian", (len(waypoints), v)))

    def set_gripper(self, width, force=None):
        from robots.arm import GripperState

        if not np.isfinite(width) or width < 0:
            raise InvalidInputError("width")
        self.moves.append(("gripper", width))
        return GripperState(float(width), 0.0, False)

    def servo_joints(self, q):
        q = np.asarray(q, dtype=np.float64)
        check_joint_limits(q)
        self.moves.append(("servo", (q.copy(), DEFAULT_WORKSPACE.min_joint_speed)))

    def stop(self):
        self.moves.append(("stop", None))


@pytest.fixture(scope="module")
def handler_server():
    from robots.server.server import RobotServer

    arm = RecordingArm()
    return RobotServer(arm), arm  # type: ignore[arg-type]


number = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10 ** 400,
                                                                                10 ** 400),
                   st.text(max_size=3), st.none(), st.booleans())


@fuzz("handlers")
@given(verb=st.sampled_from(["move_to_joints", "move_cartesian", "set_gripper", "get_state",
                             "servo_joints", "stop"]),
       q=st.one_of(st.lists(number, max_size=7), st.lists(st.floats(-3.0, 3.0), min_size=6,
                                                          max_size=6), json_value),
       speed=number, width=number,
       wps=st.one_of(st.none(), st.just(np.zeros((2, 4, 4))), st.just(np.ones((1, 3, 3))),
                     st.just(np.tile(np.eye(4), (2, 1, 1)) + np.array(
                         [[0, 0, 0, 0.4], [0, 0, 0, 0], [0, 0, 0, 0.3], [0, 0, 0, 0]]))))
def test_handlers_move_only_for_valid_in_limit_commands(handler_server, verb, q, speed, width,
                                                        wps):
    server, arm = handler_server
    header = {"q": q, "speed": speed, "width": width, "force": None}
    arrays = {} if wps is None else {"waypoints": wps}
    before = len(arm.moves)
    try:
        reply = getattr(server, f"_{verb}" if verb != "stop" else "_stop_arm")(header, arrays)
    except TeleograspError:  # becomes an error reply, no motion
        assert len(arm.moves) == before
        return
    assert codec.unpack(reply)[0]["ok"]
    for kind, what in arm.moves[before:]:
        if kind in ("joints", "servo"):
            qv, v = what
            assert np.all(qv >= C.JOINT_LOWER - 1e-6) and np.all(qv <= C.JOINT_UPPER + 1e-6)
            assert DEFAULT_WORKSPACE.min_joint_speed <= v <= DEFAULT_WORKSPACE.max_joint_speed
        elif kind == "cartesian":
            assert what[1] >= DEFAULT_WORKSPACE.min_tcp_speed
        elif kind == "gripper":
            assert np.isfinite(what) and what >= 0
    del arm.moves[:-10]


# --- the control rules ----------------------------------------------------------------------
class FakeSession:
    """What ClientHandle needs of a session; records every action that reached it."""

    def __init__(self, token: str | None) -> None:
        self.control = ControlArbiter(token, max_failures=3)
        self.acted: list[tuple[str, str | None, bool]] = []
        self.stops = 0

    def refuse(self, message, source=None, *, private=False):
        pass

    def _say(self, message, level="info", source=None):
        pass

    def _emit(self, kind, source=None, message=""):
        pass

    def client_dropped(self, client_id):
        self.control.unregister(client_id)

    def stop(self, source=None, why=""):
        self.stops += 1

    def __getattr__(self, name):  # initialize, execute, ... : record who got through
        def act(*args):
            holder = self.control.holder
            ok = holder is not None and self.control.is_authenticated(holder) \
                and args[-1] == holder  # the asking client is the authorised holder
            self.acted.append((name, holder, ok))
        return act


@fuzz("control")
@given(token=st.sampled_from([None, "right-token-123"]),
       steps=st.lists(st.tuples(st.integers(0, 3), st.sampled_from(
           ["auth_right", "auth_wrong", "take", "release", "initialize", "execute", "gizmo",
            "stop", "drop"])), max_size=25),
       vouched=st.lists(st.booleans(), min_size=4, max_size=4))
def test_control_rules(token, steps, vouched):
    s = FakeSession(token)
    handles = [ClientHandle(s, f"c{i}", vouched=vouched[i], address=f"10.0.0.{i}")  # type: ignore[arg-type]
               for i in range(4)]
    authed: set[str] = set()
    for who, op in steps:
        h = handles[who]
        holder = s.control.holder
        n_acted = len(s.acted)
        if op == "auth_right" and token is not None:
            if h.authenticate(token):
                authed.add(h.client_id)
        elif op == "auth_wrong":
            ok = h.authenticate("wrong\udcff")  # with no token, a vouched client needs none
            assert not ok or (token is None and vouched[who])
        elif op == "take":
            ok = h.take_control()
            may = (h.client_id in authed) if token is not None else vouched[who]
            assert ok == (may and holder in (None, h.client_id))
        elif op == "release":
            h.release_control()
        elif op in ("initialize", "execute"):
            getattr(h, op)()
            assert (len(s.acted) > n_acted) == (holder == h.client_id)
        elif op == "gizmo":
            h.set_target_pose([0.3, 0.0, 0.3], [1.0, 0.0, 0.0, 0.0])
            assert (len(s.acted) > n_acted) == (holder == h.client_id)
        elif op == "stop":
            stops = s.stops
            h.stop()
            assert s.stops == stops + 1  # anyone may stop
        elif op == "drop":
            h.disconnect()
            authed.discard(h.client_id)
            handles[who] = ClientHandle(s, f"c{who}", vouched=vouched[who],  # type: ignore[arg-type]
                                        address=f"10.0.0.{who}")
        holder = s.control.holder
        assert holder is None or s.control.is_authenticated(holder)
    assert all(ok for _, _, ok in s.acted), s.acted


def test_case_budget():
    assert sum(CASES.values()) >= 10_000
    assert D435I_640x480.width == 640

"""Stop means stop on the robot server: queued motions are flushed, a motion whose caller gave
up never runs later, absurd speeds are refused, a decompression bomb is refused within its
lane's limit without delaying Stop, wildcard command queries and key-less peers are refused."""

from __future__ import annotations

import threading
import time
import zlib
from typing import Sequence

import numpy as np
import pytest

pytest.importorskip("zenoh", reason="needs the 'distributed' extra (eclipse-zenoh)")

from robots.arm import Arm, ArmState, FlagConnection, GripperState  # noqa: E402
from robots.server import codec  # noqa: E402
from robots.server.client import RemoteArm  # noqa: E402
from robots.server.server import RobotServer, RobotServerConfig  # noqa: E402
from robots.server.transport import open_session, robot_key  # noqa: E402
from robots.xarm6.safety import DEFAULT_WORKSPACE  # noqa: E402
from teleograsp.core.errors import (  # noqa: E402
    ArmError,
    InvalidInputError,
    ServiceUnavailableError,
)
from tests.distributed_helpers import endpoint  # noqa: E402
from tests.helpers import free_port, in_thread  # noqa: E402

Q0 = np.zeros(6)


class SlowArm(FlagConnection, Arm):
    """Moves joints at the commanded speed in 5 ms steps (wall clock); records every motion
    that started. ``stop`` halts the running one, as the twin does."""

    def __init__(self) -> None:
        self.q = Q0.copy()
        self.started: list[tuple[float, np.ndarray]] = []
        self.stops = 0
        self._halt = threading.Event()
        self.connect()

    def get_state(self) -> ArmState:
        self._require()
        return ArmState(self.q.copy(), np.zeros(6), np.eye(4), GripperState(0.08, 0.0, False),
                        time.time())

    def move_to_joints(self, q: Sequence[float] | np.ndarray, speed: float | None = None
                       ) -> None:
        v = DEFAULT_WORKSPACE.cap_joint_speed(speed)
        goal = np.asarray(q, dtype=np.float64)
        self._halt.clear()
        self.started.append((time.monotonic(), goal.copy()))
        start = self.q.copy()
        duration = float(np.abs(goal - start).max()) / v
        t0 = time.monotonic()
        while not self._halt.is_set():
            s = min((time.monotonic() - t0) / max(duration, 1e-9), 1.0)
            self.q = start + s * (goal - start)
            if s >= 1.0:
                return
            time.sleep(0.005)

    def move_cartesian(self, waypoints: Sequence[np.ndarray], speed: float | None = None
                       ) -> None:
        DEFAULT_WORKSPACE.cap_tcp_speed(speed)
        raise ArmError("SlowArm has no Cartesian motion")

    def follow_trajectory(self, trajectory) -> None:  # noqa: ANN001 - JointTrajectory
        self._halt.clear()
        self.started.append((time.monotonic(), trajectory.q_end))
        t0 = time.monotonic()
        while not self._halt.is_set():
            t = time.monotonic() - t0
            self.q = trajectory.sample(t)[0]
            if t >= trajectory.duration:
                return
            time.sleep(0.005)

    def set_gripper(self, width: float, force: float | None = None) -> GripperState:
        return GripperState(float(width), 0.0, False)

    def stop(self) -> None:
        self.stops += 1
        self._halt.set()


@pytest.fixture
def served():
    arm = SlowArm()
    ep = endpoint(free_port())
    server = RobotServer(arm, config=RobotServerConfig(listen=ep, state_hz=0.0))
    server.start()
    remote = RemoteArm(ep, timeout=3.0, motion_timeout=30.0)
    remote.connect()
    try:
        yield arm, server, remote, ep
    finally:
        remote.disconnect()
        server.close()


def test_speed_floor_refuses_absurd_speeds(served):
    arm, _, remote, _ = served
    for speed in (1e-300, 0.0, -1.0, float("nan"), 1e-3):
        with pytest.raises(InvalidInputError, match="speed"):
            remote.move_to_joints(Q0 + 0.1, speed=speed)
    assert not arm.started and np.allclose(arm.q, Q0)
    with pytest.raises(InvalidInputError, match="TCP speed"):
        DEFAULT_WORKSPACE.cap_tcp_speed(1e-9)
    with pytest.raises(InvalidInputError):
        DEFAULT_WORKSPACE.cap_joint_speed(10 ** 400)  # type: ignore[arg-type]


def test_stale_and_queued_moves_never_run_after_stop(served):
    arm, _, remote, ep = served
    slow, _ = in_thread(remote.move_to_joints, Q0 + 0.6, speed=0.1)  # 6 s
    t_wait = time.monotonic() + 5.0
    while not arm.started and time.monotonic() < t_wait:
        time.sleep(0.01)
    assert len(arm.started) == 1
    impatient = RemoteArm(ep, timeout=3.0, motion_timeout=0.5)
    impatient.connect()
    with pytest.raises(ServiceUnavailableError):  # its caller gives up while it waits
        impatient.move_to_joints(Q0 - 0.6, speed=1.0)
    queued, queued_out = in_thread(remote.move_to_joints, Q0 + 0.3, speed=1.0)
    time.sleep(0.2)
    t0 = time.monotonic()
    remote.stop()
    stop_s = time.monotonic() - t0
    slow.join(5.0)
    queued.join(5.0)
    assert isinstance(queued_out[0], ArmError) and "cancelled by Stop" in str(queued_out[0])
    time.sleep(1.5)  # nothing left in the lane may start now
    assert len(arm.started) == 1, [q.tolist() for _, q in arm.started]
    q_after = arm.q.copy()
    time.sleep(0.5)
    assert np.allclose(arm.q, q_after) and np.all(arm.q < 0.6)
    assert stop_s < 5.0  # a safety bound (it took 27 s before); the figure: bench_stop.py
    impatient.disconnect()


def test_a_running_move_whose_caller_gave_up_is_stopped(served):
    arm, _, _, ep = served
    impatient = RemoteArm(ep, timeout=3.0, motion_timeout=0.6)
    impatient.connect()
    with pytest.raises(ServiceUnavailableError):
        impatient.move_to_joints(Q0 + 0.6, speed=0.1)  # would take 6 s
    time.sleep(0.3)
    q = arm.q.copy()
    time.sleep(0.3)
    assert arm.stops >= 1 and np.allclose(arm.q, q) and q.max() < 0.2
    impatient.disconnect()


def raw_query(session, key: str, payload: bytes, timeout: float = 5.0) -> list[dict]:
    out = []
    for r in session.get(key, payload=payload, timeout=timeout):
        if r.ok is not None:
            out.append(codec.unpack(r.ok.payload.to_bytes())[0])
    return out


def bomb(expanded: int) -> bytes:
    """A message whose body is ``expanded`` zero bytes zlib-compressed (made in 1 MiB pieces,
    so the test itself never holds the expanded body)."""
    z = zlib.compressobj(9)
    chunk = b"\0" * (1 << 20)
    body = b"".join(z.compress(chunk) for _ in range(expanded >> 20)) + z.flush()
    head = (b'{"_compress":"zlib","_arrays":[{"name":"waypoints","dtype":"<f8","shape":['
            + str(expanded // 128).encode() + b',4,4],"offset":0,"size":'
            + str(expanded // 128 * 128).encode() + b'}]}')
    import struct

    return codec.MAGIC + struct.pack("<I", len(head)) + head + body


def test_decompression_bomb_is_refused_and_stop_stays_fast(served):
    import resource

    arm, server, remote, ep = served
    session = open_session(connect=[ep])
    try:
        payload = bomb(1 << 28)  # ~260 kB on the wire, 256 MiB inflated (32x the limit)
        assert len(payload) < 2 << 20
        import gc

        gc.collect()
        rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        for verb in ("move_cartesian", "get_state", "stop"):
            (reply,) = raw_query(session, robot_key("xarm6", f"cmd/{verb}"), payload)
            assert not reply["ok"] and ("limit" in reply["message"])
        # flood the motion lane with bombs while timing Stop on the control lane
        flood = [in_thread(raw_query, session, robot_key("xarm6", "cmd/move_cartesian"),
                           payload)[0] for _ in range(8)]
        worst = 0.0
        for _ in range(10):
            t0 = time.monotonic()
            remote.stop()
            worst = max(worst, time.monotonic() - t0)
        for t in flood:
            t.join(30)
        rss1 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        assert (rss1 - rss0) < 100_000, (rss0, rss1)  # KiB: far below the 256 MiB it inflates to
        assert worst < 3.0, worst  # a safety bound; the figure: scripts/bench_stop.py
        assert not arm.started
    finally:
        session.close()


def test_codec_limits_name_the_problem():
    ok = codec.pack({"a": 1}, {"x": np.zeros((3, 4), np.float32)}, "zlib")
    assert codec.unpack(ok)[1]["x"].shape == (3, 4)
    with pytest.raises(InvalidInputError, match="exceeds the limit"):
        codec.unpack(ok, max_bytes=10)
    with pytest.raises(InvalidInputError, match="expands beyond"):
        codec.unpack(codec.pack({}, {"x": np.zeros(10_000)}, "zlib"), max_bytes=5_000)
    import struct

    def msg(head: bytes, body: bytes = b"") -> bytes:
        return codec.MAGIC + struct.pack("<I", len(head)) + head + body
    for head, what in ((b"[1]", "JSON object"), (b"[" * 100_000 + b"]" * 100_000, "corrupt"),
                       (b'{"_compress":"lz4"}', "_compress"),
                       (b'{"_arrays":[{"name":"a","dtype":"|O","shape":[1],"offset":0,'
                        b'"size":8}]}', "dtype"),
                       (b'{"_arrays":[{"name":"a","dtype":"<f8","shape":[2],"offset":0,'
                        b'"size":8}]}', "does not fill"),
                       (b'{"_arrays":[{"name":"a","dtype":"<f8","shape":[1],"offset":-1,'
                        b'"size":8}]}', "offset"),
                       (b'{"_arrays":[{"name":"a","dtype":"<f8","shape":[1],"offset":0,'
                        b'"size":8}]}', "truncated"),
                       (b'{"_arrays":7}', "_arrays"), (b"\xff\xfe", "corrupt")):
        with pytest.raises(InvalidInputError, match=what):
            codec.unpack(msg(head))
    with pytest.raises(InvalidInputError, match="frame message"):
        codec.frame_from_message({"kind": "frame"}, {})


def test_wildcard_command_queries_are_refused(served):
    arm, _, _, ep = served
    session = open_session(connect=[ep])
    try:
        replies = raw_query(session, "teleograsp/robot/xarm6/cmd/**",
                            codec.pack({"q": (Q0 + 0.2).tolist(), "width": 0.0}))
        assert len(replies) >= 1 and all(not r["ok"] and "wildcard" in r["message"]
                                         for r in replies)
        assert arm.stops == 0 and not arm.started
    finally:
        session.close()


def test_shared_key_keeps_other_peers_out(tmp_path, monkeypatch):
    from robots.server.transport import load_key, require_key

    key_file = tmp_path / "key"
    key_file.write_text("0123456789abcdef0123456789abcdef\n")
    key_file.chmod(0o600)
    with pytest.raises(InvalidInputError, match="shared key"):
        require_key("tcp/0.0.0.0:7447", None, "robot server")
    require_key("tcp/127.0.0.1:7447", None, "robot server")
    (tmp_path / "short").write_text("abc")
    with pytest.raises(InvalidInputError, match="16 to 1024"):
        load_key(tmp_path / "short")
    with pytest.raises(InvalidInputError, match="cannot read"):
        load_key(tmp_path / "missing")
    arm = SlowArm()
    ep = endpoint(free_port())
    server = RobotServer(arm, config=RobotServerConfig(listen=ep, state_hz=0.0,
                                                       key_file=str(key_file)))
    server.start()
    try:
        outsider = RemoteArm(ep, timeout=1.5, key=None)
        with pytest.raises(ServiceUnavailableError):
            outsider.connect()
        outsider.disconnect()
        monkeypatch.setenv("TELEOGRASP_ZENOH_KEY_FILE", str(key_file))
        insider = RemoteArm(ep, timeout=5.0)
        insider.connect()
        assert np.allclose(insider.get_state().q, Q0)
        insider.disconnect()
        assert not arm.started
    finally:
        server.close()

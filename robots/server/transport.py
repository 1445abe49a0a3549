"""Zenoh sessions and request/reply on top of them (optional extra ``teleograsp[distributed]``).

Why Zenoh: it is the robotics-grade transport with a ROS 2 bridge (``zenoh-bridge-ros2dds``),
peer-to-peer over TCP with no broker, pub/sub for streams (frames, arm state) and queryables
for commands, all in one small wheel. Sessions here are peers with explicit endpoints (no
multicast scouting, no gossip): a server listens on its endpoint, a client connects to it and
keeps retrying in the background, so a restarted service is found again without restarting
anything.

Key expressions::

    teleograsp/robot/<name>/frame/<cam>  publication, RGB-D frames of camera <cam> (wrist, user)
    teleograsp/robot/<name>/state        publication, arm state (JSON in a codec message)
    teleograsp/robot/<name>/cmd/<verb>   queryables: get_state, capture, move_to_joints,
                                         move_cartesian, set_gripper, stop
    teleograsp/grasp/<name>/request      queryable: frame -> grasps
"""

from __future__ import annotations

import json
import logging
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from typing import Any, Callable

from grasping.errors import InvalidInputError, ServiceUnavailableError, TeleograspError
from robots.server import codec

log = logging.getLogger(__name__)


def load_zenoh() -> Any:
    try:
        import zenoh
    except ImportError as e:
        raise TeleograspError("the distributed deployment needs Eclipse Zenoh, which is not "
                              "installed: pip install 'teleograsp[distributed]'") from e
    return zenoh


def robot_key(name: str, leaf: str) -> str:
    return f"teleograsp/robot/{name}/{leaf}"


def grasp_key(name: str) -> str:
    return f"teleograsp/grasp/{name}/request"


def check_endpoint(endpoint: str) -> str:
    """A Zenoh locator such as ``tcp/127.0.0.1:7447``."""
    proto, _, addr = endpoint.partition("/")
    if proto not in ("tcp", "udp", "quic", "tls", "ws", "unixsock-stream") or not addr:
        raise InvalidInputError(f"not a Zenoh endpoint: {endpoint!r} (e.g. tcp/127.0.0.1:7447)")
    return endpoint


def open_session(listen: list[str] | None = None, connect: list[str] | None = None) -> Any:
    """A peer session listening on / connecting to explicit endpoints only."""
    zenoh = load_zenoh()
    cfg = zenoh.Config()
    cfg.insert_json5("mode", '"peer"')
    cfg.insert_json5("scouting/multicast/enabled", "false")
    cfg.insert_json5("scouting/gossip/enabled", "false")
    cfg.insert_json5("listen/endpoints", json.dumps([check_endpoint(e) for e in listen or []]))
    cfg.insert_json5("connect/endpoints", json.dumps([check_endpoint(e) for e in connect or []]))
    cfg.insert_json5("connect/timeout_ms", "-1")  # keep retrying in the background
    cfg.insert_json5("connect/exit_on_failure", "false")
    cfg.insert_json5("connect/retry", json.dumps(
        {"period_init_ms": 100, "period_max_ms": 500, "period_increase_factor": 1.5}))
    try:
        return zenoh.open(cfg)
    except Exception as e:  # zenoh.ZError: e.g. the listen port is taken
        raise ServiceUnavailableError(f"cannot open a Zenoh session (listen {listen}, "
                                      f"connect {connect}): {e}") from e


Handler = Callable[[dict[str, Any], dict[str, Any]], bytes]


class Queryables:
    """Serve ``handler(header, arrays) -> reply bytes`` on key expressions.

    Each key has an executor lane (``lane`` name -> one worker thread), so a blocking motion on
    the ``"motion"`` lane never delays ``stop`` or ``get_state`` on the ``"control"`` lane.
    Exceptions become error replies carrying the project error's class name.
    """

    def __init__(self, session: Any) -> None:
        self._session = session
        self._lanes: dict[str, ThreadPoolExecutor] = {}
        self._queryables: list[Any] = []
        self._lock = threading.Lock()

    def serve(self, key: str, handler: Handler, lane: str = "control") -> None:
        with self._lock:
            if lane not in self._lanes:
                self._lanes[lane] = ThreadPoolExecutor(1, thread_name_prefix=f"zq-{lane}")
            pool = self._lanes[lane]

        def on_query(query: Any) -> None:
            payload = query.payload.to_bytes() if query.payload is not None else b""
            pool.submit(self._answer, query, key, handler, payload)

        self._queryables.append(self._session.declare_queryable(key, on_query))

    @staticmethod
    def _answer(query: Any, key: str, handler: Handler, payload: bytes) -> None:
        try:
            header, arrays = codec.unpack(payload) if payload else ({}, {})
            reply = handler(header, arrays)
        except BaseException as e:  # noqa: BLE001 - every failure goes back to the caller
            if not isinstance(e, TeleograspError):
                log.exception("handler for %s failed", key)
            reply = codec.error_reply(e)
        try:
            query.reply(key, reply)
        except Exception:  # the caller gave up (timeout) or left
            log.warning("could not reply on %s (caller gone?)", key)

    def close(self) -> None:
        for q in self._queryables:
            q.undeclare()
        self._queryables.clear()
        for pool in self._lanes.values():
            pool.shutdown(wait=False, cancel_futures=True)


def request(session: Any, key: str, payload: bytes, timeout: float, service: str,
            endpoint: str) -> tuple[dict[str, Any], dict[str, Any]]:
    """One request/reply; the remote error class is re-raised here.

    Raises:
        ServiceUnavailableError: no reply within ``timeout`` seconds (service down/unreachable).
    """
    t0 = time.monotonic()
    replies = session.get(key, payload=payload, timeout=float(timeout))
    for reply in replies:
        if reply.ok is not None:
            header, arrays = codec.unpack(reply.ok.payload.to_bytes())
            codec.raise_if_error(header, f"{service} at {endpoint}")
            return header, arrays
        err = reply.err
        msg = err.payload.to_string() if err is not None else "error reply"
        if msg.strip().lower() == "timeout":  # Zenoh's own reply when the deadline passes
            break
        raise ServiceUnavailableError(
            f"{service} at {endpoint} answered {key} with an error: {msg}")
    waited = time.monotonic() - t0
    if waited < 0.9 * timeout:  # Zenoh knows no queryable for the key: nobody is serving it
        raise ServiceUnavailableError(
            f"{service} at {endpoint} is not available: nothing serves {key} (is it running and "
            f"reachable? start it with the matching --listen endpoint)")
    raise ServiceUnavailableError(
        f"{service} at {endpoint} did not answer {key} within {timeout:.1f} s (busy, or the "
        f"link is down)")

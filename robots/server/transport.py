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

Who may send commands: a server that listens beyond loopback needs a shared key
(:func:`load_key`: ``--key-file`` or ``$TELEOGRASP_ZENOH_KEY_FILE``), and Zenoh's user/password
authentication lets in only peers holding it. Queries must name one command exactly: a
wildcard such as ``.../cmd/**`` is refused by every queryable it reaches.
"""

from __future__ import annotations

import abc
import json
import logging
import os
import tempfile
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from robots.server import codec
from teleograsp.core.errors import (
    ArmError,
    InvalidInputError,
    ServiceUnavailableError,
    TeleograspError,
    import_extra,
)

log = logging.getLogger(__name__)


def load_zenoh() -> Any:
    return import_extra("zenoh", "the distributed deployment", "Eclipse Zenoh", "distributed")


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


def load_key(path: str | Path | None = None) -> str | None:
    """The shared key from ``path`` (else the file named by ``$TELEOGRASP_ZENOH_KEY_FILE``;
    None if neither is given). One line, at least 16 characters.

    Raises:
        InvalidInputError: the file cannot be read or holds no usable key.
    """
    where = path if path is not None else os.environ.get(KEY_ENV) or None
    if where is None:
        return None
    p = Path(where).expanduser()
    try:
        text = p.read_text(encoding="utf-8").strip()
    except (OSError, UnicodeDecodeError) as e:
        raise InvalidInputError(f"shared key file {p}: cannot read it ({e})") from None
    if len(text) < 16 or len(text) > 1024 or any(c in text for c in ":\r\n\x00"):
        raise InvalidInputError(f"shared key file {p}: the key must be one line of 16 to 1024 "
                                "characters without ':' (e.g. `openssl rand -hex 32 > FILE`)")
    try:
        if p.stat().st_mode & 0o077:
            log.warning("shared key file %s is readable by other users (chmod 600 it)", p)
    except OSError:
        pass
    return text


def is_loopback_endpoint(endpoint: str) -> bool:
    """Whether a locator listens only on this machine (``tcp/127.0.0.1:7447``, ``[::1]``)."""
    _, _, addr = endpoint.partition("/")
    host = addr.rsplit(":", 1)[0].strip("[]")
    return host in ("127.0.0.1", "localhost", "::1") or endpoint.startswith("unixsock-stream/")


def require_key(listen: str, key: str | None, service: str) -> None:
    """Refuse to listen beyond loopback without a shared key.

    Raises:
        InvalidInputError: ``listen`` reaches the network and ``key`` is None.
    """
    if key is None and not is_loopback_endpoint(listen):
        raise InvalidInputError(
            f"the {service} would listen on {listen}, beyond this machine, with no shared key: "
            f"anyone who reaches it could command it. Give --key-file FILE (or set "
            f"{KEY_ENV}) on the server and on every client")


def open_session(listen: list[str] | None = None, connect: list[str] | None = None,
                 key: str | None = None) -> Any:
    """A peer session listening on / connecting to explicit endpoints only.

    With a shared ``key`` (else the one :func:`load_key` finds in the environment) both sides
    authenticate each other with Zenoh's user/password authentication: a peer without the key
    is not let in at all.
    """
    zenoh = load_zenoh()
    key = key if key is not None else load_key()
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
    folder = None
    try:
        if key is not None:
            folder = tempfile.mkdtemp(prefix="teleograsp-zkey-")
            dictionary = Path(folder) / "users"
            fd = os.open(dictionary, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
            with os.fdopen(fd, "w") as f:
                f.write(f"teleograsp:{key}\n")
            cfg.insert_json5("transport/auth/usrpwd/user", '"teleograsp"')
            cfg.insert_json5("transport/auth/usrpwd/password", json.dumps(key))
            cfg.insert_json5("transport/auth/usrpwd/dictionary_file", json.dumps(str(dictionary)))
        return zenoh.open(cfg)
    except Exception as e:  # zenoh.ZError: e.g. the listen port is taken
        raise ServiceUnavailableError(f"cannot open a Zenoh session (listen {listen}, "
                                      f"connect {connect}): {e}") from e
    finally:
        if folder is not None:
            for f in Path(folder).iterdir():
                f.unlink()
            os.rmdir(folder)


Handler = Callable[[dict[str, Any], dict[str, Any]], bytes]

KEY_ENV = "TELEOGRASP_ZENOH_KEY_FILE"
"""Environment variable naming the shared-key file when no key is passed in code."""


@dataclass(frozen=True)
class Lane:
    """How one executor lane takes its commands.

    Attributes:
        max_bytes: the largest request (raw and after decompression) it decodes; checked on
            arrival (raw) and while decoding (decompressed), before any work.
        max_pending: requests waiting at most; beyond that a request is refused at once.
        max_wait_s: how long a request may wait when its caller did not say (``_timeout`` in
            the header: the caller's own deadline is used then).
        cancellable: :meth:`Queryables.cancel` drops its waiting requests (motions).
    """

    max_bytes: int = 64 << 10
    max_pending: int = 64
    max_wait_s: float = 3.0
    cancellable: bool = False


class _LaneRunner:
    def __init__(self, name: str, lane: Lane) -> None:
        self.name, self.lane = name, lane
        self.pool = ThreadPoolExecutor(1, thread_name_prefix=f"zq-{name}")
        self.epoch = 0
        self.pending = 0
        self.lock = threading.Lock()


class Queryables:
    """Serve ``handler(header, arrays) -> reply bytes`` on key expressions.

    Each key has an executor lane (``lane`` name -> one worker thread), so a blocking motion on
    the ``"motion"`` lane never delays ``stop`` or ``get_state`` on the ``"control"`` lane, and
    each lane decodes its own requests under its own size limit (:class:`Lane`): a huge or
    bomb-like message sent to one lane never costs another lane any time. A request is refused
    before any work when it is a wildcard query (it must name exactly one command), too large,
    stale (its caller's ``_timeout`` passed while it waited), cancelled (:meth:`cancel`, on
    Stop) or beyond the lane's queue. Exceptions become error replies carrying the project
    error's class name.
    """

    def __init__(self, session: Any, lanes: dict[str, Lane] | None = None) -> None:
        self._session = session
        self._lane_specs = dict(lanes or {})
        self._lanes: dict[str, _LaneRunner] = {}
        self._queryables: list[Any] = []
        self._lock = threading.Lock()
        self.refused = 0
        self._warn_t = 0.0

    def _runner(self, lane: str) -> _LaneRunner:
        with self._lock:
            if lane not in self._lanes:
                self._lanes[lane] = _LaneRunner(lane, self._lane_specs.get(lane, Lane()))
            return self._lanes[lane]

    def serve(self, key: str, handler: Handler, lane: str = "control",
              overdue: Callable[[], None] | None = None) -> None:
        """Answer queries on exactly ``key`` with ``handler`` on ``lane``. ``overdue`` is
        called (from a timer thread) if the handler is still running when its caller's
        deadline passes (the robot server stops the arm: nobody waits for that motion)."""
        runner = self._runner(lane)

        def on_query(query: Any) -> None:
            t_arrival = time.monotonic()
            asked = str(query.key_expr)
            if asked != key:  # a wildcard (or any other expression) that matched this key
                self._refuse(query, key, InvalidInputError(
                    f"query {asked!r} refused: name one command exactly (no wildcards)"))
                return
            payload = query.payload.to_bytes() if query.payload is not None else b""
            if len(payload) > runner.lane.max_bytes:
                self._refuse(query, key, InvalidInputError(
                    f"request of {len(payload)} bytes exceeds the limit of "
                    f"{runner.lane.max_bytes} for {key}"))
                return
            with runner.lock:
                if runner.pending >= runner.lane.max_pending:
                    busy = True
                else:
                    busy = False
                    runner.pending += 1
                epoch = runner.epoch
            if busy:
                self._refuse(query, key, ServiceUnavailableError(
                    f"{key}: {runner.lane.max_pending} requests already waiting; refused"))
                return
            try:
                runner.pool.submit(self._answer, query, key, handler, payload, runner, epoch,
                                   t_arrival, overdue)
            except RuntimeError:  # shutting down
                with runner.lock:
                    runner.pending -= 1

        self._queryables.append(self._session.declare_queryable(key, on_query))

    def cancel(self, lane: str) -> None:
        """Drop every request waiting on ``lane`` (the running one is the caller's to halt)."""
        runner = self._runner(lane)
        with runner.lock:
            runner.epoch += 1

    def _refuse(self, query: Any, key: str, e: BaseException) -> None:
        self.refused += 1
        now = time.monotonic()
        if now - self._warn_t > 5.0:  # at most one line per 5 s however many are refused
            self._warn_t = now
            log.warning("refused a request on %s: %s", key, e)
        try:
            query.reply(key, codec.error_reply(e))
        except Exception:
            pass

    def _answer(self, query: Any, key: str, handler: Handler, payload: bytes,
                runner: _LaneRunner, epoch: int, t_arrival: float,
                overdue: Callable[[], None] | None) -> None:
        timer: threading.Timer | None = None
        try:
            with runner.lock:
                runner.pending -= 1
                cancelled = runner.lane.cancellable and runner.epoch != epoch
            if cancelled:
                raise ArmError(f"{key}: cancelled by Stop before it started")
            header, arrays = (codec.unpack(payload, runner.lane.max_bytes) if payload
                              else ({}, {}))
            wait = header.pop("_timeout", None)
            budget = (float(wait) if isinstance(wait, (int, float)) and not isinstance(
                wait, bool) and 0 < wait < 1e6 else runner.lane.max_wait_s)
            deadline = t_arrival + budget
            left = deadline - time.monotonic()
            if left <= 0:
                raise ServiceUnavailableError(
                    f"{key}: dropped unrun, it waited {budget:.1f} s and its caller has given up")
            if overdue is not None:
                timer = threading.Timer(left, self._overdue, (key, overdue))
                timer.daemon = True
                timer.start()
            reply = handler(header, arrays)
        except BaseException as e:  # noqa: BLE001 - every failure goes back to the caller
            if not isinstance(e, TeleograspError):
                log.exception("handler for %s failed", key)
            reply = codec.error_reply(e)
        finally:
            if timer is not None:
                timer.cancel()
        try:
            query.reply(key, reply)
        except Exception:  # the caller gave up (timeout) or left
            log.warning("could not reply on %s (caller gone?)", key)

    @staticmethod
    def _overdue(key: str, fn: Callable[[], None]) -> None:
        log.warning("%s still running after its caller gave up: stopping it", key)
        try:
            fn()
        except Exception:
            log.exception("stopping overdue %s failed", key)

    def close(self) -> None:
        for q in self._queryables:
            q.undeclare()
        self._queryables.clear()
        for runner in self._lanes.values():
            runner.pool.shutdown(wait=False, cancel_futures=True)


class Server(abc.ABC):
    """A server on Zenoh (the robot server, the grasp service): :meth:`start` it, then
    :meth:`serve_forever` until interrupted, or :meth:`close` it from another thread (which
    sets ``_stop``)."""

    _stop: threading.Event

    @abc.abstractmethod
    def start(self) -> None: ...

    @abc.abstractmethod
    def close(self) -> None:
        """Stop serving (set ``_stop``) and release everything; idempotent."""

    def serve_forever(self) -> None:
        """Block until interrupted (Ctrl-C / SIGTERM) or closed; closes on the way out."""
        try:
            while not self._stop.wait(0.5):
                pass
        finally:
            self.close()


def open_server(listen: str, key_file: str | None, service: str,
                lanes: dict[str, Lane]) -> tuple[Any, Queryables]:
    """The session and queryables of a server (the robot server, the grasp service): the
    shared key from ``key_file`` (:func:`load_key`), refused beyond loopback without one
    (:func:`require_key`), a session listening on ``listen`` only, its commands on ``lanes``.

    Raises:
        InvalidInputError: the key file is unusable, or ``listen`` reaches the network with
            no key.
        ServiceUnavailableError: the session cannot be opened (e.g. the port is taken).
    """
    key = load_key(key_file)
    require_key(listen, key, service)
    session = open_session(listen=[listen], key=key)
    return session, Queryables(session, lanes)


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
            f"reachable, with the matching --listen endpoint and the same shared key?)")
    raise ServiceUnavailableError(
        f"{service} at {endpoint} did not answer {key} within {timeout:.1f} s (busy, or the "
        f"link is down)")

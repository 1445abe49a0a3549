"""The WebXR bridge: one port of the ``webteleop`` process that serves the headset page under
``/xr/`` and a websocket at ``/xr/ws`` joining the page to the shared
:class:`~webteleop.session.TeleopSession` (the viser app and the headset see each other's
changes through the session's events).

Each websocket is one client of the session's :class:`~webteleop.control.ControlArbiter`: one
client at a time holds control, and when the session has an access token (any binding beyond
loopback) a client must present it first.

Who may connect: the websocket handshake is refused (HTTP 403) when its ``Origin`` is not this
bridge's page (nor an ``allow_origins`` entry). The page this bridge serves carries a per-run
secret in a ``SameSite=Strict``, ``HttpOnly`` cookie; on loopback (no token) a websocket that
presents it may take control, one that does not may only watch. Client messages are checked by
:mod:`webteleop.xr.protocol`; a bad one is logged and answered with an ``error``, and the
connection and the session go on. A dropped connection releases control and stops any motion
that client started; its pending gizmo updates are discarded.
"""

from __future__ import annotations

import asyncio
import errno
import hmac
import itertools
import logging
import secrets
import threading
import time
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from robots.camera import Camera
from teleograsp.core.errors import InvalidInputError, ServiceUnavailableError
from webteleop.access import OriginPolicy, WarningLimiter
from webteleop.control import needs_token
from webteleop.session import SessionEvent, TeleopSession
from webteleop.xr import files, messages, protocol
from webteleop.xr.armview import ArmGeometry
from webteleop.xr.clients import Client, act, build_message
from webteleop.xr.responses import http_response

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class BridgeConfig:
    """Where and how the bridge serves.

    Attributes:
        host: address to bind (anything but loopback needs the session's access token).
        port: TCP port (0 = any free port); a taken port moves to the next free one.
        port_tries: how many ports from ``port`` on to try.
        cert / key: PEM certificate and key for HTTPS (a headset needs a secure context).
        self_signed: generate a self-signed pair into ``cert_dir`` (when no cert is given).
        cert_dir: where a generated pair is kept.
        cloud_hz: point-cloud refresh rate while a page is connected (Hz).
        max_points: points per cloud frame (a headset renders ~30k smoothly).
        arm_hz: rate at which the real arm's state is checked and sent when it moved (Hz).
        max_message_bytes: the largest client message accepted.
        static_dir: the page's folder.
        allow_origins: origins besides the bridge's own page whose websockets are accepted.
    """

    host: str = "127.0.0.1"
    port: int = 8443
    port_tries: int = 100
    cert: Path | None = None
    key: Path | None = None
    self_signed: bool = False
    cert_dir: Path = field(default_factory=lambda: Path.home() / ".cache/teleograsp/xr-cert")
    cloud_hz: float = 4.0
    max_points: int = 30_000
    arm_hz: float = 15.0
    max_message_bytes: int = protocol.MAX_MESSAGE_BYTES
    static_dir: Path = files.STATIC_DIR
    allow_origins: tuple[str, ...] = ()


class XRBridge:
    """The running bridge (see the module docstring). Stop it with :meth:`stop`.

    Args:
        session: the shared session.
        cloud_camera: the workspace camera for the live cloud (None: no cloud).
        config: see :class:`BridgeConfig`.
    """

    def __init__(self, session: TeleopSession, cloud_camera: Camera | None = None,
                 config: BridgeConfig | None = None) -> None:
        self.session = session
        self.config = cfg = config or BridgeConfig()
        self.cloud_camera = cloud_camera
        if needs_token(cfg.host) and session.control.token is None:
            raise InvalidInputError(f"the XR bridge binds {cfg.host}, beyond loopback: create the "
                                    "session with an access token")
        self.ssl = self._ssl_context()
        self.arm = ArmGeometry()
        self.clients: dict[str, Client] = {}
        self.rejected_total = 0
        self.refused_handshakes = 0
        self.page_secret = secrets.token_urlsafe(24)
        self.origins: OriginPolicy | None = None
        self._warn = WarningLimiter(log)
        self.cloud_frames_sent = 0
        self._ids = itertools.count(1)
        self._jobs = ThreadPoolExecutor(1, thread_name_prefix="xr-session")
        self._halt = threading.Event()
        self._cloud_lock = threading.Lock()  # held around one capture + publish
        self._loop: asyncio.AbstractEventLoop | None = None
        self._stopping: asyncio.Event | None = None
        self._ready = threading.Event()
        self._error: BaseException | None = None
        self._port = 0
        self._rng_seed = 0
        self._thread = threading.Thread(target=self._run, name="xr-bridge", daemon=True)
        self._unsubscribe = session.subscribe(self._on_event)
        self._thread.start()
        if not self._ready.wait(15.0) or self._error is not None:
            self._unsubscribe()
            raise ServiceUnavailableError(f"XR bridge failed to start on {cfg.host}:{cfg.port}: "
                                          f"{self._error}")

    def _ssl_context(self) -> Any:
        from webteleop import certs

        cfg = self.config
        cert, key = cfg.cert, cfg.key
        if cert is None and cfg.self_signed:
            cert, key = certs.generate_self_signed(cfg.cert_dir)
        if cert is None:
            return None
        if key is None:
            raise InvalidInputError("an XR certificate needs its private key (key=...)")
        return certs.server_context(cert, key)

    @property
    def port(self) -> int:
        return self._port

    @property
    def url(self) -> str:
        """The page's address (a wildcard binding: this machine's LAN address)."""
        from webteleop.addresses import url_host

        return f"{'https' if self.ssl else 'http'}://{url_host(self.config.host)}:{self._port}/xr/"

    # ------------------------------------------------------------------ server thread
    def _run(self) -> None:
        try:
            asyncio.run(self._main())
        except BaseException as e:  # reported to the constructor
            self._error = e
            self._ready.set()

    async def _main(self) -> None:
        from websockets.asyncio.server import serve

        self._loop = asyncio.get_running_loop()
        self._stopping = asyncio.Event()
        server = await self._bind(serve)
        async with server:
            self._port = int(next(iter(server.sockets)).getsockname()[1])
            self.origins = OriginPolicy(self.config.host, self._port,
                                        ("https",) if self.ssl else ("http",),
                                        self.config.allow_origins)
            tasks = [asyncio.create_task(self._arm_loop())]
            cloud = threading.Thread(target=self._cloud_loop, name="xr-cloud", daemon=True)
            self._ready.set()
            cloud.start()
            await self._stopping.wait()
            for t in tasks:
                t.cancel()
        await asyncio.to_thread(cloud.join, 10.0)

    async def _bind(self, serve: Any) -> Any:
        """Listen on ``config.port``, or on the next free one when it is taken (as viser does;
        ``port_tries`` ports in all); port 0 = any free port."""
        cfg = self.config
        port = cfg.port
        for attempt in range(max(1, cfg.port_tries)):
            try:
                return await serve(self._serve_ws, cfg.host, port, ssl=self.ssl,
                                   process_request=self._http, max_size=1 << 20,
                                   compression=None, ping_interval=10, ping_timeout=20)
            except OSError as e:
                if port == 0 or e.errno != errno.EADDRINUSE or attempt + 1 >= cfg.port_tries:
                    raise
                port += 1
        raise AssertionError("unreachable")
    @property
    def cookie_name(self) -> str:
        return f"teleograsp_xr_{self._port}"

    def page_cookie(self) -> str:
        """The ``Cookie`` header value the served page presents (scripts may send it too)."""
        return f"{self.cookie_name}={self.page_secret}"

    def _has_page_cookie(self, request: Any) -> bool:
        for header in request.headers.get_all("Cookie"):
            for part in str(header).split(";"):
                name, _, value = part.strip().partition("=")
                if name == self.cookie_name and hmac.compare_digest(
                        value.encode("utf-8", "replace"), self.page_secret.encode()):
                    return True
        return False

    def _http(self, connection: Any, request: Any) -> Any:
        path = request.path.split("?", 1)[0]
        if path == "/xr/ws":
            origin = request.headers.get("Origin")
            if self.origins is None or self.origins.check(origin) == "foreign":
                self.refused_handshakes += 1
                address = connection.remote_address[0] if connection.remote_address else "?"
                self._warn.warn(f"origin:{address}", "xr websocket from %s refused: foreign "
                                "Origin %r", address, origin)
                return connection.respond(403, "Origin not allowed\n")
            return None
        response = http_response(path, self.config.static_dir, self.arm)
        if path in ("/xr/", "/xr/index.html") and response.status_code == 200:
            secure = "; Secure" if self.ssl else ""
            response.headers["Set-Cookie"] = (f"{self.page_cookie()}; Path=/xr; HttpOnly; "
                                              f"SameSite=Strict{secure}")
        return response

    # ------------------------------------------------------------------ clients
    async def _serve_ws(self, ws: Any) -> None:
        vouched = ws.request is not None and self._has_page_cookie(ws.request)
        address = str(ws.remote_address[0]) if ws.remote_address else "?"
        c = Client(self.session, f"xr-{next(self._ids)}", ws, vouched=vouched, address=address)
        self.clients[c.id] = c
        log.info("xr client %s connected from %s (%s)", c.id, ws.remote_address,
                 "its page" if vouched else "no page cookie")
        c.push(set(messages.SESSION_KIND_TO_MESSAGE.values()),
               {"type": "welcome", "protocol": protocol.PROTOCOL_VERSION, "client_id": c.id,
                "mesh_url": "arm.bin", "mesh_names": self.arm.names,
                "needs_token": not self.session.control.is_authenticated(c.id)
                and self.session.control.token is not None,
                "max_points": self.config.max_points})
        writer = asyncio.create_task(self._writer(c))
        try:
            async for raw in ws:
                self._dispatch(c, raw)
        except Exception as e:  # a broken connection is a disconnect
            log.info("xr client %s: connection error %s", c.id, e)
        finally:
            writer.cancel()
            c.closed = True  # its queued gizmo updates are dropped
            self.clients.pop(c.id, None)
            await asyncio.wrap_future(self._jobs.submit(c.handle.disconnect))
            log.info("xr client %s disconnected", c.id)

    async def _writer(self, c: Client) -> None:
        while True:
            await c.wake.wait()
            c.wake.clear()
            out, c.outbox = c.outbox, []
            kinds, c.dirty = c.dirty, set()
            for kind in sorted(kinds):
                msg = build_message(kind, self.session, self.arm, c)
                if msg is not None:
                    out.append(protocol.dumps(msg))
            for text in out:
                await c.ws.send(text)
            cloud, c.cloud = c.cloud, None
            if cloud is not None:
                await c.ws.send(cloud)
                self.cloud_frames_sent += 1

    def _reject(self, c: Client, why: str, ref: str | None = None) -> None:
        c.rejected += 1
        self.rejected_total += 1
        self._warn.warn(f"reject:{c.handle.session.control.address_of(c.id)}",
                        "xr client %s: rejected message: %s", c.id, why[:200])
        c.push(message={"type": "error", "message": why, "rejected": ref})

    def _dispatch(self, c: Client, raw: str | bytes) -> None:
        """Handle one frame; whatever it holds, the sender gets an answer (an ``error`` for a
        bad one) and its connection stays open."""
        try:
            self._dispatch_checked(c, raw)
        except Exception as e:  # noqa: BLE001 - a message must never close its connection
            log.debug("xr client %s: message failed", c.id, exc_info=True)
            self._reject(c, f"message could not be handled ({type(e).__name__})")

    def _dispatch_checked(self, c: Client, raw: str | bytes) -> None:
        try:
            msg = protocol.parse(raw, self.config.max_message_bytes)
        except InvalidInputError as e:
            self._reject(c, str(e))
            return
        h, s = c.handle, self.session
        gated = msg.type in protocol.GATED and not (msg.type == "action"
                                                     and msg.get("name") == "stop")
        if gated and not s.control.may_act(c.id):
            holder = s.control.holder
            why = (f"{msg.type} refused: client {c.id} does not hold control"
                   + (f" (client {holder} has it)" if holder else " (take control first)"))
            s.refuse(why, c.id, private=True)
            self._reject(c, why, msg.type)
            return
        if msg.type == "hello":
            version = msg.get("protocol", protocol.PROTOCOL_VERSION)
            if version != protocol.PROTOCOL_VERSION:
                self._reject(c, f"protocol version {version} is not served (this bridge speaks "
                                f"{protocol.PROTOCOL_VERSION})", "hello")
                return
            if msg.get("token") is not None:
                h.authenticate(msg.get("token"))
            c.push({"state"})
        elif msg.type == "auth":
            h.authenticate(msg.get("token"))
            c.push({"state"})
        elif msg.type == "take_control":
            h.take_control()
        elif msg.type == "release_control":
            h.release_control()
        elif msg.type == "ping":
            c.push(message={"type": "pong", "t": msg.get("t"), "server_time": time.time()})
        elif msg.type == "pose":
            with c.lock:
                if c.pose_slot is not None and c.last_job_was_pose:
                    c.pose_slot[0] = msg  # not started yet: only the newest pose counts
                    return
                c.pose_slot = [msg]
                c.last_job_was_pose = True
                self._jobs.submit(self._apply_pose, c, c.pose_slot)
        else:
            with c.lock:
                c.last_job_was_pose = False
            self._jobs.submit(act, c, msg)

    def _apply_pose(self, c: Client, slot: list[Any]) -> None:
        """Session worker: apply the newest pose of ``slot`` (messages run in arrival order
        on one thread; poses that arrive while one waits replace it)."""
        with c.lock:
            msg = slot[0]
            if c.pose_slot is slot:
                c.pose_slot = None
        if c.closed:
            return
        c.pose_busy = True
        try:
            c.handle.set_target_pose(msg.get("position"), msg.get("wxyz"))
        except Exception:
            log.exception("xr client %s: gizmo update failed", c.id)
        finally:
            c.pose_busy = False
        loop = self._loop
        if loop is not None and not loop.is_closed():
            loop.call_soon_threadsafe(self._ack_pose, c, msg.get("seq"))

    def _ack_pose(self, c: Client, seq: int) -> None:
        c.acked_seq = seq
        c.push({"preview"})

    def _on_event(self, ev: SessionEvent) -> None:
        loop = self._loop
        if ev.kind == "refused" and loop is not None and not loop.is_closed():
            try:  # a refusal is told to the client that asked, nobody else
                loop.call_soon_threadsafe(self._tell, ev.source, ev.message)
            except RuntimeError:
                pass
            return
        kind = messages.SESSION_KIND_TO_MESSAGE.get(ev.kind)
        if loop is None or kind is None or loop.is_closed():
            return
        try:
            loop.call_soon_threadsafe(self._mark, kind, ev.source)
        except RuntimeError:  # the loop closed meanwhile
            pass

    def _tell(self, client_id: str | None, message: str) -> None:
        c = self.clients.get(client_id or "")
        if c is not None:
            c.push(message={"type": "status", "message": message, "level": "refused"})

    def _mark(self, kind: str, source: str | None) -> None:
        for c in list(self.clients.values()):
            if kind == "preview" and source == c.id and c.pose_busy:
                continue  # its own pose reply follows with its sequence number
            c.push({kind})

    # ------------------------------------------------------------------ live loops
    async def _arm_loop(self) -> None:
        last: list[float] | None = None
        period = 1.0 / max(self.config.arm_hz, 0.1)
        while True:
            await asyncio.sleep(period)
            if not self.clients:
                continue
            msg = await asyncio.to_thread(messages.arm_state, self.session, self.arm)
            if msg is not None and (last is None or max(
                    abs(a - b) for a, b in zip(msg["q"] + [msg["gripper_width"]], last)) > 1e-4):
                last = msg["q"] + [msg["gripper_width"]]
                for c in list(self.clients.values()):
                    c.push({"arm"})

    def publish_cloud(self, frame: bytes) -> None:
        """Queue a binary cloud frame for every page (a slow page skips frames). Any thread."""
        loop = self._loop
        if loop is not None and not loop.is_closed():
            loop.call_soon_threadsafe(self._post_cloud, frame)

    def _post_cloud(self, frame: bytes) -> None:
        for c in list(self.clients.values()):
            c.cloud = frame
            c.wake.set()

    @contextmanager
    def paused_cloud(self) -> Iterator[None]:
        """Stop the live camera cloud inside the block (e.g. to show a cloud of your own).

        On entry any camera frame already being captured has been queued, so a cloud published
        inside the block is not replaced by a late camera frame."""
        with self._cloud_lock:
            camera, self.cloud_camera = self.cloud_camera, None
        try:
            yield
        finally:
            with self._cloud_lock:
                self.cloud_camera = camera

    def _cloud_loop(self) -> None:
        import numpy as np

        from webteleop.drawing import cloud_from_frame

        rng = np.random.default_rng(self._rng_seed)
        period = 1.0 / max(self.config.cloud_hz, 0.1)
        while not self._halt.is_set():
            t0 = time.perf_counter()
            with self._cloud_lock:
                camera = self.cloud_camera
                if camera is not None and self.clients:
                    try:
                        pts, cols = cloud_from_frame(camera.capture(), self.config.max_points, rng)
                        self.publish_cloud(messages.cloud_frame(pts, cols))
                    except Exception:
                        log.exception("xr point-cloud update failed")
            busy = time.perf_counter() - t0
            self._halt.wait(max(period - busy, busy, 0.02))

    def stop(self) -> None:
        """Close every connection, stop the loops, free the port."""
        self._unsubscribe()
        self._halt.set()
        loop, stopping = self._loop, self._stopping
        if loop is not None and stopping is not None and not loop.is_closed():
            loop.call_soon_threadsafe(stopping.set)
        self._thread.join(15.0)
        self._jobs.shutdown(wait=True, cancel_futures=True)


def start_bridge(session: TeleopSession, host: str = "127.0.0.1", port: int = 8443, *,
                 cloud_camera: Camera | None = None, **options: Any) -> XRBridge:
    """Serve the WebXR page and its websocket over ``session`` on ``host:port``; returns the
    running bridge (``.url``, ``.stop()``). ``options``: the other :class:`BridgeConfig`
    fields (``cert``, ``key``, ``self_signed``, ``cloud_hz``, ``max_points``, ...)."""
    return XRBridge(session, cloud_camera, BridgeConfig(host=host, port=port, **options))

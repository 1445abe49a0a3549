"""The viser operator app over a :class:`~webteleop.session.TeleopSession`.

Shared scene (every browser sees it): the live point cloud from the user camera (or, toggled, the
wrist camera), the twin's (real arm's) current state, the virtual xArm as a translucent preview,
the proposed grasps drawn as grippers (colour = provenance: initial vs demonstration-adjusted) and
the recorded waypoints as small frames joined by a line. Per browser: the draggable gripper gizmo
(locked unless that browser holds control) and the panel (:mod:`webteleop.panel`).

Who may connect: a websocket whose ``Origin`` is not this app's page (nor an ``allow_origins``
entry) is closed (code 1008) before viser reads a single message from it. viser 1.1 offers no
hook into its HTTP handshake, so this is the earliest point (right after the upgrade) rather
than an HTTP 403; the connection never gets a panel, so it can neither watch the GUI nor act.
A browser on the app's own page is vouched for (on loopback it may take control without a
token); a client without ``Origin`` (not a browser page) needs the token.
"""

from __future__ import annotations

import contextlib
import io
import logging
import threading
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import viser
import yourdfpy
from viser.extras import ViserUrdf

from robots.camera import Camera
from robots.xarm6 import constants as C
from teleograsp.core.transforms import R_to_quat_wxyz
from webteleop import drawing
from webteleop.access import OriginPolicy, WarningLimiter
from webteleop.panel import ClientPanel
from webteleop.session import SessionEvent, TeleopSession

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class AppConfig:
    """Server and view settings.

    Attributes:
        host: address to bind (anything but loopback needs the session's token).
        port: TCP port.
        cloud_hz: point-cloud refresh rate (Hz).
        cloud_duty: the most of one core the live cloud may use (captures are slow in
            software rendering).
        max_points: point-cloud downsampling target.
        point_size: rendered point size (m).
        arm_hz: twin-state refresh rate (Hz).
        preview_rgba: colour of the translucent virtual arm.
        allow_origins: origins besides the app's own page whose websockets are accepted
            (``scheme://host[:port]``).
    """

    host: str = "127.0.0.1"
    port: int = 8080
    cloud_hz: float = 4.0
    cloud_duty: float = 0.5
    max_points: int = 50_000
    point_size: float = 0.006
    arm_hz: float = 20.0
    preview_rgba: tuple[float, float, float, float] = (0.35, 0.65, 1.0, 0.35)
    allow_origins: tuple[str, ...] = ()


def load_urdf() -> yourdfpy.URDF:
    """The xArm6 + gripper URDF from pybullet_data, meshes resolved inside the wheel."""
    path = C.pybullet_data_dir() / C.URDF_PATH_RELATIVE
    base = path.parent

    def handler(fname: str) -> str:
        rel = fname.replace("package://", "")
        return str(base / rel)

    return yourdfpy.URDF.load(path, filename_handler=handler)


def drive_from_width(width: float) -> float:
    """URDF gripper drive angle for an opening (m); linear fallback if the model has no map."""
    try:
        from robots.xarm6.model import drive_from_width as exact
        return float(exact(float(width)))
    except (ImportError, AttributeError):
        frac = float(np.clip(width / C.GRIPPER_STROKE, 0.0, 1.0))
        return C.GRIPPER_DRIVE_CLOSED * (1.0 - frac)


class TeleopApp:
    """A running viser server bound to one session.

    Args:
        session: the shared session (the WebXR bridge may share it too).
        user_camera: the workspace camera for the live cloud (None: no cloud).
        wrist_camera: the robot camera (toggle in the panel; None: not offered).
        config: see :class:`AppConfig`.
    """

    def __init__(self, session: TeleopSession, user_camera: Camera | None = None,
                 wrist_camera: Camera | None = None, config: AppConfig | None = None,
                 urdf: yourdfpy.URDF | None = None) -> None:
        self.session = session
        self.config = cfg = config or AppConfig()
        self.user_camera = user_camera
        self.wrist_camera = wrist_camera
        self.cloud_source = "user"
        self._rng = np.random.default_rng(0)
        self._stopping = threading.Event()
        self._threads: list[threading.Thread] = []
        self.panels: dict[int, ClientPanel] = {}
        self._panels_lock = threading.Lock()
        self.cloud_updates = 0
        self.cloud_paused = False  # the benchmark sends its own clouds
        self._origin_verdict: dict[int, tuple[str, str]] = {}  # viser id -> (verdict, addr)
        self.refused_origins = 0
        self._warn = WarningLimiter(log)
        # viser prints a box with its own address (even with verbose=False); the app's URL is
        # printed once, by its caller, from ``self.url``.
        with contextlib.redirect_stdout(io.StringIO()):
            self.server = viser.ViserServer(host=cfg.host, port=cfg.port, verbose=False)
        self.origins = OriginPolicy(cfg.host, self.port, ("http",), cfg.allow_origins)
        # viser has no public handshake hook: its transport's connect callbacks run right after
        # the upgrade and before the connection's first message is read.
        self.server._websock_server.on_client_connect(self._check_origin)  # noqa: SLF001
        self.server.gui.configure_theme(control_width="large", dark_mode=False)
        sc = self.server.scene
        sc.add_grid("/table", width=1.6, height=1.6, cell_size=0.1, position=(0.3, 0.0, 0.0))
        urdf = urdf or load_urdf()
        self.twin_urdf = ViserUrdf(self.server, urdf, root_node_name="/twin")
        preview_urdf = load_urdf()
        self.preview_urdf = ViserUrdf(self.server, preview_urdf, root_node_name="/preview",
                                      mesh_color_override=cfg.preview_rgba)
        self.cloud = sc.add_point_cloud("/cloud", np.zeros((1, 3), np.float32),
                                        np.zeros((1, 3), np.uint8), point_size=cfg.point_size,
                                        point_shape="square", point_shading="flat")
        self.grasp_nodes: list[Any] = []
        self._waypoint_nodes: list[Any] = []
        self.preview_updates = 0
        self._twin_cfg: np.ndarray | None = None
        self._update_preview()
        self._update_twin()
        self._unsubscribe = session.subscribe(self._on_event)
        self.server.on_client_connect(self._on_connect)
        self.server.on_client_disconnect(self._on_disconnect)
        self._start_loops()

    @property
    def port(self) -> int:
        return int(self.server.get_port())

    @property
    def url(self) -> str:
        """The app's address (a wildcard binding: this machine's LAN address)."""
        from webteleop.addresses import url_host

        return f"http://{url_host(self.config.host)}:{self.port}"

    # ---------------------------------------------------------------------- clients
    async def _check_origin(self, conn: Any) -> None:
        """Close a websocket whose ``Origin`` is foreign (on viser's event loop)."""
        ws = self.server._websock_server._live_connections.get(conn.client_id)  # noqa: SLF001
        if ws is None:
            return
        origin = ws.request.headers.get("Origin") if ws.request is not None else None
        verdict = self.origins.check(origin)
        address = str(ws.remote_address[0]) if ws.remote_address else "?"
        self._origin_verdict[int(conn.client_id)] = (verdict, address)
        if verdict == "foreign":
            self.refused_origins += 1
            self._warn.warn(f"origin:{address}", "viser websocket from %s refused: foreign "
                            "Origin %r", address, origin)
            await ws.close(1008, "Origin not allowed")

    def _on_connect(self, client: viser.ClientHandle) -> None:
        verdict, address = self._origin_verdict.pop(int(client.client_id), ("absent", "?"))
        if verdict == "foreign":
            return
        panel = ClientPanel(self, client, vouched=verdict == "ours", address=address)
        with self._panels_lock:
            self.panels[client.client_id] = panel
        self.session._say(f"client {panel.handle.client_id} connected (viewer)")  # noqa: SLF001

    def _on_disconnect(self, client: viser.ClientHandle) -> None:
        with self._panels_lock:
            panel = self.panels.pop(client.client_id, None)
        if panel is not None:
            panel.closed = True
            panel.handle.disconnect()

    def client_id_for(self, viser_id: int) -> str:
        return f"browser-{viser_id}"

    def gizmo_moved(self, viser_id: int, position: Any, wxyz: Any) -> None:
        """A browser dragged its gizmo (the latency path the benchmark times)."""
        with self._panels_lock:
            panel = self.panels.get(viser_id)
        if panel is not None:
            panel.on_gizmo(position, wxyz)

    # ---------------------------------------------------------------------- session -> scene
    def _on_event(self, ev: SessionEvent) -> None:
        if ev.kind == "preview":
            self._update_preview()
        elif ev.kind in ("detections", "selection"):
            self._draw_grasps()
        elif ev.kind == "waypoints":
            self._draw_waypoints()
        elif ev.kind == "arm":
            self._update_twin()
        with self._panels_lock:
            panels = list(self.panels.values())
        for p in panels:
            p.on_session_event(ev)

    def _update_preview(self) -> None:
        s = self.session
        drive = C.GRIPPER_DRIVE_CLOSED if s.preview_gripper_closed else C.GRIPPER_DRIVE_OPEN
        self.preview_urdf.update_cfg(np.concatenate([s.q_preview, [drive]]))
        self.preview_updates += 1

    def _update_twin(self) -> None:
        try:
            st = self.session.arm.get_state()
        except Exception as e:  # the arm went away: keep serving, say so once
            log.debug("twin state unavailable: %s", e)
            return
        cfg = np.concatenate([np.asarray(st.q, dtype=np.float64)[:6],
                              [drive_from_width(st.gripper.width)]])
        last = self._twin_cfg
        if last is not None and np.abs(cfg - last).max() < 1e-4:
            return  # unchanged: send nothing (each update makes every browser re-render)
        self._twin_cfg = cfg
        self.twin_urdf.update_cfg(cfg)

    def _draw_grasps(self) -> None:
        for n in self.grasp_nodes:
            n.remove()
        self.grasp_nodes = []
        sel = self.session.selected
        for i, g in enumerate(self.session.grasps):
            colour = drawing.grasp_colour(g.provenance)
            mesh = drawing.gripper_mesh(g.width)
            chosen = sel is not None and g.object_id == sel
            node = self.server.scene.add_mesh_simple(
                f"/grasps/g{i}", mesh.vertices.astype(np.float32), mesh.faces.astype(np.uint32),
                color=colour, opacity=0.95 if chosen else 0.55,
                wxyz=R_to_quat_wxyz(g.T_world_tcp[:3, :3]), position=g.T_world_tcp[:3, 3])
            self.grasp_nodes.append(node)

    def _draw_waypoints(self) -> None:
        for n in self._waypoint_nodes:
            n.remove()
        self._waypoint_nodes = []
        wps = self.session.waypoints
        sc = self.server.scene
        for i, wp in enumerate(wps):
            self._waypoint_nodes.append(sc.add_frame(
                f"/waypoints/w{i}", axes_length=0.04, axes_radius=0.003,
                wxyz=R_to_quat_wxyz(wp.T_world_tcp[:3, :3]), position=wp.T_world_tcp[:3, 3]))
        if len(wps) >= 2:
            pts = np.array([wp.T_world_tcp[:3, 3] for wp in wps])
            self._waypoint_nodes.append(sc.add_line_segments(
                "/waypoints/line", drawing.line_segments(pts), colors=(255, 60, 160),
                thickness=0.004))

    # ---------------------------------------------------------------------- live loops
    def _start_loops(self) -> None:
        self._stopping.clear()
        for name, fn in (("cloud", self._cloud_loop), ("arm", self._arm_loop)):
            t = threading.Thread(target=fn, name=f"webteleop-{name}", daemon=True)
            t.start()
            self._threads.append(t)

    def update_cloud_once(self, max_points: int | None = None) -> int:
        """Capture from the active camera and send the downsampled cloud; returns N points."""
        cam = self.wrist_camera if self.cloud_source == "wrist" else self.user_camera
        if cam is None:
            return 0
        frame = cam.capture()
        pts, cols = drawing.cloud_from_frame(frame, max_points or self.config.max_points,
                                             self._rng)
        if len(pts) == 0:
            return 0
        with self.server.atomic():
            self.cloud.points = pts
            self.cloud.colors = cols
        self.cloud_updates += 1
        return len(pts)

    def _cloud_loop(self) -> None:
        """Refresh the cloud at ``cloud_hz`` while a browser watches, but never spend more
        than ``cloud_duty`` of a core on it (a software render can take longer than the
        period)."""
        period = 1.0 / max(self.config.cloud_hz, 0.1)
        duty = min(max(self.config.cloud_duty, 0.05), 1.0)
        while not self._stopping.is_set():
            t0 = time.perf_counter()
            if self.server.get_clients() and not self.cloud_paused:
                try:
                    self.update_cloud_once()
                except Exception:
                    log.exception("point-cloud update failed")
            busy = time.perf_counter() - t0
            self._stopping.wait(max(period - busy, busy * (1.0 - duty) / duty, 1e-3))

    def _arm_loop(self) -> None:
        period = 1.0 / max(self.config.arm_hz, 0.1)
        while not self._stopping.is_set():
            if self.server.get_clients():
                self._update_twin()
            self._stopping.wait(period)

    def stop(self) -> None:
        """Stop the loops, the arm's motion and the server (the port is free afterwards)."""
        self._stopping.set()
        for t in self._threads:
            t.join(timeout=5.0)
        self._unsubscribe()
        self.server.stop()

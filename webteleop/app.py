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
DRAG_QUIET_S = 0.3  # the live cloud resumes this long after the last gizmo drag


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
        self.capture_times: list[float] = []  # wall s of the last live-cloud renders
        self.last_drag = -1e9  # perf_counter of the last gizmo drag
        self.cloud_paused = False  # the benchmark sends its own clouds
        self._cloud_wake = threading.Event()
        self.wrist_view: tuple[np.ndarray, str] | None = None  # (image, caption) all panels show
        self._wrist_q: np.ndarray | None = None  # arm joints at the wrist image's capture
        self._search_stamp: float | None = None  # when the shown wrist image was Search's
        self._stale_grasps = False  # an Execute ran since the grasps were proposed
        self._wrist_after = "busy"  # what the next fresh wrist picture is captioned after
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
        self.object_labels: list[Any] = []
        self._highlight: list[Any] = []
        self._waypoint_nodes: list[Any] = []
        self.preview_updates = 0
        self.preview_drive = C.GRIPPER_DRIVE_OPEN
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

    def note_drag(self) -> None:
        """A gizmo is being dragged: the live cloud waits (its render would compete with the
        IK preview for the CPU) until the drag pauses for ``DRAG_QUIET_S``."""
        self.last_drag = time.perf_counter()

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
            if ev.kind == "detections":
                self._stale_grasps = False
                self._search_view()
            else:
                self._annotate_search_view()
            self._draw_grasps()
        elif ev.kind == "waypoints":
            self._draw_waypoints()
        elif ev.kind == "arm":
            self._update_twin()
        elif ev.kind == "executed":
            self._stale_grasps = True
            self._update_twin()
            self._draw_grasps()  # drawn as stale now: the objects may have moved
        self._broadcast(ev)
        if ev.kind == "executed":
            self._wrist_after = "executed"  # the fresh picture comes once the worker is idle
        if ev.kind == "busy" and self.session.busy is None:
            self.wake_cloud()
            why, self._wrist_after = self._wrist_after, "busy"
            if self._live_wrist(why):
                self._broadcast(SessionEvent("wrist", ev.source))

    def _broadcast(self, ev: SessionEvent) -> None:
        with self._panels_lock:
            panels = list(self.panels.values())
        for p in panels:
            p.on_session_event(ev)

    def wake_cloud(self) -> None:
        """Refresh the live cloud now (after a motion) rather than at the next period."""
        self._cloud_wake.set()

    # ---------------------------------------------------------------------- wrist image
    def _search_view(self) -> None:
        self._wrist_q = self._arm_q()
        self._search_stamp = time.time()
        self._annotate_search_view()

    def _annotate_search_view(self) -> None:
        s = self.session
        frame = s.frame
        if frame is None or self._search_stamp is None:
            return
        dets, sel = s.detections, s.selected
        img = drawing.overlay_masks(frame.rgb, [d.mask for d in dets], sel)
        img = drawing.label_objects(img, [d.mask for d in dets], sel)
        at = time.strftime("%H:%M:%S", time.localtime(self._search_stamp))
        self.wrist_view = (img[::2, ::2].copy(),
                           f"wrist camera at Search, {at} (numbers = the Object list)")

    def _arm_q(self) -> np.ndarray | None:
        try:
            return np.asarray(self.session.arm.get_state().q, dtype=np.float64).copy()
        except Exception:
            return None

    def _live_wrist(self, why: str) -> bool:
        """After a motion, a fresh wrist capture replaces the image (the Search picture is
        kept while the arm has not moved since). Returns whether the image changed."""
        cam = self.wrist_camera
        q = self._arm_q()
        if cam is None or q is None:
            return False
        if self._wrist_q is not None and float(np.abs(q - self._wrist_q).max()) < 1e-3 \
                and why != "executed":
            return False
        try:
            frame = cam.capture()
        except Exception:
            log.exception("wrist capture failed")
            return False
        self._wrist_q = q
        self._search_stamp = None  # the Search annotations no longer match the picture
        stamp = time.strftime("%H:%M:%S")
        what = "after Execute" if why == "executed" else "after the last motion"
        self.wrist_view = (np.ascontiguousarray(frame.rgb[::2, ::2]),
                           f"wrist camera {what}, {stamp}")
        return True

    def _update_preview(self) -> None:
        s = self.session
        drive = C.GRIPPER_DRIVE_CLOSED if s.preview_gripper_closed else C.GRIPPER_DRIVE_OPEN
        self.preview_urdf.update_cfg(np.concatenate([s.q_preview, [drive]]))
        self.preview_drive = drive  # the gripper drive angle the preview shows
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
        """Each proposal as a gripper coloured by its rule (initial / pseudo / demonstrated /
        orientation-only); the one Execute runs opaque with a frame; each object's index (the
        Object list's) drawn at the object."""
        for n in [*self.grasp_nodes, *self.object_labels, *self._highlight]:
            n.remove()
        self.grasp_nodes, self.object_labels, self._highlight = [], [], []
        s = self.session
        sel = s.selected
        _, chosen_grasp = s._execute_choice()  # noqa: SLF001 - the grasp Execute would run
        stale = self._stale_grasps
        sc = self.server.scene
        for i, g in enumerate(s.grasps):
            colour = drawing.grasp_colour(g.provenance)
            mesh = drawing.gripper_mesh(g.width)
            chosen = g is chosen_grasp
            opacity = 1.0 if chosen else (0.5 if sel is not None and g.object_id == sel else 0.25)
            if stale:
                opacity *= 0.5
            node = sc.add_mesh_simple(
                f"/grasps/g{i}", mesh.vertices.astype(np.float32), mesh.faces.astype(np.uint32),
                color=colour, opacity=opacity,
                wxyz=R_to_quat_wxyz(g.T_world_tcp[:3, :3]), position=g.T_world_tcp[:3, 3])
            self.grasp_nodes.append(node)
            if chosen:
                self._highlight.append(sc.add_frame(
                    "/grasps/selected", axes_length=0.06, axes_radius=0.004,
                    wxyz=R_to_quat_wxyz(g.T_world_tcp[:3, :3]), position=g.T_world_tcp[:3, 3]))
        frame = s.frame
        if frame is None:
            return
        T = frame.T_world_camera
        for i, d in enumerate(s.detections):
            pts = np.asarray(getattr(d, "points_camera", np.zeros((0, 3))), dtype=np.float64)
            if pts.size == 0:
                continue
            p_world = pts.mean(axis=0) @ T[:3, :3].T + T[:3, 3]
            text = str(i) if s.grasps_for(i) else f"{i}: no grasp"
            if i == sel:
                text = f"[{text}]"
            self.object_labels.append(sc.add_label(
                f"/objects/o{i}", text, position=p_world + np.array([0.0, 0.0, 0.06]),
                anchor="bottom-center"))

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
        t0 = time.perf_counter()
        frame = cam.capture()
        self.capture_times.append(time.perf_counter() - t0)
        del self.capture_times[:-50]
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
            since_drag = time.perf_counter() - self.last_drag
            if since_drag < DRAG_QUIET_S:  # a drag in progress: the preview comes first
                self._stopping.wait(DRAG_QUIET_S - since_drag)
                continue
            t0 = time.perf_counter()
            if self.server.get_clients() and not self.cloud_paused:
                try:
                    self.update_cloud_once()
                except Exception:
                    log.exception("point-cloud update failed")
            busy = time.perf_counter() - t0
            self._cloud_wake.wait(max(period - busy, busy * (1.0 - duty) / duty, 1e-3))
            self._cloud_wake.clear()

    def _arm_loop(self) -> None:
        period = 1.0 / max(self.config.arm_hz, 0.1)
        while not self._stopping.is_set():
            if self.server.get_clients():
                self._update_twin()
            self._stopping.wait(period)

    def stop(self) -> None:
        """Stop the loops, the arm's motion and the server (the port is free afterwards)."""
        self._stopping.set()
        self._cloud_wake.set()
        for t in self._threads:
            t.join(timeout=5.0)
        self._unsubscribe()
        self.server.stop()

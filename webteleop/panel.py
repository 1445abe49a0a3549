"""One browser's panel and gizmo. Every widget calls the browser's
:class:`~webteleop.client.ClientHandle`, so a viewer's clicks change nothing but the status
line; session events refresh the widgets of every browser, so they all show one state."""

from __future__ import annotations

import logging
import threading
from typing import Any, Protocol

import numpy as np
import viser

from robots.camera import Camera
from teleograsp.core.transforms import R_to_quat_wxyz
from webteleop import drawing
from webteleop.client import ClientHandle
from webteleop.session import FOLLOW_MODES, SessionEvent, TeleopSession

log = logging.getLogger(__name__)
NO_OBJECT = "(none)"
NO_DEMO = "(none)"
NO_CHOICE: list[str] = [NO_OBJECT]
NO_DEMO_CHOICE: list[str] = [NO_DEMO]


class PanelHost(Protocol):
    """What a panel uses of the app that hosts it (:class:`webteleop.app.TeleopApp`)."""

    session: TeleopSession
    wrist_camera: Camera | None
    cloud_source: str

    def client_id_for(self, viser_id: int) -> str: ...


class ClientPanel:
    """The GUI and gizmo of one connected browser."""

    def __init__(self, app: PanelHost, client: viser.ClientHandle, *, vouched: bool = True,
                 address: str | None = None) -> None:
        self.app = app
        self.client = client
        self.closed = False
        session = app.session
        self.handle = ClientHandle(session, app.client_id_for(client.client_id),
                                   vouched=vouched, address=address)
        self._gizmo_lock = threading.Lock()
        self._gizmo_dirty = False
        gui = client.gui
        client.camera.position = (0.95, -0.75, 0.70)
        client.camera.look_at = (0.40, 0.0, 0.08)
        T = session.T_target
        self.gizmo = client.scene.add_transform_controls(
            "/gizmo", scale=0.18, wxyz=R_to_quat_wxyz(T[:3, :3]), position=T[:3, 3],
            depth_test=False)
        mesh = drawing.gripper_mesh()
        client.scene.add_mesh_simple("/gizmo/gripper", mesh.vertices.astype(np.float32),
                                     mesh.faces.astype(np.uint32), color=(240, 240, 240),
                                     opacity=0.8)
        self.gizmo.on_update(self._gizmo_cb)

        with gui.add_folder("Control"):
            self.control_md = gui.add_markdown(self._control_text())
            self.token = gui.add_text("Access token", "", visible=session.control.token is not None)
            self.token_btn = gui.add_button("Submit token",
                                            visible=session.control.token is not None)
            self.take_btn = gui.add_button("Take control", color="green")
            self.release_btn = gui.add_button("Release control")
        with gui.add_folder("Teleoperation"):
            self.follow = gui.add_dropdown("Follow mode", FOLLOW_MODES,
                                           initial_value=session.follow_mode)
            self.gripper = gui.add_checkbox("Gripper closed", session.gripper_closed)
            self.init_btn = gui.add_button("Initialize")
            self.search_btn = gui.add_button("Search")
            self.object = gui.add_dropdown("Object", NO_CHOICE, initial_value=NO_OBJECT)
            self.exec_btn = gui.add_button("Execute", color="blue")
            self.record_btn = gui.add_button("Record waypoint")
            self.back_btn = gui.add_button("Back")
            self.move_btn = gui.add_button("Move")
            self.sim_btn = gui.add_button("Simulate all")
            self.stop_btn = gui.add_button("Stop", color="red")
            self.wrist_cloud = gui.add_checkbox("Wrist camera cloud", False,
                                                disabled=app.wrist_camera is None)
        with gui.add_folder("Demonstrations"):
            self.label = gui.add_text("Label", "")
            self.save_btn = gui.add_button("Save demonstration")
            self.demo = gui.add_dropdown("Demonstration", NO_DEMO_CHOICE, initial_value=NO_DEMO)
            self.delete_btn = gui.add_button("Delete demonstration")
        with gui.add_folder("Status"):
            self.status_md = gui.add_markdown(
                f"**Status:** {session.status_for(self.handle.client_id)}")
            self.image = gui.add_image(np.zeros((60, 80, 3), np.uint8), label="wrist camera")
        self._bind()
        self._refresh_objects()
        self._refresh_demos()
        self._refresh_control()

    # ------------------------------------------------------------------------- bindings
    def _bind(self) -> None:
        h = self.handle

        def user(fn: Any) -> Any:
            """Run ``fn`` only for events a person caused (not our own widget syncs), never
            letting an exception escape into viser's event loop."""
            def cb(event: Any) -> None:
                if event.client is None or self.closed:
                    return
                try:
                    fn()
                except Exception:
                    log.exception("panel callback failed")
            return cb

        self.token_btn.on_click(user(lambda: (h.authenticate(self.token.value),
                                              self._refresh_control())))
        self.take_btn.on_click(user(h.take_control))
        self.release_btn.on_click(user(h.release_control))
        self.follow.on_update(user(self._follow_changed))
        self.gripper.on_update(user(self._gripper_changed))
        self.init_btn.on_click(user(h.initialize))
        self.search_btn.on_click(user(h.search))
        self.exec_btn.on_click(user(h.execute))
        self.record_btn.on_click(user(h.record_waypoint))
        self.back_btn.on_click(user(h.back))
        self.move_btn.on_click(user(h.move))
        self.sim_btn.on_click(user(h.simulate_all))
        self.stop_btn.on_click(user(h.stop))
        self.object.on_update(user(self._object_changed))
        self.save_btn.on_click(user(lambda: h.save_demonstration(self.label.value)))
        self.delete_btn.on_click(user(self._delete_demo))
        self.wrist_cloud.on_update(user(self._cloud_toggled))

    def _follow_changed(self) -> None:
        self.handle.set_follow_mode(str(self.follow.value))
        self.follow.value = self.app.session.follow_mode

    def _gripper_changed(self) -> None:
        self.handle.set_gripper(bool(self.gripper.value))
        self.gripper.value = self.app.session.gripper_closed

    def _object_changed(self) -> None:
        v = str(self.object.value)
        idx = None if v == NO_OBJECT else int(v.split(":", maxsplit=1)[0])
        self.handle.select(idx)
        self._refresh_objects()

    def _delete_demo(self) -> None:
        v = str(self.demo.value)
        if v != NO_DEMO:
            self.handle.delete_demonstration(v.split(" ", maxsplit=1)[0])

    def _cloud_toggled(self) -> None:
        if not self.handle.has_control:
            self.app.session.refuse(f"camera toggle refused: client {self.handle.client_id} "
                                    "is a viewer", self.handle.client_id, private=True)
        else:
            self.app.cloud_source = "wrist" if self.wrist_cloud.value else "user"
        self.wrist_cloud.value = self.app.cloud_source == "wrist"

    # ------------------------------------------------------------------------- the gizmo
    def _gizmo_cb(self, event: Any) -> None:
        if event.client is None or self.closed:
            return
        self.on_gizmo(self.gizmo.position, self.gizmo.wxyz)

    def on_gizmo(self, position: Any, wxyz: Any) -> None:
        """Coalesce drags: callbacks may arrive out of order on viser's thread pool, so the
        newest pose is solved and older ones are dropped."""
        self._latest = (position, wxyz)
        if not self._gizmo_lock.acquire(blocking=False):
            self._gizmo_dirty = True
            return
        try:
            while True:
                self._gizmo_dirty = False
                pos, q = self._latest
                if not self.handle.has_control:
                    self.app.session.refuse(f"gizmo refused: client {self.handle.client_id} "
                                            "is a viewer", self.handle.client_id, private=True)
                    self._sync_gizmo(force=True)
                else:
                    self.handle.set_target_pose(pos, q)
                if not self._gizmo_dirty:
                    break
        finally:
            self._gizmo_lock.release()

    def _sync_gizmo(self, force: bool = False) -> None:
        T = self.app.session.T_target
        wxyz = R_to_quat_wxyz(T[:3, :3])
        cur_p = np.asarray(self.gizmo.position)
        cur_q = np.asarray(self.gizmo.wxyz)
        same = np.allclose(cur_p, T[:3, 3], atol=1e-5) and (
            np.allclose(cur_q, wxyz, atol=1e-5) or np.allclose(cur_q, -wxyz, atol=1e-5))
        if force or not same:
            self.gizmo.position = T[:3, 3]
            self.gizmo.wxyz = wxyz

    # ------------------------------------------------------------------------- session -> UI
    def on_session_event(self, ev: SessionEvent) -> None:
        if self.closed:
            return
        s = self.app.session
        try:
            if ev.kind == "status":
                self.status_md.content = f"**Status:** {ev.message}"
            elif ev.kind == "refused":
                if ev.source == self.handle.client_id:  # a refusal is told to its asker only
                    self.status_md.content = f"**Status:** {ev.message}"
            elif ev.kind == "target":
                self._sync_gizmo()
            elif ev.kind == "mode":
                self.follow.value = s.follow_mode
                self.gizmo.disable_rotations = s.follow_mode == "position"
            elif ev.kind == "gripper":
                self.gripper.value = s.gripper_closed
            elif ev.kind in ("detections", "selection"):
                self._refresh_objects()
            elif ev.kind == "demos":
                self._refresh_demos()
            elif ev.kind == "control":
                self._refresh_control()
        except Exception:  # a closing websocket must not break the other browsers
            log.debug("panel refresh failed", exc_info=True)

    def _control_text(self) -> str:
        s = self.app.session
        holder = s.control.holder
        me = self.app.client_id_for(self.client.client_id)
        if holder == me:
            return f"**{me}: you have control.**"
        who = f"{holder} has control" if holder else "nobody has control"
        need = ""
        if not s.control.is_authenticated(me):
            need = (" Enter the access token first." if s.control.token is not None
                    else " This page was not served by this app: view only.")
        return f"{me}: viewer ({who}).{need}"

    def _refresh_control(self) -> None:
        self.control_md.content = self._control_text()
        mine = self.handle.has_control
        self.gizmo.disable_axes = not mine
        self.gizmo.disable_sliders = not mine
        self.gizmo.disable_rotations = (not mine) or self.app.session.follow_mode == "position"

    def _refresh_objects(self) -> None:
        s = self.app.session
        dets = s.detections
        opts = [NO_OBJECT] + [f"{i}: score {float(d.score):.2f}, "
                              f"{len(s.grasps_for(i))} grasp(s)" for i, d in enumerate(dets)]
        self.object.options = opts
        sel = s.selected
        self.object.value = opts[sel + 1] if sel is not None and sel + 1 < len(opts) else NO_OBJECT
        frame = s.frame
        if frame is not None:
            img = drawing.overlay_masks(frame.rgb, [d.mask for d in dets], sel)
            self.image.image = img[::2, ::2]

    def _refresh_demos(self) -> None:
        entries = self.app.session.demo_entries()
        opts = [NO_DEMO] + [f"{e.name} ({e.label}, {e.num_waypoints} wp)" for e in entries]
        self.demo.options = opts
        self.demo.value = opts[-1]

"""One browser's panel and gizmo. Every widget calls the browser's
:class:`~webteleop.client.ClientHandle`, so a viewer's clicks change nothing but the status
line; session events refresh the widgets of every browser, so they all show one state.

From the top: the activity (what the next Execute runs, the last result, the history of actions
with times), control (who drives, where the token is), teleoperation, demonstrations and the wrist
camera. A viewer's action widgets are disabled until it takes control."""

from __future__ import annotations

import html
import logging
import threading
import time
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
TEXT_LIMIT = 200  # the most characters of one message the panel shows
LOG_LINES = 40
GIZMO_OK = (240, 240, 240)
GIZMO_UNREACHABLE = (230, 40, 40)
LEVEL_COLOURS = {"info": "#333", "refused": "#b35900", "error": "#c00"}
TOKEN_WHERE = ("The access token is printed in the operator's terminal (where `webteleop` "
               "was started).")
try:
    from grasping.demos.demonstration import LABEL_RULES
except ImportError:  # pragma: no cover - the rules live with the demonstration type
    LABEL_RULES = "letters, digits, space, '_', '.', '+', '-'"


def _stamp(t: float) -> str:
    return time.strftime("%H:%M:%S", time.localtime(t))


class PanelHost(Protocol):
    """What a panel uses of the app that hosts it (:class:`webteleop.app.TeleopApp`)."""

    session: TeleopSession
    wrist_camera: Camera | None
    cloud_source: str
    wrist_view: tuple[np.ndarray, str] | None  # (image, caption) every panel shows

    def client_id_for(self, viser_id: int) -> str: ...
    def note_drag(self) -> None: ...
    def wake_cloud(self) -> None: ...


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
        self.me = self.handle.client_id
        self._gizmo_lock = threading.Lock()
        self._gizmo_dirty = False
        self._gizmo_red: bool | None = None
        self._modal: Any = None
        gui = client.gui
        client.camera.position = (0.95, -0.75, 0.70)
        client.camera.look_at = (0.40, 0.0, 0.08)
        T = session.T_target
        self.gizmo = client.scene.add_transform_controls(
            "/gizmo", scale=0.18, wxyz=R_to_quat_wxyz(T[:3, :3]), position=T[:3, 3],
            depth_test=False)
        mesh = drawing.gripper_mesh()
        self.gizmo_mesh = client.scene.add_mesh_simple(
            "/gizmo/gripper", mesh.vertices.astype(np.float32), mesh.faces.astype(np.uint32),
            color=GIZMO_OK, opacity=0.8)
        self.gizmo.on_update(self._gizmo_cb)

        with gui.add_folder("Activity"):
            self.next_md = gui.add_markdown(self._next_text())
            self.result_md = gui.add_markdown(self._result_text())
            self.status_md = gui.add_markdown(self._status_text(session.status_for(self.me)))
            self.log_html = gui.add_html(self._log_html())
        with gui.add_folder("Control"):
            self.control_md = gui.add_markdown(self._control_text())
            has_token = session.control.token is not None
            self.token_md = gui.add_markdown(TOKEN_WHERE, visible=has_token)
            self.token = gui.add_text("Access token", "", visible=has_token,
                                      hint=TOKEN_WHERE)
            # The token field is masked like a password field (viser's text input has no type).
            uuid = getattr(getattr(self.token, "_impl", None), "uuid", "")
            self.token_css = gui.add_html(
                f'<style>div:has(> div > p > label[for="{uuid}"]) input '
                "{ -webkit-text-security: disc; text-security: disc; }</style>",
                visible=has_token)
            self.token_btn = gui.add_button("Submit token", visible=has_token)
            self.take_btn = gui.add_button("Take control", color="green")
            self.release_btn = gui.add_button("Release control")
        with gui.add_folder("Teleoperation"):
            self.follow = gui.add_dropdown("Follow mode", FOLLOW_MODES,
                                           initial_value=session.follow_mode)
            self.gripper = gui.add_checkbox("Gripper closed", session.gripper_closed)
            self.live = gui.add_checkbox(
                "Live arm", session.live,
                hint="The arm itself follows the gizmo (speed and acceleration capped; it "
                     "brakes to rest when the gizmo stops sending). Stop ends it.")
            self.target_md = gui.add_markdown(self._target_text())
            self.init_btn = gui.add_button("Initialize")
            self.search_btn = gui.add_button("Search")
            self.object = gui.add_dropdown("Object", NO_CHOICE, initial_value=NO_OBJECT)
            self.legend = gui.add_html(self._legend_html())
            self.exec_btn = gui.add_button("Execute", color="blue")
            self.record_btn = gui.add_button("Record waypoint")
            self.back_btn = gui.add_button("Back")
            self.clear_btn = gui.add_button("Clear waypoints")
            self.move_btn = gui.add_button("Move")
            self.sim_btn = gui.add_button("Simulate all")
            self.stop_btn = gui.add_button("Stop", color="red")
            self.wrist_cloud = gui.add_checkbox("Wrist camera cloud", False,
                                                disabled=app.wrist_camera is None)
        with gui.add_folder("Demonstrations"):
            self.persist_md = gui.add_markdown(self._persist_text())
            self.label = gui.add_text("Label", "", hint=f"Label rules: {LABEL_RULES}")
            self.rules_md = gui.add_markdown(f"Label: {LABEL_RULES}.")
            self.dup_md = gui.add_markdown("")
            self.save_btn = gui.add_button("Save demonstration")
            self.demo = gui.add_dropdown("Demonstration", NO_DEMO_CHOICE, initial_value=NO_DEMO)
            self.delete_btn = gui.add_button("Delete demonstration")
        with gui.add_folder("Wrist camera"):
            self.image = gui.add_image(np.zeros((60, 80, 3), np.uint8),
                                       label="wrist camera: no capture yet")
        self._actions = [self.follow, self.gripper, self.live, self.init_btn, self.search_btn,
                         self.object, self.exec_btn, self.record_btn, self.back_btn, self.clear_btn,
                         self.move_btn, self.sim_btn, self.wrist_cloud, self.label,
                         self.save_btn, self.demo, self.delete_btn]
        self._bind()
        self._refresh_objects()
        self._refresh_demos()
        self._refresh_control()
        self._refresh_wrist()

    # ------------------------------------------------------------------------- bindings
    def _bind(self) -> None:
        h = self.handle

        def user(what: str | None, fn: Any) -> Any:
            """Run ``fn`` only for events a person caused (not our own widget syncs), never
            letting an exception escape into viser's event loop; the server log records it."""
            def cb(event: Any) -> None:
                if event.client is None or self.closed:
                    return
                if what is not None:  # (not every keystroke in the label field)
                    log.info("[%s] %s", self.me, what)
                try:
                    fn()
                except Exception:
                    log.exception("panel callback failed")
            return cb

        self.token_btn.on_click(user("Submit token", lambda: (h.authenticate(self.token.value),
                                                              self._refresh_control())))
        self.take_btn.on_click(user("Take control", h.take_control))
        self.release_btn.on_click(user("Release control", h.release_control))
        self.follow.on_update(user("Follow mode", self._follow_changed))
        self.gripper.on_update(user("Gripper", self._gripper_changed))
        self.live.on_update(user("Live arm", self._live_changed))
        self.init_btn.on_click(user("Initialize", h.initialize))
        self.search_btn.on_click(user("Search", h.search))
        self.exec_btn.on_click(user("Execute", h.execute))
        self.record_btn.on_click(user("Record waypoint", h.record_waypoint))
        self.back_btn.on_click(user("Back", h.back))
        self.clear_btn.on_click(user("Clear waypoints", h.clear_waypoints))
        self.move_btn.on_click(user("Move", h.move))
        self.sim_btn.on_click(user("Simulate all", h.simulate_all))
        self.stop_btn.on_click(user("Stop", h.stop))
        self.object.on_update(user("select object", self._object_changed))
        self.label.on_update(user(None, self._refresh_duplicate))
        self.save_btn.on_click(user("Save demonstration",
                                    lambda: h.save_demonstration(self.label.value)))
        self.delete_btn.on_click(user("Delete demonstration", self._confirm_delete))
        self.wrist_cloud.on_update(user("Wrist camera cloud", self._cloud_toggled))

    def _follow_changed(self) -> None:
        self.handle.set_follow_mode(str(self.follow.value))
        self.follow.value = self.app.session.follow_mode

    def _gripper_changed(self) -> None:
        self.handle.set_gripper(bool(self.gripper.value))
        self.gripper.value = self.app.session.gripper_closed

    def _live_changed(self) -> None:
        self.handle.set_live(bool(self.live.value))
        self.live.value = self.app.session.live

    def _object_changed(self) -> None:
        v = str(self.object.value)
        idx = None if v == NO_OBJECT else int(v.split(":", maxsplit=1)[0])
        self.handle.select(idx)
        self._refresh_objects()

    def _confirm_delete(self) -> None:
        """Delete asks first (a modal naming the demonstration)."""
        v = str(self.demo.value)
        if v == NO_DEMO:
            self.app.session.refuse("nothing to delete: choose a demonstration", self.me,
                                    private=True)
            return
        if not self.handle.has_control:  # refused with the reason, no modal
            self.handle.delete_demonstration(v.split(" ", maxsplit=1)[0])
            return
        name = v.split(" ", maxsplit=1)[0]
        self._close_modal()
        with self.client.gui.add_modal("Delete demonstration?") as modal:
            self.client.gui.add_markdown(f"Delete **{html.escape(drawing.clip_text(v, 80))}** "
                                         "for good? The grasp engine forgets it at once.")
            yes = self.client.gui.add_button("Yes, delete", color="red")
            no = self.client.gui.add_button("Cancel")
        self._modal = modal

        def do(_: Any) -> None:
            self._close_modal()
            log.info("[%s] Delete demonstration %s confirmed", self.me, name)
            self.handle.delete_demonstration(name)

        yes.on_click(do)
        no.on_click(lambda _: self._close_modal())

    def _close_modal(self) -> None:
        m, self._modal = self._modal, None
        if m is not None:
            try:
                m.close()
            except Exception:
                log.debug("modal already closed", exc_info=True)

    def _cloud_toggled(self) -> None:
        if not self.handle.has_control:
            self.app.session.refuse(f"camera toggle refused: client {self.me} is a viewer "
                                    "(press Take control)", self.me, private=True)
        else:
            self.app.cloud_source = "wrist" if self.wrist_cloud.value else "user"
            self.app.wake_cloud()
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
        if self.handle.has_control:
            self.app.note_drag()
        if not self._gizmo_lock.acquire(blocking=False):
            self._gizmo_dirty = True
            return
        try:
            while True:
                self._gizmo_dirty = False
                pos, q = self._latest
                if not self.handle.has_control:
                    self.app.session.refuse(f"gizmo refused: client {self.me} is a viewer "
                                            "(press Take control)", self.me, private=True)
                    self._sync_gizmo(force=True)
                else:
                    self.handle.set_target_pose(pos, q)
                if not self._gizmo_dirty:
                    break
        finally:
            self._gizmo_lock.release()

    def _sync_gizmo(self, force: bool = False) -> None:
        s = self.app.session
        T = s.T_target
        wxyz = R_to_quat_wxyz(T[:3, :3])
        cur_p = np.asarray(self.gizmo.position)
        cur_q = np.asarray(self.gizmo.wxyz)
        same = np.allclose(cur_p, T[:3, 3], atol=1e-5) and (
            np.allclose(cur_q, wxyz, atol=1e-5) or np.allclose(cur_q, -wxyz, atol=1e-5))
        if force or not same:
            self.gizmo.position = T[:3, 3]
            self.gizmo.wxyz = wxyz
        red = not s.target_ok
        if red != self._gizmo_red:  # unreachable: the gizmo's gripper turns red
            self._gizmo_red = red
            self.gizmo_mesh.color = GIZMO_UNREACHABLE if red else GIZMO_OK
        text = self._target_text()
        if text != self.target_md.content:  # a drag sends nothing more unless it changes
            self.target_md.content = text

    # ------------------------------------------------------------------------- session -> UI
    def on_session_event(self, ev: SessionEvent) -> None:
        if self.closed:
            return
        s = self.app.session
        try:
            if ev.kind == "status":
                self._refresh_status()
            elif ev.kind == "refused":
                if ev.source == self.me:  # a refusal is told to its asker only
                    self._refresh_status()
            elif ev.kind == "target":
                self._sync_gizmo()
            elif ev.kind == "mode":
                self.follow.value = s.follow_mode
                self.gizmo.disable_rotations = s.follow_mode == "position"
            elif ev.kind == "gripper":
                self.gripper.value = s.gripper_closed
            elif ev.kind == "live":
                self.live.value = s.live
            elif ev.kind in ("detections", "selection"):
                self._refresh_objects()
                self._refresh_duplicate()
            elif ev.kind == "demos":
                self._refresh_demos()
                self._refresh_duplicate()
            elif ev.kind == "control":
                self._refresh_control()
            elif ev.kind == "executed":
                self.result_md.content = self._result_text()
            elif ev.kind == "wrist":
                self._refresh_wrist()
            if ev.kind in ("waypoints", "detections", "selection", "busy", "executed"):
                self.next_md.content = self._next_text()
        except Exception:  # a closing websocket must not break the other browsers
            log.debug("panel refresh failed", exc_info=True)

    # ------------------------------------------------------------------------- texts
    def _next_text(self) -> str:
        s = self.app.session
        busy = s.busy
        line = html.escape(drawing.clip_text(s.next_execute(), TEXT_LIMIT))
        return f"**{line}**" + (f" · now running: {busy}" if busy else "")

    def _result_text(self) -> str:
        line = self.app.session.last_execute
        if not line:
            return "Last Execute: none yet."
        return "Last Execute: " + html.escape(drawing.clip_text(line, TEXT_LIMIT))

    def _status_text(self, message: str) -> str:
        return "**Status:** " + html.escape(drawing.clip_text(message, TEXT_LIMIT))

    def _log_html(self) -> str:
        lines = self.app.session.log_for(self.me, LOG_LINES)
        rows = []
        for ln in reversed(lines):  # newest first: no scrolling needed to see the latest
            who = getattr(ln, "source", None) or "server"
            colour = LEVEL_COLOURS.get(ln.level, "#333")
            rows.append(f'<div class="teleo-log-line" style="color:{colour}">'
                        f"{_stamp(ln.stamp)} <b>{html.escape(who)}</b> "
                        f"{html.escape(drawing.clip_text(ln.message, TEXT_LIMIT))}</div>")
        body = "".join(rows) or "<i>no actions yet</i>"
        return ('<div class="teleo-log" style="max-height:10em;overflow-y:auto;'
                "font-size:0.75em;line-height:1.35;padding:0 0.5em;word-break:break-word\">"
                f"{body}</div>")

    def _refresh_status(self) -> None:
        self.status_md.content = self._status_text(self.app.session.status_for(self.me))
        self.log_html.content = self._log_html()

    def _control_text(self) -> str:
        s = self.app.session
        holder = s.control.holder
        me = self.me
        if holder == me:
            return f"**{me}: you have control.**"
        who = f"{holder} has control" if holder else "nobody has control"
        need = ""
        if not s.control.is_authenticated(me):
            need = (" Enter the access token first." if s.control.token is not None
                    else " This page was not served by this app: view only.")
        text = f"{me}: **viewer** ({who}). Your controls are disabled: press **Take " \
               f"control** to drive the arm.{need}"
        if holder is None:
            gone = [ln for ln in s.log_lines(200)
                    if "disconnected" in ln.message or ln.message.startswith("stopped (")]
            if gone:
                last = gone[-1]
                text += (f"\n\nBefore you connected: {_stamp(last.stamp)} "
                         f"{html.escape(drawing.clip_text(last.message, TEXT_LIMIT))}")
        return text

    def _target_text(self) -> str:
        s = self.app.session
        if not s.target_ok:
            return "Target: **unreachable** (the gizmo is red; the preview stays where it was)"
        note = s.target_note
        return f"Target: {html.escape(note)}" if note else "Target: reachable"

    def _legend_html(self) -> str:
        parts = []
        for name in ("initial", "pseudo", "demonstrated", "orientation-only"):
            r, g, b = drawing.grasp_colour(name)
            parts.append(f'<span style="color:rgb({r},{g},{b})">■</span> {name}')
        return ('<div style="font-size:0.75em;padding:0 0.5em">Grasps by rule: '
                + " · ".join(parts) + " (opaque: the one Execute runs)</div>")

    def _persist_text(self) -> str:
        where = getattr(self.app.session.demos, "location", None)
        if self.app.session.demos is None:
            return "No demonstration library: Save is unavailable."
        if where:
            return f"Demonstrations are saved to `{html.escape(str(where))}` and kept."
        return ("Demonstrations are kept **in memory only** and lost when the server stops "
                "(start with `--demos DIR` to keep them).")

    # ------------------------------------------------------------------------- refreshes
    def _refresh_control(self) -> None:
        self.control_md.content = self._control_text()
        mine = self.handle.has_control
        self.gizmo.disable_axes = not mine
        self.gizmo.disable_sliders = not mine
        self.gizmo.disable_rotations = (not mine) or self.app.session.follow_mode == "position"
        for w in self._actions:
            w.disabled = not mine or (w is self.wrist_cloud and self.app.wrist_camera is None)
        self.take_btn.disabled = mine
        self.release_btn.disabled = not mine

    def _refresh_objects(self) -> None:
        s = self.app.session
        dets = s.detections
        opts = [NO_OBJECT]
        for i, d in enumerate(dets):
            gs = s.grasps_for(i)
            if gs:
                opts.append(f"{i}: {len(gs)} grasp(s), best {gs[0].provenance}, "
                            f"score {float(d.score):.2f}")
            else:
                why = getattr(d, "rejection", None) or "no grasp proposed"
                opts.append(f"{i}: no grasp ({drawing.clip_text(why, 80)})")
        self.object.options = opts
        sel = s.selected
        self.object.value = opts[sel + 1] if sel is not None and sel + 1 < len(opts) else NO_OBJECT
        self._refresh_wrist()

    def _refresh_wrist(self) -> None:
        view = self.app.wrist_view
        if view is not None:
            img, caption = view
            self.image.image = img
            self.image.label = caption

    def _refresh_demos(self) -> None:
        entries = self.app.session.demo_entries()
        opts = [NO_DEMO] + [f"{e.name} ({drawing.clip_text(e.label, 40)}, {e.num_waypoints} wp"
                            + (f", object {e.object_id})" if e.object_id is not None else ")")
                            for e in entries]
        self.demo.options = opts
        self.demo.value = opts[-1]

    def _refresh_duplicate(self) -> None:
        """Warn beside the field when Save would duplicate a label on the same object."""
        s = self.app.session
        label = str(self.label.value).strip(" ")
        sel = s.selected
        same = [e.name for e in s.demo_entries()
                if label and e.label == label and (e.object_id is None or e.object_id == sel)]
        self.dup_md.content = (
            f"⚠ Already saved with this label for object {sel}: {', '.join(same)}. Save adds "
            "another one." if same else "")

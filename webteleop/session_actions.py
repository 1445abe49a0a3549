"""The long actions of :class:`~webteleop.session.TeleopSession`: Initialize, Search, Execute,
Simulate all and Stop. They run one at a time on a worker thread so that ``stop()`` (from any
thread, any UI) halts the arm at once; ``wait=True`` runs them to the end in the caller's thread
(headless tests)."""

from __future__ import annotations

import logging
import threading
import time
from typing import TYPE_CHECKING, Any, Callable

import numpy as np
from numpy.typing import NDArray

from grasping.errors import TeleograspError
from webteleop import motion

if TYPE_CHECKING:
    from webteleop.state import _State

log = logging.getLogger(__name__)


class SessionActions:
    """Mixin of :class:`TeleopSession` (which owns the attributes declared here)."""

    if TYPE_CHECKING:
        from robots.arm import Arm
        from webteleop.ports import Camera, Searcher
        from webteleop.session import LockedKinematics
        from webteleop.state import SessionConfig

        arm: Arm
        kin: LockedKinematics
        wrist_camera: Camera | None
        searcher: Searcher | None
        config: SessionConfig
        detection_joints_fn: Callable[[], NDArray[np.float64]] | None
        _lock: threading.RLock
        _stop: threading.Event
        _worker: threading.Thread | None
        _motion_owner: str | None
        _s: _State

        def _emit(self, kind: str, source: str | None = None, message: str = "") -> None: ...
        def _say(self, message: str, level: Any = "info", source: str | None = None) -> None: ...
        def refuse(self, message: str, source: str | None = None) -> None: ...
        def _set_preview_to(self, q: NDArray, gripper_closed: bool | None = None,
                            source: str | None = None) -> None: ...

    # ---------------------------------------------------------------- worker plumbing
    def _start(self, name: str, fn: Callable[[], None], source: str | None, wait: bool,
               moves_arm: bool) -> bool:
        with self._lock:
            if self._s.busy is not None:
                busy = self._s.busy
            else:
                busy = None
                self._s.busy = name
                self._stop.clear()
                self._motion_owner = source if moves_arm else None
        if busy is not None:
            self.refuse(f"{name} refused: busy with {busy} (press Stop to halt it)", source)
            return False
        self._emit("busy", source)

        def run() -> None:
            try:
                fn()
            except _Stopped:
                self._say(f"{name} halted by Stop", "info", source)
            except TeleograspError as e:
                self._say(f"{name} failed: {e}", "error", source)
            except Exception as e:  # keep the session alive; the log has the traceback
                log.exception("%s crashed", name)
                self._say(f"{name} failed: {type(e).__name__}: {e}", "error", source)
            finally:
                with self._lock:
                    self._s.busy = None
                    self._motion_owner = None
                self._emit("busy", source)
                self._emit("arm", source)

        if wait:
            run()
        else:
            t = threading.Thread(target=run, name=f"teleop-{name}", daemon=True)
            with self._lock:
                self._worker = t
            t.start()
        return True

    def wait_idle(self, timeout: float = 30.0) -> bool:
        """Block until no long action runs; returns False on timeout."""
        with self._lock:
            t = self._worker
        if t is not None and t is not threading.current_thread():
            t.join(timeout)
            return not t.is_alive()
        return True

    def _check_stop(self, what: str) -> None:
        if self._stop.is_set():
            raise _Stopped(what)

    def stop(self, source: str | None = None, why: str = "stop pressed") -> None:
        """Halt the arm at once and abandon the running action (any thread, any client)."""
        self._stop.set()
        try:
            self.arm.stop()
        except TeleograspError as e:
            self._say(f"stop: the arm reported {e}", "error", source)
        self._say(f"stopped ({why})", "info", source)

    # ---------------------------------------------------------------------- actions
    def detection_joints(self) -> NDArray[np.float64]:
        """Joint configuration of the detection pose (the arm's own, if it offers one)."""
        own = self.detection_joints_fn
        if own is not None:
            return np.asarray(own(), dtype=np.float64)
        T = motion.detection_tcp_pose(self.config.detection_xy, self.config.detection_height,
                                      yaw=-np.pi / 2)
        with self._lock:
            q0 = self._s.q_preview.copy()
        return motion.solve(self.kin, T, q0, "the detection pose")

    def initialize(self, source: str | None = None, wait: bool = False) -> bool:
        """Arm to the detection pose (wrist camera 0.45 m above the table, looking down)."""
        def run() -> None:
            self._go_to_detection_pose(source)
            self._say("at the detection pose", source=source)
        return self._start("initialize", run, source, wait, moves_arm=True)

    def _go_to_detection_pose(self, source: str | None) -> None:
        q = self.detection_joints()
        self._set_preview_to(q, gripper_closed=False, source=source)
        self._check_stop("initialize")
        self.arm.open_gripper()
        self._check_stop("initialize")
        self.arm.move_to_joints(q, speed=self.config.joint_speed)
        self._emit("arm", source)

    def search(self, source: str | None = None, wait: bool = False) -> bool:
        """Capture at the detection pose, detect objects, propose grasps and show them."""
        def run() -> None:
            if self.wrist_camera is None or self.searcher is None:
                self.refuse("search unavailable: no wrist camera or detector configured", source)
                return
            q_det = self.detection_joints()
            if float(np.max(np.abs(self.arm.get_state().q - q_det))) > 0.02:
                self._go_to_detection_pose(source)
            self._check_stop("search")
            frame = self.wrist_camera.capture()
            result = self.searcher(frame, np.asarray(self.arm.get_state().q, dtype=np.float64))
            dets, grasps = list(result.detections), list(result.grasps)
            with self._lock:
                self._s.frame = frame
                self._s.detections = dets
                self._s.grasps = grasps
                with_grasp = sorted({g.object_id for g in grasps if 0 <= g.object_id < len(dets)})
                self._s.selected = with_grasp[0] if with_grasp else (0 if dets else None)
            self._emit("detections", source)
            self._emit("selection", source)
            if not dets:
                why = result.reason or "no object segmented"
                self.refuse(f"nothing detected ({why})", source)
                return
            self._say(f"found {len(dets)} object(s), {len(grasps)} grasp(s) proposed",
                      source=source)
        return self._start("search", run, source, wait, moves_arm=True)

    def execute(self, source: str | None = None, wait: bool = False) -> bool:
        """Run the recorded trajectory on the arm if there is one, else the selected object's
        best grasp (pre-grasp, grasp, close, lift). The whole plan is solved first."""
        with self._lock:
            wps = list(self._s.waypoints)
            sel = self._s.selected
            grasps = [g for g in self._s.grasps if sel is not None and g.object_id == sel]
        if not wps and not grasps:
            self.refuse("nothing to execute: record waypoints, or Search and select an object "
                        "with a grasp", source)
            return False

        def run() -> None:
            q0 = np.asarray(self.arm.get_state().q, dtype=np.float64)
            if wps:
                steps, what = motion.plan_trajectory(wps), f"trajectory of {len(wps)} waypoints"
            else:
                g = grasps[0]  # the searcher lists an object's final grasp first
                steps = motion.plan_grasp(self.kin, g, q0, self.config.lift_height,
                                          self.config.pregrasp_distance)
                what = f"{g.provenance} grasp of object {g.object_id}"
            self._say(f"executing the {what}", source=source)
            for step in steps:
                self._check_stop("execute")
                self._run_step(step)
                self._emit("arm", source)
            self._check_stop("execute")
            self._say(f"executed the {what}", source=source)
        return self._start("execute", run, source, wait, moves_arm=True)

    def _run_step(self, step: motion.Step) -> None:
        if step.kind == "gripper":
            if step.closed:
                self.arm.close_gripper()
            else:
                self.arm.open_gripper()
        elif step.kind == "joints" and step.q is not None:
            self.arm.move_to_joints(step.q, speed=self.config.joint_speed)
        elif step.T_world_tcp is not None:
            self.arm.move_cartesian([step.T_world_tcp], speed=self.config.tcp_speed)

    def simulate_all(self, source: str | None = None, wait: bool = False,
                     on_frame: Callable[[NDArray[np.float64], bool], None] | None = None) -> bool:
        """Play the whole recorded trajectory on the virtual arm, gripper included (the real
        arm does not move). ``on_frame(q, gripper_closed)`` sees every played configuration."""
        with self._lock:
            wps = list(self._s.waypoints)
            q_from = self._s.q_preview.copy()
        if not wps:
            self.refuse("nothing to simulate: no waypoints recorded", source)
            return False
        cfg = self.config
        dt = 0.0 if cfg.simulate_rate_hz <= 0 else 1.0 / cfg.simulate_rate_hz

        def run() -> None:
            q_prev = q_from
            for i, wp in enumerate(wps):
                for q in motion.interpolate_joints(q_prev, wp.q, cfg.simulate_steps):
                    self._check_stop("simulate all")
                    closed = wps[i - 1].gripper_closed if i > 0 else wps[0].gripper_closed
                    self._set_preview_to(q, closed, source)
                    if on_frame is not None:
                        on_frame(q, closed)
                    if dt:
                        time.sleep(dt)
                self._set_preview_to(wp.q, wp.gripper_closed, source)
                if on_frame is not None:
                    on_frame(wp.q.copy(), wp.gripper_closed)
                q_prev = wp.q
            with self._lock:
                self._s.playback_index = 0
            self._say(f"simulated {len(wps)} waypoints", source=source)
        return self._start("simulate all", run, source, wait, moves_arm=False)


class _Stopped(TeleograspError):
    def __init__(self, what: str) -> None:
        super().__init__(f"halted by Stop during {what}")

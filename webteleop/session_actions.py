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

from grasping.planning.pick import execute_pick
from grasping.search import search_with_second_looks
from robots.arm import Arm, ArmState, GripperState
from robots.trajectory import JointTrajectory
from robots.xarm6 import constants as C
from teleograsp.core.errors import ArmError, TeleograspError
from teleograsp.core.frame import RGBDFrame
from teleograsp.core.grasp import Grasp
from webteleop import motion

if TYPE_CHECKING:
    from webteleop.state import EventKind, _State

log = logging.getLogger(__name__)


class SessionActions:
    """Mixin of :class:`TeleopSession` (which owns the attributes declared here)."""

    if TYPE_CHECKING:
        from grasping.planning.planner import GraspPlanner
        from robots.camera import Camera
        from webteleop.locked_kinematics import LockedKinematics
        from webteleop.ports import Searcher
        from webteleop.state import SessionConfig

        arm: Arm
        kin: LockedKinematics
        planner: GraspPlanner
        wrist_camera: Camera | None
        searcher: Searcher | None
        config: SessionConfig
        detection_joints_fn: Callable[[], NDArray[np.float64]] | None
        _lock: threading.RLock
        _stop: threading.Event
        _worker: threading.Thread | None
        _motion_owner: str | None
        _live_owner: str | None
        _s: _State

        def _emit(self, kind: EventKind, source: str | None = None, message: str = ""
                  ) -> None: ...
        def _say(self, message: str, level: Any = "info", source: str | None = None) -> None: ...
        def refuse(self, message: str, source: str | None = None) -> None: ...
        def _end_live(self, source: str | None, why: str, level: str = "info") -> None: ...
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
        if moves_arm and name != "gripper":
            self._end_live(source, f"live ended: {name} moves the arm")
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
        with self._lock:
            was_live, self._live_owner = self._live_owner is not None, None
        try:
            self.arm.stop()  # ends a live stream too
        except TeleograspError as e:
            self._say(f"stop: the arm reported {e}", "error", source)
        if was_live:
            self._emit("live", source)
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
            q_cap = np.asarray(self.arm.get_state().q, dtype=np.float64)
            searcher = self.searcher
            result = search_with_second_looks(frame, q_cap, searcher, self._look_over,
                                              self.config.second_looks)
            if len(result.frames) > 1:  # the camera moved for a second look: come back
                self._check_stop("search")
                self.arm.move_to_joints(q_det, speed=self.config.joint_speed)
                self._emit("arm", source)
            dets, grasps = list(result.detections), list(result.grasps)
            with self._lock:
                self._s.frame = frame
                self._s.detections = dets
                self._s.grasps = grasps
                best = [g.object_id for g in result.ranked() if 0 <= g.object_id < len(dets)]
                self._s.selected = best[0] if best else (0 if dets else None)
            self._emit("detections", source)
            self._emit("selection", source)
            if not dets:
                why = result.reason or "no object segmented"
                self.refuse(f"nothing detected ({why})", source)
                return
            self._say(f"found {len(dets)} object(s), {len(grasps)} grasp(s) proposed",
                      source=source)
        return self._start("search", run, source, wait, moves_arm=True)

    def _look_over(self, point: NDArray[np.float64]
                   ) -> tuple[RGBDFrame, NDArray[np.float64]] | None:
        """Search's second look: the wrist camera at the detection height straight over
        ``point`` (world), a picture; None when the arm cannot look from there."""
        if self.wrist_camera is None:
            return None
        self._check_stop("search")
        T = motion.detection_tcp_pose((float(point[0]), float(point[1])),
                                      self.config.detection_height, yaw=-np.pi / 2)
        try:
            q = motion.solve(self.kin, T, np.asarray(self.arm.get_state().q, dtype=np.float64),
                             "the second look")
            self.config.workspace.check(T, "the second look")
            self.arm.move_to_joints(q, speed=self.config.joint_speed)
        except TeleograspError:
            return None
        self._emit("arm", None)
        return self.wrist_camera.capture(), np.asarray(self.arm.get_state().q, dtype=np.float64)

    def execute(self, source: str | None = None, wait: bool = False) -> bool:
        """Run the recorded trajectory on the arm if there is one, else pick the selected
        object with its first grasp through :func:`grasping.planning.pick.execute_pick` (the
        benchmark's pick: the demonstration's approach when the grasp has one, pre-grasp,
        descend, close, lift, hold, retreat). The whole plan is solved first."""
        wps, grasp = self._execute_choice()
        if not wps and grasp is None:
            self.refuse("nothing to execute: record waypoints, or Search and select an object "
                        "with a grasp", source)
            return False

        def run() -> None:
            q0 = np.asarray(self.arm.get_state().q, dtype=np.float64)
            what = describe_grasp(grasp) if grasp is not None and not wps \
                else f"your {len(wps)} waypoints"
            with self._lock:
                self._s.last_pick, self._s.last_pick_what = None, what
                self._s.last_execute = f"{what}: running"
            try:
                if wps:
                    self._say(f"executing {what}", source=source)
                    for step in motion.plan_trajectory(wps):
                        self._check_stop("execute")
                        self._run_step(step)
                        self._emit("arm", source)
                    self._check_stop("execute")
                    with self._lock:
                        self._s.last_execute = f"{what}: done"
                    self._say(f"executed {what}", source=source)
                    return
                assert grasp is not None
                plan = self.planner.plan_pick(grasp, q0)
                self._say(f"executing {what}", source=source)
                result = execute_pick(self.arm, plan,
                                      check=lambda stage: self._check_stop(f"execute ({stage})"),
                                      on_stage=lambda stage: self._emit("arm", source))
                line = f"{what}: {result.describe()}"
                if "lift" in result.stages:  # the pick's own lift, as planned and run
                    line += f"; lifted {plan.lift_height * 100:.0f} cm"
                with self._lock:
                    self._s.last_pick, self._s.last_execute = result, line
                self._say(f"executed {line}", source=source)
            except Exception as e:  # Stop, a refused plan, an arm error: said as such
                with self._lock:
                    self._s.last_execute = f"{what}: not finished ({e})"
                raise
            finally:  # the preview and the gizmo show where the arm really is now
                st = self.arm.get_state()
                self._set_preview_to(np.asarray(st.q, dtype=np.float64),
                                     gripper_closed=bool(st.gripper.closed), source=source)
                self._emit("executed", source)
        return self._start("execute", run, source, wait, moves_arm=True)

    def _execute_choice(self) -> tuple[list[Any], Grasp | None]:
        """What Execute (and Simulate all) will run: the recorded waypoints if there are any,
        else the selected object's best grasp (the searcher's ranking: its first grasp)."""
        with self._lock:
            wps = list(self._s.waypoints)
            sel = self._s.selected
            grasps = [g for g in self._s.grasps if sel is not None and g.object_id == sel]
        return wps, (grasps[0] if grasps else None)

    def next_execute(self) -> str:
        """One line saying what the next Execute will run (the same choice Execute makes)."""
        wps, grasp = self._execute_choice()
        if wps:
            n = len(wps)
            return f"Execute: your {n} waypoint{'s' if n != 1 else ''} (Clear waypoints to " \
                   "pick the selected object instead)"
        if grasp is not None:
            return f"Execute: {describe_grasp(grasp)}"
        with self._lock:
            sel, dets = self._s.selected, list(self._s.detections)
        if sel is not None and 0 <= sel < len(dets):
            why = getattr(dets[sel], "rejection", None)
            return f"Execute: nothing (object {sel} has no grasp" + (f": {why})" if why else ")")
        return "Execute: nothing yet (Search and select an object, or record waypoints)"

    def _run_step(self, step: motion.Step) -> None:
        if step.kind == "gripper":
            if step.closed:
                self.arm.close_gripper()
            else:
                self.arm.open_gripper()
        elif step.q is not None:
            self.arm.move_to_joints(step.q, speed=self.config.joint_speed)

    def simulate_all(self, source: str | None = None, wait: bool = False,
                     on_frame: Callable[[NDArray[np.float64], bool], None] | None = None) -> bool:
        """Play on the virtual arm what Execute would run (the real arm does not move): the
        recorded trajectory, or the selected object's pick through the same
        :func:`~grasping.planning.pick.execute_pick` on a preview arm. ``on_frame(q,
        gripper_closed)`` sees every played configuration."""
        wps, grasp = self._execute_choice()
        with self._lock:
            q_from = self._s.q_preview.copy()
        if not wps and grasp is None:
            self.refuse("nothing to simulate: record waypoints, or Search and select an object "
                        "with a grasp", source)
            return False
        cfg = self.config
        dt = 0.0 if cfg.simulate_rate_hz <= 0 else 1.0 / cfg.simulate_rate_hz

        def show(q: NDArray[np.float64], closed: bool) -> None:
            self._check_stop("simulate all")
            self._set_preview_to(q, closed, source)
            if on_frame is not None:
                on_frame(np.asarray(q, dtype=np.float64).copy(), closed)
            if dt:
                time.sleep(dt)

        def run() -> None:
            if not wps:
                g = grasp
                assert g is not None
                q_arm = np.asarray(self.arm.get_state().q, dtype=np.float64)
                plan = self.planner.plan_pick(g, q_arm)
                preview = PreviewArm(q_arm, show, dt or 1.0 / 30.0)
                execute_pick(preview, plan)
                self._say(f"simulated {describe_grasp(g)} ({plan.duration:.1f} s of motion)",
                          source=source)
                return
            q_prev = q_from
            for i, wp in enumerate(wps):
                closed = wps[i - 1].gripper_closed if i > 0 else wps[0].gripper_closed
                for q in motion.interpolate_joints(q_prev, wp.q, cfg.simulate_steps):
                    show(q, closed)
                show(wp.q, wp.gripper_closed)
                q_prev = wp.q
            with self._lock:
                self._s.playback_index = 0
            self._say(f"simulated {len(wps)} waypoints", source=source)
        return self._start("simulate all", run, source, wait, moves_arm=False)


def describe_grasp(g: Grasp) -> str:
    """'the demonstrated grasp of object 2 (learned from 'bowl', similarity 0.93)'."""
    label, sim = g.info.get("label"), g.info.get("similarity")
    how = ""
    if g.provenance in ("pseudo", "demonstrated", "orientation-only") and label:
        how = f" (learned from {label!r}" + (f", similarity {sim:.2f})" if isinstance(
            sim, (int, float)) else ")")
    shape = f", through {len(g.waypoints)} demonstrated waypoints" if g.waypoints is not None \
        else ""
    return f"the {g.provenance} grasp of object {g.object_id}{how}{shape}"


class PreviewArm(Arm):
    """An :class:`Arm` that only moves the session's virtual arm: Simulate all runs the pick
    through the same :func:`execute_pick` as Execute, at ``dt`` s per shown frame."""

    def __init__(self, q0: NDArray[np.float64], show: Callable[[NDArray[np.float64], bool], None],
                 dt: float) -> None:
        self.q = np.asarray(q0, dtype=np.float64).copy()
        self.closed = False
        self.width = C.GRIPPER_STROKE
        self._show, self._dt = show, float(dt)

    def connect(self) -> None:
        pass

    def disconnect(self) -> None:
        pass

    @property
    def is_connected(self) -> bool:
        return True

    def get_state(self) -> ArmState:
        return ArmState(self.q.copy(), np.zeros(6), np.eye(4),
                        GripperState(self.width, 0.0, self.closed), time.time())

    def move_to_joints(self, q: Any, speed: float | None = None) -> None:
        self.q = np.asarray(q, dtype=np.float64).copy()
        self._show(self.q, self.closed)

    def move_cartesian(self, waypoints: Any, speed: float | None = None) -> None:
        raise ArmError("the preview arm follows planned trajectories only")

    def follow_trajectory(self, trajectory: JointTrajectory) -> None:
        ts, qs = trajectory.samples(self._dt)
        for q in qs:
            self.q = q
            self._show(q, self.closed)

    def hold(self, duration: float) -> None:
        pass

    def set_gripper(self, width: float, force: float | None = None) -> GripperState:
        self.closed = width < C.GRIPPER_STROKE - 1e-4
        self.width = C.GRIPPER_STROKE if not self.closed else 0.0
        self._show(self.q, self.closed)
        return GripperState(self.width, 0.0, self.closed)

    def stop(self) -> None:
        pass


class _Stopped(TeleograspError):
    def __init__(self, what: str) -> None:
        super().__init__(f"halted by Stop during {what}")

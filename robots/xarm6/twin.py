"""``MujocoArm``: the :class:`~robots.arm.Arm` interface over a live MuJoCo model of any scene
that contains the xArm6 (names of ``xarm6.xml``), stepping real contact physics.

Every motion validates its target first (finite, joint limits, reach, safety workspace) and
raises before the arm moves. Motions run the physics until they finish (and the arm settles),
calling an optional per-step callback (rendering, streaming). ``stop()`` may be called from any
thread; the moving thread notices it at the next step and holds position there.

    model = load_scene_model(); data = mujoco.MjData(model)
    with MujocoArm(model, data) as arm:
        arm.move_to_joints(detection_pose_joints())
        arm.move_cartesian([T_world_pregrasp, T_world_grasp], speed=0.2)
        arm.close_gripper()
"""

from __future__ import annotations

import logging
import math
import threading
import time
from dataclasses import dataclass, field
from typing import Callable, Sequence

import mujoco
import numpy as np
from numpy.typing import NDArray

from robots.arm import Arm, ArmState, FlagConnection, GripperState
from robots.servo import ServoLimits, ServoStreamer
from robots.trajectory import JointTrajectory, time_parameterize
from robots.xarm6 import constants as C
from robots.xarm6 import model as M
from robots.xarm6.cartesian import plan_cartesian_path
from robots.xarm6.kinematics import XArm6Kinematics, check_joint_limits
from robots.xarm6.safety import DEFAULT_WORKSPACE, Workspace
from teleograsp.core.errors import ArmError, InvalidInputError
from teleograsp.core.transforms import check_transform, inv_T, make_T, topdown_R

log = logging.getLogger(__name__)

START_TOLERANCE = 0.03  # rad, largest gap between the arm and a trajectory's first knot
StepCallback = Callable[[mujoco.MjModel, mujoco.MjData], None]


@dataclass(frozen=True)
class TwinConfig:
    """Settings of the MuJoCo twin.

    Attributes:
        joint_speed: default joint speed (rad/s), capped at the workspace's limit (pi).
        tcp_speed: default TCP speed (m/s) of Cartesian moves.
        tcp_turn_rate: largest TCP rotation rate (rad/s) of Cartesian moves.
        settle_tol: a motion ends once every joint is within this of its target (rad) ...
        settle_timeout: ... or this long (s) after the trajectory ended.
        gripper_speed: driver angle rate (rad/s) of the gripper's ramped target.
        gripper_timeout: longest a gripper command runs (s).
        gripper_stall_speed: the gripper has stopped when the driver moves slower (rad/s) ...
        gripper_stall_time: ... for this long (s).
        callback_every: call the step callback every this many physics steps.
        realtime: sleep so simulated time does not run ahead of wall-clock time.
        servo_rate_hz, servo_joint_acc, servo_watchdog_s: the live stream
            (:meth:`MujocoArm.start_servo`): commands per second, acceleration cap (rad/s^2),
            how long without a target before it brakes to rest (s).
        workspace: the safety workspace every target is checked against.
    """

    joint_speed: float = C.JOINT_SPEED_LIMIT
    tcp_speed: float = C.DEFAULT_TCP_SPEED
    tcp_turn_rate: float = 1.5
    settle_tol: float = 2e-3
    settle_timeout: float = 0.5
    gripper_speed: float = 1.6
    gripper_timeout: float = 1.5
    gripper_stall_speed: float = 0.02
    gripper_stall_time: float = 0.08
    callback_every: int = 1
    realtime: bool = False
    servo_rate_hz: float = 100.0
    servo_joint_acc: float = 3.0
    servo_watchdog_s: float = 0.25
    workspace: Workspace = field(default_factory=lambda: DEFAULT_WORKSPACE)


def detection_pose_joints(kinematics: XArm6Kinematics | None = None,
                          camera_xy: tuple[float, float] = C.DETECTION_CAMERA_XY,
                          height: float = C.DETECTION_HEIGHT) -> NDArray[np.float64]:
    """Joints (6,) of the detection pose: wrist camera looking straight down from ``height``
    (m) above the table at ``camera_xy``, gripper closing axis along world y."""
    kin = kinematics or XArm6Kinematics()
    T_world_tcp = make_T(topdown_R(-np.pi / 2), [0.0, 0.0, 0.0])
    T_world_camera = C.T_world_camera_from_tcp(T_world_tcp)
    # Shift so the camera lands on the requested point.
    shift = np.array([camera_xy[0], camera_xy[1], C.TABLE_Z + height]) - T_world_camera[:3, 3]
    T_world_tcp[:3, 3] += shift
    return kin.solve_or_raise(T_world_tcp, M.home_joints(), what="detection pose")


class MujocoArm(FlagConnection, Arm):
    """The xArm6 twin over ``model``/``data`` (the caller owns and may render them)."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData,
                 config: TwinConfig | None = None, kinematics: XArm6Kinematics | None = None,
                 step_callback: StepCallback | None = None) -> None:
        self.model, self.data = model, data
        self.config = config or TwinConfig()
        self.kin = kinematics or XArm6Kinematics()
        self.step_callback = step_callback
        self._stop = threading.Event()
        self._stop_epoch = 0  # counts stop() calls: a command that began before one never runs
        self._servo: ServoStreamer | None = None
        self.last_servo: ServoStreamer | None = None
        self._lock = threading.RLock()
        self._nsteps = 0
        self.sim_time = 0.0  # simulated seconds stepped by this arm
        self.wall_time = 0.0  # wall seconds spent stepping (callbacks included)
        try:
            self._qadr = M.arm_qpos_indices(model)
            self._vadr = M.arm_dof_indices(model)
            self._act = np.array([model.actuator(n).id for n in M.ARM_ACTUATORS])
            self._grip = model.actuator(M.GRIPPER_ACTUATOR).id
            self._drive = np.array([model.jnt_qposadr[model.joint(n).id]
                                    for n in ("drive_joint", "right_outer_knuckle_joint")])
            self._drive_v = np.array([model.jnt_dofadr[model.joint(n).id]
                                      for n in ("drive_joint", "right_outer_knuckle_joint")])
            self._site = model.site(M.TCP_SITE).id
            self._base = model.body("link_base").id
        except KeyError as e:
            raise ArmError(f"the model has no xArm6 element {e}: build scenes from "
                           "robots.xarm6.model.load_arm_spec()") from e
        kp = model.actuator_gainprm[self._act, 0]
        kv = -model.actuator_biasprm[self._act, 2]
        self._ff = kv / kp  # velocity feed-forward: ctrl = q_ref + kv/kp dq_ref
        self._grip_force = C.GRIPPER_MAX_FORCE
        self._grip_closed = False
        self._rt_wall0, self._rt_sim0 = time.perf_counter(), 0.0
        self._warn_badqacc = data.warning[mujoco.mjtWarning.mjWARN_BADQACC]
        self._badqacc = int(self._warn_badqacc.number)
        self._qpos = data.qpos  # live views, read every step
        self._frcrange = model.actuator_forcerange[self._grip]
        self._drive0, self._drive1 = int(self._drive[0]), int(self._drive[1])
        self._dt = float(model.opt.timestep)

    # -- connection -----------------------------------------------------------------------
    def connect(self) -> None:
        mujoco.mj_forward(self.model, self.data)
        with self._lock:
            self.data.ctrl[self._act] = self.data.qpos[self._qadr]
        super().connect()

    # -- state ----------------------------------------------------------------------------
    @property
    def T_world_base(self) -> NDArray[np.float64]:
        d = self.data
        return make_T(d.xmat[self._base].reshape(3, 3), d.xpos[self._base])

    def _drive_angle(self) -> float:
        return float(np.mean(self.data.qpos[self._drive]))

    def gripper_state(self) -> GripperState:
        drive = self._drive_angle()
        torque = float(self.data.actuator_force[self._grip])
        force = M.grip_force_from_drive_torque(max(torque, 0.0), drive)
        return GripperState(float(M.width_from_drive(drive)), force, self._grip_closed)

    def get_state(self) -> ArmState:
        self._require()
        d = self.data
        with self._lock:  # a consistent snapshot while another thread steps
            T = make_T(d.site_xmat[self._site].reshape(3, 3), d.site_xpos[self._site])
            return ArmState(d.qpos[self._qadr].copy(), d.qvel[self._vadr].copy(), T,
                            self.gripper_state(), float(d.time))

    # -- stepping -------------------------------------------------------------------------
    def step(self, n: int = 1) -> None:
        """Advance the physics ``n`` steps with the current controls (holding position)."""
        self._begin_realtime()
        for _ in range(int(n)):
            self._step_once()

    def _begin_realtime(self) -> None:
        """Anchor real-time pacing at the start of a command (idle time does not accumulate)."""
        self._rt_wall0, self._rt_sim0 = time.perf_counter(), self.sim_time

    def _step_once(self, arm_ctrl: NDArray[np.float64] | None = None) -> None:
        t0 = time.perf_counter()
        with self._lock:
            if arm_ctrl is not None:
                self.data.ctrl[self._act] = arm_ctrl
            # Grip force cap -> driver torque cap at the current angle (virtual work).
            qpos = self._qpos
            drive = 0.5 * (qpos[self._drive0] + qpos[self._drive1])
            cap = self._grip_force * 2.0 * (M.PAD_A * math.sin(drive) + M.PAD_B * math.cos(drive))
            self._frcrange[0] = -cap
            self._frcrange[1] = cap
            mujoco.mj_step(self.model, self.data)
            self._nsteps += 1
            if self._warn_badqacc.number != self._badqacc:
                self._badqacc = self._warn_badqacc.number
                raise ArmError(
                    f"the simulation became unstable at t={self.data.time:.3f} s (MuJoCo reset "
                    "the state after a non-finite acceleration); the motion was aborted")
            if self.step_callback is not None and self._nsteps % self.config.callback_every == 0:
                self.step_callback(self.model, self.data)
        self.sim_time += self._dt
        self.wall_time += time.perf_counter() - t0
        if self.config.realtime:
            ahead = (self._rt_wall0 + self.sim_time - self._rt_sim0) - time.perf_counter()
            if ahead > 0.0:
                time.sleep(ahead)

    def _hold_here(self) -> None:
        with self._lock:
            self.data.ctrl[self._act] = self.data.qpos[self._qadr]

    def _run(self, traj: JointTrajectory, epoch: int | None = None) -> None:
        """Track ``traj`` with velocity feed-forward, then settle on its last point. ``epoch``:
        the stop count when the command began (a stop since then: nothing moves)."""
        self.stop_servo()
        self._stop.clear()
        if epoch is not None and epoch != self._stop_epoch:
            self._hold_here()
            return
        self._begin_realtime()
        dt = self.model.opt.timestep
        lo, hi = C.JOINT_LOWER, C.JOINT_UPPER
        t = 0.0
        while t < traj.duration:
            if self._stop.is_set():
                self._hold_here()
                return
            t += dt
            q_ref, dq_ref = traj.sample(t)
            self._step_once(np.minimum(np.maximum(q_ref + self._ff * dq_ref, lo), hi))
        q_goal = traj.q_knots[-1]
        with self._lock:
            self.data.ctrl[self._act] = q_goal
        t_end = 0.0
        while t_end < self.config.settle_timeout and not self._stop.is_set():
            err = np.abs(self.data.qpos[self._qadr] - q_goal).max()
            if err < self.config.settle_tol and np.abs(self.data.qvel[self._vadr]).max() < 0.05:
                break
            self._step_once()
            t_end += dt
        if self._stop.is_set():
            self._hold_here()

    # -- motions --------------------------------------------------------------------------
    def move_to_joints(self, q: Sequence[float] | NDArray, speed: float | None = None) -> None:
        """Joint-space move to ``q`` (6,) rad, every joint within ``speed`` rad/s (<= pi).

        Raises:
            InvalidInputError: NaN/inf, wrong shape, outside the joint limits, bad speed.
            WorkspaceViolationError: the TCP would leave the safety workspace on the way.
        """
        self._require()
        epoch = self._stop_epoch
        q_goal = np.asarray(q, dtype=np.float64)
        check_joint_limits(q_goal, "move_to_joints target")
        v = self.config.workspace.cap_joint_speed(speed if speed is not None
                                                  else self.config.joint_speed)
        q0 = self.data.qpos[self._qadr].copy()
        n = max(2, int(np.ceil(np.abs(q_goal - q0).max() / 0.05)) + 1)
        T_world_base = self.T_world_base
        for s in np.linspace(0.0, 1.0, n)[1:]:
            T = T_world_base @ self.kin.fk(q0 + s * (q_goal - q0))
            self.config.workspace.check(T, "move_to_joints path")
        self._run(time_parameterize(np.stack([q0, q_goal]), v), epoch)

    def plan_cartesian(self, waypoints: Sequence[NDArray],
                       speed: float | None = None) -> JointTrajectory:
        """Solve and time the TCP path through ``waypoints`` from the current pose (no motion).

        Raises:
            InvalidInputError, WorkspaceViolationError, UnreachableError: before any motion.
        """
        self._require()
        ws = self.config.workspace
        v = ws.cap_tcp_speed(speed if speed is not None else self.config.tcp_speed)
        if len(waypoints) == 0:
            raise InvalidInputError("move_cartesian needs at least one waypoint")
        T_base_world = inv_T(self.T_world_base)
        targets = []
        for i, W in enumerate(waypoints):
            T = check_transform(W, f"waypoint {i}")
            ws.check(T, f"waypoint {i}")
            targets.append(T_base_world @ T)
        q0 = self.data.qpos[self._qadr].copy()
        q_knots, seg_time = plan_cartesian_path(self.kin, q0, targets, v,
                                                self.config.tcp_turn_rate)
        T_world_base = self.T_world_base
        for j, qk in enumerate(q_knots[1:], start=1):
            ws.check(T_world_base @ self.kin.fk(qk), f"path point {j}")
        return time_parameterize(q_knots, ws.cap_joint_speed(self.config.joint_speed), seg_time)

    def move_cartesian(self, waypoints: Sequence[NDArray], speed: float | None = None) -> None:
        """Move the TCP along straight lines through ``waypoints`` (each ``T_world_tcp``
        (4, 4)), at most ``speed`` m/s. The whole path is solved first; nothing moves if any
        part of it is unreachable or outside the workspace."""
        epoch = self._stop_epoch  # a stop while planning cancels the motion
        traj = self.plan_cartesian(waypoints, speed)
        self._run(traj, epoch)

    def follow_trajectory(self, trajectory: JointTrajectory) -> None:
        """Track ``trajectory`` with real physics (see :meth:`Arm.follow_trajectory`).

        Raises:
            InvalidInputError: it does not start at the current joints, leaves the joint limits,
                or is faster than the joint speed cap.
            WorkspaceViolationError: a knot's TCP leaves the safety workspace.
        """
        self._require()
        traj = trajectory
        if traj.dof != 6:
            raise InvalidInputError(f"the trajectory has {traj.dof} joints, the xArm6 has 6")
        q_now = self.data.qpos[self._qadr].copy()
        gap = float(np.abs(traj.q_knots[0] - q_now).max())
        if gap > START_TOLERANCE:
            raise InvalidInputError(
                f"the trajectory starts {gap:.3f} rad from the arm's joints (at most "
                f"{START_TOLERANCE} rad): plan it from the current state")
        ws = self.config.workspace
        cap = ws.cap_joint_speed(self.config.joint_speed)
        if traj.peak_speed > cap * (1 + 1e-6):
            raise InvalidInputError(f"the trajectory moves a joint at {traj.peak_speed:.2f} rad/s, "
                                    f"above the cap of {cap:.2f} rad/s")
        T_world_base = self.T_world_base
        for j, qk in enumerate(traj.q_knots):  # knot 0 is where the arm already is
            check_joint_limits(qk, f"trajectory knot {j}")
            if j > 0:
                ws.check(T_world_base @ self.kin.fk(qk), f"trajectory knot {j}")
        self._run(traj)

    def hold(self, duration: float) -> None:
        """Step the physics ``duration`` simulated seconds holding the current command."""
        self._require()
        self.stop_servo()
        self._stop.clear()
        n = int(round(max(0.0, float(duration)) / self._dt))
        self._begin_realtime()
        for _ in range(n):
            if self._stop.is_set():
                return
            self._step_once()

    def set_gripper(self, width: float, force: float | None = None) -> GripperState:
        """Drive the pads towards opening ``width`` (m; >= 0.085 opens fully) with a grip force
        of at most ``force`` N (default and cap: the gripper's maximum). Returns once the
        fingers have stopped (on an object: its width)."""
        self._require()
        w = float(width)
        f = C.GRIPPER_MAX_FORCE if force is None else float(force)
        if not np.isfinite(w) or w < 0:
            raise InvalidInputError(f"gripper width must be finite and >= 0 m, got {width}")
        if not np.isfinite(f) or f <= 0:
            raise InvalidInputError(f"gripper force must be positive and finite, got {force} N")
        self._grip_force = min(f, C.GRIPPER_MAX_FORCE)
        target = M.drive_from_width(w)
        self._grip_closed = w < M.WIDTH_OPEN - 1e-4
        cfg, dt = self.config, self.model.opt.timestep
        self.stop_servo()
        self._stop.clear()
        self._begin_realtime()
        ctrl = float(self.data.ctrl[self._grip])
        t, still = 0.0, 0.0
        while t < cfg.gripper_timeout and not self._stop.is_set():
            step = cfg.gripper_speed * dt
            ctrl = float(np.clip(target, ctrl - step, ctrl + step))
            with self._lock:
                self.data.ctrl[self._grip] = ctrl
            self._step_once()
            t += dt
            moving = np.abs(self.data.qvel[self._drive_v]).max() > cfg.gripper_stall_speed
            still = 0.0 if moving else still + dt
            if ctrl == target and still >= cfg.gripper_stall_time:
                break
        return self.gripper_state()

    # -- servo streaming ------------------------------------------------------------------
    def servo_limits(self) -> ServoLimits:
        c = self.config
        return ServoLimits(rate_hz=c.servo_rate_hz,
                           max_joint_speed=c.workspace.cap_joint_speed(c.joint_speed),
                           max_joint_acc=c.servo_joint_acc, watchdog_s=c.servo_watchdog_s)

    @property
    def servo_running(self) -> bool:
        servo = self._servo
        return servo is not None and servo.running

    def start_servo(self) -> None:
        """Stream joint targets (:meth:`servo_joints`) from the current pose: each tick of the
        stream steps the physics for one command period towards the capped command."""
        self._require()
        if self.servo_running:
            return
        epoch = self._stop_epoch
        with self._lock:
            q0 = self.data.qpos[self._qadr].copy()
        lim = self.servo_limits()
        n = max(1, int(round(1.0 / (lim.rate_hz * self._dt))))
        lo, hi = C.JOINT_LOWER, C.JOINT_UPPER

        def send(q: NDArray[np.float64]) -> None:
            if epoch != self._stop_epoch:
                raise ArmError("stopped")
            ctrl = np.minimum(np.maximum(q, lo), hi)
            for _ in range(n):
                self._step_once(ctrl)

        self._stop.clear()
        self._begin_realtime()
        servo = ServoStreamer(send, q0, lim, on_fault=self._on_servo_fault,
                              is_fatal=lambda e: True)
        self._servo = self.last_servo = servo
        servo.start()

    def servo_joints(self, q: Sequence[float] | NDArray) -> None:
        """New streaming target (6,) rad: joint limits and the workspace are checked here,
        along the joint path from the last command."""
        self._require()
        q_to = np.asarray(q, dtype=np.float64)
        check_joint_limits(q_to, "servo target")
        servo = self._servo
        if servo is None or not servo.running:
            raise ArmError("servo streaming is not running: call start_servo() first")
        q_from = servo.q_command
        n = max(2, int(np.ceil(np.abs(q_to - q_from).max() / 0.05)) + 1)
        T_world_base = self.T_world_base
        for s in np.linspace(0.0, 1.0, n)[1:]:
            self.config.workspace.check(T_world_base @ self.kin.fk(q_from + s * (q_to - q_from)),
                                        "servo target")
        servo.set_target(q_to)

    def stop_servo(self) -> None:
        servo, self._servo = self._servo, None
        if servo is not None:
            servo.stop()

    def _on_servo_fault(self, e: BaseException) -> None:
        if str(e) != "stopped":
            log.error("twin servo stream failed (%s); holding position", e)
        self._hold_here()

    def stop(self) -> None:
        """Halt all motion: the running command returns at its next step, holding position;
        one still being planned or checked does not start; a stream ends."""
        self._stop_epoch += 1
        self._stop.set()
        servo, self._servo = self._servo, None
        if servo is not None:
            servo.stop(join_timeout=0.5)
        if self._lock.acquire(blocking=False):
            try:
                self.data.ctrl[self._act] = self.data.qpos[self._qadr]
            finally:
                self._lock.release()

    @property
    def lock(self) -> threading.RLock:
        """The re-entrant lock the physics steps under: hold it to read or render ``data``
        consistently from another thread (a renderer, a streaming server)."""
        return self._lock

    @property
    def sim_speed(self) -> float:
        """Simulated seconds per wall second of stepping so far."""
        return self.sim_time / self.wall_time if self.wall_time > 0 else float("nan")

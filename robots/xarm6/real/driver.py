"""``XArm6Real``: the :class:`~robots.arm.Arm` interface over UFACTORY's xArm Python SDK.

Every command is validated first (finite, joint limits, the shared
:class:`~robots.xarm6.safety.Workspace` on every sampled point of the path) and refused with a
project error *before* any SDK motion call. SDK return codes and controller error/warning codes
become :class:`~robots.xarm6.real.codes.XArmError` (an ``ArmError``) carrying the code's meaning.
Any exception during a motion, a controller error reported by the SDK's callback, or a lost
connection stops the arm (``emergency_stop``: state 4).

The SDK is an optional extra (``pip install 'teleograsp[xarm]'``) imported only at ``connect``.
"""

from __future__ import annotations

import logging
import threading
import time
from typing import Any, Callable, Sequence

import numpy as np
from numpy.typing import NDArray

from robots.arm import Arm, ArmState, GripperState
from robots.servo import ServoLimits, ServoStreamer
from robots.trajectory import JointTrajectory
from robots.xarm6 import constants as C
from robots.xarm6.real import codes
from robots.xarm6.real.config_real import G2_STROKE_MM, GRIPPER_UNITS_OPEN, XArm6RealConfig
from robots.xarm6.real.geometry import T_base_flange, T_to_xarm_pose, xarm_pose_to_T
from teleograsp.core.errors import (
    ArmError,
    InvalidInputError,
    NotConnectedError,
    UnreachableError,
    import_extra,
)
from teleograsp.core.transforms import check_transform, inv_T

log = logging.getLogger(__name__)
Array = NDArray[np.float64]
MODE_POSITION = 0
MODE_SERVO = 1
STATE_READY = 0
STATE_STOP = 4
G1_STATUS_GRASP = 2  # get_gripper_status() & 3: 0 stopped, 1 moving, 2 stopped on an object
# Modbus RTU read of the G2's force register (id 8, function 3, address 0x0500, 1 register):
# the frame the SDK's XArm.get_gripper_g2_force sends, through the public set_rs485_data.
G2_READ_FORCE = (0x08, 0x03, 0x05, 0x00, 0x00, 0x01)


def load_xarm_api() -> Callable[..., Any]:
    """The SDK's ``XArmAPI`` class, or a clear error naming the extra to install."""
    wrapper = import_extra("xarm.wrapper", "the real xArm driver", "UFACTORY's xArm Python SDK",
                           "xarm", ArmError)
    return wrapper.XArmAPI


class XArm6Real(Arm):
    """The real xArm6 with the xArm Gripper.

    Args:
        config: driver settings (address, caps, workspace, servo rate).
        api_factory: builds the SDK object as ``api_factory(ip, is_radian=True,
            do_not_open=True)``; defaults to ``xarm.wrapper.XArmAPI`` (tests pass a fake).
    """

    def __init__(self, config: XArm6RealConfig | None = None,
                 api_factory: Callable[..., Any] | None = None) -> None:
        self.config = config or XArm6RealConfig()
        self._api_factory = api_factory
        self._api: Any = None
        self._lock = threading.RLock()
        self._connected = False
        self._lost = False
        self._fault: codes.XArmError | None = None
        self._servo: ServoStreamer | None = None
        self._last_servo: ServoStreamer | None = None
        self._mode = -1
        self._ready = False
        self._stop_epoch = 0  # counts stop() calls: a command that began before one never moves
        self._gripper_closed = False
        self._grip_force = self.config.gripper_max_force
        self._g1_force_warned = False
        self._halt = threading.Event()
        self.warnings: list[codes.XArmError] = []
        self.T_world_base = check_transform(np.asarray(self.config.T_world_base), "T_world_base")

    # --- connection -----------------------------------------------------------------------
    @property
    def is_connected(self) -> bool:
        return self._connected and not self._lost

    def connect(self) -> None:
        factory = self._api_factory or load_xarm_api()
        api = factory(self.config.ip, is_radian=True, do_not_open=True)
        try:
            api.connect()
        except Exception as e:  # the SDK raises its own socket errors
            raise NotConnectedError(
                f"cannot reach the xArm controller at {self.config.ip}: {e}") from e
        if not api.connected:
            raise NotConnectedError(f"cannot reach the xArm controller at {self.config.ip}")
        self._api, self._lost, self._fault = api, False, None
        api.register_connect_changed_callback(self._on_connect_changed)
        api.register_error_warn_changed_callback(self._on_error_warn_changed)
        if api.error_code != 0 or api.warn_code != 0:
            if not self.config.clean_errors_on_connect:
                err = codes.controller_error("connect", api.error_code) if api.error_code else \
                    codes.controller_warning("connect", api.warn_code)
                api.disconnect()
                self._api = None
                raise err
            self._call("clean_error", api.clean_error)
            self._call("clean_warn", api.clean_warn)
        self._call("motion_enable", api.motion_enable, enable=True)
        if self.config.zero_tcp_offset:
            self._call("set_tcp_offset", api.set_tcp_offset, [0, 0, 0, 0, 0, 0], is_radian=True,
                       wait=True)
        self._arm_mode(MODE_POSITION)
        self._call("set_gripper_mode", api.set_gripper_mode, 0)
        self._call("set_gripper_enable", api.set_gripper_enable, True)
        self._call("set_gripper_speed", api.set_gripper_speed, self.config.gripper_speed)
        self._connected = True

    def disconnect(self) -> None:
        api = self._api
        if api is None:
            return
        try:
            self.stop()
        finally:
            try:
                api.release_connect_changed_callback(self._on_connect_changed)
                api.release_error_warn_changed_callback(self._on_error_warn_changed)
            finally:
                api.disconnect()
                self._api, self._connected = None, False

    def recover(self) -> None:
        """After a controller error (collision, emergency stop released): clear the error and
        warning, re-enable the motors and make the arm ready (the SDK's documented sequence
        ``clean_error -> motion_enable(True) -> set_state(0)``). The operator calls this; the
        driver never re-enables motors on its own."""
        api = self._api
        if api is None or not self._connected:
            raise NotConnectedError("the xArm is not connected: call connect() first")
        with self._lock:
            self._call("clean_error", api.clean_error)
            self._call("clean_warn", api.clean_warn)
            self._fault = None
            self._call("motion_enable", api.motion_enable, enable=True)
            self._arm_mode(MODE_POSITION)

    # --- SDK callbacks (SDK report thread) -------------------------------------------------
    def _on_connect_changed(self, data: dict) -> None:
        if not data.get("connected", True):
            self._lost = True
            log.error("xArm connection lost; stopping the servo stream")
            if self._servo is not None:
                self._servo.stop(join_timeout=0.0)

    def _on_error_warn_changed(self, data: dict) -> None:
        err = int(data.get("error_code", 0) or 0)
        warn = int(data.get("warn_code", 0) or 0)
        if err:
            self._fault = codes.controller_error("(reported)", err)
            log.error("%s; stopping", self._fault)
            self._stop_quietly()
        elif warn:
            self.warnings.append(codes.controller_warning("(reported)", warn))

    # --- helpers --------------------------------------------------------------------------
    def _require(self) -> Any:
        if self._api is None or not self._connected:
            raise NotConnectedError("the xArm is not connected: call connect() first")
        if self._lost or not self._api.connected:
            self._lost = True
            raise NotConnectedError(f"lost the connection to the xArm at {self.config.ip}; "
                                    "the arm was stopped")
        if self._fault is not None:
            raise self._fault
        return self._api

    def _call(self, name: str, fn: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
        """Call an SDK command and turn a non-zero code into an ``XArmError``.

        Returns the SDK's value after the code (for ``(code, value)`` getters) or None.
        """
        out = fn(*args, **kwargs)
        code, value = (out[0], out[1]) if isinstance(out, tuple) else (out, None)
        code = 0 if code is None else int(code)
        if code == codes.API_SUCCESS:
            return value
        api = self._api
        if code == codes.API_HAS_ERROR and api is not None and api.error_code:
            self._fault = codes.controller_error(name, api.error_code)
            raise self._fault
        if code == codes.API_HAS_WARN and api is not None:
            warn = codes.controller_warning(name, api.warn_code)
            if api.warn_code in codes.REFUSING_WARNINGS:
                raise warn
            self.warnings.append(warn)
            return value
        if code == -1:
            self._lost = True
            raise NotConnectedError(f"xArm {name} failed: connection lost ({codes.API_CODES[-1]})")
        raise codes.api_error(name, code)

    def _arm_mode(self, mode: int) -> None:
        api = self._api
        self._call("set_mode", api.set_mode, mode)
        self._call("set_state", api.set_state, STATE_READY)
        self._mode, self._ready = mode, True

    def _ensure_mode(self, mode: int) -> None:
        if mode != MODE_SERVO:
            self.stop_servo()
        if self._mode != mode or not self._ready:
            self._arm_mode(mode)

    def _stop_quietly(self) -> None:
        try:
            self.stop()
        except Exception:  # noqa: BLE001 - stopping must not raise over the original error
            log.exception("stop after a failure also failed")

    def _moving(self, name: str, fn: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
        """A motion command: any failure or exception stops the arm before re-raising."""
        try:
            out = self._call(name, fn, *args, **kwargs)
            api = self._api
            if api.error_code:
                self._fault = codes.controller_error(name, api.error_code)
                raise self._fault
            return out
        except BaseException:
            self._stop_quietly()
            raise

    # --- validation (no SDK calls) -------------------------------------------------------
    @staticmethod
    def _validate_q(q: Sequence[float] | NDArray, what: str = "q") -> Array:
        a = np.asarray(q, dtype=np.float64).reshape(-1)
        if a.shape != (6,):
            raise InvalidInputError(f"{what} must have 6 joint angles, got shape {a.shape}")
        if not np.all(np.isfinite(a)):
            raise InvalidInputError(f"{what} is not finite: {a.tolist()}")
        bad = np.nonzero((a < C.JOINT_LOWER) | (a > C.JOINT_UPPER))[0]
        if bad.size:
            j = int(bad[0])
            raise InvalidInputError(
                f"{what}: {C.JOINT_NAMES[j]} = {a[j]:.4f} rad is outside its limits "
                f"[{C.JOINT_LOWER[j]:.4f}, {C.JOINT_UPPER[j]:.4f}]")
        return a

    def T_world_tcp_of(self, q: Array) -> Array:
        """Forward kinematics: ``T_world_tcp`` (4, 4) for joint angles q (6,)."""
        return self.T_world_base @ T_base_flange(q) @ C.T_LINK6_TCP

    def _check_joint_path(self, q_from: Array, q_to: Array) -> None:
        n = max(2, int(self.config.path_check_samples))
        for i, s in enumerate(np.linspace(0.0, 1.0, n)):
            q = (1.0 - s) * q_from + s * q_to
            what = "joint target" if i == n - 1 else f"joint path point {i}/{n - 1}"
            self.config.workspace.check(self.T_world_tcp_of(q), what)

    def _joint_speed(self, speed: float | None) -> float:
        return min(self.config.workspace.cap_joint_speed(speed), self.config.max_joint_speed)

    def _tcp_speed(self, speed: float | None) -> float:
        return min(self.config.workspace.cap_tcp_speed(speed), self.config.max_tcp_speed)

    # --- state ----------------------------------------------------------------------------
    def get_state(self) -> ArmState:
        with self._lock:
            api = self._require()
            q = np.asarray(self._call("get_servo_angle", api.get_servo_angle, is_radian=True),
                           dtype=np.float64)[:6]
            pose = self._call("get_position", api.get_position, is_radian=True)
            dq_raw = getattr(api, "realtime_joint_speeds", None)
            dq = np.zeros(6) if dq_raw is None else np.asarray(dq_raw, dtype=np.float64)[:6]
            T_world_tcp = self.T_world_base @ xarm_pose_to_T(pose) @ C.T_LINK6_TCP
            return ArmState(q, dq, T_world_tcp, self._gripper_state(api), time.time())

    def _gripper_state(self, api: Any) -> GripperState:
        if self.config.gripper_model == "g2":
            mm = float(self._call("get_gripper_g2_position", api.get_gripper_g2_position))
            width = float(np.clip(mm / 1000.0, 0.0, C.GRIPPER_STROKE))
            return GripperState(width, self._g2_force(api), self._gripper_closed)
        pos = float(self._call("get_gripper_position", api.get_gripper_position))
        width = float(np.clip(pos / GRIPPER_UNITS_OPEN, 0.0, 1.0)) * C.GRIPPER_STROKE
        return GripperState(width, self._g1_force_estimate(api, width), self._gripper_closed)

    def _g2_force(self, api: Any) -> float:
        """The G2's force read-out (N): its register 0x0500 (1..100 % of the rated force), read
        over the tool RS-485 the way the SDK's own ``get_gripper_g2_force`` does."""
        resp = self._call("set_rs485_data", api.set_rs485_data, list(G2_READ_FORCE),
                          min_res_len=5)
        if resp is None or len(resp) < 2:
            raise codes.api_error("set_rs485_data (G2 force)", 10)
        pct = int(resp[-2]) * 256 + int(resp[-1])
        return float(np.clip(pct, 0, 100)) / 100.0 * self.config.gripper_max_force

    def _g1_force_estimate(self, api: Any, width: float) -> float:
        """The xArm Gripper (G1) reports no force, and the SDK offers no force setting for it
        (only position and speed). This is a synthetic estimate: the commanded force while the
        SDK's gripper status says it stopped on an object (``get_gripper_status() & 3 == 2``,
        grasp state; firmware >= 3.4.3), else 0. Without the status (older firmware), a close
        command held open by more than 3 mm counts as a grasp."""
        if not self._gripper_closed:
            return 0.0
        code, status = api.get_gripper_status()
        if code == 0:
            gripping = (int(status) & 0x03) == G1_STATUS_GRASP
        else:
            gripping = width > 0.003
        return self._grip_force if gripping else 0.0
    # --- motion ---------------------------------------------------------------------------
    def _not_stopped_since(self, epoch: int, what: str) -> None:
        """Refuse to start ``what`` if Stop was pressed after it began (it waited for the
        command lock behind another motion, or was being checked)."""
        if self._stop_epoch != epoch:
            raise ArmError(f"{what} cancelled by Stop before it started")

    def move_to_joints(self, q: Sequence[float] | NDArray, speed: float | None = None) -> None:
        epoch = self._stop_epoch
        q_to = self._validate_q(q, "joint target")
        self.config.workspace.check(self.T_world_tcp_of(q_to), "joint target")  # no SDK call yet
        v = self._joint_speed(speed)
        acc = min(self.config.joint_acc, self.config.max_joint_acc)
        with self._lock:
            api = self._require()
            q_from = np.asarray(self._call("get_servo_angle", api.get_servo_angle,
                                           is_radian=True), dtype=np.float64)[:6]
            self._check_joint_path(q_from, q_to)
            self._not_stopped_since(epoch, "move_to_joints")
            self._ensure_mode(MODE_POSITION)
            self._moving("set_servo_angle", api.set_servo_angle, angle=q_to.tolist(), speed=v,
                         mvacc=acc, is_radian=True, wait=True, timeout=self.config.move_timeout)

    def move_cartesian(self, waypoints: Sequence[NDArray], speed: float | None = None) -> None:
        epoch = self._stop_epoch
        if len(waypoints) == 0:
            raise InvalidInputError("move_cartesian needs at least one waypoint")
        Ts = [check_transform(T, f"waypoint {i}") for i, T in enumerate(waypoints)]
        for i, T in enumerate(Ts):  # box and table plane are convex: lines between stay inside
            self.config.workspace.check(T, f"waypoint {i}")
        v_mm = self._tcp_speed(speed) * 1000.0
        acc_mm = min(self.config.tcp_acc, self.config.max_tcp_acc) * 1000.0
        T_base_world = inv_T(self.T_world_base)
        poses = [T_to_xarm_pose(T_base_world @ T @ inv_T(C.T_LINK6_TCP)) for T in Ts]
        with self._lock:
            api = self._require()
            for i, pose in enumerate(poses):  # the controller's own IK: solve all before moving
                code, _ = api.get_inverse_kinematics(pose, input_is_radian=True,
                                                     return_is_radian=True)
                if code != 0:
                    raise UnreachableError(f"waypoint {i} at {np.round(Ts[i][:3, 3], 3).tolist()} "
                                           f"m has no IK solution on the controller (code {code})")
            self._not_stopped_since(epoch, "move_cartesian")
            self._ensure_mode(MODE_POSITION)
            for pose in poses:
                self._not_stopped_since(epoch, "move_cartesian")
                self._moving("set_position", api.set_position, x=pose[0], y=pose[1], z=pose[2],
                             roll=pose[3], pitch=pose[4], yaw=pose[5], speed=v_mm, mvacc=acc_mm,
                             is_radian=True, wait=True, timeout=self.config.move_timeout)

    def follow_trajectory(self, trajectory: JointTrajectory) -> None:
        """Stream ``trajectory`` in servo mode (mode 1, ``set_servo_angle_j``) at
        ``servo_rate_hz`` on an absolute-time schedule. Everything is checked before the first
        SDK motion call: joint limits and the workspace at every knot and along each segment, the
        peak joint speed against the cap (servo mode applies no speed limit of its own), and the
        start against the arm's joints. A late tick never skips ahead by more than one sample's
        worth of motion, so a stalled controller cannot be sent a jump. Stop ends the stream."""
        epoch = self._stop_epoch
        traj = trajectory
        if traj.dof != 6:
            raise InvalidInputError(f"the trajectory has {traj.dof} joints, the xArm6 has 6")
        qs = [self._validate_q(q, f"trajectory knot {j}") for j, q in enumerate(traj.q_knots)]
        cap = self._joint_speed(None)
        if traj.peak_speed > cap * (1 + 1e-6):
            raise InvalidInputError(f"the trajectory moves a joint at {traj.peak_speed:.2f} rad/s, "
                                    f"above the cap of {cap:.2f} rad/s")
        for j, q in enumerate(qs[1:], start=1):  # knot 0 is where the arm already is
            self.config.workspace.check(self.T_world_tcp_of(q), f"trajectory knot {j}")
        rate = float(self.config.servo_rate_hz)
        ts, q_cmd = traj.samples(1.0 / rate)
        max_step = cap / rate * 1.5
        with self._lock:
            api = self._require()
            q_now = np.asarray(self._call("get_servo_angle", api.get_servo_angle,
                                          is_radian=True), dtype=np.float64)[:6]
            gap = float(np.abs(q_cmd[0] - q_now).max())
            if gap > 0.03:
                raise InvalidInputError(f"the trajectory starts {gap:.3f} rad from the arm's "
                                        "joints (at most 0.03 rad): plan it from the current state")
            for a, b in zip(qs[:-1], qs[1:]):
                self._check_joint_path(a, b)
            self._not_stopped_since(epoch, "follow_trajectory")
            self._halt.clear()
            self._ensure_mode(MODE_SERVO)
            try:
                t0 = time.perf_counter()
                q_prev = q_now
                for t, q in zip(ts, q_cmd):
                    if self._halt.is_set() or self._lost or self._fault is not None:
                        break
                    q_send = q_prev + np.clip(q - q_prev, -max_step, max_step)
                    self._call("set_servo_angle_j", api.set_servo_angle_j, q_send.tolist(),
                               is_radian=True)
                    q_prev = q_send
                    wait = t0 + float(t) + 1.0 / rate - time.perf_counter()
                    if wait > 0:
                        self._halt.wait(wait)
            except BaseException:
                self._stop_quietly()
                raise
            finally:
                self._ready = False  # back to position mode before the next move
            if self._fault is not None:
                raise self._fault

    def set_gripper(self, width: float, force: float | None = None) -> GripperState:
        """Drive the fingers to ``width`` (m) with at most ``force`` (N; default and cap:
        ``gripper_max_force``).

        The G2 gets the force with the move (``set_gripper_g2_position(pos mm, speed,
        force %)``) and reads it back from the gripper. The G1's SDK has no force setting (the
        gripper closes at its own fixed current), so there the force only scales the synthetic
        read-out (:meth:`_g1_force_estimate`), and a force below the rated one is logged once as
        not applied."""
        epoch = self._stop_epoch
        if not np.isfinite(width):
            raise InvalidInputError(f"gripper width must be finite, got {width}")
        if force is not None and (not np.isfinite(force) or force < 0):
            raise InvalidInputError(f"gripper force must be finite and >= 0, got {force}")
        f_max = self.config.gripper_max_force
        f = f_max if force is None else min(float(force), f_max)
        w = float(np.clip(width, 0.0, C.GRIPPER_STROKE))
        with self._lock:
            api = self._require()
            self._not_stopped_since(epoch, "set_gripper")
            self._gripper_closed = w <= 0.001  # a close command (close_gripper)
            self._grip_force = f
            if self.config.gripper_model == "g2":
                pct = int(np.clip(round(100.0 * f / f_max), 1, 100))
                mm = float(np.clip(w * 1000.0, 0.0, G2_STROKE_MM))
                self._moving("set_gripper_g2_position", api.set_gripper_g2_position, mm,
                             speed=self.config.gripper_g2_speed, force=pct, wait=True,
                             timeout=self.config.gripper_timeout)
            else:
                if f < f_max and not self._g1_force_warned:
                    self._g1_force_warned = True
                    log.warning("the xArm Gripper (G1) has no force setting in the SDK: a grip "
                                "force of %.1f N is not applied (it grips at its own current)",
                                f)
                pos = round(w / C.GRIPPER_STROKE * GRIPPER_UNITS_OPEN)
                self._moving("set_gripper_position", api.set_gripper_position, pos, wait=True,
                             speed=self.config.gripper_speed,
                             timeout=self.config.gripper_timeout)
            code, err = api.get_gripper_err_code()
            if code == 0 and err:
                raise codes.gripper_error("set_gripper_position", err)
            return self._gripper_state(api)

    # --- servo streaming (teleoperation) --------------------------------------------------
    def start_servo(self) -> None:
        """Enter servo mode (mode 1) and start the steady-rate stream from the current pose."""
        with self._lock:
            api = self._require()
            if self._servo is not None and self._servo.running:
                return
            q0 = np.asarray(self._call("get_servo_angle", api.get_servo_angle, is_radian=True),
                            dtype=np.float64)[:6]
            self._ensure_mode(MODE_SERVO)
            self._servo = ServoStreamer(
                self._send_servo, q0, self.servo_limits(), on_fault=self._on_servo_fault,
                is_fatal=lambda e: self._lost or self._fault is not None
                or isinstance(e, NotConnectedError))
            self._last_servo = self._servo
            self._servo.start()

    @property
    def servo_running(self) -> bool:
        servo = self._servo
        return servo is not None and servo.running

    @property
    def servo_stream(self) -> ServoStreamer | None:
        """The running stream, else the last one (its counters: ticks, stalls, missed,
        watchdog trips, fault)."""
        return self._servo or self._last_servo

    def servo_limits(self) -> ServoLimits:
        """The caps the stream enforces (servo mode applies none of its own)."""
        c = self.config
        return ServoLimits(rate_hz=c.servo_rate_hz, max_joint_speed=self._joint_speed(None),
                           max_joint_acc=min(c.joint_acc, c.max_joint_acc),
                           watchdog_s=c.servo_watchdog_s, stall_s=c.servo_stall_s,
                           max_stalls=c.servo_max_stalls, max_missed=c.servo_max_missed)

    def servo_joints(self, q: Sequence[float] | NDArray) -> None:
        """New teleoperation target (6,) rad; checked against limits and the workspace here."""
        q_to = self._validate_q(q, "servo target")
        self.config.workspace.check(self.T_world_tcp_of(q_to), "servo target")
        self._require()
        servo = self._servo
        if servo is None or not servo.running:
            raise ArmError("servo streaming is not running: call start_servo() first")
        self._check_joint_path(servo.q_command, q_to)
        servo.set_target(q_to)

    def stop_servo(self) -> None:
        servo, self._servo = self._servo, None
        if servo is not None:
            servo.stop()
            self._ready = False  # back to position mode before the next move

    def _send_servo(self, q: Array) -> None:
        api = self._api
        if api is None or self._lost or self._fault is not None:
            raise NotConnectedError("servo stream stopped: the arm is disconnected or faulted")
        self._call("set_servo_angle_j", api.set_servo_angle_j, q.tolist(), is_radian=True)

    def _on_servo_fault(self, e: BaseException) -> None:
        log.error("servo stream failed (%s); stopping the arm", e)
        threading.Thread(target=self._stop_quietly, daemon=True).start()

    # --- stop -----------------------------------------------------------------------------
    def stop(self) -> None:
        """Halt at once (SDK ``emergency_stop``: state 4). Works from any thread, without the
        command lock, so it can interrupt a blocking move; a motion waiting for the lock (or
        being checked) when Stop is pressed never starts."""
        self._stop_epoch += 1
        self._halt.set()
        servo = self._servo
        if servo is not None:
            servo.stop(join_timeout=0.5)
        self._servo = None
        api = self._api
        if api is None:
            return
        self._ready = False
        if not api.connected:
            self._lost = True
            return
        api.emergency_stop()

"""A fake xArm controller speaking the SDK side of ``xarm.wrapper.XArmAPI``.

It has the SDK's method names and signatures (checked against the real SDK when it is installed,
see ``test_real_driver.py``), records every call, and answers with the SDK's documented codes
(``xarm/x3/code.py``): 0 success, 1 controller error present, -1 not connected, -2 not ready
(motors not enabled / error not cleared), 9 state not ready to move (stopped, state 4).
Joint and Cartesian moves change its joint angles at once; Cartesian targets go through a small
numerical IK on the same flange kinematics the driver uses. Misuse the real controller would
reject or misbehave on (servo commands outside mode 1) is collected in ``violations``.
"""

from __future__ import annotations

import threading
import time
from typing import Any, Callable

import numpy as np
from scipy.optimize import least_squares

from robots.xarm6.real.geometry import T_base_flange, T_to_xarm_pose, xarm_pose_to_T

MOTION_CALLS = ("set_servo_angle", "set_position", "set_servo_angle_j", "set_servo_cartesian")


class FakeXArmAPI:
    def __init__(self, port: Any = None, is_radian: bool = False, do_not_open: bool = False,
                 **kwargs: Any) -> None:
        self.port = port
        self.is_radian = is_radian
        self.calls: list[tuple[str, tuple, dict, float]] = []
        self.violations: list[str] = []
        self._connected = False
        self._enabled = False
        self._state = 4
        self._mode = 0
        self._error_code = 0
        self._warn_code = 0
        self.q = np.array([0.0, -0.3, -0.6, 0.0, 0.9, 0.0])
        self.gripper_pos = 850.0
        self.gripper_obstacle_pos: float | None = None  # an object blocks closing here
        self.gripper_target = 850.0  # the last commanded position (units)
        self.gripper_force_pct = 0  # G2: the force read-out (% of rated)
        self.gripper_status_supported = True  # firmware >= 3.4.3 answers get_gripper_status
        self._lose_object_at: float | None = None
        self.gripper_err = 0
        self.move_delay_s = 0.0
        self.reachable = True
        self.refuse_connect = False
        self._conn_cbs: list[Callable[[dict], None]] = []
        self._err_cbs: list[Callable[[dict], None]] = []
        self._lock = threading.Lock()
        self._stop_evt = threading.Event()
        if not do_not_open:
            self.connect()

    # --- bookkeeping ----------------------------------------------------------------------
    def _rec(self, name: str, *args: Any, **kwargs: Any) -> None:
        with self._lock:
            self.calls.append((name, args, kwargs, time.perf_counter()))

    def names(self) -> list[str]:
        return [c[0] for c in self.calls]

    def calls_to(self, name: str) -> list[tuple[str, tuple, dict, float]]:
        return [c for c in self.calls if c[0] == name]

    def _move_code(self) -> int:
        if not self._connected:
            return -1
        if self._error_code:
            return 1
        if not self._enabled:
            return -2
        if self._state in (4, 5):
            return 9
        return 0

    # --- test controls (what the hardware would do) ---------------------------------------
    def inject_error(self, code: int) -> None:
        """The controller raises an error (e.g. 31 collision): it stops and reports it."""
        self._error_code = int(code)
        self._state = 4
        for cb in list(self._err_cbs):
            cb({"error_code": self._error_code, "warn_code": self._warn_code})

    def lose_object_after(self, seconds: float) -> None:
        """The held object slips out ``seconds`` from now: the fingers then close on to their
        target (what a position-controlled gripper does once nothing is between them)."""
        self._lose_object_at = time.perf_counter() + float(seconds)

    def _gripper_tick(self) -> None:
        if self._lose_object_at is not None and time.perf_counter() >= self._lose_object_at:
            self._lose_object_at = None
            self.gripper_obstacle_pos = None
            self.gripper_pos = self.gripper_target
            self.gripper_force_pct = 0

    def drop_connection(self) -> None:
        """The Ethernet cable is pulled."""
        self._connected = False
        for cb in list(self._conn_cbs):
            cb({"connected": False, "reported": False})

    # --- connection -----------------------------------------------------------------------
    def connect(self, port: Any = None, baudrate: Any = None, timeout: Any = None,
                axis: Any = None, **kwargs: Any) -> None:
        self._rec("connect", port)
        if not self.refuse_connect:
            self._connected = True

    def disconnect(self) -> None:
        self._rec("disconnect")
        self._connected = False

    @property
    def connected(self) -> bool:
        return self._connected

    @property
    def error_code(self) -> int:
        return self._error_code

    @property
    def warn_code(self) -> int:
        return self._warn_code

    @property
    def state(self) -> int:
        return self._state

    @property
    def mode(self) -> int:
        return self._mode

    @property
    def realtime_joint_speeds(self) -> list[float]:
        return [0.0] * 7

    def register_connect_changed_callback(self, callback: Any = None) -> bool:
        self._rec("register_connect_changed_callback")
        self._conn_cbs.append(callback)
        return True

    def register_error_warn_changed_callback(self, callback: Any = None) -> bool:
        self._rec("register_error_warn_changed_callback")
        self._err_cbs.append(callback)
        return True

    def release_connect_changed_callback(self, callback: Any = None) -> bool:
        self._conn_cbs = [c for c in self._conn_cbs if c != callback]
        return True

    def release_error_warn_changed_callback(self, callback: Any = None) -> bool:
        self._err_cbs = [c for c in self._err_cbs if c != callback]
        return True

    # --- states and modes -----------------------------------------------------------------
    def motion_enable(self, enable: bool = True, servo_id: Any = None) -> int:
        self._rec("motion_enable", enable=enable)
        if not self._connected:
            return -1
        self._enabled = bool(enable)
        return 0

    def set_mode(self, mode: int = 0, detection_param: int = 0) -> int:
        self._rec("set_mode", mode)
        if not self._connected:
            return -1
        self._mode = int(mode)
        return 0

    def set_state(self, state: int = 0) -> int:
        self._rec("set_state", state)
        if not self._connected:
            return -1
        if state == 0 and (self._error_code or not self._enabled):
            return 1 if self._error_code else -2
        self._state = 1 if state == 0 else int(state)
        if state == 4:
            self._stop_evt.set()
        else:
            self._stop_evt.clear()
        return 0

    def clean_error(self) -> int:
        self._rec("clean_error")
        self._error_code = 0
        return 0

    def clean_warn(self) -> int:
        self._rec("clean_warn")
        self._warn_code = 0
        return 0

    def emergency_stop(self) -> None:
        self._rec("emergency_stop")
        if self._connected:
            self._state = 4
            self._stop_evt.set()

    def set_tcp_offset(self, offset: Any, is_radian: Any = None, wait: bool = True,
                       **kwargs: Any) -> int:
        self._rec("set_tcp_offset", offset, is_radian=is_radian)
        return 0 if self._connected else -1

    # --- motion ---------------------------------------------------------------------------
    def _wait_motion(self) -> int:
        if self.move_delay_s > 0 and self._stop_evt.wait(self.move_delay_s):
            return 9  # stopped during the move
        return 0

    def set_servo_angle(self, servo_id: Any = None, angle: Any = None, speed: Any = None,
                        mvacc: Any = None, mvtime: Any = None, relative: bool = False,
                        is_radian: Any = None, wait: bool = False, timeout: Any = None,
                        radius: Any = None, **kwargs: Any) -> int:
        self._rec("set_servo_angle", angle=angle, speed=speed, mvacc=mvacc, is_radian=is_radian,
                  wait=wait)
        code = self._move_code()
        if code:
            return code
        if self._mode != 0:
            self.violations.append(f"set_servo_angle in mode {self._mode}")
        q = np.asarray(angle, dtype=np.float64)[:6]
        self.q = q if is_radian else np.deg2rad(q)
        return self._wait_motion()

    def _ik(self, pose: Any) -> tuple[np.ndarray, bool]:
        T_goal = xarm_pose_to_T(pose)

        def residual(q: np.ndarray) -> np.ndarray:
            T = T_base_flange(q)
            return np.concatenate([T[:3, 3] - T_goal[:3, 3],
                                   0.3 * (T[:3, :3] - T_goal[:3, :3]).ravel()])

        sol = least_squares(residual, self.q, xtol=1e-12, ftol=1e-12)
        return sol.x, bool(self.reachable and np.linalg.norm(residual(sol.x)) < 1e-4)

    def get_inverse_kinematics(self, pose: Any, input_is_radian: Any = None,
                               return_is_radian: Any = None, limited: bool = True,
                               ref_angles: Any = None) -> tuple[int, list[float]]:
        self._rec("get_inverse_kinematics", pose)
        q, ok = self._ik(pose)
        return (0, q.tolist()) if ok else (APIState_NO_SOLUTION, [])

    def set_position(self, x: Any = None, y: Any = None, z: Any = None, roll: Any = None,
                     pitch: Any = None, yaw: Any = None, radius: Any = None, speed: Any = None,
                     mvacc: Any = None, mvtime: Any = None, relative: bool = False,
                     is_radian: Any = None, wait: bool = False, timeout: Any = None,
                     **kwargs: Any) -> int:
        self._rec("set_position", x=x, y=y, z=z, roll=roll, pitch=pitch, yaw=yaw, speed=speed,
                  mvacc=mvacc, is_radian=is_radian, wait=wait)
        code = self._move_code()
        if code:
            return code
        q, ok = self._ik([x, y, z, roll, pitch, yaw])
        if not ok:
            self._warn_code = 14
            return 2
        self.q = q
        return self._wait_motion()

    def set_servo_angle_j(self, angles: Any, speed: Any = None, mvacc: Any = None,
                          mvtime: Any = None, is_radian: Any = None, **kwargs: Any) -> int:
        self._rec("set_servo_angle_j", list(angles), is_radian=is_radian)
        code = self._move_code()
        if code:
            return code
        if self._mode != 1:
            self.violations.append(f"set_servo_angle_j in mode {self._mode}")
            return 0
        self.q = np.asarray(angles, dtype=np.float64)[:6]
        return 0

    def set_servo_cartesian(self, mvpose: Any, speed: Any = None, mvacc: Any = None,
                            mvtime: int = 0, is_radian: Any = None, is_tool_coord: bool = False,
                            **kwargs: Any) -> int:
        self._rec("set_servo_cartesian", list(mvpose))
        return self._move_code()

    # --- readout --------------------------------------------------------------------------
    def get_servo_angle(self, servo_id: Any = None, is_radian: Any = None,
                        is_real: bool = False) -> tuple[int, list[float]]:
        self._rec("get_servo_angle")
        if not self._connected:
            return -1, []
        return 0, [*self.q.tolist(), 0.0]

    def get_position(self, is_radian: Any = None) -> tuple[int, list[float]]:
        self._rec("get_position")
        if not self._connected:
            return -1, []
        return 0, T_to_xarm_pose(T_base_flange(self.q))

    # --- gripper --------------------------------------------------------------------------
    def set_gripper_enable(self, enable: Any, **kwargs: Any) -> int:
        self._rec("set_gripper_enable", enable)
        return 0 if self._connected else -1

    def set_gripper_mode(self, mode: Any, **kwargs: Any) -> int:
        self._rec("set_gripper_mode", mode)
        return 0 if self._connected else -1

    def set_gripper_speed(self, speed: Any, **kwargs: Any) -> int:
        self._rec("set_gripper_speed", speed)
        return 0 if self._connected else -1

    def set_gripper_position(self, pos: Any, wait: bool = False, speed: Any = None,
                             auto_enable: bool = False, timeout: Any = None,
                             **kwargs: Any) -> int:
        self._rec("set_gripper_position", pos, wait=wait, speed=speed)
        code = self._move_code()
        if code:
            return code
        self._grip_to(float(pos), 0)
        return 0

    def _grip_to(self, target: float, force_pct: int) -> None:
        self.gripper_target = target
        if self.gripper_obstacle_pos is not None and target < self.gripper_obstacle_pos:
            self.gripper_pos = self.gripper_obstacle_pos
            self.gripper_force_pct = force_pct
        else:
            self.gripper_pos = target
            self.gripper_force_pct = 0

    def get_gripper_position(self, **kwargs: Any) -> tuple[int, float | None]:
        self._rec("get_gripper_position")
        self._gripper_tick()
        return (0, self.gripper_pos) if self._connected else (-1, None)

    def get_gripper_status(self) -> tuple[int, int]:
        """Status & 3: 0 stopped, 1 moving, 2 stopped on an object (grasp state)."""
        self._rec("get_gripper_status")
        self._gripper_tick()
        if not self._connected:
            return -1, 0
        if not self.gripper_status_supported:
            return 10, 0
        return 0, 2 if self.gripper_pos > self.gripper_target + 1 else 0

    # --- xArm Gripper G2 ------------------------------------------------------------------
    def set_gripper_g2_position(self, pos: Any, speed: Any = 100, force: Any = 50,
                                wait: bool = False, timeout: Any = None, **kwargs: Any) -> int:
        self._rec("set_gripper_g2_position", pos, speed=speed, force=force, wait=wait)
        code = self._move_code()
        if code:
            return code
        self._grip_to(float(pos) * 10.0, int(min(max(1, force), 100)))
        return 0

    def get_gripper_g2_position(self, **kwargs: Any) -> tuple[int, float | None]:
        self._rec("get_gripper_g2_position")
        self._gripper_tick()
        return (0, self.gripper_pos / 10.0) if self._connected else (-1, None)

    def set_rs485_data(self, datas: Any, min_res_len: int = 0, target: str = "robot",
                       protocol: str = "modbus_rtu", use_503_port: bool = False,
                       **kwargs: Any) -> tuple[int, list[int]]:
        """Modbus RTU on the tool RS-485: answers the G2's force register read (id 8,
        function 3, address 0x0500) with ``gripper_force_pct``."""
        frame = list(datas)
        self._rec("set_rs485_data", frame, min_res_len=min_res_len)
        self._gripper_tick()
        if not self._connected:
            return -1, []
        if frame == [0x08, 0x03, 0x05, 0x00, 0x00, 0x01]:
            f = int(self.gripper_force_pct)
            return 0, [0x08, 0x03, 0x02, f // 256, f % 256]
        return 10, []

    def get_gripper_err_code(self, **kwargs: Any) -> tuple[int, int]:
        self._rec("get_gripper_err_code")
        return (0, self.gripper_err) if self._connected else (-1, 0)


# get_inverse_kinematics with no solution: the controller answers "result invalid" (10).
APIState_NO_SOLUTION = 10

"""Servo streaming for teleoperation: a thread that sends joint commands at a steady rate.

The operator's targets arrive irregularly (browser messages, ~30 Hz, with gaps); an arm's servo
mode (the xArm's mode 1, ``set_servo_angle_j``; the twin's position servos) wants a steady
stream, and applies no speed limit of its own (xArm-Python-SDK issues #30, #78, #93): whatever
is sent is reached as fast as the joints can. :class:`ServoStreamer` therefore keeps the latest
target and, on every tick of an absolute-time schedule, sends one command that moves towards it
under the caps of :class:`ServoLimits`, computed here:

- **speed and acceleration**: each joint follows a trapezoidal profile, braking in time to stop
  at the target (never past it); a new target mid-motion changes speed at most at the cap (the
  one tick that lands on the target may change it by up to twice ``max_joint_acc * dt``: 0.06
  rad/s at 100 Hz and 3 rad/s^2);
- **watchdog**: with no new target for ``watchdog_s`` (a dropped browser, a frozen page), the
  stream brakes to rest at the acceleration cap and holds there;
- **stalls**: a send that takes longer than ``stall_s`` (``set_servo_angle_j`` has been seen to
  block ~190 ms, issue #154) is counted; the command never jumps to catch up (the schedule
  re-anchors; the next command is one capped step on); ``max_stalls`` in a row are a fault;
- **lost commands**: a send that raises is retried with the same command on the next tick;
  ``max_missed`` in a row are a fault.

A fault stops the stream and is reported once through ``on_fault`` (the driver then stops the
arm). :meth:`ServoStreamer.stop` is safe from any thread.
"""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from teleograsp.core.errors import ArmError, InvalidInputError

log = logging.getLogger(__name__)

Array = NDArray[np.float64]


@dataclass(frozen=True)
class ServoLimits:
    """The caps :class:`ServoStreamer` enforces.

    Attributes:
        rate_hz: commands per second.
        max_joint_speed: rad/s, per joint.
        max_joint_acc: rad/s^2, per joint.
        watchdog_s: with no new target for this long the stream brakes to rest.
        stall_s: a send slower than this is a stall.
        max_stalls: this many stalls in a row stop the stream (the link does not keep up).
        max_missed: this many failed sends in a row stop the stream.
    """

    rate_hz: float = 100.0
    max_joint_speed: float = 1.0
    max_joint_acc: float = 3.0
    watchdog_s: float = 0.25
    stall_s: float = 0.1
    max_stalls: int = 5
    max_missed: int = 3

    def __post_init__(self) -> None:
        if not (np.isfinite(self.rate_hz) and 1.0 <= self.rate_hz <= 1000.0):
            raise InvalidInputError(f"servo rate must be within 1..1000 Hz, got {self.rate_hz}")
        for name in ("max_joint_speed", "max_joint_acc", "watchdog_s", "stall_s"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise InvalidInputError(f"servo {name} must be positive, got {v}")
        if self.max_stalls < 1 or self.max_missed < 1:
            raise InvalidInputError("servo max_stalls and max_missed must be at least 1")


def capped_step(q: Array, v: Array, target: Array, vmax: float, amax: float,
                dt: float) -> tuple[Array, Array]:
    """One tick of the trapezoidal follower: ``(q_next, v_next)``.

    Each joint moves towards ``target`` at no more than ``vmax`` and changes speed by no more
    than ``amax * dt``, with the speed bounded by what still lets it stop at the target
    (discrete braking: ``v^2 / (2 a) + v dt / 2 <= distance``). The last step lands exactly.
    """
    err = target - q
    dist = np.abs(err)
    v_stop = amax * (-0.5 * dt + np.sqrt(0.25 * dt * dt + 2.0 * dist / amax))
    v_des = np.sign(err) * np.minimum(vmax, v_stop)
    v_next = np.clip(v_des, v - amax * dt, v + amax * dt)
    # within one slow step of the target (slow already, or this step would reach it): land on
    # it (this step's speed dist/dt <= amax*dt, the next 0)
    step = v_next * dt
    reaches = ((dist > 0) & (np.sign(step) == np.sign(err)) & (np.abs(step) >= dist)
               & (np.abs(v_next) <= amax * dt))
    land = (dist <= amax * dt * dt) & ((np.abs(v) <= amax * dt) | reaches)
    q_next = np.where(land, target, q + step)
    v_next = np.where(land, 0.0, v_next)
    return q_next, v_next


def braking_point(q: Array, v: Array, amax: float, dt: float) -> Array:
    """Where each joint comes to rest from speed ``v`` braking at ``amax`` (discrete ticks)."""
    return q + np.sign(v) * (v * v / (2.0 * amax) + np.abs(v) * dt / 2.0)


class ServoStreamer:
    """Steady-rate joint stream under :class:`ServoLimits`.

    Args:
        send: called with q (6,) rad once per tick from the streaming thread.
        q_start: (6,) the joint angles the stream starts from (the arm's, at rest).
        limits: rate and caps.
        on_fault: called once with the exception after a fault; the stream has stopped.
        is_fatal: whether a failed send is a fault at once (a lost connection, a controller
            error) rather than a lost command worth one more try.
    """

    def __init__(self, send: Callable[[Array], None], q_start: ArrayLike, limits: ServoLimits,
                 on_fault: Callable[[BaseException], None] | None = None,
                 is_fatal: Callable[[BaseException], bool] | None = None) -> None:
        self._send = send
        self._is_fatal = is_fatal or (lambda e: False)
        self.limits = limits
        self._dt = 1.0 / float(limits.rate_hz)
        self._on_fault = on_fault
        self._lock = threading.Lock()
        self._q_cmd = np.asarray(q_start, dtype=np.float64).reshape(6).copy()
        self._v_cmd = np.zeros(6)
        self._q_target = self._q_cmd.copy()
        self._t_target = time.perf_counter()
        self._tripped = False
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.ticks = 0
        self.watchdog_trips = 0
        self.stalls = 0
        self.missed = 0
        self.max_send_s = 0.0
        self.fault: BaseException | None = None

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    @property
    def q_command(self) -> Array:
        """The last command sent (6,) rad."""
        with self._lock:
            return self._q_cmd.copy()

    @property
    def at_rest(self) -> bool:
        with self._lock:
            return bool(np.all(self._v_cmd == 0.0))

    def set_target(self, q: ArrayLike) -> None:
        """New joint target (6,) rad (already validated by the caller: limits, workspace)."""
        with self._lock:
            self._q_target = np.asarray(q, dtype=np.float64).reshape(6).copy()
            self._t_target = time.perf_counter()
            self._tripped = False

    def start(self) -> None:
        if self.running:
            return
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="servo-stream", daemon=True)
        self._thread.start()

    def stop(self, join_timeout: float = 1.0) -> None:
        """Stop the stream (idempotent; safe from any thread, including the stream's own)."""
        self._stop.set()
        t = self._thread
        if t is not None and t is not threading.current_thread():
            t.join(join_timeout)
        self._thread = None

    def _next(self) -> tuple[Array, Array]:
        lim = self.limits
        with self._lock:
            if not self._tripped and time.perf_counter() - self._t_target > lim.watchdog_s:
                self._tripped = True
                if np.any(self._v_cmd != 0.0) or np.any(self._q_target != self._q_cmd):
                    self.watchdog_trips += 1
                    log.warning("servo: no target for %.2f s; braking to rest", lim.watchdog_s)
                rest = braking_point(self._q_cmd, self._v_cmd, lim.max_joint_acc, self._dt)
                # a joint already braking onto its target stops there, not past it
                ahead = (np.sign(self._q_target - self._q_cmd) == np.sign(self._v_cmd)) & (
                    np.abs(self._q_target - self._q_cmd) <= np.abs(rest - self._q_cmd))
                self._q_target = np.where(ahead, self._q_target, rest)
            return capped_step(self._q_cmd, self._v_cmd, self._q_target, lim.max_joint_speed,
                               lim.max_joint_acc, self._dt)

    def _fail(self, e: BaseException) -> None:
        self.fault = e
        self._stop.set()
        if self._on_fault is not None:
            self._on_fault(e)

    def _run(self) -> None:
        lim = self.limits
        t_next = time.perf_counter()
        stalls_in_row = missed_in_row = 0
        while not self._stop.is_set():
            q, v = self._next()
            t0 = time.perf_counter()
            try:
                self._send(q)
            except Exception as e:  # a lost command: the same one goes again next tick
                self.missed += 1
                missed_in_row += 1
                if self._is_fatal(e):
                    self._fail(e)
                    return
                log.warning("servo: a command failed (%s); %d in a row", e, missed_in_row)
                if missed_in_row >= lim.max_missed:
                    self._fail(ArmError(f"servo stream stopped: {missed_in_row} commands in a "
                                        f"row failed (last: {e})"))
                    return
            else:
                missed_in_row = 0
                with self._lock:
                    self._q_cmd, self._v_cmd = q, v
                self.ticks += 1
            took = time.perf_counter() - t0
            self.max_send_s = max(self.max_send_s, took)
            if took > lim.stall_s:
                self.stalls += 1
                stalls_in_row += 1
                log.warning("servo: a command took %.0f ms (stall %d in a row)", 1000 * took,
                            stalls_in_row)
                if stalls_in_row >= lim.max_stalls:
                    self._fail(ArmError(f"servo stream stopped: {stalls_in_row} commands in a "
                                        f"row took over {1000 * lim.stall_s:.0f} ms"))
                    return
            else:
                stalls_in_row = 0
            t_next += self._dt
            now = time.perf_counter()
            if t_next < now - 2 * self._dt:  # fell behind (a stall): re-anchor, never catch up
                t_next = now
            self._stop.wait(max(0.0, t_next - now))

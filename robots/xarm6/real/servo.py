"""Servo streaming for teleoperation: a thread that sends joint targets at a steady rate.

The operator's targets arrive irregularly (browser messages, ~30 Hz, with gaps); the xArm's servo
mode (mode 1, ``set_servo_angle_j``) wants a steady stream. :class:`ServoStreamer` keeps the latest
target, and on every tick of an absolute-time schedule sends one command that moves at most
``max_step`` rad per joint towards it (the joint speed cap). A watchdog holds the arm still when
targets stop coming, and any exception in ``send`` stops the stream and is reported once.
"""

from __future__ import annotations

import threading
import time
from typing import Callable

import numpy as np
from numpy.typing import NDArray

from teleograsp.core.errors import InvalidInputError

Array = NDArray[np.float64]


class ServoStreamer:
    """Steady-rate joint-target stream.

    Args:
        send: called with q (6,) rad once per tick from the streaming thread.
        q_start: (6,) the joint angles the stream starts from.
        rate_hz: ticks per second.
        max_joint_speed: rad/s; each tick moves a joint at most ``max_joint_speed / rate_hz``.
        watchdog_s: with no new target for this long the stream holds at the last command.
        on_fault: called once with the exception if ``send`` raises; the stream then stops.
    """

    def __init__(self, send: Callable[[Array], None], q_start: Array, rate_hz: float,
                 max_joint_speed: float, watchdog_s: float,
                 on_fault: Callable[[BaseException], None] | None = None) -> None:
        if not (np.isfinite(rate_hz) and 1.0 <= rate_hz <= 1000.0):
            raise InvalidInputError(f"servo rate must be within 1..1000 Hz, got {rate_hz}")
        self._send = send
        self._dt = 1.0 / float(rate_hz)
        self._max_step = float(max_joint_speed) * self._dt
        self._watchdog_s = float(watchdog_s)
        self._on_fault = on_fault
        self._lock = threading.Lock()
        self._q_cmd = np.asarray(q_start, dtype=np.float64).reshape(6).copy()
        self._q_target = self._q_cmd.copy()
        self._t_target = time.perf_counter()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.ticks = 0
        self.watchdog_trips = 0
        self.fault: BaseException | None = None

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    @property
    def q_command(self) -> Array:
        with self._lock:
            return self._q_cmd.copy()

    def set_target(self, q: Array) -> None:
        """New joint target (6,) rad (already validated by the driver)."""
        with self._lock:
            self._q_target = np.asarray(q, dtype=np.float64).reshape(6).copy()
            self._t_target = time.perf_counter()

    def start(self) -> None:
        if self.running:
            return
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="xarm-servo", daemon=True)
        self._thread.start()

    def stop(self, join_timeout: float = 1.0) -> None:
        """Stop the stream (idempotent; safe from any thread, including the stream's own)."""
        self._stop.set()
        t = self._thread
        if t is not None and t is not threading.current_thread():
            t.join(join_timeout)
        self._thread = None

    def _step(self) -> Array:
        with self._lock:
            if time.perf_counter() - self._t_target > self._watchdog_s:
                if not np.array_equal(self._q_target, self._q_cmd):
                    self.watchdog_trips += 1
                self._q_target = self._q_cmd.copy()  # hold still
            delta = np.clip(self._q_target - self._q_cmd, -self._max_step, self._max_step)
            self._q_cmd = self._q_cmd + delta
            return self._q_cmd.copy()

    def _run(self) -> None:
        t_next = time.perf_counter()
        while not self._stop.is_set():
            q = self._step()
            try:
                self._send(q)
            except BaseException as e:  # noqa: BLE001 - reported through on_fault
                self.fault = e
                self._stop.set()
                if self._on_fault is not None:
                    self._on_fault(e)
                return
            self.ticks += 1
            t_next += self._dt
            now = time.perf_counter()
            if t_next < now - 5 * self._dt:  # fell far behind (machine stalled): re-anchor
                t_next = now
            self._stop.wait(max(0.0, t_next - now))

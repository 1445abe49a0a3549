"""FK/IK behind one lock, for a session whose gizmo, worker thread and UIs all ask at once."""

from __future__ import annotations

import threading

import numpy as np
from numpy.typing import ArrayLike, NDArray

from robots.kinematics import IKResultLike, Kinematics
from robots.xarm6 import constants as C
from webteleop import motion


class LockedKinematics:
    """Serialises FK/IK calls (the mink solver is not thread-safe, and the gizmo, the worker
    and a second UI may all ask at once)."""

    def __init__(self, kin: Kinematics, shoulder: tuple[float, float, float] = (0.0, 0.0, 0.267),
                 reach: float = C.REACH + 0.17) -> None:
        self.inner = kin
        self._lock = threading.Lock()
        self._shoulder = np.asarray(shoulder)
        self._reach = reach

    def fk(self, q: ArrayLike) -> NDArray[np.float64]:
        with self._lock:
            return np.asarray(self.inner.fk(q), dtype=np.float64)

    def ik(self, T_world_tcp_target: ArrayLike, q_init: ArrayLike | None = None,
           position_only: bool = False, max_iters: int | None = None) -> IKResultLike:
        with self._lock:
            if max_iters is None:
                return self.inner.ik(T_world_tcp_target, q_init, position_only=position_only)
            return self.inner.ik(T_world_tcp_target, q_init, position_only=position_only,
                                 max_iters=max_iters)

    def solve_or_raise(self, T_world_tcp_target: ArrayLike,
                       q_init: ArrayLike | None = None, position_only: bool = False,
                       what: str = "target") -> NDArray[np.float64]:
        """Joints (6,) for the target or :class:`UnreachableError` naming ``what`` (the
        kinematics' own solver with its retries when it has one)."""
        own = getattr(self.inner, "solve_or_raise", None)
        if callable(own):
            with self._lock:
                return np.asarray(own(T_world_tcp_target, q_init, position_only, what=what),
                                  dtype=np.float64)
        q0 = np.zeros(6) if q_init is None else np.asarray(q_init, dtype=np.float64)
        return motion.solve(self, np.asarray(T_world_tcp_target, dtype=np.float64), q0, what)

    def reach_error(self, T_world_tcp: NDArray[np.float64]) -> str | None:
        """Why the target is geometrically out of reach (the kinematics' own test if it has
        one, else the TCP's distance from the shoulder), or None."""
        own = getattr(self.inner, "reach_error", None)
        if callable(own):
            with self._lock:
                out = own(T_world_tcp)
            return None if out is None else str(out)
        d = float(np.linalg.norm(T_world_tcp[:3, 3] - self._shoulder))
        if d > self._reach:
            return f"the TCP would be {d:.2f} m from the shoulder (reach {self._reach:.2f} m)"
        return None

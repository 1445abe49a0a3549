"""Time parameterisation of joint-space paths: a trapezoidal speed profile with smooth
(smoothstep) ramps, so velocity is continuous and its peak is exactly the cap.

A path is a polyline of joint points q_0..q_n (n+1, 6). Each segment gets a nominal duration
from the caps (joint speed, TCP speed, TCP turn rate), the path parameter u (nominal time)
follows the profile u(t), and q(t) interpolates linearly in u. The peak joint speed then never
exceeds the cap the segment durations were computed from.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

RAMP_TIME = 0.25  # s, longest smooth ramp up/down


@dataclass(frozen=True)
class SpeedProfile:
    """Travel ``length`` (in nominal seconds) at peak rate 1 with smooth ramps of ``ramp`` s.

    ``duration`` = length + ramp; position u(t) runs 0..length.
    """

    length: float
    ramp: float

    @classmethod
    def make(cls, length: float, ramp_max: float = RAMP_TIME) -> SpeedProfile:
        length = max(float(length), 0.0)
        return cls(length, min(ramp_max, length))

    @property
    def duration(self) -> float:
        return self.length + self.ramp

    def __call__(self, t: float) -> tuple[float, float]:
        """(u, du/dt) at time t (s)."""
        L, a = self.length, self.ramp
        if L <= 0.0:
            return 0.0, 0.0
        T = L + a
        t = min(max(t, 0.0), T)
        if a <= 0.0:
            return t, 1.0

        def ramp_pos(x: float) -> float:  # integral of smoothstep over [0, x], times a
            return a * (x**3 - 0.5 * x**4)

        if t < a:
            x = t / a
            return ramp_pos(x), 3 * x * x - 2 * x**3
        if t > T - a:
            x = (T - t) / a
            return L - ramp_pos(x), 3 * x * x - 2 * x**3
        return ramp_pos(1.0) + (t - a), 1.0


@dataclass(frozen=True)
class JointTrajectory:
    """A timed joint path: knots q (n+1, 6) at nominal times u_knots (n+1,), profile."""

    q_knots: NDArray[np.float64]
    u_knots: NDArray[np.float64]
    profile: SpeedProfile

    @property
    def duration(self) -> float:
        return self.profile.duration

    def sample(self, t: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(q, dq) (6,), (6,) at time t (s)."""
        u, du = self.profile(t)
        uk = self._u_list
        if len(uk) < 2 or uk[-1] <= 0.0:
            return self.q_knots[-1].copy(), np.zeros(self.q_knots.shape[1])
        i = min(max(bisect.bisect_right(uk, u) - 1, 0), len(uk) - 2)
        h = uk[i + 1] - uk[i]
        q0, q1 = self.q_knots[i], self.q_knots[i + 1]
        if h <= 0.0:
            return q1.copy(), np.zeros(q1.shape[0])
        dq_du = (q1 - q0) / h
        return q0 + (u - uk[i]) * dq_du, dq_du * du

    @property
    def _u_list(self) -> list[float]:
        cached = self.__dict__.get("_u_cache")
        if cached is None:
            cached = [float(x) for x in self.u_knots]
            object.__setattr__(self, "_u_cache", cached)
        return cached


def time_parameterize(q_knots: NDArray, joint_speed: float,
                      seg_min_time: NDArray | None = None,
                      ramp_max: float = RAMP_TIME) -> JointTrajectory:
    """Timed trajectory through ``q_knots`` (n+1, 6) with every joint within ``joint_speed``
    (rad/s); ``seg_min_time`` (n,) adds per-segment lower bounds (e.g. from a TCP speed cap).
    """
    q = np.asarray(q_knots, dtype=np.float64)
    if q.ndim != 2 or q.shape[0] < 1:
        raise ValueError(f"q_knots must be (n+1, dof), got {q.shape}")
    if q.shape[0] == 1:
        q = np.vstack([q, q])
    seg = np.abs(np.diff(q, axis=0)).max(axis=1) / joint_speed
    if seg_min_time is not None:
        seg = np.maximum(seg, np.asarray(seg_min_time, dtype=np.float64))
    u = np.concatenate([[0.0], np.cumsum(seg)])
    return JointTrajectory(q, u, SpeedProfile.make(float(u[-1]), ramp_max))

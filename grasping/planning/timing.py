"""Time parameterisation of a joint path: a quintic per segment, bounded by the slowest joint.

Between consecutive joint waypoints ``q_a -> q_b`` every joint follows the same normalised
quintic ``s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5`` (zero velocity and acceleration at both ends,
so the path is the straight joint-space line and the motion is smooth). Its peak velocity is
``15/8 * |dq| / T`` and its peak acceleration ``10 / sqrt(3) * |dq| / T^2``, so the segment time

    T = max(15/8 * max_j |dq_j| / v_max, sqrt(10 / sqrt(3) * max_j |dq_j| / a_max), T_min)

keeps every joint within the speed limit ``v_max`` (the xArm6's pi rad/s by default) and the
acceleration limit ``a_max``; the joint with the largest move sets the time.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from grasping.errors import InvalidInputError
from robots.xarm6 import constants as C

Array = NDArray[np.float64]
PEAK_VEL = 15.0 / 8.0
PEAK_ACC = 10.0 / np.sqrt(3.0)


@dataclass(frozen=True)
class JointTrajectory:
    """A timed joint trajectory sampled every ``dt``.

    Attributes:
        t: (K,) seconds from the start.
        q: (K, 6) joint positions (rad).
        qd: (K, 6) joint velocities (rad/s).
        knot_times: (S + 1,) the time at each joint waypoint (the arm is at rest there).
        knots: (S + 1, 6) the joint waypoints.
    """

    t: Array
    q: Array
    qd: Array
    knot_times: Array
    knots: Array

    @property
    def duration(self) -> float:
        return float(self.knot_times[-1])

    @property
    def peak_speed(self) -> float:
        """Largest joint speed anywhere on the trajectory (rad/s)."""
        return float(np.abs(self.qd).max()) if self.qd.size else 0.0

    def sample(self, time_s: float) -> Array:
        """Joint positions (6,) at ``time_s`` (clamped to the trajectory)."""
        ts = float(np.clip(time_s, 0.0, self.duration))
        k = int(np.clip(np.searchsorted(self.knot_times, ts, side="right") - 1, 0,
                        len(self.knots) - 2))
        T = self.knot_times[k + 1] - self.knot_times[k]
        tau = 0.0 if T <= 0 else (ts - self.knot_times[k]) / T
        s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
        return self.knots[k] + s * (self.knots[k + 1] - self.knots[k])


def segment_time(dq: NDArray, v_max: float, a_max: float, t_min: float = 0.05) -> float:
    """Least duration (s) of a quintic segment moving the joints by ``dq`` (6,)."""
    d = float(np.abs(dq).max())
    if d < 1e-12:
        return 0.0
    return max(PEAK_VEL * d / v_max, float(np.sqrt(PEAK_ACC * d / a_max)), t_min)


def time_parameterize(knots: NDArray, v_max: float = C.JOINT_SPEED_LIMIT, a_max: float = 10.0,
                      dt: float = 0.01) -> JointTrajectory:
    """Quintic segments through ``knots`` (S + 1, 6), stopping at each, sampled every ``dt``.

    Raises:
        InvalidInputError: non-finite knots or non-positive limits.
    """
    Q = np.asarray(knots, dtype=np.float64)
    if Q.ndim != 2 or Q.shape[0] < 1 or not np.all(np.isfinite(Q)):
        raise InvalidInputError(f"knots must be a finite (S + 1, n) array, got shape {Q.shape}")
    if not (v_max > 0 and a_max > 0 and dt > 0):
        raise InvalidInputError(f"v_max, a_max, dt must be positive, got {v_max}, {a_max}, {dt}")
    durations = [segment_time(Q[i + 1] - Q[i], v_max, a_max) for i in range(len(Q) - 1)]
    knot_times = np.concatenate([[0.0], np.cumsum(durations)])
    ts_all, qs, qds = [np.zeros(1)], [Q[:1]], [np.zeros((1, Q.shape[1]))]
    for i, T in enumerate(durations):
        if T <= 0:
            continue
        n = max(int(np.ceil(T / dt)), 1)
        tau = np.arange(1, n + 1) / n
        s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
        sd = (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / T
        dq = Q[i + 1] - Q[i]
        ts_all.append(knot_times[i] + tau * T)
        qs.append(Q[i] + s[:, None] * dq)
        qds.append(sd[:, None] * dq)
    return JointTrajectory(np.concatenate(ts_all), np.concatenate(qs), np.concatenate(qds),
                           knot_times, Q)

"""The one joint-trajectory type and the one timing function of the project.

A path is a polyline of joint knots q_0..q_n (n+1, dof). :func:`time_parameterize` gives each
segment a nominal duration from the caps (joint speed, plus optional per-segment lower bounds
from a TCP speed or turn-rate cap) and splits the path into *pieces* at the ``stops`` knots (the
arm comes to rest there: a demonstration's waypoint, the pre-grasp, the end). Each piece follows
a trapezoidal speed profile with smooth (smoothstep) ramps, so velocity is continuous within a
piece and its peak is exactly the cap; q(t) interpolates linearly between knots in the piece's
path parameter. The twin tracks ``sample(t)``; the real arm streams it at the servo rate.

    traj = time_parameterize(q_knots, joint_speed=np.pi, stops=[3])
    q, dq = traj.sample(0.5)
    arm.follow_trajectory(traj)
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from teleograsp.core.errors import InvalidInputError

Array = NDArray[np.float64]
RAMP_TIME = 0.25  # s, longest smooth ramp up/down of a piece


@dataclass(frozen=True)
class SpeedProfile:
    """Travel ``length`` (nominal seconds) at peak rate 1 with smooth ramps of ``ramp`` s.

    ``duration`` = length + ramp; the position u(t) runs 0..length.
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
    """A timed joint path.

    Attributes:
        q_knots: (n+1, dof) joint knots (rad).
        u_knots: (n+1,) nominal time at each knot (s at the capped rate), from 0.
        stops: knot indices where the arm is at rest, first 0 and last n included.
    """

    q_knots: Array
    u_knots: Array
    stops: tuple[int, ...]

    def __post_init__(self) -> None:
        q = np.asarray(self.q_knots, dtype=np.float64)
        u = np.asarray(self.u_knots, dtype=np.float64)
        if q.ndim != 2 or q.shape[0] < 2 or u.shape != (q.shape[0],):
            raise InvalidInputError(f"a trajectory needs (n+1, dof) knots with n >= 1 and (n+1,) "
                                    f"times, got {q.shape} and {u.shape}")
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(u)) and np.all(np.diff(u) >= 0)):
            raise InvalidInputError("trajectory knots and times must be finite, times increasing")
        s = tuple(int(i) for i in self.stops)
        if not s or s[0] != 0 or s[-1] != q.shape[0] - 1 or list(s) != sorted(set(s)):
            raise InvalidInputError(f"stops must rise from 0 to {q.shape[0] - 1}, got {s}")
        object.__setattr__(self, "q_knots", q)
        object.__setattr__(self, "u_knots", u)
        object.__setattr__(self, "stops", s)
        profiles = [SpeedProfile.make(float(u[b] - u[a])) for a, b in zip(s[:-1], s[1:])]
        starts = np.concatenate([[0.0], np.cumsum([p.duration for p in profiles])])
        object.__setattr__(self, "_profiles", profiles)
        object.__setattr__(self, "_starts", [float(x) for x in starts])
        object.__setattr__(self, "_u", [float(x) for x in u])

    @property
    def duration(self) -> float:
        return self._starts[-1]  # type: ignore[attr-defined]

    @property
    def dof(self) -> int:
        return int(self.q_knots.shape[1])

    @property
    def q_start(self) -> Array:
        return self.q_knots[0].copy()

    @property
    def q_end(self) -> Array:
        return self.q_knots[-1].copy()

    @property
    def stop_times(self) -> Array:
        """(len(stops),) the time (s) the arm is at rest at each stop knot."""
        return np.asarray(self._starts)  # type: ignore[attr-defined]

    @property
    def peak_speed(self) -> float:
        """Largest joint speed (rad/s) anywhere on the trajectory (peak du/dt is 1)."""
        du = np.diff(self.u_knots)
        dq = np.abs(np.diff(self.q_knots, axis=0)).max(axis=1)
        ok = du > 0
        return float((dq[ok] / du[ok]).max()) if ok.any() else 0.0

    def sample(self, t: float) -> tuple[Array, Array]:
        """(q, dq) (dof,), (dof,) at time t (s), clamped to [0, duration]."""
        starts: list[float] = self._starts  # type: ignore[attr-defined]
        p = min(max(bisect.bisect_right(starts, t) - 1, 0), len(starts) - 2)
        prof: SpeedProfile = self._profiles[p]  # type: ignore[attr-defined]
        a, b = self.stops[p], self.stops[p + 1]
        uk: list[float] = self._u  # type: ignore[attr-defined]
        du_rel, rate = prof(t - starts[p])
        u = uk[a] + du_rel
        i = min(max(bisect.bisect_right(uk, u, a, b + 1) - 1, a), b - 1)
        h = uk[i + 1] - uk[i]
        q0, q1 = self.q_knots[i], self.q_knots[i + 1]
        if h <= 0.0:
            return q1.copy(), np.zeros(self.dof)
        dq_du = (q1 - q0) / h
        return q0 + (min(u, uk[i + 1]) - uk[i]) * dq_du, dq_du * rate

    def samples(self, dt: float) -> tuple[Array, Array]:
        """Times (K,) every ``dt`` s from 0 to the end (last included) and q (K, dof)."""
        if not (np.isfinite(dt) and dt > 0):
            raise InvalidInputError(f"dt must be positive, got {dt}")
        n = max(int(np.ceil(self.duration / dt)), 1)
        ts = np.minimum(np.arange(n + 1) * dt, self.duration)
        return ts, np.stack([self.sample(float(t))[0] for t in ts])

    def then(self, other: JointTrajectory, tol: float = 1e-6) -> JointTrajectory:
        """This trajectory followed by ``other`` (which must start where this one ends)."""
        if np.abs(other.q_knots[0] - self.q_knots[-1]).max() > tol:
            raise InvalidInputError("trajectories do not join: the second starts "
                                    f"{np.abs(other.q_knots[0] - self.q_knots[-1]).max():.4f} "
                                    "rad away from the end of the first")
        n = len(self.q_knots) - 1
        return JointTrajectory(np.vstack([self.q_knots, other.q_knots[1:]]),
                               np.concatenate([self.u_knots, self.u_knots[-1]
                                               + other.u_knots[1:]]),
                               (*self.stops, *(n + s for s in other.stops[1:])))

    def to_dict(self) -> dict[str, Any]:
        return {"q_knots": self.q_knots.tolist(), "u_knots": self.u_knots.tolist(),
                "stops": list(self.stops)}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> JointTrajectory:
        try:
            return cls(np.asarray(d["q_knots"], dtype=np.float64),
                       np.asarray(d["u_knots"], dtype=np.float64),
                       tuple(int(s) for s in d["stops"]))
        except (KeyError, TypeError, ValueError) as e:
            raise InvalidInputError(f"not a joint trajectory: {e}") from e


def time_parameterize(q_knots: ArrayLike, joint_speed: float,
                      seg_min_time: ArrayLike | None = None,
                      stops: Sequence[int] = ()) -> JointTrajectory:
    """Time ``q_knots`` (n+1, dof) with every joint within ``joint_speed`` rad/s.

    Args:
        q_knots: the joint path; a single knot makes a trajectory that stays there.
        joint_speed: cap on every joint's speed (rad/s).
        seg_min_time: (n,) lower bounds on each segment's nominal duration (e.g. a TCP speed cap).
        stops: interior knot indices where the arm comes to rest (the ends always are).

    Raises:
        InvalidInputError: non-finite knots, a non-positive speed, bad stops.
    """
    q = np.asarray(q_knots, dtype=np.float64)
    if q.ndim != 2 or q.shape[0] < 1 or not np.all(np.isfinite(q)):
        raise InvalidInputError(f"q_knots must be a finite (n+1, dof) array, got {q.shape}")
    if not (np.isfinite(joint_speed) and joint_speed > 0):
        raise InvalidInputError(f"joint_speed must be positive, got {joint_speed}")
    if q.shape[0] == 1:
        q = np.vstack([q, q])
    seg = np.abs(np.diff(q, axis=0)).max(axis=1) / float(joint_speed)
    if seg_min_time is not None:
        lo = np.asarray(seg_min_time, dtype=np.float64)
        if lo.shape != seg.shape:
            raise InvalidInputError(f"seg_min_time must be ({len(seg)},), got {lo.shape}")
        seg = np.maximum(seg, lo)
    u = np.concatenate([[0.0], np.cumsum(seg)])
    n = q.shape[0] - 1
    inner = sorted({int(s) for s in stops if 0 < int(s) < n})
    return JointTrajectory(q, u, (0, *inner, n))

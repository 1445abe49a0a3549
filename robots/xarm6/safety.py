"""The safety layer shared by the twin and the real arm: a workspace box the TCP may not leave,
the table plane it may not go below, and speed caps. Both drivers call :meth:`Workspace.check`
on every target and on every point of a path *before* moving."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from robots.xarm6 import constants as C
from teleograsp.core.errors import InvalidInputError, WorkspaceViolationError

MIN_JOINT_SPEED = 0.05
"""rad/s: the slowest joint speed a command may ask for (a full 2 pi turn in ~2 min). Slower
requests are refused: a near-zero speed would hold the motion lane for ever."""
MIN_TCP_SPEED = 0.005
"""m/s: the slowest TCP speed a command may ask for (the workspace's diagonal in ~7 min)."""


@dataclass(frozen=True)
class Workspace:
    """Axis-aligned box (world frame, m) plus a table plane the TCP must stay above.

    ``table_clearance`` is the least height of the TCP above the table top (the fingertips
    reach a little past the TCP when closed, so this keeps them off the table).
    """

    lower: tuple[float, float, float] = (-0.75, -0.75, C.TABLE_Z - 0.02)
    upper: tuple[float, float, float] = (0.85, 0.75, 0.95)
    table_z: float = C.TABLE_Z
    table_clearance: float = 0.002
    max_joint_speed: float = C.JOINT_SPEED_LIMIT
    max_tcp_speed: float = C.MAX_TCP_SPEED
    min_joint_speed: float = MIN_JOINT_SPEED
    min_tcp_speed: float = MIN_TCP_SPEED

    def contains(self, p: NDArray) -> bool:
        p = np.asarray(p, dtype=np.float64).reshape(3)
        lo, hi = np.asarray(self.lower), np.asarray(self.upper)
        above = p[2] >= self.table_z + self.table_clearance
        return bool(np.all(p >= lo) and np.all(p <= hi) and above)

    def check(self, T_world_tcp: NDArray, what: str = "target") -> None:
        """Raise :class:`WorkspaceViolationError` if the TCP position of ``T_world_tcp`` (4, 4)
        (or a point (3,)) is outside the box or below the table plane."""
        a = np.asarray(T_world_tcp, dtype=np.float64)
        p = a[:3, 3] if a.shape == (4, 4) else a.reshape(3)
        x, y, z = p.tolist()  # Python floats: cheaper than numpy calls on three numbers
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z)):
            raise InvalidInputError(f"{what} position is not finite: {p}")
        if z < self.table_z + self.table_clearance:
            raise WorkspaceViolationError(
                f"{what} at z={p[2]:.3f} m is below the table plane (z >= "
                f"{self.table_z + self.table_clearance:.3f} m required)")
        (lx, ly, lz), (ux, uy, uz) = self.lower, self.upper
        if not (lx <= x <= ux and ly <= y <= uy and lz <= z <= uz):
            raise WorkspaceViolationError(
                f"{what} at {np.round(p, 3).tolist()} m is outside the workspace box "
                f"{list(self.lower)}..{list(self.upper)}")

    def clamp(self, p: NDArray) -> NDArray[np.float64]:
        """Nearest point inside the workspace (for a gizmo dragged outside it)."""
        p = np.asarray(p, dtype=np.float64).reshape(3).copy()
        lo = np.asarray(self.lower, dtype=np.float64).copy()
        lo[2] = max(lo[2], self.table_z + self.table_clearance)
        return np.clip(p, lo, np.asarray(self.upper))

    def cap_joint_speed(self, speed: float | None) -> float:
        """``speed`` (rad/s; None = the cap) capped at ``max_joint_speed``.

        Raises:
            InvalidInputError: not a finite number, or below ``min_joint_speed``.
        """
        return _capped(speed, self.max_joint_speed, self.min_joint_speed, self.max_joint_speed,
                       "joint speed", "rad/s")

    def cap_tcp_speed(self, speed: float | None) -> float:
        """``speed`` (m/s; None = the default) capped at ``max_tcp_speed``.

        Raises:
            InvalidInputError: not a finite number, or below ``min_tcp_speed``.
        """
        return _capped(speed, C.DEFAULT_TCP_SPEED, self.min_tcp_speed, self.max_tcp_speed,
                       "TCP speed", "m/s")


def _capped(speed: float | None, default: float, lowest: float, highest: float, what: str,
            unit: str) -> float:
    """``speed`` (None: ``default``) capped at ``highest``; refused below ``lowest``."""
    s = default if speed is None else _speed(speed, what)
    if not np.isfinite(s) or s < lowest:
        raise InvalidInputError(f"{what} must be finite and at least {lowest} {unit}, "
                                f"got {speed}")
    return min(s, highest)


def _speed(v: object, what: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
        raise InvalidInputError(f"{what} must be a number, got {v!r}")
    try:
        return float(v)
    except OverflowError:  # an int too large for a float
        raise InvalidInputError(f"{what} {v} is out of range") from None


DEFAULT_WORKSPACE = Workspace()

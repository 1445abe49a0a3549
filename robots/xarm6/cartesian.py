"""Cartesian paths for the xArm6: straight TCP lines (slerped orientation) between poses,
solved densely with mink IK before anything moves.

Raises :class:`~teleograsp.core.errors.UnreachableError` for any point out of reach, any point IK
cannot solve within the joint limits, and any step that would need a joint jump (a reconfiguration
through a singularity), naming the waypoint.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation, Slerp

from robots.kinematics import Kinematics
from teleograsp.core.errors import UnreachableError
from teleograsp.core.transforms import make_T, rotation_angle

STEP_LENGTH = 0.005  # m between IK points
STEP_ANGLE = np.deg2rad(2.0)  # rad between IK points
MAX_JOINT_JUMP = 0.35  # rad between consecutive IK points


def interpolate_poses(T_a: NDArray, T_b: NDArray, n: int) -> list[NDArray[np.float64]]:
    """``n`` poses from T_a (excluded) to T_b (included): linear position, slerp rotation."""
    rots = Rotation.from_matrix(np.stack([T_a[:3, :3], T_b[:3, :3]]))
    slerp = Slerp([0.0, 1.0], rots)
    out = []
    for s in np.linspace(0.0, 1.0, n + 1)[1:]:
        R = slerp([s]).as_matrix()[0]
        out.append(make_T(R, (1 - s) * T_a[:3, 3] + s * T_b[:3, 3]))
    return out


def plan_cartesian_path(kin: Kinematics, q0: NDArray, targets_base: Sequence[NDArray],
                        tcp_speed: float, turn_rate: float
                        ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Joint knots along the straight TCP path from ``kin.fk(q0)`` through ``targets_base``.

    Args:
        kin: the arm's kinematics (base frame).
        q0: start joints (6,).
        targets_base: ``T_base_tcp`` poses (4, 4), already validated.
        tcp_speed: TCP speed cap (m/s).
        turn_rate: TCP rotation rate cap (rad/s).

    Returns:
        q_knots (n+1, 6) starting at q0, and the least duration of each of the n segments (s).

    Raises:
        UnreachableError: naming the waypoint that cannot be reached.
    """
    for i, T in enumerate(targets_base):
        why = kin.reach_error(T)
        if why is not None:
            raise UnreachableError(f"waypoint {i}: {why}")
    q_prev = np.asarray(q0, dtype=np.float64).copy()
    T_prev = kin.fk(q_prev)
    knots = [q_prev]
    seg_time: list[float] = []
    for i, T_goal in enumerate(targets_base):
        dist = float(np.linalg.norm(T_goal[:3, 3] - T_prev[:3, 3]))
        ang = rotation_angle(T_prev[:3, :3], T_goal[:3, :3])
        n = max(1, int(np.ceil(max(dist / STEP_LENGTH, ang / STEP_ANGLE))))
        for T in interpolate_poses(T_prev, T_goal, n):
            res = kin.ik(T, q_prev)
            if not res.converged:
                raise UnreachableError(
                    f"waypoint {i}: the straight path to TCP {np.round(T_goal[:3, 3], 3).tolist()}"
                    f" m leaves the reachable set near {np.round(T[:3, 3], 3).tolist()} m (IK "
                    f"residual {res.pos_err * 1000:.1f} mm / {np.degrees(res.rot_err):.1f} deg)")
            jump = float(np.abs(res.q - q_prev).max())
            if jump > MAX_JOINT_JUMP:
                raise UnreachableError(
                    f"waypoint {i}: the straight path to TCP {np.round(T_goal[:3, 3], 3).tolist()}"
                    f" m needs a joint jump of {jump:.2f} rad near "
                    f"{np.round(T[:3, 3], 3).tolist()} m (a singularity or reconfiguration)")
            knots.append(res.q)
            seg_time.append(max(dist / n / tcp_speed, ang / n / turn_rate))
            q_prev = res.q
        T_prev = T_goal
    return np.stack(knots), np.asarray(seg_time)

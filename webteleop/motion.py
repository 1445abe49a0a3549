"""Motions the session sends to the arm besides a pick (which is
:func:`grasping.planning.pick.execute_pick`): the detection pose and a recorded trajectory's
playback. Everything is solved *before* the first motion, so a plan that cannot be reached
starts nothing."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, Sequence

import numpy as np
from numpy.typing import NDArray

from robots.kinematics import Kinematics
from robots.xarm6 import constants as C
from teleograsp.core.errors import UnreachableError
from teleograsp.core.transforms import make_T, topdown_R
from webteleop.ports import RecordedWaypoint

StepKind = Literal["joints", "gripper"]


@dataclass(frozen=True)
class Step:
    """One command of a recorded trajectory's playback: ``joints`` (move to ``q`` (6,)) or
    ``gripper`` (``closed``)."""

    kind: StepKind
    what: str
    q: NDArray[np.float64] | None = None
    closed: bool = False


def detection_tcp_pose(xy: Sequence[float], height: float = C.DETECTION_HEIGHT,
                       yaw: float = 0.0) -> NDArray[np.float64]:
    """TCP pose of the detection pose: the wrist camera ``height`` m above the table top, looking
    straight down, its optical centre above ``xy`` (2,) (world, m)."""
    R_world_camera = topdown_R(yaw)  # optical z straight down, like a top-down TCP
    T_world_camera = make_T(R_world_camera, [float(xy[0]), float(xy[1]), C.TABLE_Z + height])
    return C.T_world_tcp_from_camera(T_world_camera)


def solve(kin: Kinematics, T_world_tcp: NDArray, q_init: NDArray, what: str,
          pos_tol: float = 0.003, rot_tol: float = 0.03) -> NDArray[np.float64]:
    """IK for ``T_world_tcp`` (4, 4) from ``q_init`` (6,), raising :class:`UnreachableError`
    naming ``what`` if it does not converge within the tolerances (m, rad)."""
    res = kin.ik(np.asarray(T_world_tcp, dtype=np.float64), np.asarray(q_init, dtype=np.float64))
    q = np.asarray(res.q, dtype=np.float64)
    ok = bool(res.converged) or (res.pos_err <= pos_tol and res.rot_err <= rot_tol)
    if not ok or not within_limits(q):
        raise UnreachableError(
            f"{what} is unreachable: IK did not converge (position error "
            f"{res.pos_err * 1000:.1f} mm, rotation error {np.rad2deg(res.rot_err):.1f} deg)")
    return q


def within_limits(q: NDArray, tol: float = 1e-6) -> bool:
    """Whether ``q`` (6,) lies within the xArm6 joint limits."""
    q = np.asarray(q, dtype=np.float64).reshape(-1)[:6]
    return bool(np.all(q >= C.JOINT_LOWER - tol) and np.all(q <= C.JOINT_UPPER + tol))


def plan_trajectory(waypoints: Sequence[RecordedWaypoint]) -> list[Step]:
    """Joint moves to each recorded waypoint's IK configuration, switching the gripper where the
    recorded state changes (the state is applied on arrival at the waypoint)."""
    steps: list[Step] = []
    closed: bool | None = None
    for i, wp in enumerate(waypoints):
        steps.append(Step("joints", f"waypoint {i + 1}/{len(waypoints)}", q=wp.q.copy()))
        if closed is None or wp.gripper_closed != closed:
            closed = wp.gripper_closed
            steps.append(Step("gripper", "close the gripper" if closed else "open the gripper",
                              closed=closed))
    return steps


def interpolate_joints(q_from: NDArray, q_to: NDArray, n: int) -> NDArray[np.float64]:
    """``n`` configurations (n, 6) from just after ``q_from`` to ``q_to`` inclusive, linear in
    joint space (so they stay inside the joint-limit box both ends lie in)."""
    q_from = np.asarray(q_from, dtype=np.float64)
    q_to = np.asarray(q_to, dtype=np.float64)
    s = np.linspace(0.0, 1.0, max(int(n), 1) + 1)[1:, None]
    return q_from[None] + s * (q_to - q_from)[None]

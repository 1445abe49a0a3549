"""``GraspPlanner``: TCP waypoints -> a timed, collision-checked joint trajectory for the xArm6.

For waypoints ``T_world_tcp`` (M, 4, 4) from the start pose to the grasp:

1. Every waypoint is checked against the safety workspace (box, table plane) and for table
   clearance of the whole gripper (:mod:`grasping.planning.clearance`).
2. mink IK (:class:`robots.xarm6.kinematics.XArm6Kinematics`, joint limits enforced) solves each
   waypoint warm-started from the previous solution; a failure raises
   :class:`~grasping.errors.UnreachableError` naming the waypoint.
3. Each segment (the straight joint-space line the quintic follows) is checked at
   ``checks_per_segment`` points by FK: the gripper must stay ``table_clearance`` above the table.
   A segment that dips is split at its Cartesian midpoint (solved by IK), up to
   ``max_subdivisions`` times; then :class:`~grasping.errors.WorkspaceViolationError`.
4. :func:`grasping.planning.timing.time_parameterize` times it within the joint speed limit.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from grasping.demos.trajectory import interp_pose
from grasping.errors import InvalidInputError, WorkspaceViolationError
from grasping.planning.clearance import table_margin
from grasping.planning.timing import JointTrajectory, time_parameterize
from grasping.transforms import check_transform
from robots.safety import DEFAULT_WORKSPACE, Workspace
from robots.xarm6 import constants as C

Array = NDArray[np.float64]


@dataclass(frozen=True)
class PlannerConfig:
    """Limits and checks of the planner.

    Attributes:
        speed_scale: fraction of the joint speed limit to plan for (0, 1].
        max_joint_accel: rad/s^2 for every joint.
        table_clearance: least height (m) of any gripper point above the table, on the path.
        checks_per_segment: FK checks per joint-space segment.
        max_subdivisions: how often a segment that dips towards the table may be split.
        dt: sample period of the output trajectory (s).
    """

    speed_scale: float = 1.0
    max_joint_accel: float = 10.0
    table_clearance: float = 0.002
    checks_per_segment: int = 8
    max_subdivisions: int = 3
    dt: float = 0.01


@dataclass(frozen=True)
class Plan:
    """A planned grasp motion.

    Attributes:
        trajectory: the timed joint trajectory, from ``q_start`` through every waypoint.
        waypoint_q: (M, 6) the IK solution of each TCP waypoint.
        planning_time_s: wall time spent planning.
        min_table_margin: least height (m) of the gripper above the table along the path.
    """

    trajectory: JointTrajectory
    waypoint_q: Array
    planning_time_s: float
    min_table_margin: float

    def to_dict(self) -> dict[str, Any]:
        return {"duration_s": self.trajectory.duration,
                "peak_joint_speed": self.trajectory.peak_speed,
                "planning_time_ms": 1000.0 * self.planning_time_s,
                "min_table_margin_m": self.min_table_margin,
                "waypoint_q": self.waypoint_q.tolist()}


class GraspPlanner:
    """Plans waypoints into joint trajectories (one instance per thread: IK is stateful)."""

    def __init__(self, kinematics: Any = None, config: PlannerConfig | None = None,
                 workspace: Workspace = DEFAULT_WORKSPACE) -> None:
        if kinematics is None:
            from robots.xarm6.kinematics import XArm6Kinematics

            kinematics = XArm6Kinematics()
        self.kin = kinematics
        self.config = config or PlannerConfig()
        self.workspace = workspace
        if not 0 < self.config.speed_scale <= 1:
            raise InvalidInputError(f"speed_scale must be in (0, 1], got {self.config.speed_scale}")

    def _segment_margin(self, qa: Array, qb: Array, width: float) -> float:
        n = self.config.checks_per_segment
        return min(table_margin(self.kin.fk(qa + (k / n) * (qb - qa)), width,
                                self.workspace.table_z) for k in range(1, n + 1))

    def _solve(self, T: Array, q_prev: Array, what: str) -> Array:
        return self.kin.solve_or_raise(T, q_prev, what=what)

    def _connect(self, Ta: Array, Tb: Array, qa: Array, qb: Array, width: float, depth: int,
                 what: str) -> tuple[list[Array], float]:
        """Joint knots after ``qa`` up to ``qb`` whose segments all clear the table."""
        m = self._segment_margin(qa, qb, width)
        if m >= self.config.table_clearance:
            return [qb], m
        if depth >= self.config.max_subdivisions:
            raise WorkspaceViolationError(
                f"{what}: the motion passes {-m * 1000:.1f} mm into / {m * 1000:.1f} mm above the "
                f"table (needs {self.config.table_clearance * 1000:.1f} mm) even after "
                f"{depth} subdivisions")
        T_mid = interp_pose(Ta, Tb, 0.5)
        q_mid = self._solve(T_mid, qa, f"{what} (midpoint)")
        left, m1 = self._connect(Ta, T_mid, qa, q_mid, width, depth + 1, what)
        right, m2 = self._connect(T_mid, Tb, q_mid, qb, width, depth + 1, what)
        return left + right, min(m1, m2)

    def plan(self, waypoints: ArrayLike, q_start: ArrayLike,
             gripper_width: float = C.GRIPPER_STROKE) -> Plan:
        """Plan from joints ``q_start`` (6,) through ``waypoints`` (M, 4, 4) ``T_world_tcp``.

        Raises:
            InvalidInputError: malformed waypoints or start joints.
            WorkspaceViolationError: a waypoint or the path leaves the workspace or meets the
                table (names the waypoint).
            UnreachableError: IK found no joint solution for a waypoint (names it).
        """
        t0 = time.perf_counter()
        W = np.asarray(waypoints, dtype=np.float64)
        if W.ndim != 3 or W.shape[1:] != (4, 4) or W.shape[0] == 0:
            raise InvalidInputError(f"waypoints must be (M, 4, 4) with M >= 1, got {W.shape}")
        q0 = np.asarray(q_start, dtype=np.float64)
        if q0.shape != (6,) or not np.all(np.isfinite(q0)):
            raise InvalidInputError(f"q_start must be 6 finite joint angles, got {q0.tolist()}")
        M = len(W)
        for i, T in enumerate(W):
            what = f"waypoint {i} of {M}"
            check_transform(T, what)
            self.workspace.check(T, what)
            m = table_margin(T, gripper_width, self.workspace.table_z)
            if m < self.config.table_clearance:
                raise WorkspaceViolationError(
                    f"{what}: the gripper reaches {m * 1000:.1f} mm from the table at "
                    f"{np.round(T[:3, 3], 3).tolist()} (needs "
                    f"{self.config.table_clearance * 1000:.1f} mm)")
        knots, wq = [q0], []
        q_prev, T_prev = q0, self.kin.fk(q0)
        margin = np.inf
        for i, T in enumerate(W):
            what = f"waypoint {i} of {M}"
            q = self._solve(T, q_prev, what)
            more, m = self._connect(T_prev, T, q_prev, q, gripper_width, 0,
                                    f"segment to {what}")
            knots += more
            margin = min(margin, m)
            wq.append(q)
            q_prev, T_prev = q, T
        traj = time_parameterize(np.stack(knots), C.JOINT_SPEED_LIMIT * self.config.speed_scale,
                                 self.config.max_joint_accel, self.config.dt)
        return Plan(traj, np.stack(wq), time.perf_counter() - t0, float(margin))

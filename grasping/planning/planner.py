"""``GraspPlanner``: a grasp -> a :class:`PickPlan`, every motion of the pick solved and timed.

The pick sequence, for a grasp ``T_world_tcp`` (z = approach) and the arm at ``q_start``:

1. **approach**: joint-space moves from ``q_start`` through the demonstration's waypoints (when
   the grasp came from a demonstration: ``Grasp.waypoints``, shaped like the demonstrated
   approach) to the pre-grasp, ``pregrasp_distance`` back along the approach, resting at each.
   A grasp with its own waypoints whose last one already lies near the grasp descends from there
   (the demonstrated final approach) instead of from a pre-grasp.
2. **descend**: the straight TCP line to the grasp, solved densely (``robots.xarm6.cartesian``).
3. **close** with the grip force.
4. **lift**: straight up, the first of ``lifts`` that the arm reaches.
5. **hold** ``hold_time`` seconds, then **retreat** in joint space to ``q_start``.

Every pose is checked against the safety workspace and the gripper's table clearance
(:mod:`grasping.planning.clearance`); joint-space segments that dip towards the table are split
at their Cartesian midpoint. All trajectories are timed by the one timing function,
:func:`robots.trajectory.time_parameterize`, within the xArm6's joint speed limit (and the TCP
speed on the straight lines). Nothing moves if any part fails: :class:`~teleograsp.core.errors.
UnreachableError` / :class:`~teleograsp.core.errors.WorkspaceViolationError` name the part.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from grasping.planning.clearance import table_margin
from robots.kinematics import Kinematics
from robots.trajectory import JointTrajectory, time_parameterize
from robots.xarm6 import constants as C
from robots.xarm6.cartesian import plan_cartesian_path
from robots.xarm6.safety import DEFAULT_WORKSPACE, Workspace
from teleograsp.core.errors import InvalidInputError, UnreachableError, WorkspaceViolationError
from teleograsp.core.grasp import Grasp
from teleograsp.core.transforms import check_transform, interp_pose

Array = NDArray[np.float64]


@dataclass(frozen=True)
class PickConfig:
    """The pick sequence's settings (one set for the app, the benchmark and the CLIs).

    Attributes:
        pregrasp_distance: m back along the approach before the straight descent.
        descend_speed: TCP speed (m/s) of the descent and the lift.
        turn_rate: TCP rotation rate cap (rad/s) on the straight lines.
        lifts: how far (m, world z) the TCP rises after closing: the first one reachable.
        hold_time: s held in the air before the gripper is read.
        grip_force: N.
        open_margin: m added to the grasp's width when opening before the descent.
        retreat: return to the start joints after the hold (holding what was grasped).
        speed_scale: fraction (0, 1] of the joint speed limit.
        table_clearance: least height (m) of any gripper point above the table on the path.
        checks_per_segment: FK checks per joint-space segment.
        max_subdivisions: how often a segment that dips towards the table may be split.
        held_width: the gripper holds something when it reads more than this (m) once closed
            (closing on nothing reads about 1.6 mm).
        waypoint_merge: demonstration waypoints nearer than this (m) to the start or the grasp
            are not rested at.
    """

    pregrasp_distance: float = C.PREGRASP_DISTANCE
    descend_speed: float = 0.15
    turn_rate: float = 1.5
    lifts: tuple[float, ...] = (0.30, 0.25, 0.20, 0.15)
    hold_time: float = 2.0
    grip_force: float = C.GRIPPER_MAX_FORCE
    open_margin: float = C.GRIPPER_OPEN_MARGIN
    retreat: bool = True
    speed_scale: float = 1.0
    table_clearance: float = C.GRIPPER_TABLE_CLEARANCE
    checks_per_segment: int = 8
    max_subdivisions: int = 3
    held_width: float = 0.0025
    waypoint_merge: float = 0.01

    def __post_init__(self) -> None:
        if not 0 < self.speed_scale <= 1:
            raise InvalidInputError(f"speed_scale must be in (0, 1], got {self.speed_scale}")
        if not self.lifts or any(not (0 < x <= 0.5) for x in self.lifts):
            raise InvalidInputError(f"lifts must be heights in (0, 0.5] m, got {self.lifts}")
        if not (0 < self.descend_speed <= C.MAX_TCP_SPEED):
            raise InvalidInputError(f"descend_speed must be in (0, {C.MAX_TCP_SPEED}] m/s, got "
                                    f"{self.descend_speed}")

    @property
    def joint_speed(self) -> float:
        return C.JOINT_SPEED_LIMIT * self.speed_scale


@dataclass(frozen=True)
class PickPlan:
    """Every motion of one pick, solved and timed before anything moves.

    Attributes:
        grasp: the grasp it executes.
        approach: ``q_start`` -> (demonstration waypoints) -> the descent's start, resting at each.
        descend: the straight TCP line to the grasp.
        lift: straight up by ``lift_height``.
        retreat: back to ``q_start`` (None: the pick ends in the air).
        waypoints: (K, 4, 4) ``T_world_tcp`` of the approach's rest points, the descent's start
            last (the demonstrated waypoints when the grasp has them).
        open_width: opening (m) before the descent.
        grip_force: N at the close.
        hold_time: s in the air before the gripper is read.
        held_width: see :class:`PickConfig`.
        lift_height: m.
        planning_time_s: wall time spent planning.
        min_table_margin: least height (m) of the gripper above the table along the path.
    """

    grasp: Grasp
    approach: JointTrajectory
    descend: JointTrajectory
    lift: JointTrajectory
    retreat: JointTrajectory | None
    waypoints: Array
    open_width: float
    grip_force: float
    hold_time: float
    held_width: float
    lift_height: float
    planning_time_s: float
    min_table_margin: float

    @property
    def rule(self) -> str:
        """Which rule produced the grasp (``Grasp.provenance``)."""
        return self.grasp.provenance

    @property
    def motions(self) -> tuple[JointTrajectory, ...]:
        return tuple(t for t in (self.approach, self.descend, self.lift, self.retreat)
                     if t is not None)

    @property
    def duration(self) -> float:
        """Seconds of arm motion plus the hold (gripper motions not included)."""
        return sum(t.duration for t in self.motions) + self.hold_time

    @property
    def peak_speed(self) -> float:
        return max(t.peak_speed for t in self.motions)

    def to_dict(self) -> dict[str, Any]:
        return {"rule": self.rule, "duration_s": self.duration, "peak_joint_speed": self.peak_speed,
                "planning_time_ms": 1000.0 * self.planning_time_s,
                "min_table_margin_m": self.min_table_margin, "lift_height_m": self.lift_height,
                "num_waypoints": len(self.waypoints),
                "waypoints_xyz": np.round(self.waypoints[:, :3, 3], 4).tolist()}


class GraspPlanner:
    """Plans picks (one instance per thread: IK is stateful).

    Args:
        kinematics: IK/FK in the world (= robot base) frame (default :class:`XArm6Kinematics`).
        config: the pick's settings.
        workspace: the safety box and table plane every pose is checked against.
    """

    def __init__(self, kinematics: Kinematics | None = None,
                 config: PickConfig | None = None,
                 workspace: Workspace = DEFAULT_WORKSPACE) -> None:
        if kinematics is None:
            from robots.xarm6.kinematics import XArm6Kinematics

            kinematics = XArm6Kinematics()
        self.kin: Kinematics = kinematics
        self.config = config or PickConfig()
        self.workspace = workspace

    # ------------------------------------------------------------------ checks and pieces
    def _check_pose(self, T: Array, width: float, what: str) -> None:
        check_transform(T, what)
        self.workspace.check(T, what)
        m = table_margin(T, width, self.workspace.table_z)
        if m < self.config.table_clearance:
            raise WorkspaceViolationError(
                f"{what}: the gripper reaches {m * 1000:.1f} mm from the table at "
                f"{np.round(T[:3, 3], 3).tolist()} (needs "
                f"{self.config.table_clearance * 1000:.1f} mm)")

    def _segment_margin(self, qa: Array, qb: Array, width: float) -> float:
        n = self.config.checks_per_segment
        return min(table_margin(self.kin.fk(qa + (k / n) * (qb - qa)), width,
                                self.workspace.table_z) for k in range(1, n + 1))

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
        q_mid = self.kin.solve_or_raise(T_mid, qa, what=f"{what} (midpoint)")
        left, m1 = self._connect(Ta, T_mid, qa, q_mid, width, depth + 1, what)
        right, m2 = self._connect(T_mid, Tb, q_mid, qb, width, depth + 1, what)
        return left + right, min(m1, m2)

    def joint_path(self, q_start: ArrayLike, poses: ArrayLike,
                   width: float = C.GRIPPER_STROKE) -> tuple[JointTrajectory, Array, float]:
        """Joint-space moves from ``q_start`` (6,) resting at each of ``poses`` (M, 4, 4)
        ``T_world_tcp``: the trajectory, the joints (M, 6) at each pose, the least table margin.

        Raises:
            InvalidInputError, WorkspaceViolationError, UnreachableError: naming the pose.
        """
        W = np.asarray(poses, dtype=np.float64)
        if W.ndim != 3 or W.shape[1:] != (4, 4) or W.shape[0] == 0:
            raise InvalidInputError(f"waypoints must be (M, 4, 4) with M >= 1, got {W.shape}")
        q0 = _check_q(q_start)
        M = len(W)
        for i, T in enumerate(W):
            self._check_pose(T, width, f"waypoint {i} of {M}")
        knots, wq, stops = [q0], [], []
        q_prev, T_prev = q0, self.kin.fk(q0)
        margin = np.inf
        for i, T in enumerate(W):
            what = f"waypoint {i} of {M}"
            q = self.kin.solve_or_raise(T, q_prev, what=what)
            more, m = self._connect(T_prev, T, q_prev, q, width, 0, f"segment to {what}")
            knots += more
            stops.append(len(knots) - 1)
            margin = min(margin, m)
            wq.append(q)
            q_prev, T_prev = q, T
        traj = time_parameterize(np.stack(knots), self.config.joint_speed, stops=stops)
        return traj, np.stack(wq), float(margin)

    def straight_line(self, q_start: ArrayLike, T_goal: Array, width: float,
                      what: str) -> tuple[JointTrajectory, float]:
        """The straight TCP line from ``fk(q_start)`` to ``T_goal`` at the descent speed, and
        its least table margin."""
        self._check_pose(T_goal, width, what)
        try:
            knots, seg = plan_cartesian_path(self.kin, _check_q(q_start), [T_goal],
                                             self.config.descend_speed, self.config.turn_rate)
        except UnreachableError as e:
            raise UnreachableError(f"{what}: {e}") from e
        margin = np.inf
        for k, q in enumerate(knots[1:], start=1):
            T = self.kin.fk(q)
            self.workspace.check(T, f"{what}, path point {k}")
            margin = min(margin, table_margin(T, width, self.workspace.table_z))
        if margin < self.config.table_clearance:
            raise WorkspaceViolationError(
                f"{what}: the straight path passes {margin * 1000:.1f} mm from the table")
        return time_parameterize(knots, self.config.joint_speed, seg), float(margin)

    # ------------------------------------------------------------------------ the pick
    def approach_poses(self, grasp: Grasp, T_start: Array) -> Array:
        """(K, 4, 4) where the approach rests before the straight descent (see the module)."""
        cfg = self.config
        T_pre = grasp.pregrasp(cfg.pregrasp_distance)
        if grasp.waypoints is None:
            return T_pre[None]
        p_grasp, p_start = grasp.position, T_start[:3, 3]
        keep = [T for T in grasp.waypoints[1:-1]
                if np.linalg.norm(T[:3, 3] - p_grasp) > cfg.waypoint_merge
                and np.linalg.norm(T[:3, 3] - p_start) > cfg.waypoint_merge]
        if not keep or np.linalg.norm(keep[-1][:3, 3] - p_grasp) > 2 * cfg.pregrasp_distance:
            keep.append(T_pre)
        return np.stack(keep)

    def plan_pick(self, grasp: Grasp, q_start: ArrayLike) -> PickPlan:
        """Plan the whole pick of ``grasp`` from joints ``q_start`` (6,).

        Raises:
            InvalidInputError: malformed grasp or start joints.
            WorkspaceViolationError: a pose or the path leaves the workspace or meets the table.
            UnreachableError: IK found no joint solution (names the part of the pick).
        """
        t0 = time.perf_counter()
        cfg = self.config
        q0 = _check_q(q_start)
        width = float(min(C.GRIPPER_STROKE, grasp.width + cfg.open_margin))
        self._check_pose(grasp.T_world_tcp, width, "the grasp")
        poses = self.approach_poses(grasp, self.kin.fk(q0))
        approach, wq, m_app = self.joint_path(q0, poses, width)
        descend, m_desc = self.straight_line(wq[-1], grasp.T_world_tcp, width, "the descent")
        lift, lift_height, error = None, 0.0, ""
        for h in cfg.lifts:
            T_lift = grasp.T_world_tcp.copy()
            T_lift[2, 3] += h
            try:
                lift, _ = self.straight_line(descend.q_end, T_lift, 0.0, f"the {h:.2f} m lift")
                lift_height = h
                break
            except (UnreachableError, WorkspaceViolationError) as e:
                error = str(e)
        if lift is None:
            raise UnreachableError(f"no lift height in {list(cfg.lifts)} m is reachable: {error}")
        retreat = None
        if cfg.retreat:
            T_lift_now = self.kin.fk(lift.q_end)
            more, _ = self._connect(T_lift_now, self.kin.fk(q0), lift.q_end, q0, 0.0, 0,
                                    "the retreat")
            retreat = time_parameterize(np.stack([lift.q_end, *more]), cfg.joint_speed)
        return PickPlan(grasp, approach, descend, lift, retreat, poses, width, cfg.grip_force,
                        cfg.hold_time, cfg.held_width, lift_height, time.perf_counter() - t0,
                        float(min(m_app, m_desc)))


def _check_q(q: ArrayLike) -> Array:
    a = np.asarray(q, dtype=np.float64)
    if a.shape != (6,) or not np.all(np.isfinite(a)):
        raise InvalidInputError(f"start joints must be 6 finite angles, got {np.ravel(a).tolist()}")
    return a

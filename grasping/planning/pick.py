"""``execute_pick(arm, plan)``: the one pick sequence of the project, on any :class:`Arm`.

The operator's Execute, the benchmark, ``teleograsp-twin``, the examples and the tests all run a
pick through this function, so what is measured is what the operator runs:

    planner = GraspPlanner(kinematics)
    plan = planner.plan_pick(grasp, arm.get_state().q)     # everything solved first
    result = execute_pick(arm, plan)                       # open, approach, descend, close,
    result.outcome                                         # lift, hold, read, retreat

The outcome is read from the gripper alone (what a real arm knows): ``held`` when the closed
fingers still stand apart after the hold, ``dropped`` when they stood apart at the close but not
after the hold, ``empty`` when they closed on nothing. A scorer (the benchmark) may look at the
world between the hold and the retreat through ``on_stage("held")``.
"""

from __future__ import annotations

import enum
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from grasping.planning.planner import PickPlan
from robots.arm import Arm
from robots.trajectory import JointTrajectory, time_parameterize
from robots.xarm6 import constants as C

REJOIN_TOLERANCE = 1e-3  # rad: a larger gap to a trajectory's start is closed by a short move
STAGES = ("open", "approach", "descend", "close", "lift", "hold", "held", "retreat")


class PickOutcome(str, enum.Enum):
    """What the gripper says about a finished pick."""

    HELD = "held"
    DROPPED = "dropped"
    EMPTY = "empty"


@dataclass(frozen=True)
class PickResult:
    """How one pick went.

    Attributes:
        outcome: see :class:`PickOutcome`.
        width_closed: gripper opening (m) right after closing.
        width_held: gripper opening (m) after the lift and the hold.
        execution_time_s: wall seconds of the whole sequence.
        stages: the stages completed, in order (names of :data:`STAGES`).
    """

    outcome: PickOutcome
    width_closed: float
    width_held: float
    execution_time_s: float
    stages: tuple[str, ...]

    @property
    def held(self) -> bool:
        return self.outcome is PickOutcome.HELD

    def describe(self) -> str:
        """One line for an operator."""
        if self.outcome is PickOutcome.HELD:
            return f"held (fingers {self.width_held * 1000:.1f} mm apart after the lift)"
        if self.outcome is PickOutcome.DROPPED:
            return (f"slipped: closed at {self.width_closed * 1000:.1f} mm but empty after the "
                    "lift")
        return "missed: the fingers closed on nothing"


def _joined(arm: Arm, traj: JointTrajectory, joint_speed: float) -> JointTrajectory:
    """``traj`` from where the arm is now: contact (a close on an object, a bump) may have
    moved it slightly off the planned start; a short move closes the gap first."""
    q_now = np.asarray(arm.get_state().q, dtype=np.float64)
    if float(np.abs(q_now - traj.q_start).max()) <= REJOIN_TOLERANCE:
        return traj
    return time_parameterize(np.stack([q_now, traj.q_start]), joint_speed).then(traj)


def execute_pick(arm: Arm, plan: PickPlan, *,
                 check: Callable[[str], None] | None = None,
                 on_stage: Callable[[str], None] | None = None,
                 joint_speed: float = C.JOINT_SPEED_LIMIT) -> PickResult:
    """Run ``plan`` on ``arm``: open, approach, descend, close, lift, hold, read, retreat.

    Args:
        arm: any :class:`Arm` (the twin, the real xArm6, a remote arm).
        plan: from :meth:`GraspPlanner.plan_pick`, planned from the arm's current joints.
        check: called with the next stage's name before each stage; raise to abandon the pick
            (the session's Stop).
        on_stage: called with each stage's name once it is done (``held`` = after the hold,
            before the retreat: where a scorer looks).
        joint_speed: cap (rad/s) of the short move that rejoins a trajectory's start.

    Raises:
        TeleograspError: the arm refused or failed a command (nothing further is sent).
    """
    t0 = time.perf_counter()
    done: list[str] = []

    def stage(name: str, fn: Callable[[], object]) -> object:
        if check is not None:
            check(name)
        out = fn()
        done.append(name)
        if on_stage is not None:
            on_stage(name)
        return out

    def follow(traj: JointTrajectory) -> Callable[[], None]:
        return lambda: arm.follow_trajectory(_joined(arm, traj, joint_speed))

    stage("open", lambda: arm.set_gripper(plan.open_width))
    stage("approach", follow(plan.approach))
    stage("descend", follow(plan.descend))
    closed = stage("close", lambda: arm.set_gripper(0.0, plan.grip_force))
    stage("lift", follow(plan.lift))
    stage("hold", lambda: arm.hold(plan.hold_time))
    held = stage("held", lambda: arm.get_state().gripper)
    w_closed = float(getattr(closed, "width", 0.0))
    w_held = float(getattr(held, "width", 0.0))
    if w_held > plan.held_width:
        outcome = PickOutcome.HELD
    elif w_closed > plan.held_width:
        outcome = PickOutcome.DROPPED
    else:
        outcome = PickOutcome.EMPTY
    if plan.retreat is not None:
        stage("retreat", follow(plan.retreat))
    return PickResult(outcome, w_closed, w_held, time.perf_counter() - t0, tuple(done))

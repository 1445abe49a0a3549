"""One benchmark attempt: plan and execute a proposed grasp through the product's pick
(:meth:`GraspPlanner.plan_pick` + :func:`grasping.planning.pick.execute_pick`, exactly what the
operator's Execute runs), then score it from ground truth (:mod:`teleograsp.bench.scoring`).

Success = the object's lowest point is >= 10 cm above the table at the end of the lift and
still is after the 2 s hold, with the fingers on it. Every failure gets a cause.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

from grasping.planning.pick import execute_pick
from teleograsp.bench.methods import Proposal
from teleograsp.bench.scoring import Scorer
from teleograsp.bench.world import World
from teleograsp.core.errors import (
    InvalidInputError,
    TeleograspError,
    UnreachableError,
    WorkspaceViolationError,
)
from teleograsp.core.grasp import Grasp


@dataclass
class ExecOutcome:
    """What happened: the failure code (see :mod:`teleograsp.bench.records`), measurements."""

    success: bool
    failure: str
    target: int = -1  # the object the grasp was aimed at (scoring: -1 = none)
    picked: int = -1  # index of the object held at the end (-1: none)
    match_fraction: float = 0.0
    lift_height: float = 0.0
    width_closed: float = 0.0
    planning: float = 0.0
    execution: float = 0.0
    sim_time: float = 0.0
    info: dict = field(default_factory=dict)


def run_attempt(world: World, proposal: Proposal, scorer: Scorer) -> ExecOutcome:
    """Execute ``proposal`` from the detection pose and score it.

    The arm ends back at the detection pose (the pick's retreat) with the gripper open; a held
    object is taken out of the scene (the drop-off bin) by the scorer before the retreat.
    """
    if proposal.target >= 0:  # the oracle names its target itself
        target, frac = proposal.target, 1.0
    else:
        target, frac = scorer.attribute(proposal.mask, proposal.stamp)
    arm, grasp = world.arm, proposal.grasp
    t_sim0 = arm.sim_time
    t0 = time.perf_counter()
    try:
        plan = world.planner.plan_pick(grasp, arm.get_state().q)
    except (UnreachableError, WorkspaceViolationError, InvalidInputError) as e:
        return ExecOutcome(False, "unreachable", target, -1, frac,
                           planning=time.perf_counter() - t0,
                           info={"error": str(e), "error_type": type(e).__name__})
    planning = time.perf_counter() - t0
    scorer.before()
    t1 = time.perf_counter()
    info: dict = {"plan": plan.to_dict()}
    try:
        result = execute_pick(arm, plan, on_stage=scorer.on_stage)
        info["pick"] = {"outcome": result.outcome.value, "stages": list(result.stages),
                        "width_held": result.width_held}
        width_closed = result.width_closed
    except TeleograspError as e:  # the arm failed mid-motion (e.g. unstable contact)
        info.update(error=str(e), error_type=type(e).__name__)
        width_closed = arm.gripper_state().width
        try:
            arm.open_gripper()
            arm.move_to_joints(world.q_detection)
        except TeleograspError:
            pass
    execution = time.perf_counter() - t1
    v = scorer.verdict(target, frac, plan.open_width, width_closed)
    arm.open_gripper()  # the drop-off lets go
    if "error" in info and v.failure != "none":
        failure = "crashed"
    else:
        failure = v.failure
    return ExecOutcome(failure == "none", failure, v.target, v.picked, frac, v.lift_height,
                       float(width_closed), planning, execution, arm.sim_time - t_sim0,
                       {**info, **v.info})


def execute_and_score(world: World, grasp: Grasp, target: int = -1) -> ExecOutcome:
    """One attempt of ``grasp`` aimed at object ``target`` (tests, examples): the same
    :func:`run_attempt` the pick loop runs, with a fresh scorer."""
    return run_attempt(world, Proposal(grasp, None, target), Scorer(world))

"""A grasp that loses its object after the close is reported the same way on the twin and on the
real arm: ``execute_pick`` reads the gripper after the hold and says ``dropped``. On the twin the
object slips out of a weak grip by contact physics; on the real driver (against the fake SDK)
the fake gripper's fingers close on to their target once the object is gone, as a
position-controlled xArm Gripper does."""

from __future__ import annotations

import numpy as np
import pytest

from grasping.planning.pick import PickOutcome, execute_pick
from grasping.planning.planner import GraspPlanner, PickConfig
from robots.xarm6 import constants as C
from robots.xarm6.kinematics import XArm6Kinematics
from robots.xarm6.real import XArm6Real, XArm6RealConfig
from teleograsp.core.grasp import Grasp
from teleograsp.core.transforms import make_T, topdown_R
from tests.fakes.fake_xarm_api import FakeXArmAPI

KIN = XArm6Kinematics()
PICK = PickConfig(lifts=(0.10,), retreat=False, hold_time=0.6)


def _real(model: str) -> tuple[XArm6Real, FakeXArmAPI]:
    fakes: list[FakeXArmAPI] = []

    def factory(*args, **kwargs):
        fakes.append(FakeXArmAPI(*args, **kwargs))
        return fakes[-1]

    arm = XArm6Real(XArm6RealConfig(ip="10.0.0.1", gripper_model=model), api_factory=factory)
    arm.connect()
    return arm, fakes[0]


def _real_pick(model: str, lose: bool):
    arm, fake = _real(model)
    fake.gripper_obstacle_pos = 300.0  # a 30 mm object between the fingers
    g = Grasp(make_T(topdown_R(0.0), [0.40, 0.0, 0.03]), 0.05)
    plan = GraspPlanner(KIN, PICK).plan_pick(g, arm.get_state().q)

    def on_stage(name: str) -> None:
        if name == "lift" and lose:
            fake.lose_object_after(0.2)  # mid-hold

    try:
        return execute_pick(arm, plan, on_stage=on_stage), fake
    finally:
        arm.disconnect()


@pytest.mark.parametrize("model", ["g1", "g2"])
def test_real_arm_reports_an_object_lost_during_the_hold_as_dropped(model):
    res, fake = _real_pick(model, lose=True)
    assert res.outcome is PickOutcome.DROPPED, res
    assert res.width_closed == pytest.approx(0.03) and res.width_held < 0.0025
    assert "slipped" in res.describe()
    assert res.stages[-2:] == ("hold", "held")
    assert fake.violations == []


@pytest.mark.parametrize("model", ["g1", "g2"])
def test_real_arm_reports_a_kept_object_as_held(model):
    res, _ = _real_pick(model, lose=False)
    assert res.outcome is PickOutcome.HELD and res.width_held == pytest.approx(0.03)


@pytest.mark.slow
def test_twin_reports_an_object_that_slips_out_of_a_weak_grip_as_dropped():
    from tests.test_robot_twin import OBJ_XY, _scene

    arm, z = _scene("cylinder")  # 0.15 kg, 40 mm across
    obj = arm.data.body("obj")
    z0 = float(obj.xpos[2])
    planner = GraspPlanner(KIN, PickConfig(lifts=(0.10,), retreat=False, grip_force=0.5))
    g = Grasp(make_T(topdown_R(0.0), [*OBJ_XY, z]), 0.06)
    res = execute_pick(arm, planner.plan_pick(g, arm.get_state().q))
    assert res.outcome is PickOutcome.DROPPED, res
    assert res.width_closed == pytest.approx(0.04, abs=0.0035)
    assert float(obj.xpos[2]) - z0 < 0.02  # it is back on the table, not in the hand
    # The same object in a firm grip is held: the weak force is what lost it.
    arm, z = _scene("cylinder")
    firm = GraspPlanner(KIN, PickConfig(lifts=(0.10,), retreat=False,
                                        grip_force=C.GRIPPER_MAX_FORCE))
    res = execute_pick(arm, firm.plan_pick(g, arm.get_state().q))
    assert res.outcome is PickOutcome.HELD, res
    assert np.isfinite(res.width_held)

"""The IK loop's own QP step against ``mink.solve_ik``: the same step, to the bit."""

from __future__ import annotations

import mink
import numpy as np
import pytest

from robots.xarm6 import model as M
from robots.xarm6.kinematics import XArm6Kinematics


@pytest.fixture(scope="module")
def kins() -> tuple[XArm6Kinematics, XArm6Kinematics]:
    fast, plain = XArm6Kinematics(), XArm6Kinematics()

    def mink_step(task: mink.FrameTask) -> np.ndarray:
        return mink.solve_ik(plain._configuration, [task], 1.0, "daqp",
                             damping=plain.config.damping, limits=plain._limits)

    plain._qp_step = mink_step  # type: ignore[method-assign]
    return fast, plain


def _same(a, b) -> bool:
    return (a.q.tobytes() == b.q.tobytes() and a.converged == b.converged
            and a.iterations == b.iterations and a.pos_err == b.pos_err
            and a.rot_err == b.rot_err)


@pytest.mark.parametrize("position_only", [False, True])
def test_ik_matches_mink_solve_ik_bitwise(kins, position_only: bool) -> None:
    fast, plain = kins
    rng = np.random.default_rng(0)
    lo, hi = np.array([-2.0, -1.5, -2.5, -2.0, -1.5, -2.0]), np.array([2.0, 1.5, 0.0, 2, 1.5, 2])
    n_conv = 0
    for i in range(30):
        T = fast.fk(rng.uniform(lo, hi))
        if i % 3 == 0:  # some targets out of reach or beyond the joint limits
            T[:3, 3] += rng.uniform(-0.4, 0.4, 3)
        q0 = None if i % 2 else np.clip(rng.uniform(lo, hi), lo, hi)
        a = fast.ik(T, q0, position_only=position_only, max_iters=40)
        b = plain.ik(T, q0, position_only=position_only, max_iters=40)
        assert _same(a, b), i
        n_conv += a.converged
    assert 5 <= n_conv < 30  # both outcomes exercised


def test_step_matches_at_the_joint_limits(kins) -> None:
    """Active limit constraints: a warm start on the limits, a target beyond them."""
    fast, plain = kins
    q = M.home_joints().copy()
    q[1] = fast._limits[0].upper[1]
    T = fast.fk(q)
    T[2, 3] -= 0.3
    assert _same(fast.ik(T, q, max_iters=20), plain.ik(T, q, max_iters=20))

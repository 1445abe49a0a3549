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


def test_rotation_angle_matches_its_numpy_form() -> None:
    from scipy.spatial.transform import Rotation

    from teleograsp.core.transforms import rotation_angle

    rng = np.random.default_rng(2)
    Rs = Rotation.random(400, random_state=3).as_matrix()
    pairs = [(Rs[i], Rs[i + 1]) for i in range(len(Rs) - 1)] + [(R, R) for R in Rs[:50]]
    pairs += [(R, R @ Rotation.from_rotvec(rng.normal(size=3) * s).as_matrix())
              for R, s in zip(Rs, np.tile([1e-8, 1e-5, 1e-3, 3.1], 100))]
    for a, b in pairs:
        plain = float(np.arccos(np.clip((np.trace(a.T @ b) - 1.0) / 2.0, -1.0, 1.0)))
        assert rotation_angle(a, b) == plain
    assert np.isnan(rotation_angle(np.full((3, 3), np.nan), np.eye(3)))


def test_position_error_is_numpys_norm() -> None:
    kin = XArm6Kinematics()
    rng = np.random.default_rng(5)
    for _ in range(200):
        kin._configuration.update(M.home_joints() + rng.normal(size=6) * 0.3)
        T = np.eye(4)
        T[:3, 3] = rng.normal(size=3) * 0.4
        p = kin._configuration.data.site_xpos[kin._site]
        assert kin._errors(T, True)[0] == float(np.linalg.norm(p - T[:3, 3]))

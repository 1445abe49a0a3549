"""mink IK of the xArm6 TCP: round trips, position-only mode, limits, bad input, speed."""

from __future__ import annotations

import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robots.xarm6 import constants as C
from robots.xarm6.kinematics import XArm6Kinematics, check_joint_limits
from teleograsp.core.errors import InvalidInputError, UnreachableError
from teleograsp.core.transforms import make_T, rot_x, rotation_angle, topdown_R

KIN = XArm6Kinematics()


def _random_q(rng: np.random.Generator) -> np.ndarray:
    # Away from the limits by a margin so a perturbed warm start stays meaningful.
    lo, hi = C.JOINT_LOWER + 0.1, C.JOINT_UPPER - 0.1
    return rng.uniform(np.maximum(lo, -np.pi), np.minimum(hi, np.pi))


def test_fk_ik_round_trip_seeded() -> None:
    rng = np.random.default_rng(3)
    for _ in range(60):
        q = _random_q(rng)
        T = KIN.fk(q)
        res = KIN.ik(T, q + rng.normal(0.0, 0.1, 6))
        assert res.converged, res
        T2 = KIN.fk(res.q)
        assert np.linalg.norm(T2[:3, 3] - T[:3, 3]) < 5e-4
        assert rotation_angle(T2[:3, :3], T[:3, :3]) < 5e-3
        assert np.all(res.q >= C.JOINT_LOWER - 1e-9) and np.all(res.q <= C.JOINT_UPPER + 1e-9)


@settings(max_examples=40, deadline=None, derandomize=True)
@given(x=st.floats(0.25, 0.55), y=st.floats(-0.3, 0.3), z=st.floats(0.01, 0.35),
       yaw=st.floats(-np.pi / 2, np.pi / 2), tilt=st.floats(-0.3, 0.3))
def test_topdown_grasps_over_the_table_round_trip(x: float, y: float, z: float, yaw: float,
                                                  tilt: float) -> None:
    T = make_T(topdown_R(yaw) @ rot_x(tilt), [x, y, z])
    q = KIN.solve_or_raise(T)
    T2 = KIN.fk(q)
    assert np.linalg.norm(T2[:3, 3] - T[:3, 3]) < 5e-4
    assert rotation_angle(T2[:3, :3], T[:3, :3]) < 5e-3


def test_position_only_leaves_orientation_free() -> None:
    q0 = np.array([0.0, -0.5, -0.6, 0.0, 1.1, 0.0])
    T = KIN.fk(q0)
    T_far = T.copy()
    T_far[:3, :3] = rot_x(2.5)  # an orientation the full solve would chase
    T_far[:3, 3] += [0.05, 0.08, -0.05]
    res = KIN.ik(T_far, q0, position_only=True)
    assert res.converged and res.rot_err == 0.0
    assert np.linalg.norm(KIN.fk(res.q)[:3, 3] - T_far[:3, 3]) < 5e-4
    # Small position-only move: the orientation barely changes.
    assert rotation_angle(KIN.fk(res.q)[:3, :3], T[:3, :3]) < 0.5


def test_small_warm_started_moves_are_fast() -> None:
    rng = np.random.default_rng(4)
    q = np.array([0.0, -0.5, -0.6, 0.0, 1.1, 0.0])
    T0 = KIN.fk(q)
    times = []
    for _ in range(50):
        T = T0.copy()
        T[:3, 3] += rng.normal(0.0, 0.01, 3)
        t = time.perf_counter()
        res = KIN.ik(T, q)
        times.append(time.perf_counter() - t)
        assert res.converged
    assert float(np.median(times)) < 0.005


def test_limits_are_enforced() -> None:
    # A target that needs joint3 beyond its upper limit (elbow bent backwards) is refused.
    q_bad = np.array([0.0, 0.0, 0.6, 0.0, 0.0, 0.0])
    with pytest.raises(InvalidInputError, match="joint3"):
        check_joint_limits(q_bad)
    res = KIN.ik(KIN.fk(np.array([0.0, -0.5, -0.6, 0.0, 1.1, 0.0])),
                 np.array([0.0, 0.0, 0.19, 0.0, 0.0, 0.0]))
    assert np.all(res.q <= C.JOINT_UPPER + 1e-9) and np.all(res.q >= C.JOINT_LOWER - 1e-9)


def test_bad_input_raises_project_errors() -> None:
    with pytest.raises(InvalidInputError, match="NaN"):
        KIN.fk(np.array([0.0, np.nan, 0, 0, 0, 0]))
    with pytest.raises(InvalidInputError, match="shape"):
        KIN.fk(np.zeros(5))
    T = np.eye(4)
    T[0, 3] = np.nan
    with pytest.raises(InvalidInputError, match="NaN"):
        KIN.ik(T)
    with pytest.raises(InvalidInputError):
        KIN.solve_or_raise(T)


def test_unreachable_raises_before_iterating() -> None:
    T = make_T(topdown_R(0.0), [1.2, 0.0, 0.2])
    with pytest.raises(UnreachableError, match="out of reach"):
        KIN.solve_or_raise(T)
    with pytest.raises(UnreachableError, match="out of reach"):
        KIN.solve_or_raise(T, position_only=True)
    # Inside the reach sphere but behind the joint limits / too close under the base.
    with pytest.raises(UnreachableError):
        KIN.solve_or_raise(make_T(topdown_R(0.0), [0.0, 0.0, 0.05]))

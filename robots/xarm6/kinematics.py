"""Forward and inverse kinematics of the xArm6 TCP with mink, over the arm's own MJCF.

The kinematic model is ``xarm6.xml`` stripped of its gripper joints and of every geom (the
TCP site on ``link6`` is all IK needs), so a solve is a 6-DoF differential-IK loop: a mink
:class:`~mink.FrameTask` on the ``tcp`` site, a :class:`~mink.ConfigurationLimit` (joint limits
enforced at every step), Levenberg-Marquardt damping, an iteration cap. Frames: world = robot base.

    kin = XArm6Kinematics()
    T_world_tcp = kin.fk(q)
    result = kin.ik(T_world_tcp_target, q_init)        # IKResult(q, converged, ...)
    q = kin.solve_or_raise(T_world_tcp_target, q_init)  # UnreachableError if it did not converge
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import daqp
import mink
import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from robots.xarm6 import constants as C
from robots.xarm6 import model as M
from teleograsp.core.errors import InvalidInputError, UnreachableError
from teleograsp.core.transforms import check_transform, inv_T, make_T, rotation_angle

# Largest distance the link6 origin can have from the shoulder (joint2 axis point):
# upper arm |(0.0535, 0.2845)| + forearm |(0.0775, 0.3425)| + wrist |(0.076, 0.097)|.
SHOULDER = np.array([0.0, 0.0, 0.267])
LINK6_MAX_DISTANCE = float(np.hypot(0.0535, 0.2845) + np.hypot(0.0775, 0.3425)
                           + np.hypot(0.076, 0.097))
TCP_MAX_DISTANCE = LINK6_MAX_DISTANCE + C.TCP_OFFSET_Z


@dataclass(frozen=True)
class IKConfig:
    """Settings of the differential-IK loop.

    Attributes:
        max_iters: iteration cap.
        pos_tol: converged when the TCP position error is below this (m) ...
        rot_tol: ... and the orientation error below this (rad; ignored when position-only).
        damping: Levenberg-Marquardt damping of the QP (regularises near singularities).
        reach_margin: slack (m) on the geometric reach test made before any iteration.
        max_step: largest joint change (rad) of one iteration.
    """

    max_iters: int = 100
    pos_tol: float = 2e-4
    rot_tol: float = 2e-3
    damping: float = 1e-4
    reach_margin: float = 0.005
    max_step: float = 0.2


@dataclass(frozen=True)
class IKResult:
    """Outcome of :meth:`XArm6Kinematics.ik`: joints q (6,), whether it converged, the final
    position error (m) and orientation error (rad), and the iterations used."""

    q: NDArray[np.float64]
    converged: bool
    pos_err: float
    rot_err: float
    iterations: int


def _check_q(q: ArrayLike, what: str = "joint positions") -> NDArray[np.float64]:
    a = np.asarray(q, dtype=np.float64)
    if a.shape != (6,):
        raise InvalidInputError(f"{what} must have shape (6,), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise InvalidInputError(f"{what} contain NaN or inf: {a.tolist()}")
    return a


def check_joint_limits(q: ArrayLike, what: str = "joint target", tol: float = 1e-6) -> None:
    """Raise :class:`InvalidInputError` naming each joint of ``q`` (6,) outside its limits."""
    a = _check_q(q, what)
    bad = [f"{n}={v:.4f} not in [{lo:.4f}, {hi:.4f}]"
           for n, v, lo, hi in zip(C.JOINT_NAMES, a, C.JOINT_LOWER, C.JOINT_UPPER)
           if v < lo - tol or v > hi + tol]
    if bad:
        raise InvalidInputError(f"{what} outside the joint limits: " + "; ".join(bad))


def build_kinematic_model() -> mujoco.MjModel:
    """The arm alone with the 6 arm joints, no gripper joints, actuators or geoms."""
    spec = M.load_arm_spec()
    for elements in (spec.equalities, spec.actuators, spec.tendons, spec.excludes):
        for element in list(elements):
            spec.delete(element)
    for name in M.GRIPPER_JOINTS:
        spec.delete(spec.joint(name))
    for elements in (spec.keys, spec.geoms, spec.meshes):
        for element in list(elements):
            spec.delete(element)
    return spec.compile()


class XArm6Kinematics:
    """FK and mink IK of the TCP (``T_world_tcp``, world = robot base). Not thread-safe: use
    one instance per thread."""

    def __init__(self, config: IKConfig | None = None) -> None:
        self.config = config or IKConfig()
        self.model = build_kinematic_model()
        self.data = mujoco.MjData(self.model)
        self._configuration = mink.Configuration(self.model)
        self._task_pose = mink.FrameTask("tcp", "site", position_cost=1.0, orientation_cost=1.0,
                                         lm_damping=1e-6)
        self._task_pos = mink.FrameTask("tcp", "site", position_cost=1.0, orientation_cost=0.0,
                                        lm_damping=1e-6)
        self._limits = [mink.ConfigurationLimit(self.model, gain=0.95)]
        self._site = self.model.site("tcp").id
        self._link6 = self.model.body("link6").id
        self._nv = int(self.model.nv)
        lim = self._limits[0]
        if lim.projection_matrix is None or len(lim.indices) != self._nv:
            raise InvalidInputError("the kinematic model must have 6 limited hinge joints")
        self._G_limits = np.vstack([lim.projection_matrix, -lim.projection_matrix])

    # -- forward kinematics -------------------------------------------------------------
    def fk(self, q: ArrayLike) -> NDArray[np.float64]:
        """``T_world_tcp`` (4, 4) at joints ``q`` (6,) rad."""
        self.data.qpos[:] = _check_q(q)
        mujoco.mj_kinematics(self.model, self.data)
        d = self.data
        return make_T(d.site_xmat[self._site].reshape(3, 3), d.site_xpos[self._site])

    def T_world_link6(self, q: ArrayLike) -> NDArray[np.float64]:
        """Pose of the flange frame ``link6`` (4, 4) at joints ``q`` (6,)."""
        self.data.qpos[:] = _check_q(q)
        mujoco.mj_kinematics(self.model, self.data)
        return make_T(self.data.xmat[self._link6].reshape(3, 3), self.data.xpos[self._link6])

    # -- inverse kinematics -------------------------------------------------------------
    def reach_error(self, T_world_tcp: NDArray, position_only: bool = False) -> str | None:
        """Why the target is geometrically out of reach, or None if it may be reachable."""
        if position_only:
            dist, limit, what = (np.linalg.norm(T_world_tcp[:3, 3] - SHOULDER), TCP_MAX_DISTANCE,
                                 "TCP")
        else:
            p6 = (T_world_tcp @ inv_T(C.T_LINK6_TCP))[:3, 3]
            dist, limit, what = np.linalg.norm(p6 - SHOULDER), LINK6_MAX_DISTANCE, "flange"
        if dist > limit + self.config.reach_margin:
            p = np.round(T_world_tcp[:3, 3], 3).tolist()
            return (f"target TCP position {p} m is out of reach: its {what} would be "
                    f"{dist:.3f} m from the shoulder, the arm reaches at most {limit:.3f} m")
        return None

    def ik(self, T_world_tcp_target: ArrayLike, q_init: ArrayLike | None = None,
           position_only: bool = False, max_iters: int | None = None) -> IKResult:
        """Solve joints that put the TCP at ``T_world_tcp_target`` (4, 4).

        Args:
            T_world_tcp_target: target pose; with ``position_only`` only its translation counts.
            q_init: warm start (6,) rad (default: the ``home`` joints).
            position_only: leave the orientation free.
            max_iters: override of the iteration cap.

        Returns:
            IKResult; ``converged`` is False when the tolerance was not met (nothing raised for
            that here; :meth:`solve_or_raise` raises).

        Raises:
            InvalidInputError: NaN/inf or malformed target or warm start.
        """
        T = check_transform(T_world_tcp_target, "IK target T_world_tcp")
        q0 = M.home_joints() if q_init is None else _check_q(q_init, "IK warm start q_init")
        q0 = np.clip(q0, C.JOINT_LOWER, C.JOINT_UPPER)
        cfg = self.config
        iters = cfg.max_iters if max_iters is None else int(max_iters)
        task = self._task_pos if position_only else self._task_pose
        task.set_target(mink.SE3.from_matrix(T))
        conf = self._configuration
        conf.update(q0)
        pos_err, rot_err = self._errors(T, position_only)
        it = 0
        while it < iters and not (pos_err < cfg.pos_tol and rot_err < cfg.rot_tol):
            dq = self._qp_step(task)
            step = float(np.abs(dq).max())
            if step > cfg.max_step:  # a Newton step is only trusted near the solution
                dq *= cfg.max_step / step
            conf.integrate_inplace(dq, 1.0)
            it += 1
            pos_err, rot_err = self._errors(T, position_only)
            if float(np.abs(dq).max()) < 1e-9:
                break
        q = np.clip(conf.q.copy(), C.JOINT_LOWER, C.JOINT_UPPER)
        converged = pos_err < cfg.pos_tol and rot_err < cfg.rot_tol
        return IKResult(q, bool(converged), float(pos_err), float(rot_err), it)

    def _qp_step(self, task: mink.FrameTask) -> NDArray[np.float64]:
        """One differential-IK step (6,): the QP of ``mink.solve_ik(conf, [task], 1.0, "daqp",
        damping, limits)`` built and solved with the same arithmetic (the same H, c, G, h and
        DAQP call, hence the same step to the bit, ``tests/test_kinematics_fast.py``) without
        the generic problem and solution objects around it, which cost as much as the solve."""
        conf = self._configuration
        W, e, mu = task.compute_qp_residual(conf)
        H = W.T @ W
        c = -(e @ W)
        H.flat[:: self._nv + 1] += self.config.damping + (0.0 + mu)
        # ConfigurationLimit.compute_qp_inequalities for hinge joints (mj_differentiatePos
        # with dt = 1 is the plain difference): P dq <= gain (upper - q), -P dq <= gain (q - lower)
        lim, q = self._limits[0], conf.q
        h = np.concatenate([lim.gain * (lim.upper - q)[lim.indices],
                            lim.gain * (q - lim.lower)[lim.indices]])
        m = h.shape[0]  # fresh bound and sense arrays per solve, as qpsolvers passes them
        x, _, exitflag, _ = daqp.solve(H, c, self._G_limits, h, np.full(m, -1e30),
                                       np.zeros(m, dtype=np.intc))  # C int, as DAQP takes it
        if exitflag <= 0:
            raise mink.NoSolutionFound("daqp")
        return x

    def _errors(self, T: NDArray, position_only: bool) -> tuple[float, float]:
        d = self._configuration.data
        e = d.site_xpos[self._site] - T[:3, 3]
        pos_err = math.sqrt(float(e.dot(e)))  # np.linalg.norm of a vector: sqrt(x . x)
        if position_only:
            return pos_err, 0.0
        return pos_err, rotation_angle(d.site_xmat[self._site].reshape(3, 3), T[:3, :3])

    def solve_or_raise(self, T_world_tcp_target: ArrayLike, q_init: ArrayLike | None = None,
                       position_only: bool = False, what: str = "target") -> NDArray[np.float64]:
        """Joints (6,) for the target, or raise.

        Raises:
            InvalidInputError: malformed or non-finite target/warm start.
            UnreachableError: the target is beyond the arm's reach (checked geometrically
                first) or IK did not converge within the tolerance (message gives the residual).
        """
        T = check_transform(T_world_tcp_target, f"{what} T_world_tcp")
        why = self.reach_error(T, position_only)
        if why is not None:
            raise UnreachableError(f"{what}: {why}")
        res = self.ik(T, q_init, position_only)
        if res.converged:
            return res.q
        # Retry from home turned towards the target (avoids joint-limit corners of a poor
        # warm start), with a longer iteration budget.
        for seed in self._seeds(T):
            retry = self.ik(T, seed, position_only, max_iters=3 * self.config.max_iters)
            if retry.converged:
                return retry.q
        p = np.round(T[:3, 3], 3).tolist()
        raise UnreachableError(
            f"{what}: no joint solution for TCP at {p} m within the joint limits "
            f"(IK residual {res.pos_err * 1000:.1f} mm / {np.degrees(res.rot_err):.2f} deg "
            f"after {res.iterations} iterations)")

    def _seeds(self, T: NDArray) -> list[NDArray[np.float64]]:
        home = M.home_joints()
        turned = home.copy()
        turned[0] = np.arctan2(T[1, 3], T[0, 3])
        return [turned, home]

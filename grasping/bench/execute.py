"""Execute one grasp on the MuJoCo twin and score it from simulator ground truth.

The motion is the paper's: from the detection pose a joint move to the pre-grasp (0.15 m back
along the approach), a straight descent, close, a straight lift, a 2 s hold. Scoring (ground truth,
never fed back to the method): success = the object's lowest point is >= 10 cm above the table at
the end of the lift and still is 2 s later, with the fingers on it. Every failure gets a cause.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import mujoco
import numpy as np
from numpy.typing import NDArray

from grasping.errors import InvalidInputError, UnreachableError, WorkspaceViolationError
from grasping.grasp import Grasp
from grasping.planning.planner import GraspPlanner
from robots.xarm6 import constants as C
from robots.xarm6.twin import MujocoArm
from scenes.tabletop import TabletopScene

LIFT_SUCCESS = 0.10  # m, the object's lowest point above the table
HOLD_TIME = 2.0  # s


@dataclass(frozen=True)
class ExecConfig:
    """Motion settings (the xArm6's limits cap them; see ``TwinConfig``).

    Attributes:
        pregrasp_distance: m back along the approach.
        descend_speed: TCP speed of the descent and lift (m/s).
        lifts: how far the TCP rises after closing (m, world z): the first one reachable.
        hold_time: s held in the air before the check.
        grip_force: N.
        open_margin: m added to the grasp's width when opening before the descent.
    """

    pregrasp_distance: float = C.PREGRASP_DISTANCE
    descend_speed: float = 0.15
    lifts: tuple[float, ...] = (0.30, 0.25, 0.20, 0.15)
    hold_time: float = HOLD_TIME
    grip_force: float = C.GRIPPER_MAX_FORCE
    open_margin: float = 0.02


@dataclass
class ExecOutcome:
    """What happened: the failure code (see :mod:`grasping.bench.records`), measurements."""

    success: bool
    failure: str
    picked: int = -1  # index of the object held at the end (-1: none)
    lift_height: float = 0.0
    width_closed: float = 0.0
    planning: float = 0.0
    execution: float = 0.0
    sim_time: float = 0.0
    info: dict = field(default_factory=dict)


def gripper_geoms(model: mujoco.MjModel) -> NDArray[np.int64]:
    """Geom ids of the gripper (every body below ``link6``)."""
    link6 = model.body("link6").id
    below = []
    for b in range(model.nbody):
        p = b
        while p not in (0, link6):
            p = model.body_parentid[p]
        if p == link6 and b != link6:
            below.append(b)
    return np.flatnonzero(np.isin(model.geom_bodyid, below)).astype(np.int64)


def touching(scene: TabletopScene, grip: NDArray[np.int64]) -> set[int]:
    """Indices of the objects in contact with a gripper geom now."""
    d, go = scene.data, scene.geom_object
    out: set[int] = set()
    gset = set(grip.tolist())
    for c in d.contact[: d.ncon]:
        g1, g2 = int(c.geom1), int(c.geom2)
        if g1 in gset and go[g2] >= 0:
            out.add(int(go[g2]))
        elif g2 in gset and go[g1] >= 0:
            out.add(int(go[g1]))
    return out


def lowest_points(scene: TabletopScene) -> NDArray[np.float64]:
    """(N,) lowest point of each object above the table (m). Ground truth, scoring only."""
    return scene.object_aabbs()[:, 0, 2] - C.TABLE_Z


def execute_grasp(arm: MujocoArm, scene: TabletopScene, planner: GraspPlanner, grasp: Grasp,
                  target: int, q_detection: NDArray,
                  config: ExecConfig | None = None) -> ExecOutcome:
    """Run ``grasp`` (aimed at object ``target``, -1 if unknown) from the detection pose.

    The arm ends back at the detection pose with the gripper open; a held object is taken out of
    the scene (placed on the floor far from the table), as a pick-and-place would.
    """
    cfg = config or ExecConfig()
    t_sim0 = arm.sim_time
    grip = gripper_geoms(scene.model)
    T_grasp = grasp.T_world_tcp
    T_pre = grasp.pregrasp(cfg.pregrasp_distance)
    # Planning: the planner solves and checks pre-grasp -> grasp -> lift (IK, workspace, table
    # clearance, timing) before anything moves; the twin then tracks the same poses. The lift
    # is the highest of ``cfg.lifts`` the arm reaches from there.
    t0 = time.perf_counter()
    width = min(C.GRIPPER_STROKE, grasp.width + cfg.open_margin)
    error = ""
    T_lift = T_grasp
    q_pre = None
    for lift in cfg.lifts:
        T_lift = T_grasp.copy()
        T_lift[:3, 3] += np.array([0.0, 0.0, lift])
        try:
            plan = planner.plan(np.stack([T_pre, T_grasp, T_lift]), q_detection, width)
            q_pre = plan.waypoint_q[0]
            break
        except (UnreachableError, WorkspaceViolationError, InvalidInputError) as e:
            error = str(e)
            if "waypoint 2" not in error:
                break
    if q_pre is None:
        return ExecOutcome(False, "unreachable", planning=time.perf_counter() - t0,
                           info={"error": error})
    planning = time.perf_counter() - t0
    low0 = lowest_points(scene)
    pos0 = scene.object_positions()
    t1 = time.perf_counter()
    info: dict = {}
    try:
        arm.set_gripper(min(C.GRIPPER_STROKE, grasp.width + cfg.open_margin))
        arm.move_to_joints(q_pre)
        arm.move_cartesian([T_grasp], speed=cfg.descend_speed)
    except (UnreachableError, WorkspaceViolationError, InvalidInputError) as e:
        _back(arm, q_detection)
        return ExecOutcome(False, "unreachable", planning=planning,
                           execution=time.perf_counter() - t1, sim_time=arm.sim_time - t_sim0,
                           info={"error": str(e)})
    pushed = np.linalg.norm(scene.object_positions()[:, :2] - pos0[:, :2], axis=1)
    g = arm.set_gripper(0.0, cfg.grip_force)
    contact = touching(scene, grip)
    info.update(width_closed=g.width, contact=sorted(contact),
                pushed_mm=float(1000 * pushed[target]) if target >= 0 else None)
    try:
        arm.move_cartesian([T_lift], speed=cfg.descend_speed)
    except (UnreachableError, WorkspaceViolationError, InvalidInputError) as e:
        info["error"] = str(e)
    low_lift = lowest_points(scene)
    arm.step(int(round(cfg.hold_time / scene.model.opt.timestep)))
    low_hold = lowest_points(scene)
    held_now = touching(scene, grip)
    # Only objects this attempt raised count: ones already off the table (picked earlier and
    # parked in the drop-off, resting on something high) would otherwise read as "lifted".
    lifted = [i for i in range(len(low0))
              if low0[i] < LIFT_SUCCESS and low_lift[i] >= LIFT_SUCCESS]
    held = [i for i in lifted if low_hold[i] >= LIFT_SUCCESS and i in held_now]
    picked = (target if target in held else held[0]) if held else -1
    if held and (target < 0 or target in held):
        failure = "none"
    elif held:
        failure = "wrong_object"
    elif lifted:
        failure = "slipped"
    elif target >= 0 and target in contact and g.width >= width - 0.004:
        failure = "blocked"
    elif target >= 0 and target in contact:
        failure = "not_lifted"
    elif target >= 0 and pushed[target] > 0.02:
        failure = "collision"
    else:
        failure = "missed"
    if picked >= 0:
        _remove(scene, picked)
    _back(arm, q_detection)
    lift_h = float(low_hold[target]) if target >= 0 else float(max(low_hold, default=0.0))
    return ExecOutcome(failure == "none", failure, picked, lift_h, float(g.width), planning,
                       time.perf_counter() - t1, arm.sim_time - t_sim0, info)


def _back(arm: MujocoArm, q_detection: NDArray) -> None:
    """Open, rise straight up a little if low, and return to the detection pose."""
    arm.open_gripper()
    T = arm.get_state().T_world_tcp.copy()
    if T[2, 3] < 0.15:
        T[2, 3] = 0.2
        try:
            arm.move_cartesian([T], speed=0.3)
        except (UnreachableError, WorkspaceViolationError, InvalidInputError):
            pass
    arm.move_to_joints(q_detection)


def _remove(scene: TabletopScene, index: int) -> None:
    """Take a picked object out of the workspace (the pick-and-place's drop-off bin): parked
    far from the table, out of collision, weightless. Scene management after scoring, not part
    of any grasp."""
    m, d = scene.model, scene.data
    b = int(scene.object_body_ids[index])
    geoms = m.geom_bodyid == b
    m.geom_contype[geoms] = 0
    m.geom_conaffinity[geoms] = 0
    m.body_gravcomp[b] = 1.0
    j = m.body_jntadr[b]
    qa, va = m.jnt_qposadr[j], m.jnt_dofadr[j]
    d.qpos[qa:qa + 7] = [-1.5 + 0.3 * index, 2.0, 0.5, 1.0, 0.0, 0.0, 0.0]
    d.qvel[va:va + 6] = 0.0
    mujoco.mj_forward(m, d)

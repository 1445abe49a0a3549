"""The MuJoCo twin grasps by contact physics: top-down grasps of primitive objects lift 10 cm
and hold 2 s, release drops, closing on nothing reads ~0, a flat plate fails; motions respect
the speed limits; bad input raises before any motion; stop() works from another thread."""

from __future__ import annotations

import threading

import mujoco
import numpy as np
import pytest

from robots.xarm6 import constants as C
from robots.xarm6 import model as M
from robots.xarm6.kinematics import XArm6Kinematics
from robots.xarm6.twin import MujocoArm, detection_pose_joints
from teleograsp.core.errors import (
    InvalidInputError,
    NotConnectedError,
    UnreachableError,
    WorkspaceViolationError,
)
from teleograsp.core.transforms import make_T, topdown_R

KIN = XArm6Kinematics()
Q_DETECT = detection_pose_joints(KIN)
OBJ_XY = (0.40, 0.0)
G = mujoco.mjtGeom


def _add_object(spec: mujoco.MjSpec, kind: str) -> float:
    """Add primitive test object ``obj`` at OBJ_XY resting on the table; returns grasp z."""
    body = spec.worldbody.add_body(name="obj")
    body.add_freejoint()
    if kind == "plate":  # 18 cm disc with a 2 cm rim: wider than the 85 mm stroke
        base = body.add_geom(type=G.mjGEOM_CYLINDER, size=[0.09, 0.003, 0], mass=0.2)
        base.pos = [0, 0, 0.003]
        for a in np.linspace(0, 2 * np.pi, 24, endpoint=False):
            rim = body.add_geom(type=G.mjGEOM_BOX, size=[0.004, 0.012, 0.01], mass=0.01)
            rim.pos = [0.086 * np.cos(a), 0.086 * np.sin(a), 0.01]
            rim.quat = [np.cos(a / 2), 0, 0, np.sin(a / 2)]
        body.pos = [*OBJ_XY, 0.0005]
        return 0.01
    geom = body.add_geom(name="obj")
    if kind == "box":
        geom.type, geom.size, geom.mass, h = G.mjGEOM_BOX, [0.015, 0.015, 0.015], 0.05, 0.015
    elif kind == "cylinder":
        geom.type, geom.size, geom.mass, h = G.mjGEOM_CYLINDER, [0.02, 0.04, 0], 0.15, 0.04
    elif kind == "screw":  # 8 mm thick, 5 cm long, lying across the closing axis
        geom.type, geom.size, geom.mass, h = G.mjGEOM_CAPSULE, [0.004, 0.021, 0], 0.01, 0.004
        body.quat = [np.sqrt(0.5), np.sqrt(0.5), 0, 0]
    elif kind == "sphere":  # soft-ish ball: soft on the table; the pads' priority sets the grip
        geom.type, geom.size, geom.mass, h = G.mjGEOM_SPHERE, [0.025, 0, 0], 0.06, 0.025
        geom.solref, geom.solimp = [0.01, 1], [0.8, 0.95, 0.004, 0.5, 2]
    else:
        raise ValueError(kind)
    geom.friction = [0.8, 0.01, 0.0001]
    body.pos = [*OBJ_XY, h + 0.0005]
    return max(h, 0.003)


def _scene(kind: str | None) -> tuple[MujocoArm, float]:
    spec = M.load_scene_spec()
    z = _add_object(spec, kind) if kind else 0.02
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    key_q = data.qpos[M.arm_qpos_indices(model)].copy()
    data.qpos[M.arm_qpos_indices(model)] = Q_DETECT
    data.ctrl[:6] = Q_DETECT
    assert np.allclose(key_q, M.home_joints())
    arm = MujocoArm(model, data, kinematics=KIN)
    arm.connect()
    arm.step(150)  # settle the object
    return arm, z


def _warnings(arm: MujocoArm) -> list[int]:
    return [w.number for w in arm.data.warning]


def _grasp(arm: MujocoArm, z: float, yaw: float = 0.0, width: float = 0.06) -> None:
    """The product's pick (pre-grasp, descend, close, lift 10 cm, hold 2 s), ending in the air."""
    from grasping.planning.pick import execute_pick
    from grasping.planning.planner import GraspPlanner, PickConfig
    from teleograsp.core.grasp import Grasp

    planner = GraspPlanner(KIN, PickConfig(lifts=(0.10,), retreat=False))
    g = Grasp(make_T(topdown_R(yaw), [*OBJ_XY, z]), width)
    execute_pick(arm, planner.plan_pick(g, arm.get_state().q))


@pytest.mark.parametrize("kind,width", [("box", 0.030), ("cylinder", 0.040),
                                        ("screw", 0.008), ("sphere", 0.050)])
def test_topdown_grasp_lifts_holds_and_releases(kind: str, width: float) -> None:
    arm, z = _scene(kind)
    obj = arm.data.body("obj")
    z0 = float(obj.xpos[2])
    _grasp(arm, z)  # lift 10 cm, hold 2 s
    lifted = float(obj.xpos[2]) - z0
    assert lifted > 0.095, f"{kind} lifted only {lifted:.3f} m"
    state = arm.get_state().gripper
    assert state.closed and state.force > 0.5 * C.GRIPPER_MAX_FORCE
    assert state.width == pytest.approx(width, abs=0.0035), state
    # Object still between the pads, not creeping out.
    tcp = arm.get_state().T_world_tcp
    assert np.linalg.norm(obj.xpos[:2] - tcp[:2, 3]) < 0.01
    arm.open_gripper()
    arm.step(200)
    assert float(obj.xpos[2]) - z0 < 0.01, "released object did not drop"
    assert _warnings(arm) == [0] * 7


def test_closing_on_nothing_reads_zero_width() -> None:
    arm, _ = _scene(None)
    state = arm.close_gripper()
    assert state.width < 0.003 and state.closed
    state = arm.open_gripper()
    assert state.width == pytest.approx(M.WIDTH_OPEN, abs=0.001) and not state.closed


def test_flat_plate_fails_topdown_grasp() -> None:
    arm, z = _scene("plate")
    obj = arm.data.body("obj")
    z0 = float(obj.xpos[2])
    _grasp(arm, z)
    arm.step(250)
    assert float(obj.xpos[2]) - z0 < 0.03
    assert arm.get_state().gripper.width < 0.005  # the pads closed on air above the plate


def test_joint_move_respects_speed_limit_and_arrives() -> None:
    arm, _ = _scene(None)
    peak = [0.0]
    arm.step_callback = lambda m, d: peak.__setitem__(
        0, max(peak[0], float(np.abs(d.qvel[M.arm_dof_indices(m)]).max())))
    q_goal = Q_DETECT + np.array([0.8, 0.2, -0.2, 0.5, -0.3, 1.5])
    t0 = arm.sim_time
    arm.move_to_joints(q_goal)
    assert np.abs(arm.get_state().q - q_goal).max() < 3e-3
    assert peak[0] <= C.JOINT_SPEED_LIMIT * 1.05
    assert arm.sim_time - t0 >= 1.5 / C.JOINT_SPEED_LIMIT  # 1.5 rad at <= pi rad/s
    peak[0] = 0.0
    arm.move_to_joints(Q_DETECT, speed=0.5)
    assert peak[0] <= 0.5 * 1.05


def test_cartesian_move_tracks_and_caps_tcp_speed() -> None:
    arm, _ = _scene(None)
    site = arm.model.site("tcp").id
    prev = [arm.data.site_xpos[site].copy()]
    peak = [0.0]

    def watch(m: mujoco.MjModel, d: mujoco.MjData) -> None:
        v = np.linalg.norm(d.site_xpos[site] - prev[0]) / m.opt.timestep
        prev[0] = d.site_xpos[site].copy()
        peak[0] = max(peak[0], float(v))

    arm.step_callback = watch
    T = arm.get_state().T_world_tcp.copy()
    T[:3, 3] += [0.1, 0.15, -0.2]
    arm.move_cartesian([T], speed=0.2)
    assert np.linalg.norm(arm.get_state().T_world_tcp[:3, 3] - T[:3, 3]) < 2e-3
    assert peak[0] < 0.2 * 1.1


def test_bad_input_raises_before_motion() -> None:
    arm, _ = _scene(None)
    q0 = arm.get_state().q.copy()
    t0 = arm.sim_time
    with pytest.raises(InvalidInputError, match="NaN"):
        arm.move_to_joints([0.0, np.nan, 0, 0, 0, 0])
    with pytest.raises(InvalidInputError, match="joint2"):
        arm.move_to_joints([0.0, 2.5, 0, 0, 0, 0])
    far = make_T(topdown_R(0.0), [0.8, 0.0, 0.9])  # inside the workspace box, out of reach
    near = make_T(topdown_R(0.0), [0.4, 0.0, 0.2])
    with pytest.raises(UnreachableError, match="waypoint 1"):
        arm.move_cartesian([near, far])
    with pytest.raises(WorkspaceViolationError, match="below the table"):
        arm.move_cartesian([make_T(topdown_R(0.0), [0.4, 0.0, -0.05])])
    with pytest.raises(InvalidInputError):
        arm.set_gripper(float("nan"))
    assert arm.sim_time == t0 and np.allclose(arm.get_state().q, q0)
    arm.disconnect()
    with pytest.raises(NotConnectedError):
        arm.move_to_joints(q0)


def test_stop_from_another_thread_halts_motion() -> None:
    arm, _ = _scene(None)
    q_goal = Q_DETECT + np.array([2.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    done = threading.Event()

    def move() -> None:
        arm.move_to_joints(q_goal, speed=0.5)
        done.set()

    worker = threading.Thread(target=move)
    worker.start()
    while arm.sim_time < 1.0:  # let it move a while (0.5 rad/s: not there before ~4 s)
        threading.Event().wait(0.001)
    arm.stop()
    worker.join(timeout=10.0)
    assert done.is_set()
    q = arm.get_state().q
    assert abs(q[0] - q_goal[0]) > 0.5
    arm.step(250)
    assert np.abs(arm.get_state().q - q).max() < 0.02  # holds where it stopped


def test_realtime_pacing_and_sim_time_accounting() -> None:
    import time

    from robots.xarm6.twin import TwinConfig

    arm, _ = _scene(None)
    rt = MujocoArm(arm.model, arm.data, TwinConfig(realtime=True), kinematics=KIN)
    rt.connect()
    t0 = time.perf_counter()
    rt.step(150)  # 0.3 s of simulated time
    wall = time.perf_counter() - t0
    assert rt.sim_time == pytest.approx(0.3, abs=1e-9)
    assert wall >= 0.29
    assert rt.sim_speed > 1.0  # stepping itself is faster than real time


def test_unstable_simulation_aborts_with_arm_error() -> None:
    from teleograsp.core.errors import ArmError

    arm, _ = _scene(None)
    arm.data.qfrc_applied[arm.model.jnt_dofadr[arm.model.joint("joint1").id]] = np.nan
    with pytest.raises(ArmError, match="unstable"):
        arm.move_to_joints(Q_DETECT + 0.1)


@pytest.mark.parametrize("force", [15.0, C.GRIPPER_MAX_FORCE])
def test_grip_force_readout_matches_contact_forces(force: float) -> None:
    arm, z = _scene("box")
    T_grasp = make_T(topdown_R(0.0), [*OBJ_XY, z])
    arm.move_cartesian([T_grasp], speed=0.5)
    state = arm.set_gripper(0.0, force=force)
    assert state.force == pytest.approx(force, rel=0.02)
    m, d = arm.model, arm.data
    pads = {m.geom("left_pad").id: 0.0, m.geom("right_pad").id: 0.0}
    f = np.zeros(6)
    for i in range(d.ncon):
        c = d.contact[i]
        for g in (c.geom1, c.geom2):
            if g in pads:
                mujoco.mj_contactForce(m, d, i, f)
                pads[g] += f[0]  # normal component, contact frame
    for squeeze in pads.values():  # each pad presses with the commanded force
        assert squeeze == pytest.approx(force, rel=0.1)
    # More than the gripper can give is capped at its maximum.
    assert arm.set_gripper(0.0, force=500.0).force <= C.GRIPPER_MAX_FORCE * 1.02

"""The xArm6 MJCF against its URDF, its names, its gripper calibration, and Menagerie's model
test (compile, step 1 s under seeded random controls, no MuJoCo warning)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
import yourdfpy

from robots.xarm6 import constants as C
from robots.xarm6 import model as M
from teleograsp.core.transforms import inv_T, make_T, rot_x, rotation_angle


@pytest.fixture(scope="module")
def scene() -> mujoco.MjModel:
    return M.load_scene_model()


@pytest.fixture(scope="module")
def urdf() -> yourdfpy.URDF:
    return yourdfpy.URDF.load(str(M.urdf_path()), load_meshes=False, build_scene_graph=True,
                              load_collision_meshes=False, build_collision_scene_graph=False,
                              filename_handler=lambda fname: fname)


def _site_T(data: mujoco.MjData, name: str) -> np.ndarray:
    s = data.site(name)
    return make_T(s.xmat.reshape(3, 3), s.xpos)


def test_fk_matches_urdf(scene: mujoco.MjModel, urdf: yourdfpy.URDF) -> None:
    rng = np.random.default_rng(0)
    data = mujoco.MjData(scene)
    qadr = M.arm_qpos_indices(scene)
    drive = scene.jnt_qposadr[scene.joint("drive_joint").id]
    for _ in range(100):
        q = rng.uniform(C.JOINT_LOWER, C.JOINT_UPPER)
        g = rng.uniform(0.0, 0.85)
        data.qpos[:] = 0.0
        data.qpos[qadr] = q
        for name in M.GRIPPER_JOINTS:
            data.qpos[scene.jnt_qposadr[scene.joint(name).id]] = g
        mujoco.mj_kinematics(scene, data)
        urdf.update_cfg(np.concatenate([q, [g]]))
        T_urdf_tcp = urdf.get_transform("link6", "world") @ C.T_LINK6_TCP
        T_mj_tcp = _site_T(data, "tcp")
        assert np.linalg.norm(T_mj_tcp[:3, 3] - T_urdf_tcp[:3, 3]) < 1e-3
        assert rotation_angle(T_mj_tcp[:3, :3], T_urdf_tcp[:3, :3]) < 0.01
        # The gripper linkage follows the URDF's mimic joints too.
        for body in ("left_finger", "right_finger", "left_inner_knuckle"):
            T_u = urdf.get_transform(body, "world")
            b = data.body(body)
            assert np.linalg.norm(b.xpos - T_u[:3, 3]) < 1e-3
        assert data.qpos[drive] == g


def test_joint_limits_equal_urdf(scene: mujoco.MjModel, urdf: yourdfpy.URDF) -> None:
    for i, name in enumerate(C.JOINT_NAMES):
        lim = urdf.joint_map[name].limit
        lo, hi = scene.jnt_range[scene.joint(name).id]
        assert lo == pytest.approx(lim.lower, abs=1e-6) and hi == pytest.approx(lim.upper, abs=1e-6)
        assert lo == pytest.approx(C.JOINT_LOWER[i], abs=1e-4)
        assert hi == pytest.approx(C.JOINT_UPPER[i], abs=1e-4)
        # Actuator torque limits follow the URDF efforts.
        frc = scene.actuator_forcerange[scene.actuator(name).id]
        assert frc[1] == pytest.approx(lim.effort)
    lo, hi = scene.jnt_range[scene.joint("drive_joint").id]
    assert (lo, hi) == pytest.approx((C.GRIPPER_DRIVE_OPEN, C.GRIPPER_DRIVE_CLOSED))


def test_names_sites_and_camera_match_constants(scene: mujoco.MjModel) -> None:
    data = mujoco.MjData(scene)
    mujoco.mj_resetDataKeyframe(scene, data, scene.key(M.HOME_KEY).id)
    mujoco.mj_forward(scene, data)
    for name in ("link_base", "link1", "link2", "link3", "link4", "link5", "link6"):
        scene.body(name)
    for name in (*M.ARM_ACTUATORS, M.GRIPPER_ACTUATOR):
        scene.actuator(name)
    b6 = data.body("link6")
    T_world_link6 = make_T(b6.xmat.reshape(3, 3), b6.xpos)
    T_link6_tcp = inv_T(T_world_link6) @ _site_T(data, "tcp")
    assert np.allclose(T_link6_tcp, C.T_LINK6_TCP, atol=1e-6)
    cam = data.camera(M.WRIST_CAMERA)
    T_world_cam_mj = make_T(cam.xmat.reshape(3, 3), cam.xpos)
    T_link6_cam = inv_T(T_world_link6) @ T_world_cam_mj @ make_T(rot_x(np.pi))
    assert np.allclose(T_link6_cam, C.T_LINK6_CAMERA, atol=1e-6)
    fovy = scene.cam_fovy[scene.camera(M.WRIST_CAMERA).id]
    assert fovy == pytest.approx(np.rad2deg(2 * np.arctan(240 / 615.0)), abs=1e-3)
    assert np.allclose(data.qpos[M.arm_qpos_indices(scene)], M.home_joints())


def test_gripper_width_calibration(scene: mujoco.MjModel) -> None:
    data = mujoco.MjData(scene)
    assert M.WIDTH_OPEN == pytest.approx(0.089, abs=0.001)
    assert M.WIDTH_CLOSED == pytest.approx(0.0016, abs=0.0005)
    for g in np.linspace(0.0, 0.85, 7):
        for name in M.GRIPPER_JOINTS:
            data.qpos[scene.jnt_qposadr[scene.joint(name).id]] = g
        mujoco.mj_kinematics(scene, data)
        # Pad inner faces: pad centres minus the two half thicknesses, along the closing axis.
        left, right = data.geom("left_pad"), data.geom("right_pad")
        half = scene.geom_size[scene.geom("left_pad").id][1]
        gap = abs(float((left.xpos - right.xpos) @ data.site("tcp").xmat.reshape(3, 3)[:, 0]))
        assert gap - 2 * half == pytest.approx(M.width_from_drive(g), abs=1e-5)
        assert M.drive_from_width(float(M.width_from_drive(g))) == pytest.approx(g, abs=1e-9)


@pytest.mark.parametrize("loader", [M.load_scene_model, lambda: M.load_arm_spec().compile()])
def test_compiles_and_steps_without_warnings(loader) -> None:
    model = loader()
    data = mujoco.MjData(model)
    rng = np.random.default_rng(1)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    lo, hi = model.actuator_ctrlrange[:, 0], model.actuator_ctrlrange[:, 1]
    steps = int(round(1.0 / model.opt.timestep))
    for i in range(steps):
        if i % 50 == 0:
            data.ctrl[:] = rng.uniform(lo, hi)
        mujoco.mj_step(model, data)
    assert all(w.number == 0 for w in data.warning), [w.number for w in data.warning]
    assert np.all(np.isfinite(data.qpos))

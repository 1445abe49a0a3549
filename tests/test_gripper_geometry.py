"""One gripper geometry: the MJCF's collision boxes, as the planners and the candidate check use
them, agree with MuJoCo's compiled model and with the pad numbers the configs take."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from grasping.perception.initial_grasp import InitialGraspConfig
from grasping.planning.clearance import gripper_points_tcp, table_margin
from robots.xarm6 import constants as C
from robots.xarm6 import model as M
from robots.xarm6.gripper import PAD_GEOMS, gripper_geometry
from robots.xarm6.model import load_scene_model
from teleograsp.bench import oracle
from teleograsp.core.transforms import inv_T, make_T, rot_y, topdown_R

GRIPPER_JOINTS = ("drive_joint", "left_finger_joint", "left_inner_knuckle_joint",
                  "right_outer_knuckle_joint", "right_finger_joint", "right_inner_knuckle_joint")


def test_gripper_geometry_comes_from_the_model() -> None:
    geo = gripper_geometry()
    # Fully open the pads' inner faces are a little beyond the 85 mm stroke; closed, touching.
    assert C.GRIPPER_STROKE < geo.max_width < C.GRIPPER_STROKE + 0.006
    assert geo.widths[-1] < 0.003 and np.all(np.diff(geo.widths) < 0)
    np.testing.assert_allclose(geo.pad_size, [0.014, 0.029, 0.040], atol=1e-4)
    assert geo.pad_friction == pytest.approx(1.2)
    # Closing, the linkage lowers the pads to just below the TCP (the fingertips).
    assert geo.boxes_at(0.0)[0, 1, 2] == pytest.approx(0.0025, abs=0.001)
    assert geo.boxes_at(geo.max_width)[0, 1, 2] < -0.005
    # The palm stands well behind the pads.
    palm = geo.boxes_at(0.05)[geo.names.index("xarm_gripper_base_link_1")]
    assert palm[1, 2] < -0.06


def test_the_pad_numbers_configs_use_are_the_models() -> None:
    geo = gripper_geometry()
    closed_pad = geo.boxes_at(0.0)[0]
    assert C.PAD_LENGTH == pytest.approx(geo.pad_size[2], abs=1e-4)
    assert C.PAD_WIDTH == pytest.approx(geo.pad_size[1], abs=1e-4)
    assert C.PAD_TIP_BEYOND_TCP == pytest.approx(closed_pad[1, 2], abs=2e-4)
    assert C.PAD_CENTRE_BEHIND_TCP == pytest.approx(-closed_pad[:, 2].mean(), abs=2e-4)
    # ... and the configs and the oracle take them from there, not from their own literals.
    cfg = InitialGraspConfig()
    assert (cfg.grasp_depth, cfg.pad_below_tcp, cfg.pad_centre_above_tcp) == (
        C.PAD_LENGTH, C.PAD_TIP_BEYOND_TCP, C.PAD_CENTRE_BEHIND_TCP)
    assert oracle.FINGER_HALF_WIDTH == 0.5 * C.PAD_WIDTH and oracle.FINGER_DEPTH == C.PAD_LENGTH


@pytest.mark.parametrize("drive", [0.0, 0.3, 0.6, 0.85])
def test_the_boxes_match_mujocos_compiled_gripper(drive: float) -> None:
    """Pose the linkage in MuJoCo at a drive angle: each pad geom's box, in the TCP site's
    frame, is where the parsed geometry puts it for that opening."""
    model = load_scene_model()
    data = mujoco.MjData(model)
    for name in GRIPPER_JOINTS:
        data.qpos[model.jnt_qposadr[model.joint(name).id]] = drive
    mujoco.mj_kinematics(model, data)
    site = model.site(M.TCP_SITE).id
    T_world_tcp = make_T(data.site_xmat[site].reshape(3, 3), data.site_xpos[site])
    geo = gripper_geometry()
    width = float(M.width_from_drive(drive))
    boxes = geo.boxes_at(width)
    for i, name in enumerate(PAD_GEOMS):
        g = model.geom(name).id
        half = model.geom_size[g]
        sgn = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
        R, p = data.geom_xmat[g].reshape(3, 3), data.geom_xpos[g]
        corners_world = p + (sgn * half) @ R.T
        T = inv_T(T_world_tcp)
        c = corners_world @ T[:3, :3].T + T[:3, 3]
        np.testing.assert_allclose(c.min(axis=0), boxes[i, 0], atol=1.5e-3)
        np.testing.assert_allclose(c.max(axis=0), boxes[i, 1], atol=1.5e-3)


def test_table_clearance_is_the_lowest_corner_of_the_real_geometry() -> None:
    geo = gripper_geometry()
    # Top-down 5 cm over the table: the pads are the lowest part, open or closed.
    T = make_T(topdown_R(0.4), [0.4, 0.0, 0.05])
    for w in (0.0, 0.04, C.GRIPPER_STROKE):
        lowest = geo.boxes_at(w)[:, 1, 2].max()  # TCP z points down: the largest z is lowest
        assert table_margin(T, w) == pytest.approx(0.05 - lowest, abs=1e-9)
    assert gripper_points_tcp(0.04).shape == (8 * len(geo.names), 3)
    # Tipped 80 deg about the TCP's y axis with the TCP 3 cm up, the side of the gripper (the
    # outer knuckle and finger, 7.5 cm off the closing axis) goes through the table.
    T_side = make_T(topdown_R(0.0) @ rot_y(np.deg2rad(80.0)), [0.4, 0.0, 0.03])
    assert table_margin(T_side, C.GRIPPER_STROKE) < 0.0


def test_the_oracles_lowest_tcp_clears_the_table_at_every_opening() -> None:
    from grasping.planning.planner import PickConfig

    T = make_T(topdown_R(0.0), [0.4, 0.0, C.TABLE_Z + oracle.MIN_TCP_Z])
    for w in np.linspace(0.0, C.GRIPPER_STROKE, 18):
        assert table_margin(T, float(w)) >= PickConfig().table_clearance


def test_corners_at_each_opening_match_one_opening_at_a_time() -> None:
    geo = gripper_geometry()
    widths = np.r_[np.linspace(-0.01, 0.1, 23), geo.widths]  # beyond both ends, the knots
    each = geo.corners_at_each(widths)
    for w, c in zip(widths, each):
        np.testing.assert_array_equal(c, geo.corners_at(float(w)))

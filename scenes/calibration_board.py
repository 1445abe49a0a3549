"""A calibration cell on the twin: the bare robot scene with a printed ChArUco board lying on
the table, optionally with the table and the wrist camera's mount moved away from their nominal
places, so that ``teleograsp-calibrate`` can be rehearsed (and tested) on the twin.

The board is a thin visual plane textured with :meth:`robots.charuco.BoardSpec.image` (written
to a PNG in a temporary folder: MuJoCo reads textures from files), 0.5 mm above the table top so
the two surfaces do not fight in the depth buffer; it has no collision.

    T_link6_camera = C.T_LINK6_CAMERA @ make_T(rot_x(0.02), [0.004, 0.0, 0.0])  # mount error
    model, data = build_calibration_scene(BoardSpec(), table_z=-0.01,
                                          T_link6_camera=T_link6_camera)
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import cv2
import mujoco
import numpy as np
from numpy.typing import NDArray

from robots.charuco import BoardSpec
from robots.xarm6 import constants as C
from robots.xarm6.model import WRIST_CAMERA, load_scene_spec
from scenes.stage import USER_CAMERA, look_at_quat
from teleograsp.core.transforms import R_MJCAM_CV, R_to_quat_wxyz, check_transform

BOARD_LIFT = 0.0005  # m above the table top (visual only)
USER_CAMERA_POS = (0.78, 0.42, 0.50)  # beside the arm, looking down at the board


def add_board(spec: mujoco.MjSpec, board: BoardSpec, centre_xy: tuple[float, float],
              table_z: float, image_dir: Path, px_per_m: float = 5000.0) -> None:
    """Lay ``board`` flat on the table of ``spec``, centred at ``centre_xy`` (world, m)."""
    path = image_dir / "charuco_board.png"
    img = board.image(px_per_m)
    # MuJoCo maps a plane's texture with image row 0 at the plane's +y edge; the board image's
    # row 0 is the board's y = 0 edge, so the board frame is the plane's turned 180 deg about x.
    cv2.imwrite(str(path), cv2.cvtColor(img, cv2.COLOR_GRAY2BGR))
    tex = spec.add_texture(name="charuco_board", type=mujoco.mjtTexture.mjTEXTURE_2D,
                           file=str(path))
    mat = spec.add_material(name="charuco_board", texrepeat=[1, 1], texuniform=False,
                            specular=0.0, shininess=0.0, reflectance=0.0)
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = tex.name
    sx, sy = board.size
    spec.worldbody.add_geom(name="charuco_board", type=mujoco.mjtGeom.mjGEOM_PLANE,
                            size=[sx / 2, sy / 2, 0.01], material="charuco_board",
                            pos=[centre_xy[0], centre_xy[1], table_z + BOARD_LIFT],
                            contype=0, conaffinity=0, group=1)


def move_wrist_camera(spec: mujoco.MjSpec, T_link6_camera: NDArray) -> None:
    """Mount the wrist camera at ``T_link6_camera`` (4, 4, OpenCV optical frame in link6)."""
    T = check_transform(T_link6_camera, "T_link6_camera")
    cam = spec.camera(WRIST_CAMERA)
    cam.pos = T[:3, 3]
    cam.quat = R_to_quat_wxyz(T[:3, :3] @ R_MJCAM_CV)


def build_calibration_scene(board: BoardSpec | None = None,
                            board_xy: tuple[float, float] = C.DETECTION_CAMERA_XY,
                            table_z: float = C.TABLE_Z,
                            T_link6_camera: NDArray | None = None,
                            with_user_camera: bool = True,
                            user_camera_pos: tuple[float, float, float] = USER_CAMERA_POS,
                            image_dir: Path | None = None
                            ) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """The bare robot scene with the table top at ``table_z``, ``board`` on it and the wrist
    camera at ``T_link6_camera`` (default: the nominal ``C.T_LINK6_CAMERA``). The arm is at its
    ``home`` keyframe.

    Args:
        with_user_camera: add a fixed ``user_camera`` at ``user_camera_pos`` looking at the
            board (fovy 50 deg), for :class:`scenes.cameras.UserCamera`.
        image_dir: where the board texture is written (default: a temporary folder removed
            once the model is compiled: the compiled model keeps the pixels).
    """
    spec = load_scene_spec()
    spec.geom("table").pos = [0.0, 0.0, float(table_z)]
    if T_link6_camera is not None:
        move_wrist_camera(spec, T_link6_camera)
    if with_user_camera:
        eye = np.asarray(user_camera_pos, dtype=np.float64)
        target = np.array([board_xy[0], board_xy[1], table_z])
        cam = spec.worldbody.add_camera(name=USER_CAMERA, pos=eye.tolist(), fovy=50.0)
        cam.quat = look_at_quat(eye, target).tolist()
    with tempfile.TemporaryDirectory(prefix="teleograsp-board-") as tmp:
        add_board(spec, board or BoardSpec(), board_xy, table_z,
                  Path(tmp) if image_dir is None else image_dir)
        model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.keyframe("home").id)
    mujoco.mj_forward(model, data)
    return model, data

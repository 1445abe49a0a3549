"""The scene's stage: the robot (or a stand-in wrist camera), the table top at z = 0, a floor,
sky, lights and the fixed ZED-like user camera, as an MjSpec that objects are added to."""

from __future__ import annotations

from typing import TYPE_CHECKING

import mujoco
import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from scenes.config import TabletopConfig

USER_CAMERA = "user_camera"
TABLE_GEOM = "table"
_STANDIN_CAMERA_POS = (0.45, 0.0, 0.45)


def base_spec(cfg: TabletopConfig) -> mujoco.MjSpec:
    """The stage as an editable spec (robot from ``load_arm_spec`` when ``cfg.with_arm``)."""
    if cfg.with_arm:
        from robots.xarm6.model import load_arm_spec

        spec = load_arm_spec()
    else:
        spec = mujoco.MjSpec()
        spec.option.timestep = 0.002
        spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
        spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
        spec.option.impratio = 10
        cam = spec.worldbody.add_camera(name="wrist_camera", pos=list(_STANDIN_CAMERA_POS))
        cam.quat = [0.7071067811865476, 0.0, 0.0, -0.7071067811865476]  # down, image top = +x
        cam.fovy = 42.6358
    spec.modelname = "tabletop"
    spec.visual.global_.offwidth = max(spec.visual.global_.offwidth, 1280)
    spec.visual.global_.offheight = max(spec.visual.global_.offheight, 960)
    spec.visual.headlight.ambient = [0.25, 0.25, 0.25]
    spec.visual.headlight.diffuse = [0.35, 0.35, 0.35]
    spec.visual.headlight.specular = [0.0, 0.0, 0.0]
    spec.stat.center = [0.35, 0.0, 0.2]
    spec.stat.extent = 1.0
    _add_table(spec, cfg)
    _add_lights_and_user_camera(spec, cfg)
    return spec


def _add_table(spec: mujoco.MjSpec, cfg: TabletopConfig) -> None:
    tex = spec.add_texture(name="table_tex", type=mujoco.mjtTexture.mjTEXTURE_2D,
                           builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER, width=256, height=256)
    tex.rgb1 = [0.6, 0.56, 0.5]
    tex.rgb2 = [0.55, 0.51, 0.46]
    mat = spec.add_material(name="table_mat", reflectance=0.0)
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "table_tex"
    mat.texrepeat = [6, 6]
    mat.texuniform = True
    hx, hy = cfg.table_half
    # A plane: analytic contacts with every primitive (stable resting cylinders and capsules);
    # it collides as an infinite plane and renders as the table top.
    table = spec.worldbody.add_geom(name=TABLE_GEOM, type=mujoco.mjtGeom.mjGEOM_PLANE,
                                    size=[hx, hy, 0.05], pos=[0.35, 0.0, 0.0])
    table.material = "table_mat"
    table.friction = [0.8, 0.005, 0.0001]
    # Visual only: the table's thickness and a floor, so the user camera sees a real room.
    slab = spec.worldbody.add_geom(name="table_slab", type=mujoco.mjtGeom.mjGEOM_BOX,
                                   size=[hx, hy, 0.02], pos=[0.35, 0.0, -0.0205])
    slab.rgba = [0.45, 0.4, 0.35, 1.0]
    floor = spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE,
                                    size=[4.0, 4.0, 0.1], pos=[0.35, 0.0, -0.75])
    floor.rgba = [0.32, 0.33, 0.36, 1.0]
    for g in (slab, floor):
        g.contype = 0
        g.conaffinity = 0
    sky = spec.add_texture(name="sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
                           builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT, width=64, height=384)
    sky.rgb1 = [0.55, 0.6, 0.65]
    sky.rgb2 = [0.2, 0.22, 0.25]


def _add_lights_and_user_camera(spec: mujoco.MjSpec, cfg: TabletopConfig) -> None:
    key = spec.worldbody.add_light(name="key_light", pos=[0.5, -0.4, 1.4],
                                   dir=[-0.1, 0.3, -1.0])
    key.type = mujoco.mjtLightType.mjLIGHT_DIRECTIONAL
    key.diffuse = [0.55, 0.55, 0.55]
    key.castshadow = cfg.shadows
    spec.visual.quality.shadowsize = 2048
    fill = spec.worldbody.add_light(name="fill_light", pos=[0.3, 0.6, 1.2], dir=[0.0, -0.4, -1.0])
    fill.type = mujoco.mjtLightType.mjLIGHT_DIRECTIONAL
    fill.diffuse = [0.25, 0.25, 0.25]
    fill.castshadow = False
    eye = np.asarray(cfg.user_camera_pos, dtype=np.float64)
    cam = spec.worldbody.add_camera(name=USER_CAMERA, pos=eye.tolist())
    cam.quat = look_at_quat(eye, np.asarray(cfg.user_camera_target, dtype=np.float64)).tolist()
    cam.fovy = cfg.user_camera_fovy


def look_at_quat(eye: NDArray[np.float64], target: NDArray[np.float64]) -> NDArray[np.float64]:
    """``wxyz`` orientation of a MuJoCo camera (looks along -z, y up) at ``eye`` facing
    ``target`` with the image upright (world z up)."""
    from teleograsp.core.transforms import R_to_quat_wxyz

    f = target - eye
    f = f / np.linalg.norm(f)
    r = np.cross(f, [0.0, 0.0, 1.0])
    if np.linalg.norm(r) < 1e-6:
        r = np.array([0.0, -1.0, 0.0])
    r = r / np.linalg.norm(r)
    u = np.cross(r, f)
    return R_to_quat_wxyz(np.stack([r, u, -f], axis=1))

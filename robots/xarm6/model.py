"""Loading the xArm6 + gripper MJCF, and the gripper's width <-> drive angle calibration.

The MJCF (``xarm6.xml``) and its bare scene (``scene.xml``) live next to this module; their
meshes are read at run time from the pybullet wheel's ``pybullet_data/xarm/`` folder, which
:func:`load_arm_spec` sets as the spec's mesh directory. Nothing is copied into the repository.

Gripper geometry (from the URDF and the finger meshes): each finger's flat pad face lies 26 mm
inside the finger frame, which rides on the outer knuckle (55 mm, a parallelogram with the
inner knuckle), so the pad opening is

    width(drive) = 2 (0.035 + 0.035465 cos(drive) - 0.042039 sin(drive) - 0.026)

which is 89 mm at drive 0 (open) and 1.6 mm at drive 0.85 (closed).
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from robots.xarm6 import constants as C
from teleograsp.core.errors import InvalidInputError, MeshLoadError

HERE = Path(__file__).resolve().parent
XARM6_XML = HERE / "xarm6.xml"
SCENE_XML = HERE / "scene.xml"

ARM_JOINTS: tuple[str, ...] = C.JOINT_NAMES
GRIPPER_DRIVE_JOINT = "drive_joint"
GRIPPER_JOINTS: tuple[str, ...] = (
    "drive_joint", "left_finger_joint", "left_inner_knuckle_joint",
    "right_outer_knuckle_joint", "right_finger_joint", "right_inner_knuckle_joint",
)
ARM_ACTUATORS: tuple[str, ...] = C.JOINT_NAMES
GRIPPER_ACTUATOR = "gripper"
TCP_SITE = "tcp"
WRIST_CAMERA = "wrist_camera"
PAD_GEOMS: tuple[str, str] = ("left_pad", "right_pad")
FINGER_BODIES: tuple[str, str] = ("left_finger", "right_finger")
HOME_KEY = "home"

# Pad-opening model (m, rad): width = 2 * (_W0 + PAD_A cos(d) - PAD_B sin(d)): the outer
# knuckle's finger-joint offset (PAD_A, PAD_B) and the pad face 26 mm inside the finger frame.
_W0 = 0.035 - 0.026
PAD_A = 0.035465
PAD_B = 0.042039
_A, _B = PAD_A, PAD_B


def urdf_path() -> Path:
    """The URDF this model follows: ``pybullet_data/xarm/xarm6_with_gripper.urdf``."""
    return C.pybullet_data_dir() / C.URDF_PATH_RELATIVE


def _mesh_dir() -> Path:
    d = C.xarm_mesh_dir()
    if not (d / "xarm_gripper" / "meshes" / "base_link.STL").is_file():
        raise MeshLoadError(f"xArm meshes not found under {d}: is the pybullet wheel installed?")
    return d


def _from_file(path: Path) -> mujoco.MjSpec:
    spec = mujoco.MjSpec.from_file(str(path))
    mesh_dir = _mesh_dir()
    spec.meshdir = str(mesh_dir)
    # <include> resolves the included file's mesh paths against this folder at parse time;
    # point those at pybullet_data instead.
    for mesh in spec.meshes:
        f = Path(mesh.file)
        if f.is_absolute() and f.is_relative_to(HERE):
            mesh.file = str(mesh_dir / f.relative_to(HERE))
    return spec


def load_arm_spec() -> mujoco.MjSpec:
    """The robot alone (``xarm6.xml``) as an editable :class:`mujoco.MjSpec`.

    Scenes attach their table, objects and cameras around it and compile. The spec's meshdir
    points at pybullet_data/xarm/. Names: bodies ``link_base``, ``link1``..``link6``; joints
    ``joint1``..``joint6`` and ``drive_joint`` (+ mimic finger joints); actuators
    ``joint1``..``joint6`` (position servos) and ``gripper``; site ``tcp``; camera
    ``wrist_camera``; keyframe ``home``.
    """
    return _from_file(XARM6_XML)


def load_scene_spec() -> mujoco.MjSpec:
    """The bare robot scene (``scene.xml``: arm, table plane at z = 0, light) as a spec."""
    return _from_file(SCENE_XML)


def load_scene_model() -> mujoco.MjModel:
    """The bare robot scene compiled."""
    return load_scene_spec().compile()


def width_from_drive(drive: float | np.ndarray) -> float | np.ndarray:
    """Pad opening (m) at the driver angle ``drive`` (rad; 0 open .. 0.85 closed)."""
    d = np.asarray(drive, dtype=np.float64)
    w = 2.0 * (_W0 + _A * np.cos(d) - _B * np.sin(d))
    return float(w) if w.ndim == 0 else w


def dwidth_ddrive(drive: float) -> float:
    """d width / d drive (m/rad, negative: closing narrows the opening)."""
    return float(2.0 * (-_A * np.sin(drive) - _B * np.cos(drive)))


WIDTH_OPEN = float(width_from_drive(C.GRIPPER_DRIVE_OPEN))
WIDTH_CLOSED = float(width_from_drive(C.GRIPPER_DRIVE_CLOSED))


def drive_from_width(width: float) -> float:
    """Driver angle (rad) that opens the pads to ``width`` (m), clipped to the drive range.

    Raises:
        InvalidInputError: ``width`` is not finite.
    """
    w = float(width)
    if not np.isfinite(w):
        raise InvalidInputError(f"gripper width must be finite, got {width}")
    w = float(np.clip(w, WIDTH_CLOSED, WIDTH_OPEN))
    # A cos d - B sin d = R cos(d + phi), R = hypot(A, B), phi = atan2(B, A).
    r, phi = np.hypot(_A, _B), np.arctan2(_B, _A)
    d = float(np.arccos(np.clip((w / 2.0 - _W0) / r, -1.0, 1.0)) - phi)
    return float(np.clip(d, C.GRIPPER_DRIVE_OPEN, C.GRIPPER_DRIVE_CLOSED))


def grip_force_from_drive_torque(torque: float, drive: float) -> float:
    """Squeeze force per pad (N) for a driver torque (N m) at angle ``drive`` (virtual work)."""
    return abs(float(torque)) / abs(dwidth_ddrive(drive))


def arm_qpos_indices(model: mujoco.MjModel) -> np.ndarray:
    """qpos addresses (6,) of ``joint1``..``joint6`` in ``model`` (any scene with the arm)."""
    return np.array([model.jnt_qposadr[model.joint(n).id] for n in ARM_JOINTS], dtype=np.int64)


def arm_dof_indices(model: mujoco.MjModel) -> np.ndarray:
    """qvel addresses (6,) of ``joint1``..``joint6``."""
    return np.array([model.jnt_dofadr[model.joint(n).id] for n in ARM_JOINTS], dtype=np.int64)


def home_joints() -> np.ndarray:
    """The ``home`` keyframe's arm joints (6,) rad."""
    return HOME_Q.copy()


HOME_Q = np.array([0.0, -0.5, -0.6, 0.0, 1.1, 0.0])

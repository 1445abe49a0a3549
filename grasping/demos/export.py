"""Export a demonstration library to robomimic's HDF5 layout (``h5py``, an optional dependency).

Layout (robomimic "hdf5 dataset" conventions, with the grasp-specific extras under each demo)::

    data/                       attrs: total (sum of samples), env_args (JSON: env_name
                                       "teleograsp-xarm6-twin", type, env_kwargs)
      demo_<i>/                 attrs: num_samples, label, demo_id, operator, created
        obs/eef_pos             (T, 3) TCP position, world frame (m)
        obs/eef_quat            (T, 4) TCP orientation, quaternion x, y, z, w (robosuite order)
        obs/gripper_opening     (T, 1) commanded opening (m)
        obs/timestamps          (T, 1) s
        actions                 (T, 7) absolute TCP target: position (3), axis-angle (3),
                                       gripper (-1 open .. 1 closed, robosuite's sign)
        states                  (T, 16) flattened T_world_tcp
        rewards, dones          (T,) 1 at the last step (the grasp)
        object_points_camera    (N, 3) the object's cloud at the start pose, camera frame
        T_world_camera          (4, 4)
        T_world_tcp_grasp_raw   (4, 4) the grasp before fine-tuning
    mask/<label>                names of that label's demos (robomimic filter keys)

    export_robomimic(DemoLibrary("~/demos"), "demos.hdf5")
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from grasping.demos.library import DemoLibrary
from grasping.errors import InvalidInputError
from grasping.transforms import R_to_quat_wxyz
from robots.xarm6 import constants as C


def _axis_angle(R: np.ndarray) -> np.ndarray:
    q = R_to_quat_wxyz(R)
    angle = 2.0 * np.arccos(np.clip(q[0], -1.0, 1.0))
    s = np.sqrt(max(1.0 - q[0] * q[0], 0.0))
    return np.zeros(3) if s < 1e-9 else q[1:] / s * angle


def export_robomimic(library: DemoLibrary, path: str | Path) -> Path:
    """Write every demonstration of ``library`` to ``path`` (.hdf5) in robomimic's layout.

    Raises:
        InvalidInputError: h5py is not installed, or the library is empty.
    """
    try:
        import h5py
    except ImportError as e:
        raise InvalidInputError("robomimic export needs h5py: pip install h5py") from e
    demos = library.list()
    if not demos:
        raise InvalidInputError("the library has no demonstrations to export")
    out = Path(path)
    tmp = out.with_name(f".{out.name}.tmp")
    total = 0
    masks: dict[str, list[str]] = {}
    with h5py.File(tmp, "w") as f:
        data = f.create_group("data")
        for i, d in enumerate(demos):
            name = f"demo_{i}"
            g = data.create_group(name)
            W = d.waypoints
            T = len(W)
            quat_wxyz = np.stack([R_to_quat_wxyz(Ti[:3, :3]) for Ti in W])
            obs = g.create_group("obs")
            obs["eef_pos"] = W[:, :3, 3]
            obs["eef_quat"] = quat_wxyz[:, [1, 2, 3, 0]]
            obs["gripper_opening"] = d.gripper[:, None]
            obs["timestamps"] = d.timestamps[:, None]
            grip = 1.0 - 2.0 * np.clip(d.gripper / C.GRIPPER_STROKE, 0.0, 1.0)
            g["actions"] = np.concatenate(
                [W[:, :3, 3], np.stack([_axis_angle(Ti[:3, :3]) for Ti in W]), grip[:, None]],
                axis=1)
            g["states"] = W.reshape(T, 16)
            done = np.zeros(T)
            done[-1] = 1.0
            g["rewards"] = done
            g["dones"] = done.astype(np.int64)
            g["object_points_camera"] = d.points_camera
            g["T_world_camera"] = d.T_world_camera
            g["T_world_tcp_grasp_raw"] = d.T_world_tcp_grasp_raw
            g.attrs.update(num_samples=T, label=d.label, demo_id=str(d.demo_id),
                           operator=d.operator, created=d.created)
            total += T
            masks.setdefault(d.label, []).append(name)
        data.attrs["total"] = total
        data.attrs["env_args"] = json.dumps({"env_name": "teleograsp-xarm6-twin", "type": 0,
                                             "env_kwargs": {}})
        m = f.create_group("mask")
        for label, names in masks.items():
            m[label] = np.array(names, dtype="S")
    tmp.replace(out)
    return out

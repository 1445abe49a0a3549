"""Export a demonstration library to robomimic's HDF5 layout (``h5py``, an optional dependency)
or to a LeRobot dataset folder (:func:`export_lerobot`, ``pyarrow``, the ``lerobot`` extra).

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
from robots.xarm6 import constants as C
from teleograsp.core.errors import InvalidInputError
from teleograsp.core.transforms import R_to_quat_wxyz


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


# --- LeRobot --------------------------------------------------------------------------------
LEROBOT_CODEBASE_VERSION = "v2.1"
LEROBOT_CHUNK_SIZE = 1000
LEROBOT_DATA_PATH = "data/chunk-{episode_chunk:03d}/episode_{episode_index:06d}.parquet"
LEROBOT_VIDEO_PATH = "videos/chunk-{episode_chunk:03d}/{video_key}/episode_{episode_index:06d}.mp4"
STATE_NAMES = ["x", "y", "z", "qw", "qx", "qy", "qz", "gripper_opening"]
ACTION_NAMES = ["x", "y", "z", "rx", "ry", "rz", "gripper"]


def _lerobot_features() -> dict[str, dict]:
    def f(dtype: str, shape: list[int], names: list[str] | None) -> dict:
        return {"dtype": dtype, "shape": shape, "names": names}

    return {
        "observation.state": f("float32", [len(STATE_NAMES)], STATE_NAMES),
        "action": f("float32", [len(ACTION_NAMES)], ACTION_NAMES),
        "observation.recorded_time": f("float32", [1], None),
        "timestamp": f("float32", [1], None),
        "frame_index": f("int64", [1], None),
        "episode_index": f("int64", [1], None),
        "index": f("int64", [1], None),
        "task_index": f("int64", [1], None),
    }


def _stats(a: np.ndarray) -> dict[str, list]:
    a = np.asarray(a, dtype=np.float64).reshape(len(a), -1)
    return {"min": a.min(0).tolist(), "max": a.max(0).tolist(), "mean": a.mean(0).tolist(),
            "std": a.std(0).tolist(), "count": [len(a)]}


def export_lerobot(library: DemoLibrary, root: str | Path, fps: float = 10.0,
                   robot_type: str = "xarm6") -> Path:
    """Write ``library`` as a LeRobot dataset (codebase version v2.1, no videos) under ``root``.

    Layout (LeRobot's documented v2.1 format; LeRobot >= 0.4 reads v3.0 and converts a v2.1
    folder with its ``lerobot/datasets/v30/convert_dataset_v21_to_v30.py --root ROOT``)::

        meta/info.json             codebase_version "v2.1", fps, totals, splits, data_path,
                                   features {name: {dtype, shape, names}}
        meta/episodes.jsonl        {"episode_index", "tasks": [label], "length", "demo_id",
                                    "operator", "created"} per line
        meta/tasks.jsonl           {"task_index", "task"}: one task per label ("grasp the <label>")
        meta/episodes_stats.jsonl  {"episode_index", "stats": {feature: {min, max, mean, std,
                                    count}}}
        data/chunk-000/episode_000000.parquet   one row per waypoint:
            observation.state  (8,) float32  TCP x, y, z (world, m), quaternion w, x, y, z,
                                             gripper opening (m)
            action             (7,) float32  the next waypoint's absolute TCP target: x, y, z,
                                             axis-angle (3), gripper (-1 open .. 1 closed)
            observation.recorded_time (1,) float32  the operator's time stamp (s)
            timestamp (float32 = frame_index / fps), frame_index, episode_index, index (global),
            task_index (int64)

    A demonstration is a handful of key poses, not a fixed-rate recording: every waypoint is
    one frame, ``fps`` sets the nominal playback rate, and the recorded time stamps are kept in
    ``observation.recorded_time``. The object's point cloud and the RGB-D frame are not
    exported (LeRobot has no per-episode cloud feature); robomimic's export keeps the cloud.

    Raises:
        InvalidInputError: pyarrow is missing (``pip install 'teleograsp[lerobot]'``), the
            library is empty, ``fps`` is not positive, or ``root`` exists and is not empty.
    """
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError as e:
        raise InvalidInputError("LeRobot export needs pyarrow: pip install "
                                "'teleograsp[lerobot]'") from e
    if not (np.isfinite(fps) and fps > 0):
        raise InvalidInputError(f"fps must be positive, got {fps}")
    demos = library.list()
    if not demos:
        raise InvalidInputError("the library has no demonstrations to export")
    out = Path(root).expanduser()
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise InvalidInputError(f"{out} exists and is not an empty folder")
    tmp = out.with_name(f".{out.name}.tmp")
    if tmp.exists():
        import shutil

        shutil.rmtree(tmp)
    (tmp / "meta").mkdir(parents=True)
    tasks: dict[str, int] = {}
    episodes, stats_lines = [], []
    index = 0
    for ep, d in enumerate(demos):
        task = f"grasp the {d.label}"
        t_idx = tasks.setdefault(task, len(tasks))
        W = d.waypoints
        T = len(W)
        quat = np.stack([R_to_quat_wxyz(Ti[:3, :3]) for Ti in W])
        state = np.concatenate([W[:, :3, 3], quat, d.gripper[:, None]], axis=1)
        nxt = np.minimum(np.arange(T) + 1, T - 1)
        grip = 1.0 - 2.0 * np.clip(d.gripper / C.GRIPPER_STROKE, 0.0, 1.0)
        action = np.concatenate([W[nxt, :3, 3], np.stack([_axis_angle(W[i, :3, :3]) for i in nxt]),
                                 grip[nxt, None]], axis=1)
        frame_index = np.arange(T, dtype=np.int64)
        cols = {
            "observation.state": state.astype(np.float32),
            "action": action.astype(np.float32),
            "observation.recorded_time": (d.timestamps - d.timestamps[0]).astype(np.float32),
            "timestamp": (frame_index / fps).astype(np.float32),
            "frame_index": frame_index,
            "episode_index": np.full(T, ep, np.int64),
            "index": index + frame_index,
            "task_index": np.full(T, t_idx, np.int64),
        }
        table = pa.table({k: (pa.array(list(v), type=pa.list_(pa.float32(), v.shape[1]))
                              if v.ndim == 2 else pa.array(v)) for k, v in cols.items()})
        path = tmp / LEROBOT_DATA_PATH.format(episode_chunk=ep // LEROBOT_CHUNK_SIZE,
                                              episode_index=ep)
        path.parent.mkdir(parents=True, exist_ok=True)
        pq.write_table(table, path)
        episodes.append({"episode_index": ep, "tasks": [task], "length": T,
                         "demo_id": str(d.demo_id), "operator": d.operator,
                         "created": d.created})
        stats_lines.append({"episode_index": ep,
                            "stats": {k: _stats(v) for k, v in cols.items()}})
        index += T
    n_chunks = (len(demos) - 1) // LEROBOT_CHUNK_SIZE + 1
    info = {"codebase_version": LEROBOT_CODEBASE_VERSION, "robot_type": robot_type,
            "total_episodes": len(demos), "total_frames": index, "total_tasks": len(tasks),
            "total_videos": 0, "total_chunks": n_chunks, "chunks_size": LEROBOT_CHUNK_SIZE,
            "fps": float(fps), "splits": {"train": f"0:{len(demos)}"},
            "data_path": LEROBOT_DATA_PATH, "video_path": LEROBOT_VIDEO_PATH,
            "features": _lerobot_features()}

    def jsonl(rows: list[dict]) -> str:
        return "".join(json.dumps(r) + "\n" for r in rows)

    (tmp / "meta" / "info.json").write_text(json.dumps(info, indent=4) + "\n")
    (tmp / "meta" / "episodes.jsonl").write_text(jsonl(episodes))
    (tmp / "meta" / "tasks.jsonl").write_text(
        jsonl([{"task_index": i, "task": t} for t, i in tasks.items()]))
    (tmp / "meta" / "episodes_stats.jsonl").write_text(jsonl(stats_lines))
    if out.exists():
        out.rmdir()
    tmp.replace(out)
    return out

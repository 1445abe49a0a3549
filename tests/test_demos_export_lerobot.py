"""LeRobot export: the documented v2.1 dataset layout, read back with pyarrow alone.

``lerobot`` itself cannot share this environment (its wheels pin torch < 2.11 and
opencv-python-headless < 4.13, the project pins torch 2.13 and opencv 5), so the export is
checked against LeRobot's documented layout instead of its dataset class."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from grasping.demos import DemoLibrary
from grasping.demos.cli import main as demos_main
from grasping.demos.export import ACTION_NAMES, STATE_NAMES, export_lerobot
from robots.xarm6 import constants as C
from teleograsp.core.errors import InvalidInputError
from tests.demos_fixtures import demo_for, disc_cloud, rim_grasp

pq = pytest.importorskip("pyarrow.parquet")


def _library(root=None, n: int = 4) -> DemoLibrary:
    lib = DemoLibrary(root)
    for i in range(n):
        d = demo_for(disc_cloud(0.08, n=300, seed=i), rim_grasp([0.35, 0.0, 0.0], 0.075, 0.1 * i),
                     label=("plate", "bowl")[i % 2], M=3 + i, opening=0.02 + 0.01 * i)
        lib.add(replace(d, timestamps=np.linspace(5.0, 5.0 + 0.7 * (2 + i), 3 + i),
                        operator=f"op{i}", created=1.7e9 + i))
    return lib


def test_export_has_the_documented_layout(tmp_path):
    lib = _library()
    fps = 15.0
    root = export_lerobot(lib, tmp_path / "ds", fps=fps)
    info = json.loads((root / "meta" / "info.json").read_text())
    demos = lib.list()
    assert info["codebase_version"] == "v2.1" and info["fps"] == fps
    assert info["total_episodes"] == 4 and info["total_tasks"] == 2
    assert info["total_frames"] == sum(d.num_waypoints for d in demos)
    assert info["splits"] == {"train": "0:4"} and info["total_videos"] == 0
    episodes = [json.loads(x) for x in (root / "meta" / "episodes.jsonl").read_text().splitlines()]
    tasks = [json.loads(x) for x in (root / "meta" / "tasks.jsonl").read_text().splitlines()]
    stats = [json.loads(x) for x in
             (root / "meta" / "episodes_stats.jsonl").read_text().splitlines()]
    task_of = {t["task_index"]: t["task"] for t in tasks}
    assert sorted(task_of.values()) == ["grasp the bowl", "grasp the plate"]
    index = 0
    for ep, d in enumerate(demos):
        T = d.num_waypoints
        assert episodes[ep] == {"episode_index": ep, "tasks": [f"grasp the {d.label}"],
                                "length": T, "demo_id": d.demo_id, "operator": d.operator,
                                "created": d.created}
        path = root / info["data_path"].format(episode_chunk=0, episode_index=ep)
        assert path.name == f"episode_{ep:06d}.parquet" and path.parent.name == "chunk-000"
        table = pq.read_table(path)
        assert set(table.column_names) == set(info["features"])
        for name, feat in info["features"].items():  # dtype and shape as declared
            col = table.column(name)
            arr = np.asarray(col.to_pylist())
            assert arr.shape[0] == T
            assert arr.reshape(T, -1).shape[1] == int(np.prod(feat["shape"])), name
            base = col.type.value_type if hasattr(col.type, "value_type") else col.type
            assert str(base) == {"float32": "float", "int64": "int64"}[feat["dtype"]], name
        assert info["features"]["observation.state"]["names"] == STATE_NAMES
        assert info["features"]["action"]["names"] == ACTION_NAMES
        state = np.asarray(table.column("observation.state").to_pylist())
        np.testing.assert_allclose(state[:, :3], d.waypoints[:, :3, 3], atol=1e-6)
        R = Rotation.from_quat(state[:, [4, 5, 6, 3]]).as_matrix()
        np.testing.assert_allclose(R, d.waypoints[:, :3, :3], atol=1e-5)
        np.testing.assert_allclose(state[:, 7], d.gripper, atol=1e-7)
        action = np.asarray(table.column("action").to_pylist())
        nxt = np.minimum(np.arange(T) + 1, T - 1)  # the next waypoint is the target
        np.testing.assert_allclose(action[:, :3], d.waypoints[nxt, :3, 3], atol=1e-6)
        np.testing.assert_allclose(Rotation.from_rotvec(action[:, 3:6]).as_matrix(),
                                   d.waypoints[nxt, :3, :3], atol=1e-5)
        np.testing.assert_allclose(action[:, 6], 1 - 2 * d.gripper[nxt] / C.GRIPPER_STROKE,
                                   atol=1e-6)
        fi = np.asarray(table.column("frame_index").to_pylist())
        np.testing.assert_array_equal(fi, np.arange(T))
        np.testing.assert_allclose(table.column("timestamp").to_pylist(), fi / fps, atol=1e-6)
        np.testing.assert_array_equal(table.column("index").to_pylist(), index + fi)
        assert set(table.column("episode_index").to_pylist()) == {ep}
        assert {task_of[t] for t in table.column("task_index").to_pylist()} == {
            f"grasp the {d.label}"}
        np.testing.assert_allclose(
            np.asarray(table.column("observation.recorded_time").to_pylist()).ravel(),
            d.timestamps - d.timestamps[0], atol=1e-5)
        s = stats[ep]["stats"]["observation.state"]
        assert stats[ep]["episode_index"] == ep and s["count"] == [T]
        np.testing.assert_allclose(s["mean"], state.mean(0), atol=1e-6)
        index += T


def test_cli_export_lerobot_and_its_errors(tmp_path, capsys):
    _library(tmp_path / "lib", n=2)
    out = tmp_path / "ds"
    assert demos_main(["export", str(tmp_path / "lib"), str(out), "--format", "lerobot",
                       "--fps", "5"]) == 0
    assert json.loads((out / "meta" / "info.json").read_text())["fps"] == 5.0
    assert demos_main(["export", str(tmp_path / "lib"), str(out), "--format", "lerobot"]) == 1
    assert "is not an empty folder" in capsys.readouterr().err
    with pytest.raises(InvalidInputError, match="no demonstrations"):
        export_lerobot(DemoLibrary(), tmp_path / "empty")
    with pytest.raises(InvalidInputError, match="fps"):
        export_lerobot(_library(n=1), tmp_path / "x", fps=0.0)
    assert not (tmp_path / "x").exists()

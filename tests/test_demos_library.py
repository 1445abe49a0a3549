"""Demonstration records and the on-disk library: validation, round trips, crash safety."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from grasping.demos import DemoLibrary, Demonstration
from grasping.demos.geometry import fine_tune_grasp
from teleograsp.core.errors import DemoFormatError, InvalidInputError
from teleograsp.core.frame import D435I_640x480, RGBDFrame
from teleograsp.core.transforms import inv_T, make_T, topdown_R, transform_points
from tests.demos_fixtures import T_WORLD_CAMERA, demo_for, disc_cloud, initial_for, rim_grasp

REPO = Path(__file__).resolve().parent.parent


def _demo(i: int = 0, frame: bool = False) -> Demonstration:
    pts = disc_cloud(0.08 + 0.002 * i, n=500, seed=i)
    d = demo_for(pts, rim_grasp([0.35, 0.0, 0.0], 0.075, angle=0.1 * i),
                 label=f"plate{i % 3}", M=3 + i % 5, initial=initial_for(pts))
    d = replace(d, created=1.7e9 + i, operator=f"op{i % 2}")
    if frame:
        rng = np.random.default_rng(i)
        f = RGBDFrame(rng.integers(0, 255, (480, 640, 3), dtype=np.uint8),
                      rng.uniform(0.3, 0.5, (480, 640)).astype(np.float32), D435I_640x480,
                      T_WORLD_CAMERA, 12.5)
        d = replace(d, frame=f)
    return d


def _same(a: Demonstration, b: Demonstration) -> None:
    assert a.label == b.label and a.operator == b.operator and a.created == b.created
    for name in ("points_camera", "T_world_camera", "waypoints", "gripper", "timestamps",
                 "T_world_tcp_grasp_raw"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert (a.initial_grasp is None) == (b.initial_grasp is None)
    if a.initial_grasp is not None and b.initial_grasp is not None:
        np.testing.assert_allclose(a.initial_grasp.T_world_tcp, b.initial_grasp.T_world_tcp,
                                   atol=1e-12)
    if a.frame is not None:
        assert b.frame is not None
        np.testing.assert_array_equal(a.frame.rgb, b.frame.rgb)
        np.testing.assert_array_equal(a.frame.depth, b.frame.depth)


def test_round_trip_with_frame(tmp_path):
    lib = DemoLibrary(tmp_path / "lib")
    stored = [lib.add(_demo(i, frame=i == 0)) for i in range(4)]
    again = DemoLibrary(tmp_path / "lib")
    assert again.problems == [] and len(again) == 4
    for d in stored:
        assert d.demo_id is not None
        _same(d, again.get(d.demo_id))
    assert again.labels() == ["plate0", "plate1", "plate2"]
    assert {k: len(v) for k, v in again.by_label().items()} == {"plate0": 2, "plate1": 1,
                                                               "plate2": 1}
    removed = again.remove(stored[1].demo_id or "")
    assert removed.demo_id not in DemoLibrary(tmp_path / "lib")
    index = json.loads((tmp_path / "lib" / "index.json").read_text())
    assert len(index["demos"]) == 3


def test_fine_tune_pulls_a_floating_grasp_onto_the_object_and_keeps_the_raw_one():
    pts = disc_cloud(0.1, seed=0)
    raw = rim_grasp([0.35, 0.0, 0.0], 0.106, z=0.022)  # 6 mm outside, 7 mm above the rim
    ft = fine_tune_grasp(raw, pts)
    r = np.linalg.norm(ft.T_world_tcp[:2, 3] - [0.35, 0.0])
    assert 0.095 < r <= 0.1 and ft.T_world_tcp[2, 3] <= 0.015 + 1e-9
    np.testing.assert_array_equal(ft.T_world_tcp[:3, :3], raw[:3, :3])
    d = demo_for(pts, raw, fine_tune=True)
    np.testing.assert_array_equal(d.T_world_tcp_grasp_raw, raw)
    np.testing.assert_allclose(d.T_world_tcp_grasp, ft.T_world_tcp)
    assert d.info["fine_tune"]["pulled_to_outline"]


def _args(**over):
    pts = disc_cloud(0.08, n=200)
    W = np.stack([make_T(topdown_R(0.0), [0.35, 0, 0.3]), rim_grasp([0.35, 0, 0], 0.07)])
    base = {"label": "plate", "points_camera": transform_points(inv_T(T_WORLD_CAMERA), pts),
            "T_world_camera": T_WORLD_CAMERA, "waypoints": W}
    base.update(over)
    return base


@pytest.mark.parametrize("over, match", [
    ({"waypoints": np.zeros((0, 4, 4))}, "at least one waypoint"),
    ({"waypoints": np.full((2, 4, 4), np.nan)}, "NaN"),
    ({"waypoints": np.stack([np.diag([2.0, 1, 1, 1])] * 2)}, "orthonormal"),
    ({"points_camera": np.ones((3, 3))}, "3 points"),
    ({"label": "../etc"}, "'/'"),
    ({"label": "a/b"}, "'/'"),
    ({"label": ".."}, "'/'"),
    ({"label": ""}, "1-64"),
    ({"gripper": np.array([0.04])}, "one entry per waypoint"),
    ({"timestamps": np.array([1.0, 0.0])}, "must not decrease"),
])
def test_bad_demonstrations_are_refused(over, match):
    with pytest.raises(InvalidInputError, match=match):
        Demonstration.record(**_args(**over))


def test_foreign_and_corrupt_folders(tmp_path):
    foreign = tmp_path / "photos"
    foreign.mkdir()
    (foreign / "holiday.jpg").write_bytes(b"\xff\xd8")
    with pytest.raises(DemoFormatError, match="not a teleograsp"):
        DemoLibrary(foreign)
    assert (foreign / "holiday.jpg").read_bytes() == b"\xff\xd8"  # nothing touched
    (tmp_path / "v9").mkdir()
    (tmp_path / "v9" / "teleograsp-demos.json").write_text(
        json.dumps({"format": "teleograsp-demo-library", "version": 9}))
    with pytest.raises(DemoFormatError, match="version 9"):
        DemoLibrary(tmp_path / "v9")

    lib = DemoLibrary(tmp_path / "lib")
    good = [lib.add(_demo(i)) for i in range(3)]
    demos = tmp_path / "lib" / "demos"
    arrays = demos / (good[0].demo_id or "") / "arrays.npz"
    arrays.write_bytes(arrays.read_bytes()[:100])  # truncated
    (demos / (good[1].demo_id or "") / "meta.json").write_text("{not json")
    (demos / "stranger").mkdir()
    again = DemoLibrary(tmp_path / "lib")
    assert [d.demo_id for d in again] == [good[2].demo_id]
    reported = " ".join(p + " " + m for p, m in again.problems)
    assert "checksum" in reported and "unreadable" in reported and "stranger" in reported
    assert str(good[0].demo_id) in reported and str(good[1].demo_id) in reported


WRITER = textwrap.dedent("""
    import sys
    sys.path.insert(0, {repo!r})
    from tests.test_demos_library import _demo
    from grasping.demos import DemoLibrary
    lib = DemoLibrary(sys.argv[1])
    for i in range(20):
        d = lib.add(_demo(i, frame=True))
        print(i, d.demo_id, flush=True)
""")


def _temps(root: Path) -> list[Path]:
    d = root / "demos"
    return [p for p in d.iterdir() if p.name.startswith(".tmp-")] if d.exists() else []


@pytest.mark.parametrize("kill_after, phase", [(3, "between"), (8, "folder"), (14, "arrays")])
def test_writer_killed_mid_save_loses_nothing_saved(tmp_path, kill_after, phase):
    """A real writer process saving 20 demonstrations is SIGKILLed after ``kill_after`` saves:
    right away ("between": anywhere in the next save), once the next save's temporary folder
    exists, or once its arrays file is being written."""
    root = tmp_path / "lib"
    proc = subprocess.Popen([sys.executable, "-c", WRITER.format(repo=str(REPO)), str(root)],
                            stdout=subprocess.PIPE, text=True, cwd=tmp_path,
                            env={**os.environ, "PYTHONPATH": str(REPO)})
    saved: dict[int, str] = {}
    assert proc.stdout is not None
    caught_mid_write = False
    try:
        for line in proc.stdout:
            i, demo_id = line.split()
            saved[int(i)] = demo_id
            if len(saved) < kill_after:
                continue
            deadline = time.monotonic() + 20.0
            while phase != "between" and time.monotonic() < deadline:
                temps = _temps(root)
                if temps and (phase == "folder" or (temps[0] / "arrays.npz").exists()):
                    caught_mid_write = True
                    break
                time.sleep(0.0002)
            proc.send_signal(signal.SIGKILL)
            break
    finally:
        proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    if phase != "between":
        assert caught_mid_write, "the writer was not interrupted mid-save"
    lib = DemoLibrary(root)
    assert lib.problems == [], lib.problems
    loaded = {d.demo_id: d for d in lib}
    for i, demo_id in saved.items():
        assert demo_id in loaded, f"demonstration {i} ({demo_id}) was lost"
        _same(_demo(i, frame=True), loaded[demo_id])
    assert len(loaded) - len(saved) in (0, 1)  # at most the one being written when killed
    for extra in set(loaded) - set(saved.values()):  # completed but not yet reported: intact
        _same(_demo(len(saved), frame=True), loaded[extra])
    assert _temps(root) == []  # the interrupted write's temp folder was cleaned up on load


def test_robomimic_export(tmp_path):
    h5py = pytest.importorskip("h5py")
    from grasping.demos.export import export_robomimic

    lib = DemoLibrary()
    demos = [lib.add(_demo(i)) for i in range(4)]
    path = export_robomimic(lib, tmp_path / "demos.hdf5")
    with h5py.File(path, "r") as f:
        assert f["data"].attrs["total"] == sum(d.num_waypoints for d in demos)
        json.loads(f["data"].attrs["env_args"])
        for i, d in enumerate(lib.list()):
            g = f[f"data/demo_{i}"]
            assert g.attrs["label"] == d.label and g.attrs["num_samples"] == d.num_waypoints
            np.testing.assert_allclose(g["obs/eef_pos"][()], d.waypoints[:, :3, 3])
            np.testing.assert_allclose(g["states"][()].reshape(-1, 4, 4), d.waypoints)
            assert g["actions"].shape == (d.num_waypoints, 7)
            R = Rotation.from_rotvec(g["actions"][:, 3:6]).as_matrix()
            np.testing.assert_allclose(R, d.waypoints[:, :3, :3], atol=1e-9)
            np.testing.assert_allclose(Rotation.from_quat(g["obs/eef_quat"][()]).as_matrix(),
                                       d.waypoints[:, :3, :3], atol=1e-9)
            assert g["dones"][-1] == 1
            np.testing.assert_array_equal(g["object_points_camera"][()], d.points_camera)
        names = {k: [n.decode() for n in f[f"mask/{k}"][()]] for k in f["mask"]}
        assert sorted(names) == lib.labels()
    with pytest.raises(InvalidInputError):
        export_robomimic(DemoLibrary(), tmp_path / "empty.hdf5")


@settings(max_examples=60, deadline=None, derandomize=True)
@given(label=st.text(min_size=0, max_size=70))
def test_any_label_is_refused_or_stays_inside_the_library(tmp_path_factory, label):
    root = tmp_path_factory.mktemp("lib")
    lib = DemoLibrary(root)
    try:
        d = lib.add(Demonstration.record(**_args(label=label)))
    except InvalidInputError:
        assert list((root / "demos").iterdir()) == []
        return
    assert "/" not in label and ".." not in label
    folders = [p for p in root.rglob("meta.json")]
    assert len(folders) == 1 and folders[0].parent.parent == root / "demos"
    assert DemoLibrary(root).get(d.demo_id or "").label == label


def test_cli_lists_removes_and_refuses_foreign_folders(tmp_path, capsys):
    from grasping.demos.cli import main

    root = tmp_path / "lib"
    lib = DemoLibrary(root)
    ids = [lib.add(_demo(i)).demo_id or "" for i in range(2)]
    assert main(["list", str(root)]) == 0
    assert ids[0] in capsys.readouterr().out
    assert main(["remove", str(root), ids[0]]) == 0
    assert [d.demo_id for d in DemoLibrary(root)] == [ids[1]]
    assert main(["remove", str(root), "../../etc"]) == 1
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "notes.txt").write_text("mine")
    assert main(["list", str(tmp_path / "other")]) == 1
    assert "not a teleograsp" in capsys.readouterr().err

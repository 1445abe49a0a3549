"""``grasping detect`` answers every bad input with a one-line error naming the file and the
field (exit 2), never a traceback; it creates no folders; millimetre depth is called so."""

from __future__ import annotations

import json

import numpy as np
import pytest

from grasping.perception.frame_io import save_frame_png
from scenes.synthetic import make_scene
from teleograsp.cli.grasping import main as grasping_main
from teleograsp.core.frame import RGBDFrame


@pytest.fixture(scope="module")
def frame() -> RGBDFrame:
    return make_scene(0, 2).frame


def run(args: list[str], capsys) -> tuple[int, str]:
    code = grasping_main(["detect", *args])
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return code, err


def arrays_of(frame: RGBDFrame) -> dict[str, np.ndarray]:
    k = frame.intrinsics
    return {"rgb": frame.rgb, "depth": frame.depth, "K": k.K,
            "size": np.array([k.width, k.height]), "T_world_camera": frame.T_world_camera,
            "stamp": np.array(frame.stamp)}


def test_bad_frame_files(frame, tmp_path, capsys):
    good = tmp_path / "good.npz"
    frame.save_npz(good)
    data = good.read_bytes()
    cases: dict[str, tuple[bytes | dict, str]] = {
        "empty.npz": (b"", "empty file"),
        "truncated.npz": (data[: len(data) // 2], "not a readable RGB-D frame"),
        "junk.npz": (b"PK\x03\x04" + b"\x00" * 50, "not a readable RGB-D frame"),
        "scalar_size.npz": ({**arrays_of(frame), "size": np.array(640)}, "'size'"),
        "text_size.npz": ({**arrays_of(frame), "size": np.array(["a", "b"])}, "'size'"),
        "stamp.npz": ({**arrays_of(frame), "stamp": np.array([1.0, 2.0])}, "'stamp'"),
        "missing.npz": ({"rgb": frame.rgb}, "missing fields"),
        "mm.npz": ({**arrays_of(frame), "depth": frame.depth * 1000.0}, "millimetres"),
    }
    for name, (content, why) in cases.items():
        p = tmp_path / name
        if isinstance(content, bytes):
            p.write_bytes(content)
        else:
            np.savez(p, **content)  # pyright: ignore[reportArgumentType]
        code, err = run(["--frame", str(p), "--overlay", str(tmp_path / "o.png")], capsys)
        assert code == 2 and why in err and name in err, (name, err)
    code, err = run(["--frame", str(tmp_path / "nope.npz")], capsys)
    assert code == 2 and "no such frame file" in err


def test_bad_camera_json(frame, tmp_path, capsys):
    rgb, depth, cam = tmp_path / "c.png", tmp_path / "d.png", tmp_path / "cam.json"
    save_frame_png(frame, rgb, depth, cam)
    good = json.loads(cam.read_text())
    cases = {
        "scale_text": ({**good, "depth_scale": "abc"}, "'depth_scale' must be a number"),
        "scale_zero": ({**good, "depth_scale": 0}, "depth_scale must be positive"),
        "scale_huge_int": ({**good, "depth_scale": 10 ** 400}, "out of range"),
        "fx_null": ({**good, "intrinsics": {**good["intrinsics"], "fx": None}}, "'fx'"),
        "no_intrinsics": ({"T_world_camera": good["T_world_camera"]}, "'intrinsics'"),
        "T_bad": ({**good, "T_world_camera": [[1, 2]]}, "T_world_camera"),
        "stamp_text": ({**good, "stamp": "now"}, "'stamp'"),
        "list": ([1, 2], "JSON object"),
    }
    for name, (content, why) in cases.items():
        p = tmp_path / f"{name}.json"
        p.write_text(json.dumps(content))
        code, err = run(["--frame", str(rgb), "--depth", str(depth), "--camera", str(p),
                         "--overlay", str(tmp_path / "o.png")], capsys)
        assert code == 2 and why in err and name in err, (name, err)
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 100_000 + "]" * 100_000)
    code, err = run(["--frame", str(rgb), "--depth", str(depth), "--camera", str(deep)], capsys)
    assert code == 2 and "deep.json" in err
    code, err = run(["--frame", str(rgb), "--depth", str(tmp_path / "none.png"), "--camera",
                     str(cam)], capsys)
    assert code == 2 and "none.png" in err


def test_bad_arguments_and_output_paths(frame, tmp_path, capsys):
    good = tmp_path / "good.npz"
    frame.save_npz(good)
    cases = [
        (["--scene-seed", "-1"], "--scene-seed must be a non-negative"),
        (["--synthetic-seed", "-5"], "--synthetic-seed must be a non-negative"),
        (["--synthetic-seed", "1", "--num-objects", "0"], "--num-objects"),
        (["--frame", str(good), "--output", str(tmp_path)], "is a folder"),
        (["--frame", str(good), "--output", str(tmp_path / "no" / "out.json")],
         "does not exist"),
        (["--frame", str(good), "--overlay", str(tmp_path / "overlay")], ".png"),
        (["--frame", str(good), "--overlay", str(tmp_path)], ".png"),
        (["--frame", str(good), "--overlay", str(tmp_path / "deep" / "er" / "o.png")],
         "does not exist"),
        (["--frame", str(good), "--save-frame", str(tmp_path / "x.txt")], ".npz"),
        ([], "exactly one of"),
    ]
    for args, why in cases:
        code, err = run(args, capsys)
        assert code == 2 and why in err, (args, err)
    assert not (tmp_path / "no").exists() and not (tmp_path / "deep").exists()
    code, _ = run(["--frame", str(good), "--output", str(tmp_path / "out.json"), "--overlay",
                   str(tmp_path / "o.png")], capsys)
    assert code == 0 and json.loads((tmp_path / "out.json").read_text())["overlay"]

"""``grasping detect``, frame files, the overlay, and the FastSAM adapter's error paths."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from grasping.perception import FastSAMConfig, FastSAMSegmenter, detect
from grasping.perception.frame_io import load_frame, save_frame_png
from grasping.perception.overlay import render_overlay
from scenes.synthetic import make_scene
from teleograsp.cli.grasping import main as grasping_main
from teleograsp.core.errors import InvalidInputError, ModelWeightsError
from teleograsp.core.frame import RGBDFrame


@pytest.fixture(scope="module")
def frame() -> RGBDFrame:
    return make_scene(7, 4, noise_std=0.002).frame


def test_detect_npz_prints_json_and_writes_overlay(frame, tmp_path: Path, capsys) -> None:
    path = tmp_path / "f.npz"
    frame.save_npz(path)
    overlay = tmp_path / "o.png"
    assert grasping_main(["detect", "--frame", str(path), "--overlay", str(overlay)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert len(out["grasps"]) == len(detect(frame).grasps) > 0
    g = out["grasps"][0]
    assert set(g) >= {"position", "quat_wxyz", "yaw", "width", "score", "object_id"}
    assert out["timings_ms"]["total"] > 0
    img = cv2.imread(str(overlay))
    assert img is not None and img.shape == (480, 640, 3)


def test_detect_png_triple_round_trip(frame, tmp_path: Path) -> None:
    rgb, depth, cam = tmp_path / "rgb.png", tmp_path / "depth.png", tmp_path / "cam.json"
    save_frame_png(frame, rgb, depth, cam)
    f2 = load_frame(rgb, depth, cam)
    np.testing.assert_array_equal(f2.rgb, frame.rgb)
    assert np.abs(f2.depth - frame.depth).max() <= 0.0005 + 1e-6  # 1 mm PNG units
    out_json = tmp_path / "out.json"
    rc = grasping_main(["detect", "--frame", str(rgb), "--depth", str(depth), "--camera",
                        str(cam), "--output", str(out_json)])
    assert rc == 0
    out = json.loads(out_json.read_text())
    assert len(out["grasps"]) == len(detect(frame).grasps)
    assert Path(out["overlay"]).is_file() and Path(out["overlay"]).parent == tmp_path


def test_intrinsics_that_do_not_match_the_image_are_a_clear_error(frame, tmp_path: Path,
                                                                  capsys) -> None:
    rgb, depth, cam = tmp_path / "rgb.png", tmp_path / "depth.png", tmp_path / "cam.json"
    save_frame_png(frame, rgb, depth, cam)
    d = json.loads(cam.read_text())
    d["intrinsics"]["width"] = 1280
    cam.write_text(json.dumps(d))
    with pytest.raises(InvalidInputError, match="intrinsics are for 1280x480"):
        load_frame(rgb, depth, cam)
    rc = grasping_main(["detect", "--frame", str(rgb), "--depth", str(depth), "--camera",
                        str(cam)])
    assert rc == 2 and "1280x480" in capsys.readouterr().err


def test_bad_files_are_clear_errors(tmp_path: Path) -> None:
    with pytest.raises(InvalidInputError, match="no such frame"):
        load_frame(tmp_path / "missing.npz")
    with pytest.raises(InvalidInputError, match="--depth"):
        load_frame(tmp_path / "rgb.png")
    (tmp_path / "cam.json").write_text("{not json")
    cv2.imwrite(str(tmp_path / "rgb.png"), np.zeros((4, 4, 3), np.uint8))
    cv2.imwrite(str(tmp_path / "d.png"), np.zeros((4, 4), np.uint8))  # 8-bit: wrong
    with pytest.raises(InvalidInputError, match="16-bit"):
        load_frame(tmp_path / "rgb.png", tmp_path / "d.png", tmp_path / "cam.json")
    cv2.imwrite(str(tmp_path / "d.png"), np.zeros((4, 4), np.uint16))
    with pytest.raises(InvalidInputError, match="camera JSON"):
        load_frame(tmp_path / "rgb.png", tmp_path / "d.png", tmp_path / "cam.json")


def test_sources_must_be_exactly_one(capsys) -> None:
    assert grasping_main(["detect"]) == 2
    assert "exactly one" in capsys.readouterr().err


def test_synthetic_seed_source(tmp_path: Path, capsys) -> None:
    rc = grasping_main(["detect", "--synthetic-seed", "3", "--num-objects", "3", "--overlay",
                        str(tmp_path / "o.png"), "--save-frame", str(tmp_path / "f.npz")])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    assert len(out["detections"]) == 3
    assert RGBDFrame.load_npz(tmp_path / "f.npz").shape == (480, 640)


def test_overlay_marks_masks_and_grasps(frame) -> None:
    result = detect(frame)
    img = render_overlay(frame, result)
    assert img.shape == frame.rgb.shape and img.dtype == np.uint8
    changed = np.any(img != frame.rgb, axis=2)
    for d in result.detections:
        assert changed[d.mask].mean() > 0.9
    assert (img == [0, 255, 0]).all(axis=2).sum() > 50  # grasp rectangles drawn


def test_fastsam_without_weights_says_how_to_get_them(tmp_path: Path) -> None:
    with pytest.raises(ModelWeightsError, match="not found.*FastSAM-s.pt"):
        FastSAMSegmenter(FastSAMConfig(tmp_path / "FastSAM-s.pt"))


def test_fastsam_without_ultralytics_says_so(tmp_path: Path, monkeypatch) -> None:
    import sys

    weights = tmp_path / "FastSAM-s.pt"
    weights.write_bytes(b"not really weights")
    monkeypatch.setitem(sys.modules, "ultralytics", None)  # import fails even if installed
    with pytest.raises(ModelWeightsError, match="ultralytics"):
        FastSAMSegmenter(FastSAMConfig(weights))


def test_cli_fastsam_error_is_reported(frame, tmp_path: Path, capsys) -> None:
    path = tmp_path / "f.npz"
    frame.save_npz(path)
    rc = grasping_main(["detect", "--frame", str(path), "--fastsam-weights",
                        str(tmp_path / "nope.pt")])
    assert rc == 2 and "FastSAM weights not found" in capsys.readouterr().err

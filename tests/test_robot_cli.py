"""The ``teleograsp-twin`` CLI renders the wrist and free cameras headless and grasps."""

from __future__ import annotations

import os
import re

os.environ.setdefault("MUJOCO_GL", "egl")  # the Makefile exports it for the whole suite

from pathlib import Path  # noqa: E402

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from teleograsp.cli.twin import TwinCliConfig, main  # noqa: E402


def test_cli_renders_pngs_and_reports_speed(tmp_path: Path, capsys) -> None:
    main(TwinCliConfig(out=tmp_path, objects=2, width=320, height=240, grasp=True))
    out = capsys.readouterr().out
    assert "sim s / wall s" in out
    m = re.search(r"grasp of obj0: (\w+) .*the object rose (-?\d+) mm", out)
    assert m is not None, out
    assert m.group(1) == "held" and int(m.group(2)) >= 100, out  # the outcome, not a substring
    wrist = cv2.imread(str(tmp_path / "wrist_rgb.png"))
    free = cv2.imread(str(tmp_path / "free_camera.png"))
    assert wrist.shape == (480, 640, 3) and free.shape == (240, 320, 3)
    assert float(np.std(wrist)) > 5.0 and float(np.std(free)) > 5.0  # not a blank frame

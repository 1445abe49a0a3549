"""The console scripts: every one prepares offscreen rendering the same way before MuJoCo is
imported, so a headless machine needs no ``MUJOCO_GL`` of its own."""

from __future__ import annotations

import importlib
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from teleograsp.cli import entrypoints
from teleograsp.core.display import use_egl_without_display

REPO = Path(__file__).resolve().parent.parent


def test_every_console_script_goes_through_the_shared_entry_point():
    tomllib = pytest.importorskip("tomllib")  # Python >= 3.11
    scripts = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["scripts"]
    assert set(scripts) == set(entrypoints.COMMANDS)
    for name, target in scripts.items():
        module, func = target.split(":")
        assert module == "teleograsp.cli.entrypoints", name
        assert callable(getattr(entrypoints, func)), name
        assert func == name.replace("-", "_")
        assert callable(importlib.import_module(entrypoints.COMMANDS[name]).main), name


def test_egl_only_without_a_display_and_a_choice_is_kept():
    env: dict[str, str] = {}
    assert use_egl_without_display(env) == "egl"
    assert env == {"MUJOCO_GL": "egl", "PYOPENGL_PLATFORM": "egl"}
    desktop = {"DISPLAY": ":0"}
    assert use_egl_without_display(desktop) is None and "MUJOCO_GL" not in desktop
    wayland = {"WAYLAND_DISPLAY": "wayland-0"}
    assert use_egl_without_display(wayland) is None
    chosen = {"MUJOCO_GL": "osmesa"}
    assert use_egl_without_display(chosen) == "osmesa" and "PYOPENGL_PLATFORM" not in chosen


def test_grasping_detect_renders_headless_without_mujoco_gl(tmp_path):
    # `grasping detect --scene-seed` used to end in a FatalError (no OpenGL platform) and a
    # libc++ abort on a machine without DISPLAY unless MUJOCO_GL was exported by hand.
    env = {k: v for k, v in os.environ.items()
           if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM", "DISPLAY", "WAYLAND_DISPLAY")}
    env["PYTHONPATH"] = os.pathsep.join(x for x in (str(REPO), env.get("PYTHONPATH")) if x)
    out = tmp_path / "grasps.json"
    res = subprocess.run(
        [sys.executable, "-c", "from teleograsp.cli.entrypoints import grasping; "
         "raise SystemExit(grasping())", "detect", "--scene-seed", "0", "--num-objects", "2",
         "--output", str(out), "--overlay", str(tmp_path / "overlay.png")],
        env=env, cwd=tmp_path, capture_output=True, text=True, timeout=300, check=False)
    assert res.returncode == 0, res.stderr[-2000:]
    assert len(json.loads(out.read_text())["detections"]) >= 1

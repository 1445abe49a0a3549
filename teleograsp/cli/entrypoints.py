"""The console scripts of ``[project.scripts]``: each one prepares the process the same way
(offscreen rendering without a display, :mod:`teleograsp.core.display`) *before* it imports its
command's module, which may import MuJoCo at its top."""

from __future__ import annotations

import importlib
from typing import Any

from teleograsp.core.display import use_egl_without_display

COMMANDS: dict[str, str] = {
    "webteleop": "webteleop.cli",
    "grasping": "teleograsp.cli.grasping",
    "teleograsp-twin": "teleograsp.cli.twin",
    "teleograsp-robot-server": "teleograsp.cli.robot_server",
    "teleograsp-grasp-service": "grasping.service.cli",
    "teleograsp-calibrate": "teleograsp.cli.calibrate",
}
"""Console script name -> the module whose ``main()`` it runs."""


def _run(script: str) -> Any:
    use_egl_without_display()
    return importlib.import_module(COMMANDS[script]).main()


def webteleop() -> Any:
    return _run("webteleop")


def grasping() -> Any:
    return _run("grasping")


def teleograsp_twin() -> Any:
    return _run("teleograsp-twin")


def teleograsp_robot_server() -> Any:
    return _run("teleograsp-robot-server")


def teleograsp_grasp_service() -> Any:
    return _run("teleograsp-grasp-service")


def teleograsp_calibrate() -> Any:
    return _run("teleograsp-calibrate")

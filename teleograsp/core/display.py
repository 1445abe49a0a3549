"""Offscreen rendering on machines without a display.

MuJoCo picks its OpenGL platform from ``MUJOCO_GL`` when it is first imported; its default
(GLFW) needs an X11 or Wayland display and, on a headless server, ends in a ``FatalError`` at the
first render. Every entry point calls :func:`use_egl_without_display` before anything imports
MuJoCo, so the commands behave the same on a desktop and over SSH.
"""

from __future__ import annotations

import os
from typing import MutableMapping


def use_egl_without_display(environ: MutableMapping[str, str] | None = None) -> str | None:
    """Set ``MUJOCO_GL=egl`` (and ``PYOPENGL_PLATFORM=egl``) when no display is present.

    A choice the user made (``MUJOCO_GL`` already set) is kept, and so is the default on a
    machine with ``DISPLAY`` or ``WAYLAND_DISPLAY``.

    Args:
        environ: the environment to edit (default ``os.environ``).

    Returns:
        The ``MUJOCO_GL`` in effect afterwards (None: MuJoCo's own default).
    """
    env = os.environ if environ is None else environ
    if "MUJOCO_GL" not in env and not (env.get("DISPLAY") or env.get("WAYLAND_DISPLAY")):
        env["MUJOCO_GL"] = "egl"
    if env.get("MUJOCO_GL") == "egl":
        env.setdefault("PYOPENGL_PLATFORM", "egl")
    return env.get("MUJOCO_GL")

"""Shared set-up of the WebXR browser tests and the XR benchmark: the page's npm packages
and helpers that drive the emulated Quest 3 (IWER)."""

from __future__ import annotations

import shutil
import subprocess
from typing import Any

import numpy as np

from webteleop.xr import files

# Rotation of the page's default robot placement (static/js/app.js): world x = room -z,
# world y = room -x, world z = room y. Maps room vectors into the world.
R_WORLD_ROOM = np.array([[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


def ensure_node_modules() -> str | None:
    """Install the page's packages with ``npm ci`` if missing; returns why not, or None."""
    if files.vendor_installed():
        return None
    npm = shutil.which("npm")
    if npm is None:
        return "static/node_modules is missing and npm is not installed (run make setup)"
    res = subprocess.run([npm, "ci", "--no-audit", "--no-fund", "--loglevel=error"],
                         cwd=files.STATIC_DIR, capture_output=True, text=True, timeout=300,
                         check=False)
    if res.returncode != 0 or not files.vendor_installed():
        return f"npm ci in static/ failed: {res.stderr.strip()[-500:]}"
    return None


def frames(page: Any) -> int:
    return int(page.evaluate("teleo.stats.renderFrames"))


def wait_frames(page: Any, n: int = 3, timeout: float = 10_000) -> None:
    """Let the page render ``n`` more frames (each XR frame polls the controllers)."""
    page.wait_for_function(f"teleo.stats.renderFrames >= {frames(page) + n}", timeout=timeout)


def wait_synced(page: Any, timeout: float = 10_000) -> None:
    """Wait until the page has no gizmo pose in flight or waiting (after >= 2 frames)."""
    wait_frames(page, 2, timeout)
    try:
        page.wait_for_function("teleo.conn.inFlight === null && teleo.conn.pendingPose === null",
                               timeout=timeout)
    except Exception as e:
        state = page.evaluate("JSON.stringify([teleo.conn.inFlight, teleo.conn.pendingPose,"
                              " teleo.conn.open, teleo.stats, teleo.state.errors])")
        raise AssertionError(f"the page's gizmo pose never got its preview: {state}") from e


def set_controller(page: Any, hand: str, position: Any) -> None:
    page.evaluate("([h, p]) => xrDevice.controllers[h].position.set(p[0], p[1], p[2])",
                  [hand, [float(x) for x in position]])


def controller_position(page: Any, hand: str) -> np.ndarray:
    return np.array(page.evaluate(
        "(h) => { const p = xrDevice.controllers[h].position; return [p.x, p.y, p.z]; }", hand))


def press(page: Any, hand: str, button: str, hold_frames: int = 3) -> None:
    """Press and release an emulated controller button (``trigger``, ``squeeze``,
    ``a-button``, ``b-button``, ``x-button``, ``y-button``)."""
    set_button(page, hand, button, 1.0)
    wait_frames(page, hold_frames)
    set_button(page, hand, button, 0.0)
    wait_frames(page, hold_frames)


def set_button(page: Any, hand: str, button: str, value: float) -> None:
    page.evaluate("([h, b, v]) => xrDevice.controllers[h].updateButtonValue(b, v)",
                  [hand, button, float(value)])


def aim_left_at(page: Any, name: str) -> None:
    """Turn the left controller until its ray points at the panel button ``name``."""
    for _ in range(3):
        page.evaluate("(n) => { const p = teleo.panel.buttonPosition(n);"
                      " xrEmulator.aimRay(xrDevice, teleo.controllers.hands.left.ray, 'left',"
                      " [p.x, p.y, p.z]); }", name)
        wait_frames(page, 2)
    page.wait_for_function(f"teleo.panel.hover === {name!r}", timeout=5000)


def enter_xr(page: Any, url: str, mode_button: str = "#enter-vr") -> None:
    page.goto(url)
    page.wait_for_function("window.teleo && teleo.armLoaded && teleo.state.preview"
                           " && teleo.state.control && teleo.state.control.you", timeout=30_000)
    page.wait_for_function(f"!document.querySelector('{mode_button}').disabled", timeout=10_000)
    page.click(mode_button)
    page.wait_for_function("teleo.renderer.xr.isPresenting && teleo.controllers.hands.right"
                           " && teleo.controllers.hands.left", timeout=15_000)

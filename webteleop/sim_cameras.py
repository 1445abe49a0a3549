"""The twin's cameras as the app uses them from several threads.

Two facts shape this module: an EGL context may be current in one thread only (so every
``mujoco.Renderer`` is created, used and closed on one render thread), and a software render
takes a few hundred milliseconds (so it must not hold the physics lock: each capture copies the
live ``MjData`` into a private snapshot under the twin's lock, about a millisecond, and renders
the snapshot with physics running on).
"""

from __future__ import annotations

import threading
from concurrent.futures import ThreadPoolExecutor
from typing import Any, Callable, TypeVar

import mujoco

from robots.camera import RenderedCamera
from teleograsp.core.frame import RGBDFrame

T = TypeVar("T")


class RenderThread:
    """The one thread that owns every offscreen GL context of the app."""

    def __init__(self) -> None:
        self._ex = ThreadPoolExecutor(max_workers=1, thread_name_prefix="webteleop-render")
        self._closed = False

    def call(self, fn: Callable[..., T], *args: Any) -> T:
        """Run ``fn(*args)`` on the render thread and return its result."""
        return self._ex.submit(fn, *args).result()

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self._ex.shutdown(wait=True)


class SnapshotCamera(RenderedCamera):
    """A ``scenes.cameras`` camera built over a snapshot of the live scene.

    Args:
        render: the render thread.
        factory: ``factory(model, snapshot_data) -> camera`` (e.g. ``lambda m, d:
            WristCamera(m, d)``), called on the render thread.
        model, live: the twin's model and live data.
        lock: the twin's physics lock (held only while copying the state).
    """

    def __init__(self, render: RenderThread, factory: Callable[[mujoco.MjModel, mujoco.MjData],
                                                                 Any],
                 model: mujoco.MjModel, live: mujoco.MjData, lock: Any) -> None:
        self._render = render
        self.model, self.live = model, live
        self._lock = lock if lock is not None else threading.RLock()
        self.snapshot = mujoco.MjData(model)
        self.camera = render.call(factory, model, self.snapshot)

    def _capture(self) -> RGBDFrame:
        with self._lock:
            mujoco.mj_copyData(self.snapshot, self.model, self.live)
        return self.camera.capture()

    def capture(self) -> RGBDFrame:
        """An RGB-D frame of the scene as it is now."""
        return self._render.call(self._capture)

    def _release(self) -> None:
        # on the render thread, which owns the camera's GL context
        self._render.call(self.camera.close)

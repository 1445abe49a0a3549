"""One camera, several live views: :class:`SharedCamera` hands every caller the same capture
while it is fresh, so the viser app's cloud loop and the XR bridge's do not render the twin's
user camera twice (a software render takes a large share of a core)."""

from __future__ import annotations

import threading
import time

from robots.camera import Camera
from teleograsp.core.errors import InvalidInputError
from teleograsp.core.frame import RGBDFrame


class SharedCamera(Camera):
    """A :class:`~robots.camera.Camera` that captures from ``camera`` at most once per
    ``max_age`` seconds; concurrent callers wait for the capture in progress.

    Args:
        camera: the camera to share.
        max_age: how long (s) a capture is handed out again.
    """

    def __init__(self, camera: Camera, max_age: float = 0.25) -> None:
        if not max_age >= 0:
            raise InvalidInputError(f"max_age must be >= 0 s, got {max_age}")
        self.camera = camera
        self.max_age = float(max_age)
        self.captures = 0
        self._lock = threading.Lock()
        self._frame: RGBDFrame | None = None
        self._stamp = -float("inf")

    def capture(self) -> RGBDFrame:
        with self._lock:
            now = time.monotonic()
            if self._frame is None or now - self._stamp > self.max_age:
                self._frame = self.camera.capture()
                self._stamp = time.monotonic()
                self.captures += 1
            return self._frame

    def connect(self) -> None:
        self.camera.connect()

    def disconnect(self) -> None:
        self.camera.disconnect()

    @property
    def is_connected(self) -> bool:
        return self.camera.is_connected

    def close(self) -> None:
        """Close the shared camera."""
        self.camera.close()

"""``ReplayCamera``: plays recorded RGB-D frames (``RGBDFrame.save_npz`` files) as a camera.

For running the robot server without a camera (recorded sessions, tests, benchmarks). Each
``capture()`` returns the next recorded frame, in a loop, stamped with the capture time.
"""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path
from typing import Sequence

from robots.camera import Camera
from teleograsp.core.errors import InvalidInputError, NotConnectedError
from teleograsp.core.frame import RGBDFrame


class ReplayCamera(Camera):
    """Replays frames from ``.npz`` files (or given frames) in order, looping."""

    def __init__(self, sources: Sequence[str | Path | RGBDFrame]) -> None:
        if len(sources) == 0:
            raise InvalidInputError("ReplayCamera needs at least one frame or .npz file")
        self._sources = list(sources)
        self._frames: list[RGBDFrame] = []
        self._i = 0

    @property
    def is_connected(self) -> bool:
        return bool(self._frames)

    def connect(self) -> None:
        self._frames = [s if isinstance(s, RGBDFrame) else RGBDFrame.load_npz(s)
                        for s in self._sources]

    def disconnect(self) -> None:
        self._frames = []

    def capture(self) -> RGBDFrame:
        if not self._frames:
            raise NotConnectedError("ReplayCamera not connected: call connect() first")
        frame = self._frames[self._i % len(self._frames)]
        self._i += 1
        return replace(frame, stamp=time.time())

"""The ``Camera`` interface (LeRobot style): every RGB-D source, simulated or real, is one.

Implemented by :class:`robots.realsense.RealSenseCamera` (the wrist D435i), the remote camera of
the robot server (:class:`robots.server.client.RemoteCamera`), the twin's MuJoCo cameras
(:class:`scenes.cameras.SimCamera`, connected from construction) and the app's thread-safe
views of them (``scenes.cameras.SnapshotCamera``, also the robot server's twin cameras, and
``webteleop.xr.shared_camera``).
``capture()`` returns an aligned :class:`~teleograsp.core.frame.RGBDFrame` whose
``T_world_camera`` is the camera's pose at capture. ``close()`` releases everything.
"""

from __future__ import annotations

import abc

from teleograsp.core.frame import RGBDFrame


class Camera(abc.ABC):
    """An RGB-D camera producing aligned colour + depth frames."""

    @abc.abstractmethod
    def connect(self) -> None:
        """Open the device (or stream); raises a ``TeleograspError`` if it cannot."""

    @abc.abstractmethod
    def disconnect(self) -> None:
        """Release the device; idempotent."""

    @property
    @abc.abstractmethod
    def is_connected(self) -> bool: ...

    @abc.abstractmethod
    def capture(self) -> RGBDFrame:
        """One aligned frame: rgb (H, W, 3) uint8, depth (H, W) float32 metres, intrinsics,
        ``T_world_camera`` (4, 4) at capture time.

        Raises:
            NotConnectedError: before ``connect()`` or after ``disconnect()``.
        """

    def close(self) -> None:
        """Release everything the camera holds (device, stream, renderer); idempotent. The
        base disconnects; a camera holding more extends it."""
        self.disconnect()

    def __enter__(self) -> Camera:
        self.connect()
        return self

    def __exit__(self, *exc: object) -> None:
        self.disconnect()


class RenderedCamera(Camera):
    """A camera that renders from construction until :meth:`close` (the twin's cameras):
    there is nothing to open, so it is connected at once, and closing frees its renderer."""

    _closed = False

    def connect(self) -> None:
        """Nothing to open: the camera renders from construction until :meth:`close`."""

    def disconnect(self) -> None:
        self.close()

    @property
    def is_connected(self) -> bool:
        return not self._closed

    def close(self) -> None:
        """Free the renderer (once; later calls do nothing)."""
        if not self._closed:
            self._closed = True
            self._release()

    @abc.abstractmethod
    def _release(self) -> None:
        """Free what the camera renders with (its GL context)."""

"""A stand-in for the parts of ``pyrealsense2`` that :class:`RealSenseCamera` uses, playing back
recorded frames in the device's layout (``tests/test_real_realsense.py``'s fixture: raw z16
depth, bgr8/rgb8 colour, depth scale, colour intrinsics) per device serial.

    rs = FakeRealSense({"111": "wrist.npz", "222": "user.npz"})
    monkeypatch.setitem(sys.modules, "pyrealsense2", rs)
"""

from __future__ import annotations

import json
import types
from pathlib import Path
from typing import Any

import numpy as np


class _Intrinsics:
    def __init__(self, d: dict) -> None:
        for k, v in d.items():
            setattr(self, k, v)


class _Recording:
    def __init__(self, path: Path) -> None:
        with np.load(path) as z:
            self.depth = z["depth_z16"]
            self.color = z["color_bgr8"]
            self.scale = float(z["depth_scale"])
            self.intr = json.loads(str(z["intrinsics"]))
            self.stamp = float(z["stamp"])


class _Frame:
    def __init__(self, data: np.ndarray, stamp_s: float) -> None:
        self._data, self._stamp = data, stamp_s

    def get_data(self) -> np.ndarray:
        return self._data

    def get_timestamp(self) -> float:
        return self._stamp * 1000.0  # ms, like the device

    def __bool__(self) -> bool:
        return True


class _Frameset:
    def __init__(self, rec: _Recording, fmt: str) -> None:
        color = rec.color if fmt == "bgr8" else rec.color[:, :, ::-1].copy()
        self.color, self.depth = _Frame(color, rec.stamp), _Frame(rec.depth, rec.stamp)

    def get_color_frame(self) -> _Frame:
        return self.color

    def get_depth_frame(self) -> _Frame:
        return self.depth


class FakeRealSense(types.ModuleType):
    """The module: ``pipeline``, ``config``, ``align``, ``stream``, ``format``."""

    def __init__(self, recordings: dict[str, Path]) -> None:
        super().__init__("pyrealsense2")
        self.recordings = {s: _Recording(Path(p)) for s, p in recordings.items()}
        self.started: list[dict[str, Any]] = []
        fake = self
        self.stream = types.SimpleNamespace(color="color", depth="depth")
        self.format = types.SimpleNamespace(rgb8="rgb8", bgr8="bgr8", z16="z16")

        class config:  # noqa: N801 - pyrealsense2's names
            def __init__(self) -> None:
                self.serial: str | None = None
                self.streams: dict[str, tuple] = {}

            def enable_device(self, serial: str) -> None:
                self.serial = serial

            def enable_stream(self, stream: str, w: int, h: int, fmt: str, fps: int) -> None:
                self.streams[stream] = (w, h, fmt, fps)

        class pipeline:  # noqa: N801
            def __init__(self) -> None:
                self.rec: _Recording | None = None
                self.fmt = "rgb8"

            def start(self, cfg: config) -> Any:
                serial = cfg.serial or next(iter(fake.recordings))
                if serial not in fake.recordings:
                    raise RuntimeError(f"No device connected with serial {serial}")
                rec = fake.recordings[serial]
                w, h, fmt, _ = cfg.streams["color"]
                if (w, h) != (rec.intr["width"], rec.intr["height"]):
                    raise RuntimeError(f"Couldn't resolve requests ({w}x{h})")
                self.rec, self.fmt = rec, fmt
                fake.started.append({"serial": serial, "streams": dict(cfg.streams)})
                sensor = types.SimpleNamespace(get_depth_scale=lambda: rec.scale)
                device = types.SimpleNamespace(first_depth_sensor=lambda: sensor)
                vsp = types.SimpleNamespace(get_intrinsics=lambda: _Intrinsics(rec.intr))
                prof = types.SimpleNamespace(as_video_stream_profile=lambda: vsp)
                return types.SimpleNamespace(get_device=lambda: device,
                                             get_stream=lambda s: prof)

            def wait_for_frames(self, timeout_ms: int = 5000) -> _Frameset:
                if self.rec is None:
                    raise RuntimeError("pipeline not started")
                return _Frameset(self.rec, self.fmt)

            def stop(self) -> None:
                self.rec = None

        class align:  # noqa: N801
            def __init__(self, stream: str) -> None:
                self.to = stream

            def process(self, frames: _Frameset) -> _Frameset:
                return frames  # the recordings are aligned already

        self.config, self.pipeline, self.align = config, pipeline, align

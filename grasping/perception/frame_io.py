"""Reading and writing RGB-D frames as image files: a colour PNG, a 16-bit depth PNG in
millimetres (0 = no return, as RealSense tools write it) and a JSON camera file::

    {"intrinsics": {"width": 640, "height": 480, "fx": 615.0, "fy": 615.0,
                    "cx": 320.0, "cy": 240.0},
     "T_world_camera": [[...4 rows of 4...]],
     "depth_scale": 0.001,            # metres per depth unit (optional, default 1 mm)
     "stamp": 0.0}                    # optional

``.npz`` frames (:meth:`teleograsp.core.frame.RGBDFrame.save_npz`) are read by
:func:`load_frame` too.
"""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np

from teleograsp.core.errors import InvalidInputError
from teleograsp.core.frame import CameraIntrinsics, RGBDFrame


def load_camera_json(path: str | Path) -> tuple[CameraIntrinsics, np.ndarray, float, float]:
    """Read a camera JSON file -> (intrinsics, T_world_camera (4, 4), depth_scale, stamp).

    Raises:
        InvalidInputError: the file is missing, not JSON, or lacks a field.
    """
    path = Path(path)
    try:
        if path.stat().st_size > MAX_CAMERA_JSON_BYTES:
            raise InvalidInputError(f"{path}: larger than {MAX_CAMERA_JSON_BYTES} bytes; not a "
                                    "camera file")
        d = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise InvalidInputError(f"{path}: not a readable camera JSON file ({e})") from None
    except RecursionError:
        raise InvalidInputError(f"{path}: nested too deeply; not a camera file") from None
    if not isinstance(d, dict):
        raise InvalidInputError(f"{path}: must hold a JSON object")
    k = d.get("intrinsics")
    if not isinstance(k, dict):
        raise InvalidInputError(f"{path}: needs 'intrinsics' (width, height, fx, fy, cx, cy)")
    vals = {name: _field_number(k, name, f"{path}: intrinsics") for name in
            ("width", "height", "fx", "fy", "cx", "cy")}
    try:
        intr = CameraIntrinsics(int(vals["width"]), int(vals["height"]), vals["fx"],
                                vals["fy"], vals["cx"], vals["cy"])
        T = np.asarray(d.get("T_world_camera"), dtype=np.float64)
        if T.shape != (4, 4):
            raise InvalidInputError(f"'T_world_camera' must be 4x4, got shape {T.shape}")
    except (TypeError, ValueError, OverflowError) as e:
        raise InvalidInputError(f"{path}: {e}") from None
    scale = _field_number(d, "depth_scale", str(path), 0.001)
    if scale <= 0:
        raise InvalidInputError(f"{path}: depth_scale must be positive, got {scale}")
    return intr, T, scale, _field_number(d, "stamp", str(path), 0.0)


MAX_CAMERA_JSON_BYTES = 1 << 20


def _field_number(d: dict, name: str, where: str, default: float | None = None) -> float:
    if name not in d and default is not None:
        return default
    v = d.get(name)
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise InvalidInputError(f"{where}: {name!r} must be a number, got {v!r}"[:300])
    try:
        f = float(v)
    except OverflowError:
        raise InvalidInputError(f"{where}: {name!r} is out of range") from None
    if not np.isfinite(f):
        raise InvalidInputError(f"{where}: {name!r} must be finite, got {f}")
    return f


def load_frame_png(rgb_path: str | Path, depth_path: str | Path,
                   camera_path: str | Path) -> RGBDFrame:
    """Colour PNG + 16-bit depth PNG + camera JSON -> frame.

    Raises:
        InvalidInputError: a file is missing or unreadable, the depth is not 16-bit, or the
            sizes disagree with each other or with the intrinsics.
    """
    for p in (rgb_path, depth_path):
        if not Path(p).is_file():
            raise InvalidInputError(f"{p}: no such image file")
    rgb_bgr = cv2.imread(str(rgb_path), cv2.IMREAD_COLOR)
    if rgb_bgr is None:
        raise InvalidInputError(f"{rgb_path}: not a readable colour image")
    depth_raw = cv2.imread(str(depth_path), cv2.IMREAD_UNCHANGED)
    if depth_raw is None:
        raise InvalidInputError(f"{depth_path}: not a readable depth image")
    if depth_raw.ndim != 2 or depth_raw.dtype != np.uint16:
        raise InvalidInputError(f"{depth_path}: depth must be a single-channel 16-bit PNG, got "
                                f"{depth_raw.dtype} with shape {depth_raw.shape}")
    intr, T, scale, stamp = load_camera_json(camera_path)
    depth = depth_raw.astype(np.float32) * np.float32(scale)
    rgb = np.ascontiguousarray(rgb_bgr[..., ::-1], dtype=np.uint8)
    return RGBDFrame(rgb, depth, intr, T, stamp)


def save_frame_png(frame: RGBDFrame, rgb_path: str | Path, depth_path: str | Path,
                   camera_path: str | Path) -> None:
    """Write a frame as colour PNG, 16-bit depth PNG (mm) and camera JSON."""
    cv2.imwrite(str(rgb_path), frame.rgb[..., ::-1])
    mm = np.clip(np.round(frame.depth * 1000.0), 0, 65535).astype(np.uint16)
    cv2.imwrite(str(depth_path), mm)
    Path(camera_path).write_text(json.dumps({
        "intrinsics": frame.intrinsics.to_dict(), "T_world_camera": frame.T_world_camera.tolist(),
        "depth_scale": 0.001, "stamp": frame.stamp}, indent=1))


def load_frame(path: str | Path, depth_path: str | Path | None = None,
               camera_path: str | Path | None = None) -> RGBDFrame:
    """A frame from ``path``: an ``.npz``, or a colour PNG with ``depth_path`` and
    ``camera_path``.

    Raises:
        InvalidInputError: unknown format or missing companion files.
    """
    path = Path(path)
    if path.suffix.lower() == ".npz":
        if not path.is_file():
            raise InvalidInputError(f"{path}: no such frame file")
        return RGBDFrame.load_npz(path)
    if depth_path is None or camera_path is None:
        raise InvalidInputError(
            f"{path}: an image frame needs --depth (16-bit PNG, mm) and --camera (JSON)")
    return load_frame_png(path, depth_path, camera_path)

"""Pure conversion from the RealSense's raw buffers to an :class:`~teleograsp.core.frame.RGBDFrame`.

Layout as the device delivers it (after ``rs.align(rs.stream.color)``): colour (H, W, 3) uint8 in
``rgb8`` or ``bgr8``; depth (H, W) uint16 ``z16`` in device units, metres = units x
``depth_scale`` (0.001 on the D400 series by default), 0 = no return; the colour stream's
intrinsics ``width, height, fx, fy, ppx, ppy`` (+ ``model``, ``coeffs``). Kept free of
``pyrealsense2`` so it is tested on recorded frames without a device.
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np
from numpy.typing import NDArray

from robots.xarm6 import constants as C
from teleograsp.core.errors import InvalidInputError
from teleograsp.core.frame import CameraIntrinsics, RGBDFrame
from teleograsp.core.transforms import check_transform

INTRINSICS_FIELDS = ("width", "height", "fx", "fy", "ppx", "ppy")


def intrinsics_to_dict(intr: Any) -> dict[str, Any]:
    """A ``pyrealsense2.intrinsics`` (or a mapping with its fields) as a plain dict."""
    if isinstance(intr, Mapping):
        d = dict(intr)
    else:
        d = {k: getattr(intr, k) for k in INTRINSICS_FIELDS if hasattr(intr, k)}
        if hasattr(intr, "coeffs"):
            d["coeffs"] = [float(c) for c in intr.coeffs]
        if hasattr(intr, "model"):
            d["model"] = str(intr.model)
    missing = [k for k in INTRINSICS_FIELDS if k not in d]
    if missing:
        raise InvalidInputError(f"RealSense intrinsics lack fields {missing}")
    return d


def intrinsics_from_realsense(intr: Any) -> CameraIntrinsics:
    """Pinhole intrinsics from the device's ``rs.intrinsics`` (ppx/ppy = principal point).

    The D400 colour stream's distortion (inverse Brown-Conrady) is near zero and ignored, as the
    project's frames are pinhole.
    """
    d = intrinsics_to_dict(intr)
    return CameraIntrinsics(int(d["width"]), int(d["height"]), float(d["fx"]), float(d["fy"]),
                            float(d["ppx"]), float(d["ppy"]))


def depth_to_metres(depth_z16: NDArray, depth_scale: float) -> NDArray[np.float32]:
    """Raw z16 depth (H, W) uint16 -> float32 metres; 0 stays 0 (no return)."""
    d = np.asarray(depth_z16)
    if d.ndim != 2:
        raise InvalidInputError(f"z16 depth must be (H, W), got shape {d.shape}")
    if d.dtype != np.uint16:
        raise InvalidInputError(f"z16 depth must be uint16, got {d.dtype}")
    if not (np.isfinite(depth_scale) and 0 < depth_scale < 1):
        raise InvalidInputError(f"depth_scale must be in (0, 1) m per unit, got {depth_scale}")
    return (d.astype(np.float32) * np.float32(depth_scale)).astype(np.float32)


def color_to_rgb(color: NDArray, color_format: str) -> NDArray[np.uint8]:
    """Colour (H, W, 3) uint8 in ``rgb8`` or ``bgr8`` -> RGB."""
    c = np.asarray(color)
    if c.ndim != 3 or c.shape[2] != 3 or c.dtype != np.uint8:
        raise InvalidInputError(f"colour must be (H, W, 3) uint8, got {c.shape} {c.dtype}")
    if color_format == "rgb8":
        return np.ascontiguousarray(c)
    if color_format == "bgr8":
        return np.ascontiguousarray(c[:, :, ::-1])
    raise InvalidInputError(f"unsupported colour format {color_format!r} (rgb8 or bgr8)")


def T_world_camera_from_tcp(T_world_tcp: NDArray,
                            T_link6_camera: NDArray = C.T_LINK6_CAMERA) -> NDArray[np.float64]:
    """Camera pose from the arm's TCP pose at capture: world <- link6 <- camera."""
    return C.T_world_camera_from_tcp(check_transform(T_world_tcp, "T_world_tcp"),
                                     check_transform(T_link6_camera, "T_link6_camera"))


def frame_from_raw(color: NDArray, depth_z16: NDArray, depth_scale: float, intrinsics: Any,
                   T_world_camera: NDArray, stamp: float, color_format: str = "rgb8") -> RGBDFrame:
    """Aligned raw buffers -> an :class:`RGBDFrame` (depth in metres, intrinsics from the
    device, pose given).

    Raises:
        InvalidInputError: wrong dtype/shape/format, or sizes that disagree with the intrinsics.
    """
    K = intrinsics_from_realsense(intrinsics)
    rgb = color_to_rgb(color, color_format)
    depth = depth_to_metres(depth_z16, depth_scale)
    return RGBDFrame(rgb, depth, K, T_world_camera, float(stamp))

"""Compact binary messages for the robot server and the grasp service.

A message is ``b"TGM1"``, a little-endian uint32 header length, a UTF-8 JSON header, then the raw
bytes of the arrays the header lists (name, dtype, shape, offset, size; optionally zlib-compressed
as a whole). Frames travel as rgb uint8 + depth uint16 in units of ``depth_scale`` metres
(default 0.1 mm, range 6.5 m: exact to 0.05 mm, half the bytes of float32) or float16/float32.
"""

from __future__ import annotations

import json
import struct
import zlib
from typing import Any

import numpy as np
from numpy.typing import NDArray

from grasping import errors
from grasping.errors import InvalidInputError, TeleograspError
from grasping.frame import CameraIntrinsics, RGBDFrame
from grasping.grasp import Grasp
from robots.arm import ArmState, GripperState

MAGIC = b"TGM1"
DEPTH_CODECS = ("u16", "f16", "f32")
COMPRESSIONS = ("none", "zlib")
DEFAULT_DEPTH_SCALE = 1e-4  # m per uint16 unit


def pack(header: dict[str, Any], arrays: dict[str, NDArray] | None = None,
         compress: str = "none") -> bytes:
    """Header dict + named arrays -> one message."""
    if compress not in COMPRESSIONS:
        raise InvalidInputError(f"compression must be one of {COMPRESSIONS}, got {compress!r}")
    blobs, table, offset = [], [], 0
    for name, a in (arrays or {}).items():
        a = np.ascontiguousarray(a)
        b = a.tobytes()
        table.append({"name": name, "dtype": a.dtype.str, "shape": list(a.shape),
                      "offset": offset, "size": len(b)})
        blobs.append(b)
        offset += len(b)
    body = b"".join(blobs)
    if compress == "zlib":
        body = zlib.compress(body, 1)
    head = json.dumps({**header, "_arrays": table, "_compress": compress}).encode()
    return MAGIC + struct.pack("<I", len(head)) + head + body


def unpack(data: bytes | bytearray | memoryview) -> tuple[dict[str, Any], dict[str, NDArray]]:
    """One message -> (header, arrays). Raises InvalidInputError on a foreign or cut message."""
    mv = memoryview(data)
    if len(mv) < 8 or bytes(mv[:4]) != MAGIC:
        raise InvalidInputError("not a teleograsp message (bad magic)")
    (n,) = struct.unpack("<I", mv[4:8])
    if 8 + n > len(mv):
        raise InvalidInputError("truncated teleograsp message header")
    try:
        header = json.loads(bytes(mv[8:8 + n]))
    except ValueError as e:
        raise InvalidInputError(f"corrupt teleograsp message header: {e}") from e
    body: bytes | memoryview = mv[8 + n:]
    if header.pop("_compress", "none") == "zlib":
        body = zlib.decompress(body)
    arrays = {}
    for t in header.pop("_arrays", []):
        end = t["offset"] + t["size"]
        if end > len(body):
            raise InvalidInputError(f"teleograsp message array {t['name']!r} is truncated")
        arrays[t["name"]] = np.frombuffer(body[t["offset"]:end], dtype=np.dtype(t["dtype"])
                                          ).reshape(t["shape"])
    return header, arrays


# --- frames ---------------------------------------------------------------------------------
def encode_frame(frame: RGBDFrame, depth_codec: str = "u16", compress: str = "none",
                 depth_scale: float = DEFAULT_DEPTH_SCALE, **extra: Any) -> bytes:
    """An RGB-D frame as a message (``extra`` goes into the header)."""
    if depth_codec == "u16":
        d = np.round(frame.depth / depth_scale)
        depth = np.clip(d, 0, 65535).astype(np.uint16)
    elif depth_codec == "f16":
        depth = frame.depth.astype(np.float16)
    elif depth_codec == "f32":
        depth = frame.depth
    else:
        raise InvalidInputError(f"depth codec must be one of {DEPTH_CODECS}, got {depth_codec!r}")
    header = {"ok": True, "kind": "frame", "intrinsics": frame.intrinsics.to_dict(),
              "T_world_camera": frame.T_world_camera.tolist(), "stamp": frame.stamp,
              "depth_codec": depth_codec, "depth_scale": depth_scale, **extra}
    return pack(header, {"rgb": frame.rgb, "depth": depth}, compress)


def frame_from_message(header: dict[str, Any], arrays: dict[str, NDArray]) -> RGBDFrame:
    if header.get("kind") != "frame":
        raise InvalidInputError(f"expected a frame message, got {header.get('kind')!r}")
    depth = arrays["depth"]
    if header["depth_codec"] == "u16":
        depth = depth.astype(np.float32) * np.float32(header["depth_scale"])
    k = header["intrinsics"]
    K = CameraIntrinsics(int(k["width"]), int(k["height"]), k["fx"], k["fy"], k["cx"], k["cy"])
    return RGBDFrame(arrays["rgb"], depth.astype(np.float32), K,
                     np.asarray(header["T_world_camera"]), float(header["stamp"]))


def decode_frame(data: bytes) -> RGBDFrame:
    return frame_from_message(*unpack(data))


# --- arm state ------------------------------------------------------------------------------
def state_to_dict(s: ArmState) -> dict[str, Any]:
    return {"q": s.q.tolist(), "dq": s.dq.tolist(), "T_world_tcp": s.T_world_tcp.tolist(),
            "gripper": {"width": s.gripper.width, "force": s.gripper.force,
                        "closed": s.gripper.closed}, "stamp": s.stamp}


def state_from_dict(d: dict[str, Any]) -> ArmState:
    g = d["gripper"]
    return ArmState(np.asarray(d["q"], dtype=np.float64), np.asarray(d["dq"], dtype=np.float64),
                    np.asarray(d["T_world_tcp"], dtype=np.float64),
                    GripperState(float(g["width"]), float(g["force"]), bool(g["closed"])),
                    float(d["stamp"]))


# --- grasps ---------------------------------------------------------------------------------
def grasp_to_dict(g: Grasp) -> dict[str, Any]:
    return {**g.to_dict(), "T_world_tcp": g.T_world_tcp.tolist()}


def grasp_from_dict(d: dict[str, Any]) -> Grasp:
    if "T_world_tcp" in d:
        return Grasp(np.asarray(d["T_world_tcp"]), float(d["width"]), float(d["score"]),
                     int(d["object_id"]), str(d["provenance"]), dict(d.get("info", {})))
    return Grasp.from_dict(d)


# --- replies and errors ---------------------------------------------------------------------
def ok(**fields: Any) -> bytes:
    return pack({"ok": True, **fields})


def error_reply(e: BaseException) -> bytes:
    name = type(e).__name__ if isinstance(e, TeleograspError) else "TeleograspError"
    return pack({"ok": False, "error": name, "message": str(e) or type(e).__name__})


def raise_if_error(header: dict[str, Any], where: str) -> dict[str, Any]:
    """Re-raise a remote failure as the same project error class, naming where it happened."""
    if header.get("ok", False):
        return header
    cls = getattr(errors, str(header.get("error", "")), None)
    if not (isinstance(cls, type) and issubclass(cls, TeleograspError)):
        cls = TeleograspError
    raise cls(f"{where}: {header.get('message', 'remote failure')}")

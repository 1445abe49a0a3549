"""Compact binary messages for the robot server and the grasp service.

A message is ``b"TGM1"``, a little-endian uint32 header length, a UTF-8 JSON header, then the raw
bytes of the arrays the header lists (name, dtype, shape, offset, size; optionally zlib-compressed
as a whole). Frames travel as rgb uint8 + depth uint16 in units of ``depth_scale`` metres
(default 0.1 mm, range 6.5 m: exact to 0.05 mm, half the bytes of float32) or float16/float32.

:func:`unpack` trusts nothing: the message, its header and its body *after decompression* are
held to ``max_bytes`` (decompression stops at the limit, so a zlib bomb costs at most that much
memory and time), the array table is checked entry by entry (plain numeric dtypes, shapes that
match the sizes, arrays inside the body), and every failure is an
:class:`~teleograsp.core.errors.InvalidInputError` naming the field.
"""

from __future__ import annotations

import json
import struct
import zlib
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robots.arm import ArmState, GripperState
from teleograsp.core import errors
from teleograsp.core.errors import InvalidInputError, TeleograspError
from teleograsp.core.frame import CameraIntrinsics, RGBDFrame
from teleograsp.core.grasp import Grasp

MAGIC = b"TGM1"
DEPTH_CODECS = ("u16", "f16", "f32")
COMPRESSIONS = ("none", "zlib")
DEFAULT_DEPTH_SCALE = 1e-4  # m per uint16 unit
MAX_MESSAGE_BYTES = 64 << 20
"""The default limit of :func:`unpack` (message and decompressed body, bytes)."""
MAX_HEADER_BYTES = 1 << 20
MAX_ARRAYS = 64
ARRAY_DTYPES = frozenset(np.dtype(t).str for t in (
    "u1", "i1", "<u2", "<i2", "<u4", "<i4", "<u8", "<i8", "<f2", "<f4", "<f8", "?"))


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


def unpack(data: bytes | bytearray | memoryview, max_bytes: int = MAX_MESSAGE_BYTES
           ) -> tuple[dict[str, Any], dict[str, NDArray]]:
    """One message -> (header, arrays), every size held to ``max_bytes`` (see the module).

    Raises:
        InvalidInputError: foreign, cut, oversized (raw or decompressed) or malformed message.
    """
    mv = memoryview(data)
    if len(mv) > max_bytes:
        raise InvalidInputError(f"teleograsp message of {len(mv)} bytes exceeds the limit of "
                                f"{max_bytes}")
    if len(mv) < 8 or bytes(mv[:4]) != MAGIC:
        raise InvalidInputError("not a teleograsp message (bad magic)")
    (n,) = struct.unpack("<I", mv[4:8])
    if n > MAX_HEADER_BYTES:
        raise InvalidInputError(f"teleograsp message header of {n} bytes exceeds the limit of "
                                f"{MAX_HEADER_BYTES}")
    if 8 + n > len(mv):
        raise InvalidInputError("truncated teleograsp message header")
    try:
        header = json.loads(bytes(mv[8:8 + n]))
    except (ValueError, RecursionError) as e:  # UnicodeDecodeError is a ValueError
        raise InvalidInputError(f"corrupt teleograsp message header: {e}") from None
    if not isinstance(header, dict):
        raise InvalidInputError("teleograsp message header must be a JSON object")
    body: bytes | memoryview = mv[8 + n:]
    compress = header.pop("_compress", "none")
    if compress == "zlib":
        body = _inflate(body, max_bytes)
    elif compress != "none":
        raise InvalidInputError(f"teleograsp message _compress must be one of {COMPRESSIONS}, "
                                f"got {compress!r}")
    table = header.pop("_arrays", [])
    if not isinstance(table, list) or len(table) > MAX_ARRAYS:
        raise InvalidInputError(f"teleograsp message _arrays must be a list of at most "
                                f"{MAX_ARRAYS} entries")
    arrays = {}
    for i, t in enumerate(table):
        name, dtype, shape = _array_entry(t, i, len(body))
        arrays[name] = np.frombuffer(body[t["offset"]:t["offset"] + t["size"]],
                                     dtype=dtype).reshape(shape)  # checked by _array_entry
    return header, arrays


def _inflate(body: bytes | memoryview, max_bytes: int) -> bytes:
    """zlib-decompress ``body``, never producing more than ``max_bytes``."""
    d = zlib.decompressobj()
    try:
        out = d.decompress(body, max_bytes + 1)
    except zlib.error as e:
        raise InvalidInputError(f"teleograsp message body is not valid zlib: {e}") from None
    if len(out) > max_bytes or d.unconsumed_tail:
        raise InvalidInputError(f"teleograsp message body expands beyond the limit of "
                                f"{max_bytes} bytes (decompression stopped)")
    if not d.eof:
        raise InvalidInputError("teleograsp message body is a truncated zlib stream")
    return out


def _is_count(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool) and 0 <= v < 1 << 62


def _array_entry(t: Any, i: int, body_len: int) -> tuple[str, np.dtype, tuple[int, ...]]:
    if not isinstance(t, dict):
        raise InvalidInputError(f"teleograsp message _arrays[{i}] must be an object")
    name, dtype, shape = t.get("name"), t.get("dtype"), t.get("shape")
    where = f"teleograsp message array {name!r}" if isinstance(name, str) else \
        f"teleograsp message _arrays[{i}]"
    if not isinstance(name, str) or len(name) > 64:
        raise InvalidInputError(f"{where}: 'name' must be a string of at most 64 characters")
    if dtype not in ARRAY_DTYPES:
        raise InvalidInputError(f"{where}: dtype {dtype!r} is not accepted (plain numbers only)")
    if not isinstance(shape, list) or len(shape) > 8 or not all(_is_count(d) for d in shape):
        raise InvalidInputError(f"{where}: 'shape' must be a list of at most 8 sizes")
    offset, size = t.get("offset"), t.get("size")
    if not isinstance(offset, int) or not isinstance(size, int) or not _is_count(offset) \
            or not _is_count(size):
        raise InvalidInputError(f"{where}: 'offset' and 'size' must be non-negative integers")
    dt = np.dtype(dtype)
    if int(np.prod(shape, dtype=object)) * dt.itemsize != size:
        raise InvalidInputError(f"{where}: shape {shape} of {dtype} does not fill {size} bytes")
    if offset + size > body_len:
        raise InvalidInputError(f"{where} is truncated")
    return name, dt, tuple(int(d) for d in shape)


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
    """The frame of a decoded frame message.

    Raises:
        InvalidInputError: not a frame message, or a field missing or of the wrong kind.
    """
    if header.get("kind") != "frame":
        raise InvalidInputError(f"expected a frame message, got {header.get('kind')!r}")
    try:
        depth = arrays["depth"]
        if header["depth_codec"] == "u16":
            depth = depth.astype(np.float32) * np.float32(header["depth_scale"])
        k = header["intrinsics"]
        K = CameraIntrinsics(int(k["width"]), int(k["height"]), k["fx"], k["fy"], k["cx"],
                             k["cy"])
        return RGBDFrame(arrays["rgb"], depth.astype(np.float32), K,
                         np.asarray(header["T_world_camera"], dtype=np.float64),
                         float(header["stamp"]))
    except KeyError as e:
        raise InvalidInputError(f"frame message lacks {e}") from None
    except (TypeError, ValueError, OverflowError, AttributeError) as e:
        raise InvalidInputError(f"frame message has a bad field: {e}") from None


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
    """The exact pose when the sender included it, and the demonstrated approach (waypoints)."""
    g = Grasp.from_dict(d)
    if "T_world_tcp" in d:
        g = g.with_(T_world_tcp=np.asarray(d["T_world_tcp"], dtype=np.float64))
    return g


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

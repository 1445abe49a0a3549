"""On-disk format of one demonstration, and atomic file writes.

Format version 1 (one folder per demonstration, ``<library>/demos/<demo_id>/``):

- ``arrays.npz`` (numpy, no pickles): ``points_camera`` (N, 3) float64, ``T_world_camera``
  (4, 4), ``waypoints`` (M, 4, 4), ``T_world_tcp_grasp_raw`` (4, 4); when the start frame is kept
  also ``frame_rgb`` (H, W, 3) uint8, ``frame_depth`` (H, W) float32 m, ``frame_K`` (3, 3),
  ``frame_size`` (2,) = (W, H), ``frame_T_world_camera`` (4, 4), ``frame_stamp`` ().
- ``meta.json``: ``{"format": "teleograsp-demo", "version": 1, "demo_id", "label", "operator",
  "created", "gripper": [M], "timestamps": [M], "initial_grasp": Grasp.to_dict() | null,
  "info": {...}, "has_frame", "num_waypoints", "num_points", "normalization": {"centre_camera",
  "scale"} (informational: recomputed from the cloud on load), "arrays_sha256"}``; the
  checksum covers ``arrays.npz`` byte for byte, so a truncated or altered array file is caught.

A folder is complete when ``meta.json`` exists: it is written last, and the whole folder is built
under a temporary name and renamed into place (:func:`write_demo_folder`), so a reader never sees a
half-written demonstration. A write that fails (a full disk) removes its temporary folder and
raises :class:`~teleograsp.core.errors.StorageError`.

Reading trusts nothing in the folder: files are opened without following links and must be
regular files within :data:`MAX_META_BYTES` / :data:`MAX_ARRAYS_BYTES` (checked before reading);
every array's declared size and dtype are checked before it is read (no object arrays, no
member that expands past :data:`MAX_ARRAYS_EXPANDED_BYTES`); any failure, including a deeply
nested ``meta.json`` or a folder without read permission, is a
:class:`~teleograsp.core.errors.DemoFormatError` naming the file and the problem.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import re
import shutil
from pathlib import Path
from typing import Any

import numpy as np

from grasping.demos.demonstration import Demonstration
from teleograsp.core.errors import DemoFormatError, InvalidInputError, TeleograspError
from teleograsp.core.files import (
    fsync_dir,
    load_npz_checked,
    read_regular_file,
    read_versioned_json,
    storage_error,
    write_bytes_durable,
)
from teleograsp.core.frame import CameraIntrinsics, RGBDFrame
from teleograsp.core.grasp import Grasp

DEMO_FORMAT = "teleograsp-demo"
DEMO_VERSION = 1
META_NAME = "meta.json"
ARRAYS_NAME = "arrays.npz"
MAX_ARRAYS_BYTES = 256 << 20
"""The largest ``arrays.npz`` read (bytes on disk)."""
DEMO_ID_RE = re.compile(r"^\d{8}T\d{6}-[0-9a-f]{8}$")
"""A demonstration id: UTC time stamp + 8 hex digits (also its folder name)."""



def _arrays_bytes(demo: Demonstration) -> bytes:
    arrays: dict[str, np.ndarray] = {
        "points_camera": demo.points_camera, "T_world_camera": demo.T_world_camera,
        "waypoints": demo.waypoints, "T_world_tcp_grasp_raw": demo.T_world_tcp_grasp_raw}
    if demo.frame is not None:
        f = demo.frame
        arrays.update(frame_rgb=f.rgb, frame_depth=f.depth, frame_K=f.intrinsics.K,
                      frame_size=np.array([f.intrinsics.width, f.intrinsics.height]),
                      frame_T_world_camera=f.T_world_camera, frame_stamp=np.array(f.stamp))
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)  # pyright: ignore[reportArgumentType]
    return buf.getvalue()


def demo_meta(demo: Demonstration, arrays_sha256: str) -> dict[str, Any]:
    centre, scale = demo.normalization
    return {
        "format": DEMO_FORMAT, "version": DEMO_VERSION, "demo_id": demo.demo_id,
        "label": demo.label, "operator": demo.operator, "created": demo.created,
        "gripper": demo.gripper.tolist(), "timestamps": demo.timestamps.tolist(),
        "initial_grasp": None if demo.initial_grasp is None else demo.initial_grasp.to_dict(),
        "info": demo.info, "has_frame": demo.frame is not None,
        "num_waypoints": demo.num_waypoints, "num_points": int(demo.points_camera.shape[0]),
        "normalization": {"centre_camera": centre.tolist(), "scale": scale},
        "arrays_sha256": arrays_sha256,
    }


def write_demo_folder(demos_dir: Path, demo: Demonstration) -> Path:
    """Write ``demo`` (with its ``demo_id`` set) as ``demos_dir/<demo_id>/``, atomically.

    The folder is built as ``.tmp-<demo_id>-<pid>`` (arrays first, ``meta.json`` last, each
    fsynced), then renamed into place and the parent fsynced.
    """
    if demo.demo_id is None:
        raise InvalidInputError("a demonstration needs a demo_id before it is written")
    final = demos_dir / demo.demo_id
    if final.exists():
        raise InvalidInputError(f"demonstration {demo.demo_id} already exists in {demos_dir}")
    data = _arrays_bytes(demo)
    meta = demo_meta(demo, hashlib.sha256(data).hexdigest())
    try:
        text = json.dumps(meta, indent=1, allow_nan=False)
    except ValueError as e:
        raise InvalidInputError(f"demonstration {demo.demo_id}: info is not plain JSON ({e})") \
            from e
    tmp = demos_dir / temp_demo_name(demo.demo_id)
    try:
        tmp.mkdir(parents=False)
        write_bytes_durable(tmp / ARRAYS_NAME, data)
        write_bytes_durable(tmp / META_NAME, text.encode())
        fsync_dir(tmp)
        os.replace(tmp, final)
        fsync_dir(demos_dir)
    except OSError as e:
        shutil.rmtree(tmp, ignore_errors=True)  # the space it held is given back
        raise storage_error(e, demos_dir, f"demonstration {demo.demo_id} was not saved") \
            from None
    return final


def temp_demo_name(demo_id: str) -> str:
    """The name a folder is built under before it is renamed to ``demo_id``."""
    return f".tmp-{demo_id}-{os.getpid()}"


def _get(meta: dict[str, Any], key: str, path: Path) -> Any:
    if key not in meta:
        raise DemoFormatError(f"{path}: meta.json has no {key!r}")
    return meta[key]


def read_demo_folder(folder: Path) -> Demonstration:
    """Load and validate one demonstration folder.

    Raises:
        DemoFormatError: missing or corrupt files, a foreign or newer format, a checksum
            mismatch, or contents that fail the :class:`Demonstration` validation (the message
            names the folder and the problem).
    """
    meta_path, arrays_path = folder / META_NAME, folder / ARRAYS_NAME
    if folder.is_symlink():
        raise DemoFormatError(f"{folder}: is a link (the library follows no links)")
    try:
        if not meta_path.exists() and not meta_path.is_symlink():
            raise DemoFormatError(f"{folder}: no meta.json (incomplete or foreign folder)")
    except OSError as e:  # no permission to look inside the folder
        raise DemoFormatError(f"{folder}: unreadable ({e.strerror})") from None
    meta = read_versioned_json(meta_path, DEMO_FORMAT, DEMO_VERSION,
                               "a teleograsp demonstration")
    data = read_regular_file(arrays_path, MAX_ARRAYS_BYTES)
    if meta.get("demo_id") != folder.name:
        raise DemoFormatError(f"{meta_path}: demo_id {meta.get('demo_id')!r} does not match the "
                              f"folder name {folder.name!r}")
    return _demo_from_parts(meta, data, meta_path, arrays_path, folder)


def demo_to_message(demo: Demonstration) -> tuple[dict[str, Any], bytes]:
    """``(meta, arrays)``: the stored form of ``demo`` (its ``meta.json`` as a dict and its
    ``arrays.npz`` bytes, ``meta["arrays_sha256"]`` their checksum), to send it elsewhere.

    Raises:
        InvalidInputError: ``demo`` has no id, or its info is not plain JSON.
    """
    if demo.demo_id is None:
        raise InvalidInputError("a demonstration needs a demo_id before it is sent")
    data = _arrays_bytes(demo)
    meta = demo_meta(demo, hashlib.sha256(data).hexdigest())
    try:
        json.dumps(meta, allow_nan=False)
    except ValueError as e:
        raise InvalidInputError(f"demonstration {demo.demo_id}: info is not plain JSON ({e})") \
            from e
    return meta, data


def demo_from_message(meta: Any, data: bytes, source: str) -> Demonstration:
    """The inverse of :func:`demo_to_message`, trusting nothing (the same checks as a folder).

    Raises:
        DemoFormatError: a foreign or newer format, a checksum mismatch, a bad id, arrays over
            the limits or contents that fail validation (the message names ``source``).
    """
    where = Path(source)
    if not isinstance(meta, dict) or meta.get("format") != DEMO_FORMAT:
        raise DemoFormatError(f"{source}: not a teleograsp demonstration")
    if meta.get("version") != DEMO_VERSION:
        raise DemoFormatError(f"{source}: format version {meta.get('version')!r}; this build "
                              f"reads version {DEMO_VERSION}")
    if len(data) > MAX_ARRAYS_BYTES:
        raise DemoFormatError(f"{source}: arrays of {len(data)} bytes exceed "
                              f"{MAX_ARRAYS_BYTES}")
    demo_id = meta.get("demo_id")
    if not isinstance(demo_id, str) or not DEMO_ID_RE.match(demo_id):
        raise DemoFormatError(f"{source}: demo_id {demo_id!r} is not a library id")
    return _demo_from_parts(meta, data, where, where, where.with_name(demo_id))


def _demo_from_parts(meta: dict[str, Any], data: bytes, meta_path: Path, arrays_path: Path,
                     folder: Path) -> Demonstration:
    if hashlib.sha256(data).hexdigest() != _get(meta, "arrays_sha256", meta_path):
        raise DemoFormatError(f"{arrays_path}: checksum mismatch (truncated or altered)")
    arr = load_npz_checked(data, arrays_path)
    try:
        frame = None
        if meta.get("has_frame"):
            size = np.asarray(arr["frame_size"])
            if size.shape != (2,) or not np.issubdtype(size.dtype, np.integer) \
                    or not ((size > 0) & (size <= 16384)).all():
                raise DemoFormatError(f"{arrays_path}: frame_size must be (W, H), two "
                                      f"positive integers, got shape {size.shape}")
            K = CameraIntrinsics.from_K(arr["frame_K"], int(size[0]), int(size[1]))
            frame = RGBDFrame(arr["frame_rgb"], arr["frame_depth"], K,
                              arr["frame_T_world_camera"], float(arr["frame_stamp"]))
        g = meta.get("initial_grasp")
        return Demonstration(
            label=_get(meta, "label", meta_path), points_camera=arr["points_camera"],
            T_world_camera=arr["T_world_camera"], waypoints=arr["waypoints"],
            gripper=np.asarray(_get(meta, "gripper", meta_path), dtype=np.float64),
            timestamps=np.asarray(_get(meta, "timestamps", meta_path), dtype=np.float64),
            T_world_tcp_grasp_raw=arr["T_world_tcp_grasp_raw"], frame=frame,
            initial_grasp=None if g is None else Grasp.from_dict(g),
            operator=str(meta.get("operator", "unknown")), created=float(meta["created"]),
            demo_id=str(meta["demo_id"]), info=dict(meta.get("info") or {}))
    except DemoFormatError:
        raise
    except (TeleograspError, KeyError, ValueError, TypeError, OSError, IndexError,
            AttributeError, OverflowError) as e:
        raise DemoFormatError(f"{folder}: invalid contents ({type(e).__name__}: {e})") from None

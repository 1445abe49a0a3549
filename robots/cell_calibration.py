"""The cell's calibration on disk: where the wrist camera sits on the flange, where the table
is, the cameras' intrinsics, and (optionally) where the fixed user camera stands. Written by
``teleograsp-calibrate``; read by every consumer given ``--calibration FILE`` (the robot server,
the grasp engine, the safety layer, the web app). Without a file the twin's constants are used.

Format version 1, one JSON object (written atomically, like the demonstration library):

    {"format": "teleograsp-calibration", "version": 1, "created": ISO-8601 UTC,
     "source": "twin" | "real 192.168.1.222", "board": BoardSpec.to_dict(),
     "T_link6_camera": 4 x 4 rows,          # wrist camera (OpenCV optical) in link6
     "table_z": float,                       # table top height in the world (robot base), m
     "table_normal": [x, y, z],              # fitted plane normal (informational)
     "camera": {"width", "height", "fx", "fy", "cx", "cy"},   # wrist camera intrinsics
     "user_camera": null | {"T_world_camera": 4 x 4, "intrinsics": {...}, "name": str},
     "residuals": {"hand_eye_translation_m", "hand_eye_rotation_deg", "reprojection_rms_px",
                   "table_rms_m", "table_tilt_deg", "user_camera_reprojection_rms_px"?},
     "num_captures": int}

    cal = CellCalibration.load("cell.json")
    workspace = cal.workspace()             # DEFAULT_WORKSPACE with the measured table plane
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robots.xarm6 import constants as C
from robots.xarm6.safety import DEFAULT_WORKSPACE, Workspace
from teleograsp.core.errors import InvalidInputError
from teleograsp.core.frame import CameraIntrinsics, D435I_640x480
from teleograsp.core.transforms import check_transform

CALIBRATION_FORMAT = "teleograsp-calibration"
CALIBRATION_VERSION = 1


@dataclass(frozen=True)
class UserCameraCalibration:
    """A fixed camera's pose in the world and its intrinsics."""

    T_world_camera: NDArray[np.float64]
    intrinsics: CameraIntrinsics
    name: str = "user"


@dataclass(frozen=True)
class CellCalibration:
    """One cell's calibration (see the module docstring for the file)."""

    T_link6_camera: NDArray[np.float64] = field(
        default_factory=C.T_LINK6_CAMERA.copy)
    table_z: float = C.TABLE_Z
    camera: CameraIntrinsics = D435I_640x480
    user_camera: UserCameraCalibration | None = None
    residuals: dict[str, float] = field(default_factory=dict)
    created: str = ""
    source: str = "constants"
    board: dict[str, Any] = field(default_factory=dict)
    table_normal: tuple[float, float, float] = (0.0, 0.0, 1.0)
    num_captures: int = 0

    def __post_init__(self) -> None:
        check_transform(self.T_link6_camera, "T_link6_camera")
        if not math.isfinite(self.table_z):
            raise InvalidInputError(f"table_z must be finite, got {self.table_z}")
        if self.user_camera is not None:
            check_transform(self.user_camera.T_world_camera, "user_camera.T_world_camera")

    @classmethod
    def nominal(cls) -> CellCalibration:
        """The twin's constants (``T_LINK6_CAMERA``, ``TABLE_Z``, the D435i intrinsics)."""
        return cls()

    def workspace(self, base: Workspace = DEFAULT_WORKSPACE) -> Workspace:
        """``base`` with its table plane (and the box's floor) moved to the measured table."""
        shift = self.table_z - base.table_z
        lower = (base.lower[0], base.lower[1], base.lower[2] + shift)
        return dataclasses.replace(base, table_z=self.table_z, lower=lower)

    def with_(self, **changes: Any) -> CellCalibration:
        return dataclasses.replace(self, **changes)

    # --- file ---------------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        user = None
        if self.user_camera is not None:
            u = self.user_camera
            user = {"name": u.name, "T_world_camera": np.asarray(u.T_world_camera).tolist(),
                    "intrinsics": _intrinsics_dict(u.intrinsics)}
        return {"format": CALIBRATION_FORMAT, "version": CALIBRATION_VERSION,
                "created": self.created or datetime.now(timezone.utc).isoformat(),
                "source": self.source, "board": dict(self.board),
                "T_link6_camera": np.asarray(self.T_link6_camera).tolist(),
                "table_z": float(self.table_z), "table_normal": list(self.table_normal),
                "camera": _intrinsics_dict(self.camera), "user_camera": user,
                "residuals": {k: float(v) for k, v in self.residuals.items()},
                "num_captures": int(self.num_captures)}

    def save(self, path: str | Path) -> Path:
        """Write atomically (temp file, fsync, rename) and return the path."""
        from teleograsp.core.files import write_atomic

        out = Path(path).expanduser()
        out.parent.mkdir(parents=True, exist_ok=True)
        write_atomic(out, (json.dumps(self.to_dict(), indent=2) + "\n").encode())
        return out

    @classmethod
    def from_dict(cls, d: Any, where: str = "calibration") -> CellCalibration:
        """Parse a file's object; every problem is an ``InvalidInputError`` naming the field."""
        if not isinstance(d, dict):
            raise InvalidInputError(f"{where}: expected a JSON object, got {type(d).__name__}")
        if d.get("format") != CALIBRATION_FORMAT:
            raise InvalidInputError(f"{where}: field 'format' is {d.get('format')!r}, expected "
                                    f"{CALIBRATION_FORMAT!r} (not a teleograsp calibration)")
        if d.get("version") != CALIBRATION_VERSION:
            raise InvalidInputError(f"{where}: field 'version' is {d.get('version')!r}; this "
                                    f"teleograsp reads version {CALIBRATION_VERSION}")
        user = None
        if d.get("user_camera") is not None:
            u = _field(d, "user_camera", dict, where)
            user = UserCameraCalibration(
                _matrix(u, "T_world_camera", f"{where}: user_camera"),
                _intrinsics(u, "intrinsics", f"{where}: user_camera"), str(u.get("name", "user")))
        res = d.get("residuals", {})
        if not isinstance(res, dict) or not all(isinstance(v, (int, float))
                                                for v in res.values()):
            raise InvalidInputError(f"{where}: field 'residuals' must map names to numbers")
        normal = d.get("table_normal", [0.0, 0.0, 1.0])
        try:
            return cls(T_link6_camera=_matrix(d, "T_link6_camera", where),
                       table_z=float(_field(d, "table_z", (int, float), where)),
                       camera=_intrinsics(d, "camera", where), user_camera=user,
                       residuals={str(k): float(v) for k, v in res.items()},
                       created=str(d.get("created", "")), source=str(d.get("source", "")),
                       board=dict(d.get("board") or {}),
                       table_normal=tuple(float(x) for x in normal)[:3],  # type: ignore[arg-type]
                       num_captures=int(d.get("num_captures", 0)))
        except InvalidInputError as e:
            msg = str(e)
            raise InvalidInputError(msg if msg.startswith(where) else f"{where}: {msg}") from None

    @classmethod
    def load(cls, path: str | Path) -> CellCalibration:
        """Read a calibration file.

        Raises:
            InvalidInputError: missing or unreadable file, not JSON, wrong format or version, or
                a bad field (the message names the file and the field).
        """
        p = Path(path).expanduser()
        try:
            text = p.read_text()
        except OSError as e:
            raise InvalidInputError(f"cannot read the calibration file {p}: {e.strerror}") from e
        try:
            d = json.loads(text)
        except json.JSONDecodeError as e:
            raise InvalidInputError(f"calibration file {p} is not JSON: {e}") from e
        return cls.from_dict(d, str(p))


def load_calibration(path: str | Path | None) -> CellCalibration:
    """The file's calibration, or the twin's constants when ``path`` is None."""
    return CellCalibration.nominal() if path is None else CellCalibration.load(path)


def _intrinsics_dict(K: CameraIntrinsics) -> dict[str, float]:
    return {"width": K.width, "height": K.height, "fx": K.fx, "fy": K.fy, "cx": K.cx,
            "cy": K.cy}


def _field(d: dict, name: str, kind: Any, where: str) -> Any:
    if name not in d:
        raise InvalidInputError(f"{where}: field {name!r} is missing")
    v = d[name]
    if not isinstance(v, kind) or isinstance(v, bool):
        raise InvalidInputError(f"{where}: field {name!r} has the wrong type "
                                f"({type(v).__name__})")
    return v


def _matrix(d: dict, name: str, where: str) -> NDArray[np.float64]:
    v = _field(d, name, list, where)
    try:
        T = np.asarray(v, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise InvalidInputError(f"{where}: field {name!r} is not a 4 x 4 number matrix") from e
    if T.shape != (4, 4):
        raise InvalidInputError(f"{where}: field {name!r} must be 4 x 4, got shape {T.shape}")
    return check_transform(T, f"{where}: field {name!r}")


def _intrinsics(d: dict, name: str, where: str) -> CameraIntrinsics:
    v = _field(d, name, dict, where)
    try:
        return CameraIntrinsics(int(v["width"]), int(v["height"]), float(v["fx"]),
                                float(v["fy"]), float(v["cx"]), float(v["cy"]))
    except KeyError as e:
        raise InvalidInputError(f"{where}: field {name!r} lacks {e.args[0]!r}") from e
    except (TypeError, ValueError) as e:
        raise InvalidInputError(f"{where}: field {name!r} is not valid intrinsics: {e}") from e

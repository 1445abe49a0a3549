"""The ``Demonstration`` record: one human demonstration of how to grasp one object.

A demonstration holds what the paper records at the start pose (the object's cloud from its mask
and the depth, the RGB-D frame) and what the operator did (the TCP waypoints from the start pose to
the grasp pose with the gripper opening and a time stamp each), plus the label the operator gave
and the initial grasp the system had proposed. The last waypoint is the grasp; it is stored
fine-tuned against the object's centre (:func:`grasping.demos.geometry.fine_tune_grasp`) and the
raw one is kept in ``T_world_tcp_grasp_raw``.
"""

from __future__ import annotations

import re
import time
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import NDArray

from grasping.demos.geometry import check_cloud, fine_tune_grasp, normalize_cloud
from grasping.demos.registration import PlanarModel, planar_model
from robots.xarm6 import constants as C
from teleograsp.core.errors import InvalidInputError
from teleograsp.core.frame import RGBDFrame
from teleograsp.core.grasp import Grasp
from teleograsp.core.transforms import check_transform, transform_points

Array = NDArray[np.float64]

LABEL_RE = re.compile(r"^[^\W_][\w .+-]{0,63}$")  # Unicode letters; file names use demo ids
LABEL_RULES = ("1-64 characters: letters (any language), digits, space, '_', '.', '+', '-', "
               "starting with a letter or digit")
MAX_WAYPOINTS = 64


MAX_COORDINATE = 100.0
"""m: no point or pose of a demonstration lies farther from the robot (finite but absurd
values, e.g. x1e300, are refused at load)."""


def validate_label(label: object) -> str:
    """Check a label is a plain name (used in file names and shown in the UI).

    Raises:
        InvalidInputError: empty, too long, with a path separator, ``..`` or other characters.
    """
    if not isinstance(label, str):
        raise InvalidInputError(f"label must be a string, got {type(label).__name__}")
    if "/" in label or "\\" in label or ".." in label or "\x00" in label:
        raise InvalidInputError(f"label {label[:80]!r} contains '/', '\\\\', '..' or NUL")
    if not LABEL_RE.match(label) or label != label.strip():
        raise InvalidInputError(
            f"label {label[:80]!r} must be {LABEL_RULES}")
    return label


def _check_waypoints(waypoints: NDArray) -> Array:
    W = np.asarray(waypoints, dtype=np.float64)
    if W.ndim != 3 or W.shape[1:] != (4, 4):
        raise InvalidInputError(f"waypoints must be (M, 4, 4) poses, got shape {W.shape}")
    if W.shape[0] == 0:
        raise InvalidInputError("a demonstration needs at least one waypoint (the grasp pose)")
    if W.shape[0] > MAX_WAYPOINTS:
        raise InvalidInputError(f"{W.shape[0]} waypoints; at most {MAX_WAYPOINTS} are kept")
    for i, T in enumerate(W):
        check_transform(T, f"waypoint {i}")
    return W


@dataclass(frozen=True, eq=False)
class Demonstration:
    """One demonstration (immutable; every array is validated at construction; compared by
    identity).

    Attributes:
        label: the object kind the operator named (a plain name, see :func:`validate_label`).
        points_camera: (N, 3) the object's cloud at the start pose, camera (optical) frame.
        T_world_camera: (4, 4) camera pose at the start pose.
        waypoints: (M, 4, 4) ``T_world_tcp`` from the start pose to the grasp pose; the last one
            is the fine-tuned grasp.
        gripper: (M,) commanded opening at each waypoint (m, 0 = closed).
        timestamps: (M,) seconds, non-decreasing.
        T_world_tcp_grasp_raw: (4, 4) the grasp as the operator placed it, before fine-tuning.
        frame: the RGB-D frame at the start pose (None when only the cloud was kept).
        initial_grasp: the grasp the system had proposed for this object, if any.
        operator: who demonstrated.
        created: creation time (s since the epoch).
        demo_id: set by the :class:`~grasping.demos.library.DemoLibrary` when stored.
        info: free-form JSON details (the fine-tune shift, the session).
    """

    label: str
    points_camera: Array
    T_world_camera: Array
    waypoints: Array
    gripper: Array
    timestamps: Array
    T_world_tcp_grasp_raw: Array
    frame: RGBDFrame | None = None
    initial_grasp: Grasp | None = None
    operator: str = "unknown"
    created: float = field(default_factory=time.time)
    demo_id: str | None = None
    info: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        validate_label(self.label)
        pts = check_cloud(self.points_camera, "points_camera")
        T_wc = check_transform(self.T_world_camera, "T_world_camera")
        W = _check_waypoints(self.waypoints)
        M = W.shape[0]
        g = np.asarray(self.gripper, dtype=np.float64).reshape(-1)
        ts = np.asarray(self.timestamps, dtype=np.float64).reshape(-1)
        if g.shape != (M,) or ts.shape != (M,):
            raise InvalidInputError(
                f"gripper {g.shape} and timestamps {ts.shape} must have one entry per waypoint "
                f"({M})")
        if not (np.all(np.isfinite(g)) and np.all(np.isfinite(ts))):
            raise InvalidInputError("gripper openings or timestamps contain NaN or inf")
        if np.any(g < 0) or np.any(g > C.GRIPPER_STROKE + 1e-6):
            raise InvalidInputError(
                f"gripper openings must lie in [0, {C.GRIPPER_STROKE}] m, got {g.tolist()}")
        if np.any(np.diff(ts) < 0):
            raise InvalidInputError(f"timestamps must not decrease, got {ts.tolist()}")
        raw = check_transform(self.T_world_tcp_grasp_raw, "T_world_tcp_grasp_raw")
        for name, xyz in (("points_camera", pts), ("T_world_camera", T_wc[:3, 3]),
                          ("waypoints", W[:, :3, 3]), ("T_world_tcp_grasp_raw", raw[:3, 3])):
            if xyz.size and float(np.abs(xyz).max()) > MAX_COORDINATE:
                raise InvalidInputError(
                    f"{name} has a coordinate of {float(np.abs(xyz).max()):.3g} m; a "
                    f"demonstration lies within {MAX_COORDINATE:g} m of the robot")
        if not isinstance(self.operator, str) or len(self.operator) > 128:
            raise InvalidInputError("operator must be a string of at most 128 characters")
        if not np.isfinite(self.created):
            raise InvalidInputError(f"created must be a finite time, got {self.created}")
        if self.frame is not None and not isinstance(self.frame, RGBDFrame):
            raise InvalidInputError(f"frame must be an RGBDFrame, got {type(self.frame).__name__}")
        if self.initial_grasp is not None and not isinstance(self.initial_grasp, Grasp):
            raise InvalidInputError("initial_grasp must be a Grasp or None")
        for name, val in (("points_camera", pts), ("T_world_camera", T_wc), ("waypoints", W),
                          ("gripper", g), ("timestamps", ts), ("T_world_tcp_grasp_raw", raw)):
            val = val.copy()
            val.setflags(write=False)
            object.__setattr__(self, name, val)

    # --- derived ------------------------------------------------------------------------
    @property
    def num_waypoints(self) -> int:
        """M, the number of waypoints (the engine splits a new trajectory into as many)."""
        return int(self.waypoints.shape[0])

    @property
    def T_world_tcp_grasp(self) -> Array:
        """(4, 4) the (fine-tuned) demonstrated grasp: the last waypoint."""
        return self.waypoints[-1].copy()

    @cached_property
    def points_world(self) -> Array:
        """(N, 3) the object's cloud in the world frame (read-only)."""
        p = transform_points(self.T_world_camera, self.points_camera)
        p.setflags(write=False)
        return p

    @cached_property
    def planar(self) -> PlanarModel:
        """The object's shape and outline on the table (cached for registration)."""
        return planar_model(self.points_world, C.TABLE_Z)

    @property
    def normalization(self) -> tuple[Array, float]:
        """(centre (3,), scale) of the camera-frame cloud: ``(p - centre) / scale`` fits the unit
        sphere (what the encoder sees)."""
        _, centre, scale = normalize_cloud(self.points_camera)
        return centre, scale

    @property
    def grasp_width(self) -> float:
        """Opening before closing: the largest opening over the last two waypoints (m)."""
        w = float(self.gripper[-2:].max())
        return w if w > 0.005 else C.GRIPPER_STROKE

    # --- construction -------------------------------------------------------------------
    @classmethod
    def record(cls, label: str, points_camera: NDArray, T_world_camera: NDArray,
               waypoints: NDArray, gripper: NDArray | None = None,
               timestamps: NDArray | None = None, frame: RGBDFrame | None = None,
               initial_grasp: Grasp | None = None, operator: str = "unknown",
               table_z: float = C.TABLE_Z, fine_tune: bool = True,
               info: dict[str, Any] | None = None) -> Demonstration:
        """Build a demonstration as the operator gave it, fine-tuning the last waypoint.

        Args:
            points_camera: (N, 3) the object's cloud at the start pose, camera frame (from the
                mask and the depth: ``frame.points_camera(mask)``).
            T_world_camera: (4, 4) camera pose at the start pose.
            waypoints: (M, 4, 4) raw ``T_world_tcp`` from the start pose to the grasp pose.
            gripper: (M,) openings (m); default fully open.
            timestamps: (M,) seconds; default one second apart.

        Raises:
            InvalidInputError: any argument is malformed (names which).
        """
        W = _check_waypoints(waypoints).copy()
        M = W.shape[0]
        g = np.full(M, C.GRIPPER_STROKE) if gripper is None else np.asarray(gripper, float)
        ts = np.arange(M, dtype=np.float64) if timestamps is None else np.asarray(timestamps,
                                                                                     float)
        pts = check_cloud(points_camera, "points_camera")
        T_wc = check_transform(T_world_camera, "T_world_camera")
        raw = W[-1].copy()
        details = dict(info or {})
        if fine_tune:
            ft = fine_tune_grasp(raw, transform_points(T_wc, pts), table_z=table_z)
            W[-1] = ft.T_world_tcp
            details["fine_tune"] = {"shift": ft.shift.tolist(),
                                    "pulled_to_outline": ft.pulled_to_outline,
                                    "clipped_height": ft.clipped_height}
        return cls(label=label, points_camera=pts, T_world_camera=T_wc, waypoints=W, gripper=g,
                   timestamps=ts, T_world_tcp_grasp_raw=raw, frame=frame,
                   initial_grasp=initial_grasp, operator=operator, info=details)

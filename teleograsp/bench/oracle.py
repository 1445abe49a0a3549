"""Grasps chosen by looking at an object's true geometry (ground truth).

Used by the ``oracle-topdown`` baseline (an upper reference, named as such) and by the scripted
demonstrator, who looks at the object the way an operator's eyes would. Never used by ``ours``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from grasping.planning.planner import PickConfig
from robots.xarm6 import constants as C
from robots.xarm6.gripper import gripper_geometry
from teleograsp.core.grasp import Grasp
from teleograsp.core.transforms import make_T, topdown_R

FINGER_HALF_WIDTH = 0.5 * C.PAD_WIDTH  # m, half the pad width across the closing axis
FINGER_DEPTH = C.PAD_LENGTH  # m, deepest TCP below the top (the pads' length: the necks stay above)
PAD_CENTRE_ABOVE_TCP = C.PAD_CENTRE_BEHIND_TCP  # m, the pads' centre behind the TCP
# m, the lowest TCP height above the table: the pads, which swing up to 3 mm past the TCP on
# their arc, stay the planner's clearance (plus half a millimetre) above it at any opening.
MIN_TCP_Z = gripper_geometry().reach_beyond_tcp + PickConfig.table_clearance + 0.0005
MAX_WIDTH = C.GRIPPER_STROKE - 0.015  # m, widest span the open fingers straddle with margin


@dataclass(frozen=True)
class GeometricGrasp:
    """A top-down grasp from geometry: TCP position (3,), yaw of the closing axis, the width."""

    position: NDArray[np.float64]
    yaw: float
    width: float
    kind: str  # "centre" (across the body) or "rim" (the edge of a wide flat object)

    def grasp(self, provenance: str, object_id: int = -1, score: float = 1.0) -> Grasp:
        T = make_T(topdown_R(self.yaw), self.position)
        return Grasp(T, min(C.GRIPPER_STROKE, self.width + 0.01), score, object_id, provenance,
                     {"kind": self.kind})


def _band(v: NDArray, z: float) -> NDArray:
    return v[v[:, 2] >= z - 0.008]


def centre_grasp(vertices_world: NDArray, yaw_steps: int = 36,
                 offsets: int = 17) -> GeometricGrasp | None:
    """Best top-down grasp across the object's body: over yaws and over points along its long
    axis (a bottle's neck, a tool's handle), the narrowest span under the fingers (they close
    across it), preferring points near the centre and surfaces that face the pads squarely
    (the same span under both halves of a pad); None when nothing fits the gripper.

    Args:
        vertices_world: (N, 3) the object's surface points, world frame.
    """
    v = np.asarray(vertices_world, dtype=np.float64)
    xy = v[:, :2]
    c0 = 0.5 * (xy.min(axis=0) + xy.max(axis=0))
    evals, evecs = np.linalg.eigh(np.cov((xy - c0).T))
    major = evecs[:, int(np.argmax(evals))]
    proj = (xy - c0) @ major
    half = 0.85 * float(proj.max() - proj.min()) / 2.0
    best: GeometricGrasp | None = None
    best_cost = np.inf
    for off in np.linspace(-half, half, offsets) if half > 0.005 else [0.0]:
        c = c0 + off * major
        near = v[np.linalg.norm(xy - c, axis=1) < 0.025]
        if len(near) < 3:
            continue
        top = float(near[:, 2].max())
        # The pads' centre at the part's mid-height (a ball's equator), at most FINGER_DEPTH.
        depth = min(FINGER_DEPTH, 0.5 * (top - C.TABLE_Z) + PAD_CENTRE_ABOVE_TCP)
        z = float(np.clip(top - depth, C.TABLE_Z + MIN_TCP_Z,
                          max(C.TABLE_Z + MIN_TCP_Z, top - 0.003)))
        band = _band(v, z)
        rel_all = band[:, :2] - c
        for yaw in np.linspace(0.0, np.pi, yaw_steps, endpoint=False):
            a = np.array([np.cos(yaw), np.sin(yaw)])
            n = np.array([-a[1], a[0]])
            sel = (np.abs(rel_all @ n) < FINGER_HALF_WIDTH) & (np.abs(rel_all @ a) < 0.06)
            under = rel_all[sel]
            if len(under) < 3 or abs(float(np.mean(under @ n))) > 0.004:
                continue  # the fingers would not sit centred across the part
            s = under @ a
            width = float(s.max() - s.min())
            if width > MAX_WIDTH:
                continue
            # A surface that slopes across the pads (a chord of a ball, a box's corner) pushes
            # the object sideways out of the grip: compare the span under each half of a pad.
            side = under @ n
            lo, hi = s[side < 0], s[side >= 0]
            skew = (abs(float(np.ptp(lo)) - float(np.ptp(hi)))
                    if len(lo) >= 2 and len(hi) >= 2 else width)
            cost = width + 0.5 * abs(off) + skew
            if cost < best_cost - 1e-4:
                mid = c + a * 0.5 * (s.max() + s.min())
                best_cost = cost
                best = GeometricGrasp(np.array([mid[0], mid[1], z]), float(yaw), width, "centre")
    return best


def rim_grasp(vertices_world: NDArray, toward_xy: NDArray | None = None) -> GeometricGrasp | None:
    """A top-down grasp on the rim of a wide object (plate, bowl): the fingers straddle the rim
    on the side facing ``toward_xy`` (default: the robot base), closing radially."""
    v = np.asarray(vertices_world, dtype=np.float64)
    lo, hi = v[:, :2].min(axis=0), v[:, :2].max(axis=0)
    c = 0.5 * (lo + hi)
    target = np.zeros(2) if toward_xy is None else np.asarray(toward_xy, dtype=np.float64)
    u = target - c
    u = u / (np.linalg.norm(u) + 1e-12)
    n = np.array([-u[1], u[0]])
    rel = v[:, :2] - c
    strip = v[np.abs(rel @ n) < FINGER_HALF_WIDTH]
    if len(strip) < 3:
        return None
    s = (strip[:, :2] - c) @ u
    edge = float(s.max())
    near = strip[s > edge - 0.03]  # the outer 3 cm: the rim
    top = float(near[:, 2].max())
    z = float(max(MIN_TCP_Z, top - 0.012))  # the pads clear the table (a thin flat object)
    under = near[near[:, 2] >= z - 0.006]
    su = (under[:, :2] - c) @ u
    mid_s = 0.5 * (su.max() + su.min())
    width = float(su.max() - su.min()) + 0.01
    if width > MAX_WIDTH:
        mid_s, width = edge - 0.012, 0.04
    p = c + u * mid_s
    return GeometricGrasp(np.array([p[0], p[1], z]), float(np.arctan2(u[1], u[0])), width, "rim")


def best_topdown(vertices_world: NDArray) -> GeometricGrasp | None:
    """The centre grasp when the object fits the gripper, else the rim grasp."""
    return centre_grasp(vertices_world) or rim_grasp(vertices_world)

"""Waypoints for a new grasp: the initial trajectory split into M points, shaped like the
demonstration.

Construction (``M`` = the demonstration's number of waypoints, ``a_i = i / (M - 1)``):

1. The initial trajectory is the straight path from the start pose to the final grasp (position
   interpolated linearly, orientation by slerp), split evenly: ``B_i = interp(T_start, T_final,
   a_i)``.
2. The demonstrated approach shape relative to the object: each demonstrated waypoint expressed in
   the demonstrated grasp's frame, re-attached to the new grasp, ``C_i = T_final @
   inv(T_demo_grasp) @ W_i``. Since the new grasp is the demonstrated one moved with (or rotated
   about) the object, this carries the shape over relative to the object.
3. The waypoints blend from the start to the shape: ``T_i = interp(B_i, C_i, a_i)``, so the first
   is the start pose, the last is the final grasp, and the approach takes on the demonstrated
   shape as it nears the object.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from teleograsp.core.transforms import interp_pose, inv_T

Array = NDArray[np.float64]


def split_evenly(T_start: NDArray, T_final: NDArray, M: int) -> Array:
    """The straight path start -> final split into ``M`` poses (M, 4, 4), both ends included."""
    if M <= 1:
        return np.asarray(T_final, dtype=np.float64)[None].copy()
    return np.stack([interp_pose(T_start, T_final, i / (M - 1)) for i in range(M)])


def shaped_waypoints(T_start: NDArray, T_final: NDArray, demo_waypoints: NDArray) -> Array:
    """Waypoints (M, 4, 4) from ``T_start`` to ``T_final`` shaped like ``demo_waypoints`` (M, 4,
    4), whose last pose is the demonstrated grasp (see the module docstring)."""
    W = np.asarray(demo_waypoints, dtype=np.float64)
    M = W.shape[0]
    base = split_evenly(T_start, T_final, M)
    if M == 1:
        return base
    T_final_demo = inv_T(W[-1])
    out = np.empty_like(base)
    for i in range(M):
        a = i / (M - 1)
        C_i = np.asarray(T_final) @ T_final_demo @ W[i]
        out[i] = interp_pose(base[i], C_i, a)
    out[-1] = np.asarray(T_final, dtype=np.float64)
    return out


def initial_waypoints(T_start: NDArray, T_grasp: NDArray, pregrasp_distance: float) -> Array:
    """Waypoints (3, 4, 4) of a grasp without a demonstration: start, pre-grasp, grasp."""
    T_grasp = np.asarray(T_grasp, dtype=np.float64)
    pre = T_grasp.copy()
    pre[:3, 3] -= pregrasp_distance * T_grasp[:3, 2]
    return np.stack([np.asarray(T_start, dtype=np.float64), pre, T_grasp])

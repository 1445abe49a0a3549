"""The initial 4-DoF grasp (x, y, z, yaw) of one segmented object, or the reason there is none.

From the mask, its key points and the table plane fitted to the same frame:

* **yaw**: the minimum-area rectangle around the mask, seen from straight above: the mask's 3-D
  points projected onto the table (world x/y). For a camera looking straight down this is the
  paper's image rectangle; it also removes the perspective lean of tall objects seen off-axis.
  The fingers close across its short side (TCP x = closing axis), yaw folded into (-pi/2, pi/2].
* **x/y**: the rectangle's centre across the short side (the fingers close symmetrically) and
  the centre of mass of the object's top surface along the long side.
* **z**: from the depth of the key points and the mask: the object's top (a high percentile of
  the heights above the plane, robust to noise and holes). The xArm TCP is at the fingertips
  and the 4 cm pads lie above it, so the TCP goes low enough to put the pads' centre at the
  object's mid-height (where a ball or a lying can is widest and its surface faces the pads
  squarely), at most ``grasp_depth`` (the pad length) below the top for tall objects, never
  lower than ``min_tcp_height`` above the table.
* **width**: the rectangle's short side plus ``width_margin``.

Rejections (each with its reason string): too few depth points, the object cut by the image
border across the closing direction, wider than the stroke, a grasp that would put the fingers
into the table, a grasp or pre-grasp outside the safety workspace.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from grasping.perception.keypoints import KeyPoints, min_area_rect_axes
from grasping.perception.plane import Plane
from robots.xarm6 import constants as C
from robots.xarm6.safety import DEFAULT_WORKSPACE, Workspace
from teleograsp.core.errors import WorkspaceViolationError
from teleograsp.core.frame import RGBDFrame, pixel_indices
from teleograsp.core.grasp import Grasp
from teleograsp.core.transforms import make_T, topdown_R, transform_points


@dataclass(frozen=True)
class InitialGraspConfig:
    """Settings of the initial grasp (metres).

    Attributes:
        grasp_depth: the deepest the TCP goes below the object's top (tall objects): the
            xArm TCP sits at the bottom of the 4 cm finger pads, so the pads then lie on the
            object over their whole length, and the finger necks stay above its top.
        min_tcp_height: least TCP height above the measured table plane (the closed pads reach
            2.5 mm below the TCP).
        min_grip: the closed pads must overlap at least this much of the object's height.
        pad_below_tcp: how far the closed pads reach below the TCP (xArm gripper: 2.5 mm).
        pad_centre_above_tcp: height of the pads' centre above the TCP (xArm gripper: the
            40 mm pads from 2.5 mm below the TCP, so 17.5 mm).
        width_margin: added to the object's extent across the closing axis.
        max_width: the gripper's stroke; wider objects are rejected.
        pregrasp_distance: pre-grasp offset back along the approach.
        top_percentile: percentile of the heights taken as the object's top.
        top_band: points within max(top_band, 25% of the height) of the top form its top surface.
        keypoint_radius: pixels around a key point whose depths give its depth (median).
        min_points: fewer mask points with depth than this and there is no grasp.
        reject_border: reject objects cut by the image border across the closing direction
            (where the fingers would close: the width is unknown). Objects cut only along
            their long side keep their grasp, flagged ``partly_out_of_view``.
        workspace: the safety workspace grasps and pre-grasps must lie in.
    """

    grasp_depth: float = C.PAD_LENGTH
    min_tcp_height: float = 0.004
    min_grip: float = 0.002
    pad_below_tcp: float = C.PAD_TIP_BEYOND_TCP
    pad_centre_above_tcp: float = C.PAD_CENTRE_BEHIND_TCP
    width_margin: float = 0.02
    max_width: float = C.GRIPPER_STROKE
    pregrasp_distance: float = C.PREGRASP_DISTANCE
    top_percentile: float = 95.0
    top_band: float = 0.006
    keypoint_radius: int = 4
    min_points: int = 20
    reject_border: bool = True
    workspace: Workspace = field(default_factory=lambda: DEFAULT_WORKSPACE)


def fold_yaw(yaw: float) -> float:
    """Fold an angle of a symmetric closing axis into (-pi/2, pi/2]."""
    y = float(np.mod(yaw + np.pi / 2, np.pi) - np.pi / 2)
    return np.pi / 2 if y <= -np.pi / 2 + 1e-12 else y


def fast_median(x: NDArray) -> float:
    """Median of a 1-D array (upper median for even sizes; no NaN handling: give valid data)."""
    n = x.shape[0]
    return float(np.partition(x, n // 2)[n // 2])


def box_slices(box: NDArray, shape: tuple[int, int]) -> tuple[slice, slice]:
    """Row and column slices of an ``x0, y0, x1, y1`` box, clipped to an (H, W) image."""
    x0, y0, x1, y1 = (int(round(v)) for v in np.asarray(box, dtype=np.float64).reshape(4))
    h, w = shape
    return slice(max(0, y0), min(h, max(y1, y0 + 1))), slice(max(0, x0), min(w, max(x1, x0 + 1)))


def mask_points(frame: RGBDFrame, mask: NDArray[np.bool_],
                box: NDArray) -> NDArray[np.float64]:
    """Camera-frame points (N, 3) of the mask's pixels with depth, looked for inside ``box``
    only (the mask must lie within it)."""
    rs, cs = box_slices(box, frame.shape)
    sub = mask[rs, cs] & (frame.depth[rs, cs] > 0)
    v, u = pixel_indices(sub)
    return frame.deproject(u + cs.start, v + rs.start, frame.depth[rs, cs][v, u])


def keypoint_depths(frame: RGBDFrame, mask: NDArray[np.bool_], uv: NDArray,
                    radius: int, fallback: float) -> NDArray[np.float64]:
    """Depth (m) of each key point (K, 2): median of the valid mask depths within ``radius``
    pixels, else ``fallback`` (the mask's median depth)."""
    h, w = mask.shape
    uv = np.asarray(uv, np.float64).reshape(-1, 2)
    # Every window at once, (K, 2r + 1, 2r + 1): the pixels outside the image or the mask, or
    # without depth, sort last (+inf), so each window's median of its n valid depths is its
    # (n // 2)-th smallest, the value fast_median picks.
    off = np.arange(-radius, radius + 1)
    rows = np.rint(uv[:, 1:2]).astype(np.intp) + off  # round(): half to even, as np.rint
    cols = np.rint(uv[:, 0:1]).astype(np.intp) + off
    in_r, in_c = (rows >= 0) & (rows < h), (cols >= 0) & (cols < w)
    r_i = np.minimum(np.maximum(rows, 0), h - 1)[:, :, None]  # np.clip, cheaper on ints
    c_i = np.minimum(np.maximum(cols, 0), w - 1)[:, None, :]
    d = frame.depth[r_i, c_i]
    ok = mask[r_i, c_i] & (d > 0) & in_r[:, :, None] & in_c[:, None, :]
    vals = np.sort(np.where(ok, d, np.inf).reshape(len(uv), -1), axis=1)
    n = np.count_nonzero(ok.reshape(len(uv), -1), axis=1)
    out = np.full(len(uv), fallback)
    has = n > 0
    out[has] = vals[has, n[has] // 2]
    return out


def plane_to_world(plane: Plane, T_world_camera: NDArray) -> tuple[NDArray, float]:
    """The plane in the world frame: (normal (3,), offset) with height = n . p + offset."""
    R, t = T_world_camera[:3, :3], T_world_camera[:3, 3]
    n_w = R @ plane.normal
    return n_w, float(plane.offset - n_w @ t)


def initial_grasp(frame: RGBDFrame, mask: NDArray[np.bool_], box: NDArray, kp: KeyPoints,
                  plane: Plane, object_id: int, mask_score: float,
                  config: InitialGraspConfig | None = None,
                  points_camera: NDArray[np.float64] | None = None,
                  ) -> tuple[Grasp | None, str | None, dict]:
    """Propose the initial grasp of one object.

    Args:
        frame: the RGB-D frame.
        mask: (H, W) bool mask of the object.
        box: (4,) its ``x0, y0, x1, y1`` box.
        kp: its key points.
        plane: the table plane fitted to this frame (camera frame).
        object_id: the detection's index.
        mask_score: the mask's confidence.
        config: settings.
        points_camera: (N, 3) the mask's points with depth, if already computed
            (:func:`mask_points`).

    Returns:
        ``(grasp, None, info)`` or ``(None, reason, info)``; ``info`` holds the measurements
        (object height, key points in the world, ...), JSON-serialisable.
    """
    cfg = config or InitialGraspConfig()
    info: dict = {}
    h, w = mask.shape
    x0, y0, x1, y1 = np.asarray(box, dtype=np.float64).reshape(4)
    p_cam = mask_points(frame, mask, box) if points_camera is None else points_camera
    n = int(p_cam.shape[0])
    if n < cfg.min_points:
        return None, f"only {n} mask pixels have depth (need {cfg.min_points})", info
    if x0 <= 0 or y0 <= 0 or x1 >= w or y1 >= h:
        info["partly_out_of_view"] = True
        # Cut across the closing direction: the width (and the centre) are unknown.
        u, v = kp.uv[2:4, 0], kp.uv[2:4, 1]
        on_border = (u <= 1) | (v <= 1) | (u >= w - 2) | (v >= h - 2)
        if cfg.reject_border and on_border.any():
            return None, ("object is cut by the image border across the closing direction "
                          "(only partly in view)"), info
    T = frame.T_world_camera
    p_world = transform_points(T, p_cam)
    heights = plane.height(p_cam)
    k_top = min(n - 1, int(round(cfg.top_percentile / 100.0 * (n - 1))))
    top = float(np.partition(heights, k_top)[k_top])
    info["object_height"] = top
    top_sel = heights >= top - max(cfg.top_band, 0.25 * top)
    # Key points in the world (their depth: median of the mask's depths around each).
    kd = keypoint_depths(frame, mask, kp.uv, cfg.keypoint_radius, np.nan)
    missing = np.isnan(kd)
    if missing.any():  # the mask's median depth, only when some key point has none around it
        kd[missing] = fast_median(p_cam[:, 2])
    kp_world = transform_points(T, frame.deproject(kp.uv[:, 0], kp.uv[:, 1], kd))
    info["keypoints_world"] = np.round(kp_world, 5).tolist()
    # The rectangle on the table: all mask points seen from straight above.
    xy = p_world[:, :2]
    step = max(1, xy.shape[0] // 1500)
    rect_c, rect_size, short = min_area_rect_axes(xy[::step])
    long_ = np.array([-short[1], short[0]])
    com_top = np.compress(top_sel, p_world, axis=0)[:, :2].mean(axis=0)  # = [top_sel, :2]
    centre = rect_c + ((com_top - rect_c) @ long_) * long_
    yaw = fold_yaw(float(np.arctan2(short[1], short[0])))
    width = float(rect_size[1]) + cfg.width_margin
    info.update(yaw=yaw, extent=[float(rect_size[0]), float(rect_size[1])],
                rect_centre=[float(rect_c[0]), float(rect_c[1])],
                short_axis=[float(short[0]), float(short[1])],
                grasp_centre=[float(centre[0]), float(centre[1])])
    # Heights in the world: table plane under the grasp, and the object's top above it.
    n_w, off_w = plane_to_world(plane, T)
    if abs(n_w[2]) < 0.5:
        return None, "table plane is not horizontal in the world frame (check T_world_camera)", info
    table_z = -(off_w + n_w[0] * centre[0] + n_w[1] * centre[1]) / n_w[2]
    top_z = table_z + top
    # Pads' centre at mid-height (z + pad_centre = table + top / 2), at most grasp_depth deep.
    depth = min(cfg.grasp_depth, 0.5 * top + cfg.pad_centre_above_tcp)
    z = max(top_z - depth, table_z + cfg.min_tcp_height)
    info.update(table_z=float(table_z), top_z=float(top_z), paper_depth=float(top_z - z))
    if width - cfg.width_margin > cfg.max_width:
        return None, (f"object is {1000 * (width - cfg.width_margin):.0f} mm across its short "
                      f"side, wider than the {1000 * cfg.max_width:.0f} mm stroke"), info
    width = min(width, cfg.max_width)
    if top_z - max(table_z, z - cfg.pad_below_tcp) < cfg.min_grip:
        return None, (f"object top only {1000 * top:.1f} mm above the table: the fingers would "
                      f"collide with the table"), info
    T_world_tcp = make_T(topdown_R(yaw), [centre[0], centre[1], z])
    score = float(mask_score * np.sum(kp.conf * (kd > 0)))
    grasp = Grasp(T_world_tcp, width, min(1.0, score), object_id, "initial",
                  {"object_height": top, "extent": info["extent"]})
    try:
        cfg.workspace.check(T_world_tcp, "grasp")
        cfg.workspace.check(grasp.pregrasp(cfg.pregrasp_distance), "pre-grasp")
    except WorkspaceViolationError as e:
        return None, f"outside the workspace: {e}", info
    return grasp, None, info

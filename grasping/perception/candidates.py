"""Label-free grasp candidates around the paper's initial grasp, on the observed cloud.

Around the object's minimum-area rectangle (the paper's initial grasp's measurements) the search
tries top-down grasps over yaw (the paper's, +-20 deg, across the long side), position along the
object (its centre, +-40% of its half-length: a tool's handle or blade when the whole outline
is wider than the stroke) and depth (the paper's and 12 mm shallower), and edge pinches: the
closing axis tilted 45 or 60 deg in the vertical plane across one of the rectangle's four
edges, one pad on the top face and one on the side face (a box lying flat whose top is wider
than the stroke while its height fits). Every candidate's width and position across the closing
axis are set from the solid found between its pads; the paper's own grasp is checked as it is.
All are checked and scored by :func:`grasping.perception.quality.evaluate` (collision with the
observed points and the table with the gripper's real geometry, points between the pads,
antipodality from the normals, grip, balance) and the best are returned, best first.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from grasping.errors import WorkspaceViolationError
from grasping.grasp import Grasp
from grasping.perception.quality import Array, CloudModel, Evaluation, QualityConfig, evaluate
from grasping.transforms import rot_y, topdown_R
from robots.safety import DEFAULT_WORKSPACE, Workspace
from robots.xarm6 import constants as C


@dataclass(frozen=True)
class CandidateConfig:
    """What the search tries around the paper's initial grasp.

    Attributes:
        yaw_offsets_deg: top-down yaws relative to the rectangle's short side (90 = across the
            long side).
        along_fractions: positions along the object (fractions of its half-length, across
            the closing axis).
        depth_offsets: TCP depths relative to the paper's depth (m; negative = shallower).
        pinch_tilts_deg: tilts of the edge pinch (closing axis tilted from horizontal, the
            pads on the top face and the side face of an edge); empty = none.
        pinch_depth: how far the TCP goes past the edge along the approach (m).
        pinch_along: positions along each edge (fractions of its half-length).
        pinch_below: the edge pinches are tried only when no top-down candidate reaches this
            quality (they hold by friction at 45-60 deg: a last resort).
        keep: at most this many candidates are returned, best first.
        max_checks: collisions are checked for this many searched candidates, those of
            highest quality before the check.
    """

    yaw_offsets_deg: tuple[float, ...] = (0.0, -20.0, 20.0, 90.0)
    along_fractions: tuple[float, ...] = (0.0, -0.4, 0.4)
    depth_offsets: tuple[float, ...] = (0.0, -0.012)
    pinch_tilts_deg: tuple[float, ...] = (45.0, 60.0)
    pinch_depth: float = 0.018
    pinch_along: tuple[float, ...] = (0.0, -0.4, 0.4)
    pinch_below: float = 0.3
    keep: int = 5
    max_checks: int = 8


def candidate_poses(centre: Array, short_axis: Array, size: Array, top_height: float,
                    table_z: float, paper_depth: float, cfg: CandidateConfig,
                    topdown: bool = True, pinch: bool = True) -> tuple[Array, list[str]]:
    """Candidate TCP poses (K, 4, 4) around an object and their kinds ("topdown", "pinch").

    Args:
        centre: (2,) the rectangle's centre (world x, y).
        short_axis: (2,) unit vector of the rectangle's short side.
        size: (2,) the rectangle's long and short extents (m).
        top_height: the object's top above the table (m).
        table_z: the table's world z under the centre.
        paper_depth: the paper's TCP depth below the top (m).
        cfg: what to try.
        topdown: include the top-down candidates.
        pinch: include the edge pinches.
    """
    s = np.asarray(short_axis, float) / max(1e-12, float(np.linalg.norm(short_axis)))
    long_ = np.array([-s[1], s[0]])
    yaw0 = float(np.arctan2(s[1], s[0]))
    c = np.asarray(centre, float)
    top_z = table_z + top_height
    # Top-down: yaw x position along the object x depth (all combinations, vectorised).
    yaws = yaw0 + np.deg2rad(np.asarray(cfg.yaw_offsets_deg, float))
    x = np.stack([np.cos(yaws), np.sin(yaws)], axis=1)  # closing axes (Y, 2)
    along = np.stack([-x[:, 1], x[:, 0]], axis=1)
    half_along = 0.5 * (np.abs(along @ long_) * size[0] + np.abs(along @ s) * size[1])
    fr = np.asarray(cfg.along_fractions, float)
    keep_f = (fr[None, :] == 0.0) | (half_along[:, None] >= 0.025)  # (Y, F)
    depth = np.maximum(0.008, paper_depth + np.asarray(cfg.depth_offsets, float))
    z = np.maximum(top_z - depth, table_z + 0.004)  # (D,)
    yi, fi, di = np.nonzero(np.broadcast_to(keep_f[:, :, None],
                                            (yaws.size, fr.size, depth.size)))
    xy = c + (fr[fi] * np.maximum(0.0, half_along[yi] - 0.012))[:, None] * along[yi]
    n_td = yi.size
    T_td = np.zeros((n_td, 4, 4))
    T_td[:, 3, 3] = 1.0
    T_td[:, 0, 0], T_td[:, 1, 0] = x[yi, 0], x[yi, 1]  # x = closing axis
    T_td[:, 0, 1], T_td[:, 1, 1] = x[yi, 1], -x[yi, 0]  # y = z cross x, z = down
    T_td[:, 2, 2] = -1.0
    T_td[:, :2, 3] = xy
    T_td[:, 2, 3] = z[di]
    poses, kinds = ([T_td], ["topdown"] * n_td) if topdown else ([np.zeros((0, 4, 4))], [])
    if pinch and top_height >= 0.02 and cfg.pinch_tilts_deg:
        sides = ((s, 0.5 * size[1], 0.5 * size[0]), (-s, 0.5 * size[1], 0.5 * size[0]),
                 (long_, 0.5 * size[0], 0.5 * size[1]), (-long_, 0.5 * size[0], 0.5 * size[1]))
        out = []
        for tilt in cfg.pinch_tilts_deg:
            Ry = rot_y(-np.deg2rad(tilt))
            for e, half_e, half_edge in sides:
                # Top-down with x = e (outward), turned about the TCP y: approach toward -e
                # and down, closing axis from the top face to the side face.
                R = topdown_R(float(np.arctan2(e[1], e[0]))) @ Ry
                edge_dir = np.array([-e[1], e[0]])
                for f in cfg.pinch_along:
                    if f != 0.0 and half_edge < 0.03:
                        continue
                    corner = np.r_[c + half_e * e + f * (half_edge - 0.015) * edge_dir, top_z]
                    T = np.eye(4)
                    T[:3, :3] = R
                    T[:3, 3] = corner + cfg.pinch_depth * R[:, 2]
                    out.append(T)
        if out:
            poses.append(np.asarray(out))
            kinds += ["pinch"] * len(out)
    return np.concatenate(poses), kinds


def _refine(points_world: Array, T: Array, width: float,
            cfg: QualityConfig) -> tuple[Array, float]:
    """Centre a checked candidate between the object's own points in its pads' band and
    narrow its opening to their extent + ``width_margin`` (never wider than checked)."""
    R, t = T[:3, :3], T[:3, 3]
    p = (points_world - t) @ R
    sel = (np.abs(p[:, 1]) <= 0.0145) & (p[:, 2] > -0.05) & (p[:, 2] < 0.003) & (
        np.abs(p[:, 0]) < 0.5 * width)
    if np.count_nonzero(sel) < 5:
        return T, width
    lo, hi = np.percentile(p[sel, 0], [1.0, 99.0])
    w = float(min(width, hi - lo + cfg.width_margin))
    shift = 0.5 * (lo + hi)
    # Keep the pads where they were checked: the narrower opening must lie inside it.
    if abs(shift) + 0.5 * w > 0.5 * width:
        return T, width
    T2 = T.copy()
    T2[:3, 3] = t + shift * R[:, 0]
    return T2, w


def search_grasps(model: CloudModel, info: dict, paper: Grasp | None, object_id: int,
                  points_world: Array | None = None,
                  cfg: CandidateConfig | None = None, quality: QualityConfig | None = None,
                  workspace: Workspace = DEFAULT_WORKSPACE,
                  pregrasp_distance: float = C.PREGRASP_DISTANCE,
                  ) -> tuple[list[Grasp], str | None]:
    """Ranked grasp candidates of one object, best first (quality > 0 only).

    Args:
        model: the observed solid of the frame, centred on this object
            (:meth:`CloudModel.with_centre`).
        info: the initial grasp's measurements (``rect_centre``, ``short_axis``, ``extent``,
            ``object_height``, ``table_z``, ``paper_depth``), see
            :func:`grasping.perception.initial_grasp.initial_grasp`.
        paper: the paper's initial grasp, or None; checked as it is (its pose and width).
        object_id: the detection's index.
        points_world: (N, 3) the object's points: a searched candidate's opening and centre
            are refined on them (the height field's 4 mm cells only bound them), never wider
            than what was checked.
        cfg: what to try.
        quality: the check's settings.
        workspace: grasps and pre-grasps must lie in it.
        pregrasp_distance: pre-grasp offset.

    Returns:
        ``(grasps, None)`` or ``([], reason)``.
    """
    cfg = cfg or CandidateConfig()
    need = ("rect_centre", "short_axis", "extent", "object_height", "table_z", "paper_depth")
    if not all(k in info for k in need):
        return [], "no measurements to search candidates around"
    args = (np.asarray(info["rect_centre"]), np.asarray(info["short_axis"]),
            np.asarray(info["extent"]), float(info["object_height"]), float(info["table_z"]),
            float(info["paper_depth"]), cfg)
    poses, kinds = candidate_poses(*args, pinch=False)
    widths = np.full(len(kinds), np.nan)
    if paper is not None:
        poses = np.concatenate([poses, paper.T_world_tcp[None]])
        widths = np.r_[widths, paper.width]
        kinds = [*kinds, "paper"]
    ev = evaluate(model, poses, widths, quality, recentre=True, max_checks=cfg.max_checks)
    if cfg.pinch_tilts_deg and float(ev.quality.max(initial=0.0)) < cfg.pinch_below:
        # No good top-down grasp: try the edge pinches too.
        p2, k2 = candidate_poses(*args, topdown=False)
        if k2:
            ev2 = evaluate(model, p2, None, quality, recentre=True, max_checks=cfg.max_checks)
            ev = Evaluation(*(np.concatenate([x, y]) if isinstance(x, np.ndarray) else x + y
                              for x, y in zip(ev.__dict__.values(), ev2.__dict__.values())))
            kinds = [*kinds, *k2]
    Ts, ws, qs = ev.T_world_tcp, ev.width, ev.quality
    reasons = ev.reason
    order = np.argsort(-np.asarray(qs), kind="stable")
    out: list[Grasp] = []
    outside: list[str] = []
    for i in order:
        if qs[i] <= 0.0 or len(out) >= cfg.keep:
            continue
        T_i, w_i = Ts[i], float(ws[i])
        if kinds[i] != "paper" and points_world is not None:
            T_i, w_i = _refine(points_world, T_i, w_i, quality or QualityConfig())
        g = Grasp(T_i, w_i, float(qs[i]), object_id, "initial",
                  {"candidate": kinds[i], "antipodal": round(float(ev.antipodal[i]), 4),
                   "grip": round(float(ev.grip[i]), 4),
                   "balance": round(float(ev.balance[i]), 4),
                   "object_height": info.get("object_height"), "extent": info.get("extent")})
        try:
            workspace.check(g.T_world_tcp, "grasp")
            workspace.check(g.pregrasp(pregrasp_distance), "pre-grasp")
        except WorkspaceViolationError as e:
            outside.append(str(e))
            continue
        out.append(g)
    if out:
        return out, None
    counts: dict[str, int] = {}
    for r in reasons:
        if r:
            counts[r] = counts.get(r, 0) + 1
    if outside:
        counts[f"outside the workspace: {outside[0]}"] = len(outside)
    why = ", ".join(f"{k} ({v})" for k, v in sorted(counts.items(), key=lambda kv: -kv[1]))
    return [], f"no candidate passed the check of {len(reasons)}: {why}"

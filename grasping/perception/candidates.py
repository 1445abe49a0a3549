"""Label-free grasp candidates around the paper's initial grasp, on the observed cloud.

Around the object's minimum-area rectangle (the paper's initial grasp's measurements) the search
tries top-down grasps over yaw (the paper's, +-20 deg, across the long side), position along the
object (its centre, +-40% of its half-length: a tool's handle or blade when the whole outline
is wider than the stroke) and depth (the paper's and 12 mm shallower). For an object none of
whose top-down candidates reaches ``pinch_below``, it then tries

- edge pinches: the closing axis tilted 45 or 60 deg in the vertical plane across one of the
  rectangle's four edges, one pad on the top face and one on the side face (a box lying flat
  whose top is wider than the stroke while its height fits), at two depths past the edge;
- rim grasps: top-down, the closing axis radial at points of the observed outline around the
  centre, one pad outside the wall and one inside the cavity (a plate, bowl or tray);

and, when none of those passes either, chord grasps: top-down along chords of the outline off
its centre (a donut wider than the stroke across is narrower along a chord of its ring). Tilted
grasps whose approach points back toward the arm's base rank lower (:func:`reach_factor`).
Every candidate's width and position across the closing axis are set from the solid found
between its pads; the paper's own grasp is checked as it is, always. All are checked and scored
by :func:`grasping.perception.quality.evaluate` (collision with the observed points and the
table with the gripper's real geometry, points between the pads, antipodality from the normals,
grip, balance) and the best are returned, best first. A thin object's (a screw, a hex key)
paper grasp comes first when it passes; when nothing passes, the paper's grasp (where its rule
gave one) is kept at a tenth of its score, to be tried last (in :mod:`.detect`).
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from grasping.perception.quality import Array, CloudModel, Evaluation, QualityConfig, evaluate
from robots.xarm6 import constants as C
from robots.xarm6.gripper import gripper_geometry
from robots.xarm6.safety import DEFAULT_WORKSPACE, Workspace
from teleograsp.core.errors import WorkspaceViolationError
from teleograsp.core.grasp import Grasp
from teleograsp.core.transforms import rot_y, topdown_R

# m beyond the planner's table clearance that a tilted grasp keeps above the fitted table
# plane (the plane fit's error: the planner measures from the table it was given).
TABLE_NOISE = 0.0015


@dataclass(frozen=True)
class CandidateConfig:
    """What the search tries around the paper's initial grasp.

    Attributes:
        yaw_offsets_deg: top-down yaws relative to the rectangle's short side (90 = across the
            long side).
        along_fractions: positions along the object (fractions of its half-length, across
            the closing axis).
        depth_offsets: TCP depths relative to the paper's depth (m; negative = shallower), at
            the object's centre (elsewhere along it, the first).
        pinch_tilts_deg: tilts of the edge pinch (closing axis tilted from horizontal, the
            pads on the top face and the side face of an edge); empty = none.
        pinch_depths: how far the TCP goes past the edge along the approach (m; the shallower
            keeps the lower pad off the table beside a box 4 cm high).
        pinch_along: positions along each edge (fractions of its half-length).
        pinch_below: the edge pinches and rim grasps are tried only when no top-down
            candidate reaches this quality (a last resort); the chord grasps only when
            none of those passes.
        rim_directions: rim grasps are tried at this many directions around the object's
            centre, where its observed outline lies (0 = none).
        rim_tilts_deg: tilts of the rim grasps' closing axis (radial: 0 = top-down, the
            pads straddling a plate's or bowl's wall, the inner pad in the cavity; tilted
            = down and outward, the pads across a ring's tube or a rim's lip).
        rim_depths: top-down rim grasps' TCP depths below the object's top (m).
        rim_inset: the top-down rim grasp's TCP starts this far inside the outline (the
            solid between the pads then recentres it).
        chord_yaws: chord grasps are tried at this many yaws over a half turn (0 = none):
            top-down, the closing axis along a chord of the outline off its centre (a ring
            or a round object wider than the stroke across, narrower along the chord).
        chord_fractions: the chords' distances from the centre (fractions of the outline's
            distance across the closing axis, on both sides).
        chord_depths: the chord grasps' TCP depths below the object's top (m; 18 mm puts the
            pads across a 3 cm donut's tube below its crown: 10 mm held 0 of 11 on the tuning
            seeds, where the pads slid off the rounded top, 18 mm 26 of 26).
        back_penalty: a tilted grasp's quality falls by this much times how much its
            approach points back toward the arm's base (see :func:`reach_factor`).
        unchecked_paper: when no candidate of an object passes the check, the paper's own
            grasp (if its rule gave one) is kept, scored this times its key-point score, so it
            is tried after every checked grasp (0 = report "no grasp" instead).
        thin_below: an object whose height and rectangle's short side are both at most
            this (m) is thin: its paper grasp, when it passes the check, comes first.
        keep: at most this many candidates are returned, best first.
        max_raise: a tilted candidate whose opened gripper would come nearer the table than
            the planner allows is raised by what it lacks, up to this (m), and checked again.
        max_checks: collisions are checked for this many searched candidates per object,
            those of highest quality before the check (twice as many more when none passes;
            twice these for the edge pinches and rim grasps, which are many more).
    """

    yaw_offsets_deg: tuple[float, ...] = (0.0, -20.0, 20.0, 90.0)
    along_fractions: tuple[float, ...] = (0.0, -0.4, 0.4)
    depth_offsets: tuple[float, ...] = (0.0, -0.012)
    pinch_tilts_deg: tuple[float, ...] = (45.0, 60.0)
    pinch_depths: tuple[float, ...] = (0.018, 0.012)
    pinch_along: tuple[float, ...] = (0.0, -0.4, 0.4)
    pinch_below: float = 0.3
    rim_directions: int = 8
    rim_tilts_deg: tuple[float, ...] = (0.0,)
    rim_depths: tuple[float, ...] = (0.012, 0.022, 0.035)
    rim_inset: float = 0.012
    chord_yaws: int = 8
    chord_fractions: tuple[float, ...] = (0.6, 0.7, 0.8)
    chord_depths: tuple[float, ...] = (0.018,)
    back_penalty: float = 0.6
    unchecked_paper: float = 0.1
    thin_below: float = 0.03
    keep: int = 4
    max_raise: float = 0.012
    max_checks: int = 4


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
    poses: list[Array] = [np.zeros((0, 4, 4))]
    kinds: list[str] = []
    if topdown:
        T_td = _topdown_poses(c, s, long_, yaw0, size, top_z, table_z, paper_depth, cfg)
        poses, kinds = [T_td], ["topdown"] * T_td.shape[0]
    if pinch and top_height >= 0.02 and cfg.pinch_tilts_deg:
        sides = ((s, 0.5 * size[1], 0.5 * size[0]), (-s, 0.5 * size[1], 0.5 * size[0]),
                 (long_, 0.5 * size[0], 0.5 * size[1]), (-long_, 0.5 * size[0], 0.5 * size[1]))
        along_f = np.asarray(cfg.pinch_along, float)
        depths = np.asarray(cfg.pinch_depths, float)
        Rs, xys = [], []
        for tilt in cfg.pinch_tilts_deg:
            Ry = rot_y(-np.deg2rad(tilt))
            for e, half_e, half_edge in sides:
                # Top-down with x = e (outward), turned about the TCP y: approach toward -e
                # and down, closing axis from the top face to the side face.
                R = topdown_R(float(np.arctan2(e[1], e[0]))) @ Ry
                edge_dir = np.array([-e[1], e[0]])
                base = c + half_e * e
                f = along_f if half_edge >= 0.03 else along_f[along_f == 0.0]
                # The corners along the edge (the same products as one at a time), each at
                # every depth.
                xy = base + (f * (half_edge - 0.015))[:, None] * edge_dir
                Rs.append(np.broadcast_to(R, (f.size * depths.size, 3, 3)))
                xys.append(np.repeat(xy, depths.size, axis=0))
        if Rs:
            # TCP = the corner (xy, top) + depth along the approach, all poses at once.
            R_all = np.concatenate(Rs)
            T = np.zeros((R_all.shape[0], 4, 4))
            T[:, :3, :3] = R_all
            T[:, :2, 3] = np.concatenate(xys)
            T[:, 2, 3] = top_z
            T[:, :3, 3] += np.tile(depths, R_all.shape[0] // depths.size)[:, None] * R_all[:, :, 2]
            T[:, 3, 3] = 1.0
            poses.append(T)
            kinds += ["pinch"] * R_all.shape[0]
    return np.concatenate(poses), kinds


def _topdown_poses(c: Array, s: Array, long_: Array, yaw0: float, size: Array, top_z: float,
                   table_z: float, paper_depth: float, cfg: CandidateConfig) -> Array:
    """:func:`candidate_poses`'s top-down candidates (K, 4, 4): yaw x position along the object
    x depth (all combinations, vectorised), around the centre ``c`` (2,), short axis ``s``."""
    offsets, fr, centre_only, keep_d = _topdown_grid(cfg.yaw_offsets_deg, cfg.along_fractions,
                                                     len(cfg.depth_offsets))
    yaws = yaw0 + offsets
    x = np.empty((yaws.size, 2))  # closing axes (Y, 2)
    x[:, 0], x[:, 1] = np.cos(yaws), np.sin(yaws)
    along = np.empty_like(x)
    along[:, 0], along[:, 1] = -x[:, 1], x[:, 0]
    half_along = 0.5 * (np.abs(along @ long_) * size[0] + np.abs(along @ s) * size[1])
    # Yaws across which the whole rectangle is wider than the stroke are kept only when every
    # yaw is (then a part of the object may fit: a tool's handle).
    across = np.abs(x @ long_) * size[0] + np.abs(x @ s) * size[1]
    fits = across <= C.GRIPPER_STROKE
    yaw_ok = fits if fits.any() else np.ones_like(fits)
    keep_f = (centre_only[None, :] | (half_along[:, None] >= 0.025)) & yaw_ok[:, None]
    depth = np.maximum(0.008, paper_depth + np.asarray(cfg.depth_offsets, float))
    z = np.maximum(top_z - depth, table_z + 0.004)  # (D,)
    # Every depth at the centre, the paper's depth elsewhere along the object.
    yi, fi, di = np.nonzero(keep_f[:, :, None] & keep_d)
    xy = c + (fr[fi] * np.maximum(0.0, half_along[yi] - 0.012))[:, None] * along[yi]
    n_td = yi.size
    xs = x[yi]
    T_td = np.zeros((n_td, 4, 4))
    T_td[:, 3, 3] = 1.0
    T_td[:, 0, 0], T_td[:, 1, 0] = xs[:, 0], xs[:, 1]  # x = closing axis
    T_td[:, 0, 1], T_td[:, 1, 1] = xs[:, 1], -xs[:, 0]  # y = z cross x, z = down
    T_td[:, 2, 2] = -1.0
    T_td[:, :2, 3] = xy
    T_td[:, 2, 3] = z[di]
    return T_td


@lru_cache(maxsize=16)
def _topdown_grid(yaw_offsets_deg: tuple[float, ...], along_fractions: tuple[float, ...],
                  n_depths: int) -> tuple[Array, Array, NDArray[np.bool_], NDArray[np.bool_]]:
    """The top-down grid's constants, once per configuration (read-only): the yaw offsets
    (rad), the fractions along the object, which fractions are the centre, and (1, F, D)
    which (fraction, depth) pairs are tried (every depth at the centre, the first elsewhere)."""
    offsets = np.deg2rad(np.asarray(yaw_offsets_deg, float))
    fr = np.asarray(along_fractions, float)
    centre_only = fr == 0.0
    keep_d = centre_only[None, :, None] | (np.arange(n_depths)[None, None, :] == 0)
    for a in (offsets, fr, centre_only, keep_d):
        a.setflags(write=False)
    return offsets, fr, centre_only, keep_d


def rim_poses(centre: Array, points_world: Array, top_height: float, table_z: float,
              yaw0: float, cfg: CandidateConfig) -> Array:
    """Rim grasps (K, 4, 4) around an object's observed outline.

    For each of ``cfg.rim_directions`` directions d from the centre, the outline's distance
    r along d is the farthest observed point within 1 cm of the ray. The closing axis is
    radial (x = d turned down by the tilt about the tangent): top-down (tilt 0) the TCP
    lies ``rim_inset`` inside the outline at each of ``rim_depths`` below the top, so one
    pad passes outside the wall and the other inside the cavity (a plate, bowl or tray);
    tilted, the TCP lies past the middle of the outermost part's cross-section (half the
    height inside the outline, half the height up, 1 cm on along the approach), the
    pads across a ring's tube or a rim's lip. Whether the fingers fit (in a donut's hole, a
    bowl's cavity) is the check's to say.

    Args:
        centre: (2,) the object's centre (world x, y).
        points_world: (N, 3) its observed points (world).
        top_height: its top above the table (m).
        table_z: the table's world z under it.
        yaw0: the first direction (rad about world z).
        cfg: what to try.
    """
    n = int(cfg.rim_directions)
    if n <= 0 or points_world.shape[0] < 5:
        return np.zeros((0, 4, 4))
    c = np.asarray(centre, float)
    q = np.asarray(points_world, float)[:, :2] - c
    ang = yaw0 + 2.0 * np.pi * np.arange(n) / n
    d = np.stack([np.cos(ang), np.sin(ang)], axis=1)  # (n, 2)
    along = q @ d.T  # (N, n)
    perp = q @ np.stack([-d[:, 1], d[:, 0]], axis=1).T
    r = np.where((np.abs(perp) < 0.01) & (along > 0.0), along, -np.inf).max(axis=0)
    top_z = table_z + top_height
    half = min(0.5 * top_height, 0.02)
    out = []
    ks = np.flatnonzero(np.isfinite(r) & (r > 0.02))
    for tilt in cfg.rim_tilts_deg:
        R = _topdown_Rs(ang[ks])
        if tilt != 0.0:
            R = R @ rot_y(-np.deg2rad(tilt))
        for depth in (cfg.rim_depths if tilt == 0.0 else (None,)):
            T = np.zeros((ks.size, 4, 4))
            T[:, :3, :3] = R
            T[:, 3, 3] = 1.0
            if depth is not None:
                T[:, :2, 3] = c + (r[ks] - cfg.rim_inset)[:, None] * d[ks]
                T[:, 2, 3] = max(top_z - depth, table_z + 0.005)
            else:
                T[:, :2, 3] = c + (r[ks] - half)[:, None] * d[ks]
                T[:, 2, 3] = table_z + half
                T[:, :3, 3] += 0.01 * R[:, :, 2]
            out.append(T)
    return np.concatenate(out) if out else np.zeros((0, 4, 4))


def chord_poses(centre: Array, points_world: Array, top_height: float, table_z: float,
                yaw0: float, cfg: CandidateConfig) -> Array:
    """Chord grasps (K, 4, 4): top-down, the closing axis at each of ``cfg.chord_yaws`` yaws
    over a half turn from ``yaw0``, the TCP off the centre across the closing axis by each
    of ``chord_fractions`` (both sides) of the observed outline's distance that way, at each
    of ``chord_depths`` below the top (a donut wider than the stroke is narrower along a
    chord through its ring; the check says where the pads' contacts hold).

    Args:
        centre: (2,) the object's centre (world x, y).
        points_world: (N, 3) its observed points (world).
        top_height: its top above the table (m).
        table_z: the table's world z under it.
        yaw0: the first yaw (rad about world z).
        cfg: what to try.
    """
    n = int(cfg.chord_yaws)
    if n <= 0 or points_world.shape[0] < 5 or not cfg.chord_fractions:
        return np.zeros((0, 4, 4))
    c = np.asarray(centre, float)
    q = np.asarray(points_world, float)[:, :2] - c
    yaws = yaw0 + np.pi * np.arange(n) / n
    fr = np.asarray(cfg.chord_fractions, float)
    fr = np.r_[fr, -fr]
    depth = np.asarray(cfg.chord_depths, float)
    a = np.stack([-np.sin(yaws), np.cos(yaws)], axis=1)  # across the closing axes (n, 2)
    proj = q @ a.T  # (N, n)
    r = np.where(fr[None, :] > 0, proj.max(axis=0)[:, None], -proj.min(axis=0)[:, None])
    yi, fi, di = (g.ravel() for g in np.meshgrid(np.arange(n), np.arange(fr.size),
                                                  np.arange(depth.size), indexing="ij"))
    T = np.zeros((yi.size, 4, 4))
    T[:, :3, :3] = _topdown_Rs(yaws[yi])
    T[:, :2, 3] = c + (fr[fi] * r[yi, fi])[:, None] * a[yi]
    T[:, 2, 3] = np.maximum(table_z + top_height - depth[di], table_z + 0.005)
    T[:, 3, 3] = 1.0
    return T


def _topdown_Rs(yaws: Array) -> Array:
    """(K, 3, 3) top-down orientations (:func:`topdown_R`) for yaws (K,), vectorised."""
    c, s = np.cos(yaws), np.sin(yaws)
    R = np.zeros((yaws.size, 3, 3))
    R[:, 0, 0], R[:, 1, 0] = c, s
    R[:, 0, 1], R[:, 1, 1] = s, -c
    R[:, 2, 2] = -1.0
    return R


def reach_factor(T_world_tcp: Array, penalty: float) -> Array:
    """(C,) 1 - ``penalty`` x how much each tilted approach points back toward the arm's base
    (the world origin): the arm reaches past an object and turns its wrist back only at
    the edge of its reach, so such grasps rank after those from the near side or across.

    Args:
        T_world_tcp: (C, 4, 4) the grasps (z = approach).
        penalty: the factor's fall for an approach that points straight at the base.
    """
    T = np.asarray(T_world_tcp, np.float64).reshape(-1, 4, 4)
    t = T[:, :2, 3]
    radial = t / np.maximum(np.linalg.norm(t, axis=1, keepdims=True), 1e-9)
    toward = -np.einsum("ci,ci->c", T[:, :2, 2], radial)
    return 1.0 - penalty * np.clip(toward, 0.0, 1.0)


@dataclass(frozen=True)
class SortedCloud:
    """A frame's observed points sorted by world x, for :func:`_refine`: each candidate then
    reads only the slice of points that can lie in its pads' band (the same points pass).

    Attributes:
        points: (N, 3) the points (world), sorted by x.
        x: (N,) their x, increasing (contiguous, for ``np.searchsorted``).
    """

    points: Array
    x: Array

    @staticmethod
    def of(points_world: Array) -> SortedCloud:
        """The points (N, 3) (world) sorted by x."""
        p = np.asarray(points_world, np.float64).reshape(-1, 3)
        p = p[np.argsort(p[:, 0])]  # (ties in any order: the slices hold the same points)
        return SortedCloud(p, np.ascontiguousarray(p[:, 0]))


# The pads' band around the TCP that :func:`_refine` narrows the opening on (TCP frame, m):
# |y| <= BAND_Y, BAND_Z_LO < z < BAND_Z_HI, |x| < half the opening.
BAND_Y, BAND_Z_LO, BAND_Z_HI = 0.0145, -0.05, 0.003


def _refine(cloud: SortedCloud, T: Array, width: Array,
            cfg: QualityConfig) -> tuple[Array, Array]:
    """Centre checked candidates between the observed points in their pads' band (the
    object's and any neighbour's) and narrow their openings to the points' extent +
    ``width_margin`` (never wider than checked).

    Args:
        cloud: the frame's points.
        T: (K, 4, 4) the candidates (x = closing axis).
        width: (K,) their checked openings.
        cfg: the check's settings.

    Returns:
        (K, 4, 4) the poses and (K,) the openings (a candidate with fewer than 5 points in
        its band, or whose narrowed opening would leave the checked one, as it was).
    """
    T = np.asarray(T, np.float64).reshape(-1, 4, 4)
    width = np.asarray(width, np.float64).reshape(-1)
    T_out, w_out = T.copy(), width.copy()
    # A point in the band lies within |R[0, :]| . (w / 2, BAND_Y, |BAND_Z_LO|) of the TCP
    # along world x (R orthonormal; the 1 um covers the rounding): only that slice is read.
    reach = (np.abs(T[:, 0, 0]) * (0.5 * width) + np.abs(T[:, 0, 1]) * BAND_Y
             + np.abs(T[:, 0, 2]) * max(-BAND_Z_LO, BAND_Z_HI) + 1e-6)
    lo_i = np.searchsorted(cloud.x, T[:, 0, 3] - reach, side="left").tolist()
    hi_i = np.searchsorted(cloud.x, T[:, 0, 3] + reach, side="right").tolist()
    for k in range(T.shape[0]):
        if hi_i[k] - lo_i[k] < 5:
            continue
        R, t, w_k = T[k, :3, :3], T[k, :3, 3], float(width[k])
        # The same product per point as on the whole cloud (the rows are independent).
        p = (cloud.points[lo_i[k]:hi_i[k]] - t) @ R
        sel = (np.abs(p[:, 1]) <= BAND_Y) & (p[:, 2] > BAND_Z_LO) & (p[:, 2] < BAND_Z_HI) & (
            np.abs(p[:, 0]) < 0.5 * w_k)
        if np.count_nonzero(sel) < 5:
            continue
        x = np.compress(sel, p[:, 0])  # = p[sel, 0], faster
        lo, hi = float(x.min()), float(x.max())
        w = float(min(w_k, hi - lo + cfg.width_margin))
        shift = 0.5 * (lo + hi)
        # Keep the pads where they were checked: the narrower opening must lie inside it.
        if abs(shift) + 0.5 * w > 0.5 * w_k:
            continue
        T_out[k, :3, 3] = t + shift * R[:, 0]
        w_out[k] = w
    return T_out, w_out


def table_lack(model: CloudModel, T_world_tcp: Array, width: Array,
               qcfg: QualityConfig) -> Array:
    """(C,) how far (m) each grasp's gripper, opened as the pick opens it (``width`` +
    ``open_margin``), comes nearer the fitted table than the planner's clearance plus
    ``TABLE_NOISE`` (<= 0: clear), from the corners of the gripper's real collision boxes."""
    geo = gripper_geometry()
    w_pick = np.minimum(np.asarray(width, np.float64) + qcfg.open_margin, qcfg.max_width)
    T = np.asarray(T_world_tcp, np.float64).reshape(-1, 4, 4)
    if len(T) == 0:
        return np.zeros(0)
    # Every grasp at once: matmul runs the same product per grasp as one grasp at a time.
    corners = geo.corners_at_each(w_pick) @ np.transpose(T[:, :3, :3], (0, 2, 1))
    corners += T[:, None, :3, 3]
    return (qcfg.table_clearance + TABLE_NOISE) - model.heights(corners).min(axis=1)


def _clear_table(model: CloudModel, ev: Evaluation, qcfg: QualityConfig, centres: Array,
                 max_raise: float) -> Evaluation:
    """Tilted candidates whose gripper, opened as the pick opens it, would come nearer the
    table than the planner allows (a 45 deg edge pinch of a box lying flat: the lower finger
    swings down as the gripper opens), raised along the table's normal by what they lack (at
    most ``max_raise``) and checked again; those still short get quality 0."""
    lack = table_lack(model, ev.T_world_tcp, ev.width, qcfg)
    sel = np.flatnonzero(lack > 0.0)
    if sel.size == 0:
        return ev
    up = np.asarray(model.plane[:3], np.float64)
    T2 = ev.T_world_tcp[sel].copy()
    T2[:, :3, 3] += np.minimum(lack[sel], max_raise)[:, None] * up
    ev2 = evaluate(model, T2, ev.width[sel], qcfg, centres=centres[sel])
    q2 = np.where(table_lack(model, ev2.T_world_tcp, ev2.width, qcfg) > 0.0, 0.0, ev2.quality)
    reason = list(ev.reason)
    for k, i in enumerate(sel):
        reason[i] = ev2.reason[k] or ("" if q2[k] > 0.0 else
                                      "the opened gripper would come too near the table")
    out = {}
    for name in ("quality", "T_world_tcp", "width", "antipodal", "grip", "balance"):
        a = getattr(ev, name).copy()
        a[sel] = q2 if name == "quality" else getattr(ev2, name)
        out[name] = a
    return Evaluation(out["quality"], out["T_world_tcp"], out["width"], tuple(reason),
                      out["antipodal"], out["grip"], out["balance"])


def _thin(info: dict, cfg: CandidateConfig) -> bool:
    """Whether an object is thin: low and narrow (its rectangle's short side)."""
    ext = info.get("extent", (1.0, 1.0))
    return (float(info.get("object_height", 1.0)) <= cfg.thin_below
            and float(min(ext)) <= cfg.thin_below)


NEEDED = ("rect_centre", "short_axis", "extent", "object_height", "table_z", "paper_depth")


@dataclass(frozen=True)
class SearchItem:
    """One object to search grasps for.

    Attributes:
        info: the initial grasp's measurements (``rect_centre``, ``short_axis``, ``extent``,
            ``object_height``, ``table_z``, ``paper_depth``), see
            :func:`grasping.perception.initial_grasp.initial_grasp`.
        paper: the paper's initial grasp, or None; checked as it is (its pose and width).
        object_id: the detection's index.
        points_world: (N, 3) the object's points (rim and chord grasps are placed on its
            outline); a searched candidate's opening and centre are refined on the frame's
            points (the height field's cells only bound them), never wider than checked.
        centre: (3,) the object's centre (world) for the balance term.
    """

    info: dict
    paper: Grasp | None
    object_id: int
    points_world: Array
    centre: Array


def search_frame(model: CloudModel, items: list[SearchItem], cfg: CandidateConfig | None = None,
                 quality: QualityConfig | None = None, workspace: Workspace = DEFAULT_WORKSPACE,
                 pregrasp_distance: float = C.PREGRASP_DISTANCE,
                 points_world: Array | None = None,
                 ) -> list[tuple[list[Grasp], str | None]]:
    """Ranked grasp candidates of every object of a frame, best first (quality > 0 only),
    checked in one batch on the frame's observed solid.

    Args:
        model: the observed solid of the frame (every object's points).
        items: the objects.
        cfg: what to try.
        quality: the check's settings.
        workspace: grasps and pre-grasps must lie in it.
        pregrasp_distance: pre-grasp offset.
        points_world: (N, 3) the points ``model`` was built from (every detection's, those
            without a search item too); default: the items' points.

    Returns:
        Per item ``(grasps, None)`` or ``([], reason)``.
    """
    cfg = cfg or CandidateConfig()
    qcfg = quality or QualityConfig()
    ok = [all(k in it.info for k in NEEDED) for it in items]

    def args(it: SearchItem) -> tuple:
        i = it.info
        return (np.asarray(i["rect_centre"]), np.asarray(i["short_axis"]),
                np.asarray(i["extent"]), float(i["object_height"]), float(i["table_z"]),
                float(i["paper_depth"]), cfg)

    def batch(which: list[int], tier: int,
              ) -> tuple[Evaluation, list[str], NDArray[np.intp]] | None:
        """Tier 0: top-down and the paper's; 1: edge pinches and rim grasps; 2: chords."""
        topdown = tier == 0
        Ts, ws, kinds, grp = [], [], [], []
        for g in which:
            it = items[g]
            if tier == 2:
                P, K = np.zeros((0, 4, 4)), []
            else:
                P, K = candidate_poses(*args(it), topdown=topdown, pinch=not topdown)
            if not topdown:
                sa = np.asarray(it.info["short_axis"], float)
                where = (np.asarray(it.info["rect_centre"], float), it.points_world,
                         float(it.info["object_height"]), float(it.info["table_z"]),
                         float(np.arctan2(sa[1], sa[0])), cfg)
                extra = rim_poses(*where) if tier == 1 else chord_poses(*where)
                P = np.concatenate([P, extra])
                K = [*K, *[("rim", "chord")[tier - 1]] * len(extra)]
            w = np.full(len(K), np.nan)
            if topdown and it.paper is not None:
                P = np.concatenate([P, it.paper.T_world_tcp[None]])
                w = np.r_[w, it.paper.width]
                K = [*K, "paper"]
            Ts.append(P)
            ws.append(w)
            kinds += K
            grp.append(np.full(len(K), g, np.intp))
        if not kinds:
            return None
        gr = np.concatenate(grp)
        cen = np.stack([np.asarray(it.centre, np.float64) for it in items])[gr]
        T_all, w_all = np.concatenate(Ts), np.concatenate(ws)
        is_paper = np.array([k == "paper" for k in kinds])
        # The paper's grasp is always checked: a group of its own, never ranked out of the
        # check's budget by the searched candidates.
        ev = evaluate(model, T_all, w_all, qcfg, recentre=True,
                      max_checks=cfg.max_checks * (1 if topdown else 2), centres=cen,
                      groups=np.where(is_paper, gr + len(items), gr))
        if not topdown:
            ev = _clear_table(model, ev, qcfg, cen, cfg.max_raise)
            ev = replace(ev, quality=ev.quality * reach_factor(ev.T_world_tcp, cfg.back_penalty))
        return ev, kinds, gr

    first = batch([g for g in range(len(items)) if ok[g]], 0)
    evs = [] if first is None else [first]
    best = np.zeros(len(items))
    for tier, below in ((1, cfg.pinch_below), (2, 1e-9)):
        for ev, _, gr in evs[-1:]:
            np.maximum.at(best, gr, ev.quality)
        low = [g for g in range(len(items)) if ok[g] and best[g] < below]
        nxt = batch(low, tier) if low and evs else None
        if nxt is not None:
            evs.append(nxt)
    # Every object's points: a candidate's opening is narrowed to what lies between its pads,
    # a neighbour's points included (the pads must not close onto the rest of the frame).
    if points_world is not None:
        seen = np.asarray(points_world, np.float64).reshape(-1, 3)
    else:
        seen = (np.concatenate([it.points_world for it in items]) if items
                else np.zeros((0, 3)))
    cloud = SortedCloud.of(seen)
    # Flatten the batches: quality, group, kind and where each candidate lies.
    q_all = np.concatenate([ev.quality for ev, _, _ in evs]) if evs else np.zeros(0)
    g_all = np.concatenate([gr for _, _, gr in evs]) if evs else np.zeros(0, np.intp)
    src = [(b, i) for b, (_, kinds, _) in enumerate(evs) for i in range(len(kinds))]
    kind_all = [k for _, kinds, _ in evs for k in kinds]  # flat, as src
    reasons = [r for ev, _, _ in evs for r in ev.reason]  # flat, as src
    order = np.lexsort((-q_all, g_all))
    # Per object, its candidates (flat indices), those that passed in the order tried, and
    # the best quality found.
    mine_of: list[NDArray[np.intp]] = []
    passed_of: list[NDArray[np.intp]] = []
    top_of: list[float] = []
    for g, it in enumerate(items):
        lo_i, hi_i = np.searchsorted(g_all[order], [g, g + 1])
        mine = order[lo_i:hi_i]
        passed = mine[q_all[mine] > 0.0]
        top_of.append(float(q_all[passed[0]]) if passed.size else 0.0)
        if passed.size > 1 and _thin(it.info, cfg):
            # A thin object (a hex key, a screw, a screwdriver): the paper's grasp first when
            # it passes the check, at the best quality found (its fingertips sit at the
            # table on the object's long axis, where the other candidates pinch less of it).
            is_paper = np.array([kind_all[int(c)] == "paper" for c in passed])
            passed = np.r_[passed[is_paper], passed[~is_paper]]
        mine_of.append(mine)
        passed_of.append(passed)

    def refined(cs: list[int]) -> dict[int, tuple[Array, float]]:
        """Searched candidates (flat indices) refined on the frame's points, all at once; a
        refined one whose gripper would come too near the table keeps its checked pose (a
        tilted grasp's recentring may lower it)."""
        if not cs:
            return {}
        T_c = np.stack([evs[src[c][0]][0].T_world_tcp[src[c][1]] for c in cs])
        w_c = np.array([evs[src[c][0]][0].width[src[c][1]] for c in cs], np.float64)
        T_r, w_r = _refine(cloud, T_c, w_c, qcfg)
        clear = (table_lack(model, T_r, w_r, qcfg) <= 0.0).tolist()
        return {c: (T_r[k], float(w_r[k])) if clear[k] else (T_c[k], float(w_c[k]))
                for k, c in enumerate(cs)}

    # The candidates every object returns unless the workspace turns some away, refined in
    # one batch (any further one as the loop below reaches it).
    done = refined([int(c) for g, passed in enumerate(passed_of) if ok[g]
                    for c in passed[:cfg.keep] if kind_all[int(c)] != "paper"])
    out: list[tuple[list[Grasp], str | None]] = []
    for g, it in enumerate(items):
        if not ok[g]:
            out.append(([], "no measurements to search candidates around"))
            continue
        mine, passed, top_q = mine_of[g], passed_of[g], top_of[g]
        grasps: list[Grasp] = []
        outside: list[str] = []
        for c in passed:
            if len(grasps) >= cfg.keep:
                break
            b, i = src[int(c)]
            ev, kinds, _ = evs[b]
            T_i, w_i, kind = ev.T_world_tcp[i], float(ev.width[i]), kinds[i]
            q_i = float(q_all[c])
            if kind != "paper":
                if int(c) not in done:
                    done.update(refined([int(c)]))
                T_i, w_i = done[int(c)]
            elif not grasps:
                q_i = max(q_i, top_q)
            grasp = Grasp(T_i, w_i, q_i, it.object_id, "initial",
                          {"candidate": kind, "antipodal": round(float(ev.antipodal[i]), 4),
                           "grip": round(float(ev.grip[i]), 4),
                           "balance": round(float(ev.balance[i]), 4),
                           "object_height": it.info.get("object_height"),
                           "extent": it.info.get("extent")})
            try:
                workspace.check(grasp.T_world_tcp, "grasp")
                workspace.check(grasp.pregrasp(pregrasp_distance), "pre-grasp")
            except WorkspaceViolationError as e:
                outside.append(str(e))
                continue
            grasps.append(grasp)
        if grasps:
            out.append((grasps, None))
            continue
        # The reasons in order of first appearance (a Counter keeps it), most frequent first.
        counts = Counter(r for r in map(reasons.__getitem__, mine.tolist()) if r)
        if outside:
            counts[f"outside the workspace: {outside[0]}"] = len(outside)
        why = ", ".join(f"{k} ({v})" for k, v in sorted(counts.items(), key=lambda kv: -kv[1]))
        out.append(([], f"no candidate passed the check of {mine.size}: {why}"))
    return out


def search_grasps(model: CloudModel, info: dict, paper: Grasp | None, object_id: int,
                  points_world: Array, cfg: CandidateConfig | None = None,
                  quality: QualityConfig | None = None,
                  workspace: Workspace = DEFAULT_WORKSPACE,
                  pregrasp_distance: float = C.PREGRASP_DISTANCE,
                  ) -> tuple[list[Grasp], str | None]:
    """Ranked grasp candidates of one object (:func:`search_frame` for one
    :class:`SearchItem`, its centre the model's)."""
    item = SearchItem(info, paper, object_id, np.asarray(points_world, np.float64),
                      np.asarray(model.centre, np.float64))
    return search_frame(model, [item], cfg, quality, workspace, pregrasp_distance)[0]

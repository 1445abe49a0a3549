"""The one grasp quality in [0, 1], from the observed cloud alone (no labels, no learning).

The scene model (:class:`CloudModel`) is built from the observed points alone: a height field
over the table (4 mm cells, world x/y, heights above the fitted table plane), each cell as high
as the highest point seen in it, and the space under an observed surface taken as solid down to
the table (the camera looks from above: what it cannot see under a top surface is the object).
Normals are estimated on the same cloud, through its height field: a top surface's from the
smaller one-sided slope (minmod: an edge does not tilt the top beside it), a wall that the
camera cannot see gets the horizontal direction of the smoothed field's slope. A ray across the
closing axis that enters the solid through a wall takes the wall's normal, else the top's.
``normals`` given with the points (e.g. estimated on the depth image) replace the top-surface
normals of the cells they fall in.

A grasp (``T_world_tcp``: z = approach, x = closing axis, width = opening) is checked with the
gripper's real geometry (:mod:`robots.xarm6.gripper`, from the MJCF):

1. *collision*: no sample of the pads, fingers, knuckles, palm or camera housing, at the
   opening the pick descends with (the width + ``open_margin``, as the planner opens it) and
   at the width the pads close to, lies inside the solid or within
   ``table_clearance`` of the table plane (the pads also back along the approach by ``sweep``);
2. *points between the pads*: rays across the closing axis through the pads' faces must meet
   the solid (at least ``min_rays`` of them), and the solid between them must fit the opening;
3. *quality* = antipodality x grip x balance, each in [0, 1]:

   - antipodality: per ray, each end's contact normal against the closing axis, scored 0
     outside the friction cone (``friction_deg``) and 0.5..1 inside (1 = the normal along the
     axis); the rays' mean of the worse of the two ends;
   - grip: 0.5 + 0.5 x the share of rays that meet the solid (how much of the pads' faces
     presses on the object);
   - balance: 0.5 + 0.5 x exp(-d^2 / 2 sigma^2), d = the lever of the object's centre about the
     closing axis under gravity (a long tool held at one end turns out of the fingers).

A colliding grasp, one with nothing between its pads or with a contact outside the friction
cone has quality 0. The same function
scores the paper's initial grasp, the searched candidates and the demonstration-derived grasps
(:func:`grasp_quality`), so their scores mean the same thing.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np
from numpy.typing import NDArray

from robots.xarm6 import constants as C
from robots.xarm6.gripper import GripperGeometry, gripper_geometry
from teleograsp.core.errors import InvalidInputError
from teleograsp.core.reductions import column_means

Array = NDArray[np.float64]


@dataclass(frozen=True)
class QualityConfig:
    """Settings of the grasp check (metres, degrees).

    Attributes:
        cell: height-field cell size.
        margin: how far around the points the height field reaches (beyond it nothing was
            seen: free, as an empty cell).
        surface_tol: a gripper sample this far under an observed surface still counts as free
            (depth noise).
        contact_tol: a ray sample this far under an observed surface is in the solid (the
            solid between the pads; thin objects need a small one).
        table_clearance: gripper samples must stay this far above the table plane (the
            planner's clearance).
        unclaimed_min_height: observed points this high above the table that no detection
            claims (a sliver the segmenter dropped) are solid for the check too.
        open_margin: the pick opens this much wider than the grasp's width before the
            descent (clipped to the stroke): the gripper's parts are checked at that opening.
        sweep: the pads and fingers are also checked this far back along the approach.
        width_margin: opening beyond the solid between the pads (split on both sides).
        max_width: the stroke.
        min_rays: least number of rays between the pads that must meet the solid.
        friction_deg: half-angle of the friction cone; None = the pads' friction from the MJCF
            (mu = 1.2: 50 deg).
        balance_sigma: the lever (m) at which the balance term has fallen to 0.5 + 0.5 e^-0.5.
    """

    cell: float = 0.004
    margin: float = 0.02
    surface_tol: float = 0.003
    contact_tol: float = 0.001
    table_clearance: float = C.GRIPPER_TABLE_CLEARANCE
    unclaimed_min_height: float = 0.004
    open_margin: float = C.GRIPPER_OPEN_MARGIN
    sweep: float = 0.03
    width_margin: float = 0.02
    max_width: float = C.GRIPPER_STROKE
    min_rays: int = 2
    friction_deg: float | None = None
    balance_sigma: float = 0.05


@dataclass(frozen=True)
class CloudModel:
    """The observed solid: a height field above the table plane, world x/y.

    Attributes:
        height: (NY, NX) float32 height above the table of the solid (0 = table).
        normals: (NY, NX, 3) float32 unit normals of the top surfaces (world).
        wall_normals: (NY, NX, 3) float32 unit horizontal normals of the walls under them.
        origin: (2,) world x, y of cell (0, 0)'s corner.
        cell: cell size (m).
        plane: (4,) the table plane in the world: height(p) = plane[:3] . p + plane[3].
        centre: (3,) the object's centre (world), for the balance term; NaN = unknown.
    """

    height: NDArray[np.float32]
    normals: NDArray[np.float32]
    wall_normals: NDArray[np.float32]
    origin: Array
    cell: float
    plane: Array
    centre: Array

    def lookup(self, p: NDArray[np.floating]
               ) -> tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.bool_]]:
        """Cells (iy, ix) of world points (..., 3) and whether they fall inside the field."""
        inv = 1.0 / self.cell
        fx = (p[..., 0] - float(self.origin[0])) * inv
        fy = (p[..., 1] - float(self.origin[1])) * inv
        ny, nx = self.height.shape
        inside = (fx >= 0) & (fx < nx) & (fy >= 0) & (fy < ny)
        ix, iy = fx.astype(np.intp), fy.astype(np.intp)
        for a, top in ((ix, nx - 1), (iy, ny - 1)):  # np.clip in place, faster
            np.maximum(a, 0, out=a)
            np.minimum(a, top, out=a)
        return iy, ix, inside

    def cells(self, p: NDArray[np.floating]) -> tuple[NDArray[np.intp], NDArray[np.bool_]]:
        """Flat cell indices ``iy * NX + ix`` of world points (..., 3) (:meth:`lookup`'s
        cells, for ``np.take`` on the raveled fields: the same values as ``height[iy, ix]``,
        faster) and whether they fall inside the field."""
        iy, ix, inside = self.lookup(p)
        iy *= self.height.shape[1]
        iy += ix
        return iy, inside

    def heights(self, p: NDArray[np.floating]) -> NDArray[np.floating]:
        """Heights (...,) of world points above the table plane."""
        return p @ self.plane[:3].astype(p.dtype) + float(self.plane[3])

    def with_centre(self, centre: Array) -> CloudModel:
        return CloudModel(self.height, self.normals, self.wall_normals, self.origin, self.cell,
                          self.plane, np.asarray(centre, np.float64))


def table_plane_world(normal: Array, offset: float) -> Array:
    """(4,) a world-frame plane (unit normal up, offset) as the models here take it."""
    n = np.asarray(normal, np.float64).reshape(3)
    nn = float(np.linalg.norm(n))
    if nn < 1e-9 or n[2] / nn < 0.5:
        raise InvalidInputError(f"table plane normal {n.tolist()} is not horizontal enough "
                                f"(check T_world_camera)")
    return np.r_[n / nn, offset / nn]


def build_model(points_world: Array, table_plane: Array, normals: Array | None = None,
                config: QualityConfig | None = None, centre: Array | None = None,
                bounds: tuple[Array, Array] | None = None) -> CloudModel:
    """The solid seen in ``points_world`` (N, 3) above ``table_plane`` (4,).

    Args:
        points_world: (N, 3) observed points (world); points on or under the table are ignored.
        table_plane: (4,) ``n . p + d`` = height above the table (see :func:`table_plane_world`).
        normals: (N, 3) optional unit normals of the points (world).
        config: settings.
        centre: (3,) the object's centre for the balance term (default: the points' mean).
        bounds: optional (lo (2,), hi (2,)) world x/y the field must cover.
    """
    cfg = config or QualityConfig()
    p = np.asarray(points_world, np.float64).reshape(-1, 3)
    if not np.all(np.isfinite(p)):
        raise InvalidInputError("points_world contains NaN or inf")
    plane = np.asarray(table_plane, np.float64).reshape(4)
    h = p @ plane[:3] + plane[3]
    keep = h > 0.0
    if not keep.all():
        p, h = np.compress(keep, p, axis=0), h[keep]
    if bounds is None:
        # Per column (contiguous reductions: the same extremes, faster than along axis 0).
        lo = (np.array([p[:, 0].min(), p[:, 1].min()]) if p.size else np.zeros(2)) - cfg.margin
        hi = (np.array([p[:, 0].max(), p[:, 1].max()]) if p.size else np.zeros(2)) + cfg.margin
    else:
        lo = np.asarray(bounds[0], float) - cfg.margin
        hi = np.asarray(bounds[1], float) + cfg.margin
    nx = max(2, int(np.ceil((hi[0] - lo[0]) / cfg.cell)))
    ny = max(2, int(np.ceil((hi[1] - lo[1]) / cfg.cell)))
    ix = np.clip(((p[:, 0] - lo[0]) / cfg.cell).astype(np.intp), 0, nx - 1)
    iy = np.clip(((p[:, 1] - lo[1]) / cfg.cell).astype(np.intp), 0, ny - 1)
    flat = iy * nx + ix
    grid = np.zeros(ny * nx, np.float64)
    np.maximum.at(grid, flat, h)  # the highest point per cell
    height = grid.reshape(ny, nx).astype(np.float32)
    # Close one-cell gaps between the samples of one surface (no growth outward).
    height = cv2.morphologyEx(height, cv2.MORPH_CLOSE, np.ones((3, 3), np.uint8))
    # Top surfaces: normals from the minmod of the one-sided slopes (an edge does not tilt the
    # top next to it). Walls: the horizontal direction of the smoothed field's slope (it then
    # follows the object's outline rather than the grid's staircase).
    def minmod(a: NDArray, b: NDArray) -> NDArray:
        return np.where(a * b > 0, np.where(np.abs(a) < np.abs(b), a, b), 0.0)

    hp = cv2.copyMakeBorder(height, 1, 1, 1, 1, cv2.BORDER_REPLICATE)  # np.pad "edge"
    gx = minmod(hp[1:-1, 2:] - hp[1:-1, 1:-1], hp[1:-1, 1:-1] - hp[1:-1, :-2]) / cfg.cell
    gy = minmod(hp[2:, 1:-1] - hp[1:-1, 1:-1], hp[1:-1, 1:-1] - hp[:-2, 1:-1]) / cfg.cell
    inv = 1.0 / np.sqrt(gx * gx + gy * gy + 1.0)
    nrm = np.stack([-gx * inv, -gy * inv, inv], axis=-1)
    sy, sx = np.gradient(cv2.GaussianBlur(height, (7, 7), 1.5), cfg.cell)
    inv = 1.0 / np.maximum(np.sqrt(sx * sx + sy * sy), 1e-9)
    wall = np.stack([-sx * inv, -sy * inv, np.zeros_like(height)], axis=-1)
    if normals is not None:
        nv = np.asarray(normals, np.float64).reshape(-1, 3)[keep]
        if nv.shape[0] == flat.shape[0]:
            acc = np.zeros((ny * nx, 3))
            np.add.at(acc, flat, nv)
            norm = np.linalg.norm(acc, axis=1)
            use = norm > 1e-9
            flat_n = nrm.reshape(-1, 3)
            flat_n[use] = (acc[use] / norm[use, None]).astype(np.float32)
    if centre is not None:
        c = centre
    elif p.size:  # p.mean(axis=0), the same sums (teleograsp.core.reductions) in fewer passes
        c = column_means(p) if p.flags.c_contiguous else p.mean(axis=0)
    else:
        c = np.full(3, np.nan)
    return CloudModel(height.astype(np.float32, copy=False), nrm.astype(np.float32, copy=False),
                      wall.astype(np.float32, copy=False), lo, cfg.cell, plane,
                      np.asarray(c, np.float64))


@lru_cache(maxsize=4)
def _part_samples(spacing_pad: float = 0.01, spacing_small: float = 0.014,
                  spacing_large: float = 0.025,
                  ) -> tuple[Array, NDArray[np.intp], NDArray[np.bool_], NDArray[np.bool_]]:
    """Sample points of the gripper's parts: unit-cube coordinates (P, 3) in their part's box,
    the part of each (P,) (grouped by part, in the parts' order), whether it is a pad (P,) and
    whether it moves with the opening (P,) (finer samples for the pads, fingers and knuckles
    than for the palm and camera)."""
    geo = gripper_geometry()
    size = geo.boxes[0, :, 1] - geo.boxes[0, :, 0]
    us, parts, pads, moving = [], [], [], []
    for b, name in enumerate(geo.names):
        big = "base" in name or "camera" in name
        sp = spacing_large if big else (spacing_pad if b < 2 else spacing_small)
        axes = [np.linspace(0.0, 1.0, max(2, int(np.ceil(s / sp)) + 1)) for s in size[b]]
        g = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        us.append(g)
        parts.append(np.full(g.shape[0], b, np.intp))
        pads.append(np.full(g.shape[0], b < 2))
        moving.append(np.full(g.shape[0], not big))
    return (np.concatenate(us), np.concatenate(parts), np.concatenate(pads),
            np.concatenate(moving))


def _boxes_at(geo: GripperGeometry, widths: Array) -> Array:
    """(C, B, 2, 3) the parts' boxes at each of the openings (C,) (linear in the opening)."""
    w = np.clip(np.asarray(widths, np.float64), geo.widths[-1], geo.widths[0])
    rev = geo.widths[::-1]
    i = np.clip(np.searchsorted(rev, w), 1, rev.size - 1)
    w0, w1 = rev[i - 1], rev[i]
    f = np.where(w1 > w0, (w - w0) / np.maximum(w1 - w0, 1e-12), 0.0)
    boxes = geo.boxes[::-1]
    return ((1.0 - f)[:, None, None, None] * boxes[i - 1]
            + f[:, None, None, None] * boxes[i])


def _ray_grid(geo: GripperGeometry, cfg: QualityConfig) -> tuple[Array, Array]:
    """Ray origins (y, z) in the TCP frame through the pads' faces, and x samples across."""
    half_y = 0.5 * geo.pad_size[1]
    ys = np.array([-0.6 * half_y, 0.0, 0.6 * half_y])
    # Along the pads' length, down to just above the fingertips (closing lowers the pads to
    # 2.5 mm below the TCP: a flat object is held there).
    zs = np.array([-0.024, -0.012, -0.002, 0.0015])
    yz = np.stack(np.meshgrid(ys, zs, indexing="ij"), axis=-1).reshape(-1, 2)
    half = 0.5 * min(cfg.max_width, geo.max_width)
    xs = np.arange(-half, half + 1e-9, 0.003)
    return yz, xs


@lru_cache(maxsize=8)
def _ray_samples(max_width: float) -> tuple[Array, Array, NDArray[np.float32]]:
    """:func:`_ray_grid` for the gripper's geometry and a stroke, with the rays' samples in
    the TCP frame (Ry, X, 3) float32 (read-only: shared by every call)."""
    yz, xs = _ray_grid(gripper_geometry(), QualityConfig(max_width=max_width))
    loc = np.zeros((yz.shape[0], xs.size, 3))
    loc[..., 0] = xs[None, :]
    loc[..., 1] = yz[:, 0, None]
    loc[..., 2] = yz[:, 1, None]
    loc32 = loc.astype(np.float32)
    for a in (yz, xs, loc32):
        a.setflags(write=False)
    return yz, xs, loc32


@dataclass(frozen=True)
class Evaluation:
    """Checked grasps (C candidates).

    Attributes:
        quality: (C,) in [0, 1] (0 = rejected).
        T_world_tcp: (C, 4, 4) the poses, centred between the solid's ends along the closing
            axis when ``recentre`` was asked.
        width: (C,) the openings.
        reason: (C,) why a candidate was rejected ("" when it was not).
        antipodal, grip, balance: (C,) the terms of the quality.
    """

    quality: Array
    T_world_tcp: Array
    width: Array
    reason: tuple[str, ...]
    antipodal: Array
    grip: Array
    balance: Array


REASONS = ("", "nothing between the pads", "solid between the pads wider than the stroke",
           "contact normals outside the friction cone",
           "the gripper would pass through the observed points or the table",
           "not checked (ranked below the checked candidates)")
"""Why :func:`evaluate` rejects a candidate (``Evaluation.reason``; "" = not rejected)."""
_FEW, _WIDE, _CONE, _HIT, _UNCHECKED = 1, 2, 3, 4, 5


def evaluate(model: CloudModel, T_world_tcp: Array, width: Array | None = None,
             config: QualityConfig | None = None, recentre: bool = False,
             max_checks: int | None = None, centres: Array | None = None,
             groups: NDArray[np.intp] | None = None) -> Evaluation:
    """Check a batch of grasps against the observed solid (see the module docstring).

    Args:
        model: the observed solid.
        T_world_tcp: (C, 4, 4) TCP poses (z = approach, x = closing axis).
        width: (C,) openings; None or NaN entries = decided here: the solid's extent between
            the pads + ``width_margin``.
        config: settings.
        recentre: move each pose whose width is decided here along its closing axis to the
            middle of the solid between the pads.
        max_checks: check collisions only for this many candidates (per group), those of
            highest quality before the check, and for a group none of which passes the next
            ``2 * max_checks`` (the rest get quality 0, "not checked"); None = all.
        centres: (C, 3) each candidate's object centre for the balance term (default: the
            model's).
        groups: (C,) which object each candidate belongs to (for ``max_checks``).
    """
    cfg = config or QualityConfig()
    T = np.asarray(T_world_tcp, np.float64).reshape(-1, 4, 4).copy()
    n = T.shape[0]
    geo = gripper_geometry()
    R, t = T[:, :3, :3], T[:, :3, 3]
    reason = np.zeros(n, np.int8)  # an index into REASONS
    # Rays across the closing axis through the pads' faces.
    yz, xs, loc32 = _ray_samples(float(cfg.max_width))
    # float32 for the many samples (world coordinates within a metre: micrometre precision).
    pw = np.matmul(loc32.reshape(1, -1, 3),
                   np.transpose(R, (0, 2, 1)).astype(np.float32)).reshape(n, *loc32.shape)
    _add_per_row(pw, t.astype(np.float32))  # (C, Ry, X, 3)
    cell, inside = model.cells(pw)
    hq = model.heights(pw)
    height = model.height.ravel()
    occ = inside & (hq < np.take(height, cell) - cfg.contact_tol) & (hq > 0.0)
    any_occ = occ.any(axis=2)  # (C, Ry)
    first = np.where(any_occ, occ.argmax(axis=2), -1)
    last = np.where(any_occ, xs.size - 1 - occ[:, :, ::-1].argmax(axis=2), -1)
    x_lo = np.where(any_occ, xs[np.maximum(first, 0)], np.inf).min(axis=1)
    x_hi = np.where(any_occ, xs[np.maximum(last, 0)], -np.inf).max(axis=1)
    n_rays = np.count_nonzero(any_occ, axis=1)
    few = n_rays < cfg.min_rays
    x_lo, x_hi = np.where(few, 0.0, x_lo), np.where(few, 0.0, x_hi)
    reason[few] = _FEW
    at_edge = any_occ & ((first == 0) | (last == xs.size - 1))
    wide = ~few & at_edge.any(axis=1)
    reason[wide & (reason == 0)] = _WIDE
    contact = x_hi - x_lo
    w_in = np.full(n, np.nan) if width is None else np.asarray(width, np.float64).reshape(n)
    auto = ~np.isfinite(w_in)
    too = auto & (contact + 0.003 + 0.5 * cfg.width_margin > cfg.max_width)
    reason[too & (reason == 0)] = _WIDE
    w = np.where(auto, np.minimum(contact + 0.003 + cfg.width_margin, cfg.max_width), w_in)
    if recentre:
        shift = np.where(auto, 0.5 * (x_lo + x_hi), 0.0)
        t = t + R[:, :, 0] * shift[:, None]
        T[:, :3, 3] = t
    # Antipodality from the contact normals at both ends of every ray.
    cidx = np.arange(n)[:, None]
    ridx = np.arange(yz.shape[0])[None, :]
    fi, la = np.maximum(first, 0), np.maximum(last, 0)
    n_lo = _contact_normals(model, cell, hq, cidx, ridx, fi, np.maximum(fi - 1, 0))
    n_hi = _contact_normals(model, cell, hq, cidx, ridx, la, np.minimum(la + 1, xs.size - 1))
    xa = R[:, :, 0][:, None, :]
    c_hi = np.sum(n_hi * xa, axis=-1)   # the +x end's normal should point along +x
    c_lo = -np.sum(n_lo * xa, axis=-1)  # the -x end's along -x
    cone = (np.cos(np.arctan(geo.pad_friction)) if cfg.friction_deg is None
            else np.cos(np.deg2rad(cfg.friction_deg)))

    def cone_score(c: Array) -> Array:
        return np.where(c >= cone, 0.5 + 0.5 * (c - cone) / (1.0 - cone), 0.0)

    per_ray = np.minimum(cone_score(c_hi), cone_score(c_lo)) * any_occ
    antipodal = per_ray.sum(axis=1) / np.maximum(n_rays, 1)
    reason[(antipodal <= 0.0) & (reason == 0)] = _CONE
    grip = 0.5 + 0.5 * n_rays / yz.shape[0]
    # Balance: lever of the object's centre about the closing axis under gravity.
    c = (np.broadcast_to(model.centre, (n, 3)) if centres is None
         else np.asarray(centres, np.float64).reshape(n, 3))
    up = model.plane[:3]
    lever = np.abs(np.einsum("ci,ci->c", c - t, _cross_rows(up, R[:, :, 0])))
    finite = np.isfinite(lever)
    balance = np.where(finite,
                       0.5 + 0.5 * np.exp(-0.5 * (np.where(finite, lever, 0.0)
                                                  / cfg.balance_sigma) ** 2),
                       1.0)
    # Collision of the gripper's parts at the opening and at the contact width.
    w_contact = np.clip(contact + 0.5 * cfg.width_margin, geo.widths[-1], w)
    q = np.where(reason == 0, np.clip(antipodal * grip * balance, 0.0, 1.0), 0.0)
    todo = np.flatnonzero(q > 0.0)
    w_pick = np.minimum(w + cfg.open_margin, cfg.max_width)  # the pick descends so opened
    if max_checks is None or todo.size <= max_checks:
        hit = _collides(model, R[todo], t[todo], w_pick[todo], w_contact[todo], geo, cfg)
        reason[todo[hit]] = _HIT
        q[todo[hit]] = 0.0
    else:
        # Per group, best first: the first ``max_checks``; for a group none of which passes,
        # the next ``2 * max_checks``; the rest are not checked.
        grp = np.zeros(n, np.intp) if groups is None else np.asarray(groups, np.intp)
        todo = todo[np.lexsort((-q[todo], grp[todo]))]
        g_sorted = grp[todo]
        rank = np.arange(todo.size) - np.searchsorted(g_sorted, g_sorted, side="left")
        passed = np.zeros(int(grp.max(initial=0)) + 1, bool)
        for lo, hi in ((0, max_checks), (max_checks, 3 * max_checks)):
            sel = todo[(rank >= lo) & (rank < hi) & ~passed[g_sorted]]
            if sel.size == 0:
                continue
            hit = _collides(model, R[sel], t[sel], w_pick[sel], w_contact[sel], geo, cfg)
            reason[sel[hit]] = _HIT
            q[sel[hit]] = 0.0
            passed[grp[sel[~hit]]] = True
        unchecked = todo[(rank >= 3 * max_checks) | ((rank >= max_checks) & passed[g_sorted])]
        unchecked = unchecked[reason[unchecked] == 0]
        reason[unchecked] = _UNCHECKED
        q[unchecked] = 0.0
    return Evaluation(q, T, w, tuple(REASONS[r] for r in reason.tolist()), antipodal, grip,
                      balance)


def _add_per_row(p: NDArray[np.float32], t: NDArray[np.float32]) -> None:
    """``p += t[:, None, ..., :]`` in place for samples p (C, ..., 3) (C-contiguous) and one
    offset per candidate t (C, 3): the same sums, on a tile of t as long as each candidate's
    samples (numpy's broadcast over a last axis of 3 runs several times slower)."""
    if p.size == 0:
        return
    flat = p.reshape(p.shape[0], -1)
    flat += np.tile(t, flat.shape[1] // 3)


def _cross_rows(a: Array, b: Array) -> Array:
    """(C, 3) ``np.cross(a[None], b)`` for one vector a (3,) and rows b (C, 3): the same
    products and differences, without np.cross's per-call overhead."""
    a0, a1, a2 = a[0], a[1], a[2]
    b0, b1, b2 = b[:, 0], b[:, 1], b[:, 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def _contact_normals(model: CloudModel, cell: NDArray, hq: NDArray[np.floating], ci: NDArray,
                     ri: NDArray, k: NDArray, k_out: NDArray) -> NDArray:
    """(C, Ry, 3) the normal where each ray meets the solid (sample ``k``; ``cell``: the
    samples' flat cells, :meth:`CloudModel.cells`), from the sample just outside
    (``k_out``): entered through a wall (the column outside is lower than the contact) the
    wall's horizontal normal, else the top surface's."""
    c_in = cell[ci, ri, k]
    h_out = np.take(model.height.ravel(), cell[ci, ri, k_out])
    through_wall = (h_out < hq[ci, ri, k])[..., None]
    return np.where(through_wall, np.take(model.wall_normals.reshape(-1, 3), c_in, axis=0),
                    np.take(model.normals.reshape(-1, 3), c_in, axis=0))


def _collides(model: CloudModel, R: Array, t: Array, w_open: Array, w_contact: Array,
              geo: GripperGeometry, cfg: QualityConfig) -> NDArray[np.bool_]:
    """(C,) whether any gripper part at the opening (or, for the fingers and knuckles, at the
    contact width) lies inside the solid or too near the table."""
    u, part, pad, moving = _part_samples()
    hit = np.zeros(R.shape[0], bool)
    if R.shape[0] == 0:
        return hit
    Rt = np.transpose(R, (0, 2, 1)).astype(np.float32)
    t32 = t.astype(np.float32)
    for widths, sel in ((w_open, None), (w_contact, moving & ~pad)):
        if sel is not None:  # the contact width: only for those that did not hit already
            left = np.flatnonzero(~hit)
            if left.size == 0:
                break
            Rt, t32, widths = Rt[left], t32[left], widths[left]
        else:
            left = None
        boxes = _boxes_at(geo, widths)
        lo, size = boxes[:, :, 0].copy(), boxes[:, :, 1] - boxes[:, :, 0]
        if sel is None:  # every part; the pads also back along the approach
            lo[:, :2, 2] -= cfg.sweep
            size[:, :2, 2] += cfg.sweep
            pi, us = part, u
        else:
            pi, us = part[sel], u[sel]
        # (C, P, 3) = lo[:, pi] + us * size[:, pi]: the samples are grouped by part in order,
        # so np.repeat by the parts' counts gathers the same boxes (faster), and the sum is
        # formed in place.
        counts = np.bincount(pi, minlength=lo.shape[1])
        loc = np.repeat(size, counts, axis=1)
        loc *= us
        loc += np.repeat(lo, counts, axis=1)
        pw = np.matmul(loc.astype(np.float32), Rt)
        _add_per_row(pw, t32)
        hq = model.heights(pw)
        cell, inside = model.cells(pw)
        bad = (hq < cfg.table_clearance) | (
            inside & (hq < np.take(model.height.ravel(), cell) - cfg.surface_tol))
        if left is None:
            hit |= bad.any(axis=1)
        else:
            hit[left] |= bad.any(axis=1)
    return hit


def grasp_quality(points_world: Array, normals: Array | None, T_world_tcp: Array,
                  width: float, table_plane: Array,
                  config: QualityConfig | None = None) -> float:
    """The quality in [0, 1] of one grasp on an observed cloud (see the module docstring).

    Args:
        points_world: (N, 3) the observed points around the grasp (the object's, and its
            neighbours' where they matter), world frame.
        normals: (N, 3) their unit normals (world), or None (from the height field).
        T_world_tcp: (4, 4) the grasp pose (z = approach, x = closing axis).
        width: the opening (m).
        table_plane: (4,) the table plane in the world (``n . p + d`` = height above it).
        config: settings.

    Returns:
        0 when the gripper would collide or nothing lies between the pads, else the product of
        antipodality, grip and balance.
    """
    model = build_model(points_world, table_plane, normals, config)
    ev = evaluate(model, np.asarray(T_world_tcp, np.float64)[None], np.array([width]), config)
    return float(ev.quality[0])


def learned_grasp_score(points_world: Array, T_world_tcp: Array, width: float,
                        similarity: float, t_r: float, table_z: float = C.TABLE_Z,
                        normals: Array | None = None,
                        config: QualityConfig | None = None,
                        solid: CloudModel | None = None) -> tuple[float, float]:
    """The score of a demonstration-derived grasp (pseudo, demonstrated, orientation-only) on
    the scale of the initial grasps: its geometric quality plus a bonus for the similarity.

    ``bonus = 0.25 + 0.5 * (i_s - t_r) / (1 - t_r)`` (0.25 at the rotation threshold, 0.75 at
    i_s = 1), ``score = min(1, quality + bonus)``, so a learned grasp that applies ranks above
    an initial grasp of the same geometric quality. When the check rejects the learned grasp
    (quality 0: the fingers would meet the observed points or the table) the score is
    ``bonus / 2``: the demonstration's evidence keeps it in the list, below the checked grasps
    of comparable objects.

    Args:
        points_world: (N, 3) the object's cloud (world).
        T_world_tcp: (4, 4) the grasp.
        width: its opening (m).
        similarity: the similarity index i_s of the demonstration that produced it.
        t_r: the rotation threshold (the least i_s that lets a demonstration apply).
        table_z: the table's height in the world (a horizontal table).
        normals: optional (N, 3) normals of the points.
        config: the check's settings.
        solid: the frame's observed solid (``DetectionResult.solid``: every object's points
            and the fitted table), to check the grasp the way the initial grasps were
            checked, neighbours included; the balance term uses ``points_world``'s centre.
            None: the check sees ``points_world`` and a table at ``table_z`` only.

    Returns:
        ``(score, quality)``, both in [0, 1].
    """
    if solid is not None:
        p = np.asarray(points_world, np.float64).reshape(-1, 3)
        above = p[solid.heights(p) > 0.0]
        centre = column_means(above if len(above) else p)
        ev = evaluate(solid, np.asarray(T_world_tcp, np.float64)[None], np.array([width]),
                      config, centres=centre[None])
        q = float(ev.quality[0])
    else:
        q = grasp_quality(points_world, normals, T_world_tcp, width,
                          np.array([0.0, 0.0, 1.0, -table_z]), config)
    span = max(1e-6, 1.0 - t_r)
    bonus = 0.25 + 0.5 * float(np.clip((similarity - t_r) / span, 0.0, 1.0))
    score = min(1.0, q + bonus) if q > 0.0 else 0.5 * bonus
    return float(np.clip(score, 0.0, 1.0)), q

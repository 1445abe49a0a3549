"""Region operations of the geometric segmenter on a label image (0 = background): growing
labels over cut pixels, and merging regions that belong to one object."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from teleograsp.core.frame import pixel_indices


@dataclass(frozen=True)
class MergeParams:
    """When touching regions merge (see :func:`merge_regions`).

    Attributes:
        merge_chroma: greatest mean-chromaticity difference of one colour; 0 = no colour merges.
        merge_intensity_ratio: greatest mean-intensity ratio of one colour.
        merge_hue_deg: greatest hue difference (degrees) of one saturated colour under shading.
    """

    merge_chroma: float = 0.03
    merge_intensity_ratio: float = 1.6
    merge_hue_deg: float = 15.0


def merge_regions(lab: NDArray[np.int32], rgb: NDArray[np.uint8], cfg: MergeParams,
                  min_contact: int, min_area: int) -> NDArray[np.int32]:
    """Merge touching regions of one colour, and small regions into their neighbour.

    A region smaller than ``min_area`` joins the neighbour it shares the longest border with
    (a sliver cut off by edges); alone, it stays and is dropped later as too small.

    Two touching regions (sharing at least ``min_contact`` pixels of border) are one object when
    their mean chromaticity differs by less than ``cfg.merge_chroma`` and their mean intensity
    by less than ``cfg.merge_intensity_ratio`` times (self-occlusion cut one object along a depth
    jump: a toy's limbs, a crumpled shape), or when both are saturated colours whose hues differ
    by less than ``cfg.merge_hue_deg`` (the lit top and the shaded side of one object: shading
    changes saturation and brightness, not hue). Two touching objects of the same colour merge
    too: colour is the only cue there, a depth jump alone does not tell two objects from one
    object's folds.
    """
    n = int(lab.max()) + 1
    if n <= 2:
        return lab
    # Pairs of right and down neighbours with two different labels (the few where the label
    # changes first, then which of those are both labelled), on the raveled image: the pairs
    # of lab[:, :-1] / lab[:, 1:] and lab[:-1] / lab[1:] in the same (row-major) order.
    w = lab.shape[1]
    flat_lab = np.ascontiguousarray(lab).reshape(-1)
    a_l, b_l = [], []
    for x, y, across in ((flat_lab[:-1], flat_lab[1:], True),
                         (flat_lab[:-w], flat_lab[w:], False)):
        ne = x != y
        if across:
            ne[w - 1::w] = False  # a row's last pixel and the next row's first are no pair
        sel = np.flatnonzero(ne)
        xa, ya = x[sel], y[sel]
        both = (xa > 0) & (ya > 0)
        a_l.append(xa[both])
        b_l.append(ya[both])
    a, b = np.concatenate(a_l), np.concatenate(b_l)
    if a.size == 0:
        return lab
    lo, hi = np.minimum(a, b).astype(np.int64), np.maximum(a, b)
    keys, contact = np.unique(lo * n + hi, return_counts=True)
    idx = np.flatnonzero(lab)
    flat = lab.ravel()[idx]
    cols = np.take(rgb.reshape(-1, 3), idx, axis=0).astype(np.float64)  # = [idx], faster
    cnt = np.maximum(np.bincount(flat, minlength=n), 1)
    mean = np.stack([np.bincount(flat, cols[:, c], n) / cnt for c in range(3)], axis=1) + 1.0
    tot = mean.sum(axis=1)
    chroma = mean[:, :2] / tot[:, None]
    mx, mn = mean.max(axis=1), mean.min(axis=1)
    sat = (mx - mn) / mx
    r, g, bl = mean[:, 0], mean[:, 1], mean[:, 2]
    hue = np.rad2deg(np.arctan2(np.sqrt(3.0) * (g - bl), 2.0 * r - g - bl))
    i, j = keys // n, keys % n
    merge = np.zeros(keys.shape, bool)
    if cfg.merge_chroma > 0:
        tmax, tmin = np.maximum(tot[i], tot[j]), np.minimum(tot[i], tot[j])
        same = (np.hypot(*(chroma[i] - chroma[j]).T) < cfg.merge_chroma) & (
            tmax < cfg.merge_intensity_ratio * tmin)
        dh = np.abs((hue[i] - hue[j] + 180.0) % 360.0 - 180.0)
        shade = (np.minimum(sat[i], sat[j]) > 0.25) & (dh < cfg.merge_hue_deg)
        merge = (contact >= min_contact) & (same | shade)
    # Each small region joins the neighbour it shares the longest border with.
    src, dst, c2 = np.r_[i, j], np.r_[j, i], np.r_[contact, contact]
    small = cnt[src] < min_area
    src, dst, c2 = src[small], dst[small], c2[small]
    order = np.lexsort((-c2, src))
    src, dst = src[order], dst[order]
    first = np.r_[True, src[1:] != src[:-1]] if src.size else np.zeros(0, bool)
    ea, eb = np.r_[i[merge], src[first]], np.r_[j[merge], dst[first]]
    if ea.size == 0:
        return lab
    return np.take(_relabel(ea, eb, n), lab)  # = roots[lab], faster


def grow_labels(lab: NDArray[np.int32], region: NDArray[np.bool_],
                 iterations: int = 4) -> NDArray[np.int32]:
    """Hand the unlabelled pixels of ``region`` to a neighbouring label: up to ``iterations``
    3x3 dilations of the labels, each confined to ``region`` (so a label never leaps a gap);
    where two labels meet, the larger id wins. Pixels outside ``region``, or farther than
    ``iterations`` pixels from any label, get 0."""
    out = lab.astype(np.uint16)
    reg = region.view(np.uint8)
    ker = np.ones((3, 3), np.uint8)
    for _ in range(iterations):
        todo = (out == 0) & region
        if not todo.any():
            break
        grown = cv2.dilate(out, ker)
        cv2.copyTo(grown, todo.view(np.uint8), out)  # = np.where(todo, grown, out), faster
    out[reg == 0] = 0
    return out.astype(np.int32)


@dataclass(frozen=True)
class FragmentParams:
    """When touching regions are fragments of one object (see :func:`merge_fragments`).

    Attributes:
        jump: a boundary pixel pair is continuous when its heights differ by less than this
            (m), plus ``jump_rel`` times the larger height.
        jump_rel: height-proportional part of ``jump``.
        min_continuous: least share of continuous pairs along the shared boundary.
        min_span: the shared boundary must be at least this times the square root of the
            smaller region's area long (it spans a real part of the smaller's width: a limb's
            joint, a handle's neck; two objects that merely touch share a short stretch).
        min_solidity: least solidity (area / convex-hull area) of the union, relative to the
            mean solidity of the two parts.
        enclosed_share: a smaller region with at least this share of its outline on a larger
            one, and no higher than it, is inside it (a bowl's base inside its rim); 0 = off.
        surrounded_share: ... with at least this share, whatever its height (a cap on a
            bottle, seen from above in the middle of it).
        normal_cos: least cosine between the mean surface normals of the two sides of the
            boundary (-1 = off).
        block_solidity: two parts at least this convex, with no valley between them (normals'
            cosine above ``block_normal_cos``) and a union less convex than they are (below
            0.97 of their mean solidity), are two blocks side by side, never merged.
        block_normal_cos: see ``block_solidity``.
        wrap_share: a smaller region with at least this share of its outline on the larger,
            whose union with it is as convex as the two (``wrap_solidity``), is part of it
            whatever the depth across the boundary; 0 = off.
        wrap_solidity: see ``wrap_share``.
        appendage_aspect: a region at least this elongated (and smaller than the other)
            whose whole end meets the other is its appendage (a tool's shaft at its handle);
            0 = off.
    """

    jump: float = 0.004
    jump_rel: float = 0.02
    min_continuous: float = 0.6
    min_span: float = 0.4
    min_solidity: float = 0.75
    enclosed_share: float = 0.55
    surrounded_share: float = 0.9
    normal_cos: float = -0.5
    block_solidity: float = 0.96
    block_normal_cos: float = 0.8
    appendage_aspect: float = 3.0
    wrap_share: float = 0.4
    wrap_solidity: float = 0.97


def merge_fragments(lab: NDArray[np.int32], height: NDArray[np.float32],
                    valid: NDArray[np.bool_], cfg: FragmentParams, min_contact: int,
                    metres_per_pixel: float, rgb: NDArray[np.uint8] | None = None,
                    log: list[dict] | None = None) -> NDArray[np.int32]:
    """Merge touching regions that are fragments of one object, by geometry alone.

    Two touching regions are one object when

    * the smaller is a thin bar (``appendage_aspect``) whose whole end meets the larger: a
      tool's shaft or blade at its handle; or
    * much of the smaller's outline (``wrap_share``) lies on the larger and their union is as
      convex as they are (``wrap_solidity``): one compact object seen in pieces; or
    * the smaller is enclosed by the larger (``enclosed_share`` of its outline on it) and no
      higher than it: the inside of a container (a bowl's base inside its rim); or
    * the surface runs on across their shared boundary: most boundary pixel pairs
      (``min_continuous``) have no height jump, the mean surface normals on the two sides do
      not fold back (``normal_cos``), the boundary spans the smaller's width (``min_span``), and
      their union is about as convex as its parts (``min_solidity``): colour cut one object
      (a toy's parts, a can's lid and label).

    Args:
        lab: (H, W) int32 labels (0 = background).
        height: (H, W) heights above the table (m).
        valid: (H, W) where the height is measured.
        cfg: thresholds.
        min_contact: least shared-boundary length (pixels) of a merge.
        metres_per_pixel: the pixels' size on the table (for the surface slopes).
        rgb: (H, W, 3) the colours (for ``max_colour``), or None.
        log: when given, one dict of features per touching pair is appended (for tuning).
    """
    n = int(lab.max()) + 1
    if n <= 2:
        return lab
    # Work on the labelled pixels' bounding box only.
    rows, cols = np.flatnonzero(lab.any(axis=1)), np.flatnonzero(lab.any(axis=0))
    crop = (slice(rows[0], rows[-1] + 1), slice(cols[0], cols[-1] + 1))
    if lab[crop].size < lab.size:
        out = lab.copy()
        out[crop] = merge_fragments(np.ascontiguousarray(lab[crop]), height[crop], valid[crop],
                                    cfg, min_contact, metres_per_pixel,
                                    None if rgb is None else rgb[crop], log)
        return out
    # Boundary pixel pairs only (right and down neighbours with two different labels).
    pairs = []
    for dr, dc in ((0, 1), (1, 0)):
        la, lb = lab[: lab.shape[0] - dr, : lab.shape[1] - dc], lab[dr:, dc:]
        r, c = pixel_indices((la != lb) & (la > 0) & (lb > 0))
        pairs.append((r, c, r + dr, c + dc))
    r0 = np.concatenate([p[0] for p in pairs])
    c0 = np.concatenate([p[1] for p in pairs])
    r1 = np.concatenate([p[2] for p in pairs])
    c1 = np.concatenate([p[3] for p in pairs])
    if r0.size == 0:
        return lab
    a, b = lab[r0, c0].astype(np.int64), lab[r1, c1].astype(np.int64)
    ha, hb = height[r0, c0], height[r1, c1]
    key = np.minimum(a, b) * n + np.maximum(a, b)
    keys, inv, contact = np.unique(key, return_inverse=True, return_counts=True)
    if not (contact >= min_contact).any():
        return lab
    both = valid[r0, c0] & valid[r1, c1]
    dh = np.abs(ha - hb)
    cont = both & (dh < cfg.jump + cfg.jump_rel * np.maximum(ha, hb))
    n_both = np.bincount(inv, both.astype(np.float64), keys.size)
    n_cont = np.bincount(inv, cont.astype(np.float64), keys.size)
    frac_cont = n_cont / np.maximum(n_both, 1.0)
    # Median height step across each boundary (pairs with both heights).
    order = np.lexsort((np.where(both, dh, np.inf), inv))
    starts = np.searchsorted(inv[order], np.arange(keys.size))
    med_dh = dh[order][np.minimum(starts + (n_both // 2).astype(np.intp), dh.size - 1)]
    # Per region: area, outline length (pixels with a 4-neighbour outside it), top, mean
    # height and colour, over the labelled pixels only.
    slices = ndimage_find(lab)
    idx = np.flatnonzero(lab)
    flat = lab.ravel()[idx]
    area = np.bincount(flat, minlength=n).astype(np.float64)
    hv = np.where(valid, height, 0.0).ravel()[idx]
    vv = valid.ravel()[idx]
    mean_h = np.bincount(flat, hv, n) / np.maximum(np.bincount(flat, vv.astype(float), n), 1.0)
    top = np.zeros(n)
    o = np.lexsort((hv, flat))
    last = np.r_[flat[o][1:] != flat[o][:-1], True]
    top[flat[o][last]] = hv[o][last]
    pad = np.pad(lab, 1)
    core = pad[1:-1, 1:-1]
    edge = ((core != pad[:-2, 1:-1]) | (core != pad[2:, 1:-1]) | (core != pad[1:-1, :-2])
            | (core != pad[1:-1, 2:])) & (core > 0)
    outline = np.bincount(lab[edge], minlength=n).astype(np.float64)
    i_all, j_all = keys // n, keys % n
    chroma = np.zeros((n, 2))
    if rgb is not None:
        cols = rgb.reshape(-1, 3)[idx].astype(np.float64)
        cnt = np.maximum(area, 1.0)
        mean_c = np.stack([np.bincount(flat, cols[:, c], n) / cnt for c in range(3)], 1) + 1.0
        chroma = mean_c[:, :2] / mean_c.sum(axis=1, keepdims=True)
    hgt = np.where(valid, height, 0.0).astype(np.float32)
    merge = np.zeros(keys.size, bool)
    for k in range(keys.size):
        i, j = int(i_all[k]), int(j_all[k])
        if contact[k] < min_contact:
            continue
        small, big = (i, j) if area[i] <= area[j] else (j, i)
        share = contact[k] / max(1.0, outline[small])
        enclosed = cfg.enclosed_share > 0 and share >= cfg.enclosed_share and (
            top[small] <= top[big] + 0.003 or share >= cfg.surrounded_share)
        feats = {"i": i, "j": j, "contact": int(contact[k]), "share": float(share),
                 "cont": float(frac_cont[k]), "area_small": float(area[small]),
                 "area_big": float(area[big]), "top_small": float(top[small]),
                 "top_big": float(top[big]), "mean_small": float(mean_h[small]),
                 "mean_big": float(mean_h[big]), "enclosed": bool(enclosed),
                 "dchroma": float(np.hypot(*(chroma[i] - chroma[j]))),
                 "med_dh": float(med_dh[k])}
        ok = enclosed
        if not ok and cfg.appendage_aspect > 0 and area[small] < 0.6 * area[big]:
            aspect, width = _elongation(lab, slices, small)
            feats.update(aspect=aspect, width=width)
            # A thin bar whose whole end meets the larger region: a tool's shaft or blade at
            # its handle (a depth step between them, as between two objects, but end-on).
            ok = aspect >= cfg.appendage_aspect and contact[k] >= 0.6 * width
        if not ok and cfg.wrap_share > 0 and share >= cfg.wrap_share:
            sol_u, sol_i, sol_j, _, _ = _pair_shape(lab, slices, i, j, hgt, valid,
                                                    metres_per_pixel)
            feats.update(wrap_sol_union=sol_u)
            # Much of the smaller's outline on the larger and a union as convex as its parts:
            # one compact object seen in pieces (a toy car's body and cabin).
            ok = sol_u >= cfg.wrap_solidity * 0.5 * (sol_i + sol_j)
        if not ok and frac_cont[k] >= cfg.min_continuous and (
                contact[k] >= cfg.min_span * np.sqrt(area[small])):
            sol_u, sol_i, sol_j, ncos, nz = _pair_shape(lab, slices, i, j, hgt, valid,
                                                        metres_per_pixel)
            feats.update(sol_union=sol_u, sol_i=sol_i, sol_j=sol_j, normal_cos=ncos, nz=nz)
            mean_sol = 0.5 * (sol_i + sol_j)
            # Two convex flat-topped blocks side by side (no valley between them) whose union
            # is less convex than they are: two objects, not one cut by colour.
            blocks = (min(sol_i, sol_j) >= cfg.block_solidity and sol_u < 0.97 * mean_sol
                      and ncos >= cfg.block_normal_cos)
            ok = (sol_u >= cfg.min_solidity * mean_sol and ncos >= cfg.normal_cos
                  and not blocks)
        feats["merge"] = bool(ok)
        if log is not None:
            log.append(feats)
        merge[k] = ok
    if not merge.any():
        return lab
    return np.take(_relabel(i_all[merge], j_all[merge], n), lab)


def _relabel(ea: NDArray[np.integer], eb: NDArray[np.integer], n: int) -> NDArray[np.int32]:
    """(n,) new label of each of the labels 0..n-1 when the pairs (ea, eb) merge: the
    connected components of that graph, numbered 1, 2, ... in the order of their least label
    (label 0 stays 0 and, as a node, joins no other: the order of
    ``scipy.sparse.csgraph.connected_components`` + 1, which this replaces on a few edges)."""
    parent = list(range(n))

    def find(x: int) -> int:
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    for a, b in zip(ea.tolist(), eb.tolist()):
        ra, rb = find(a), find(b)
        if ra != rb:
            parent[max(ra, rb)] = min(ra, rb)  # a component's root is its least label
    roots = np.empty(n, np.int32)
    comp_of_root: dict[int, int] = {}
    for x in range(n):
        r = find(x)
        if r not in comp_of_root:
            comp_of_root[r] = len(comp_of_root)
        roots[x] = comp_of_root[r] + 1
    roots[0] = 0
    return roots


def ndimage_find(lab: NDArray[np.int32]) -> list:
    """Bounding slices of every label (index = label - 1)."""
    return ndimage.find_objects(lab)


def _elongation(lab: NDArray[np.int32], slices: list, i: int) -> tuple[float, float]:
    """Aspect ratio (long / short side of the minimum-area rectangle) and short side (pixels)
    of region ``i``."""
    sl = slices[i - 1]
    pts = cv2.findNonZero((lab[sl] == i).view(np.uint8))
    if pts is None or len(pts) < 3:
        return 1.0, 1.0
    (_, _), (w, h), _ = cv2.minAreaRect(pts)
    lo, hi = sorted((max(w, 1.0), max(h, 1.0)))
    return float(hi / lo), float(lo)


def _solidity(mask: NDArray[np.bool_]) -> float:
    pts = cv2.findNonZero(mask.view(np.uint8))
    if pts is None or len(pts) < 3:
        return 1.0
    hull = cv2.convexHull(pts)
    return float(np.count_nonzero(mask) / max(1.0, cv2.contourArea(hull) + 0.5 * len(hull)))


def _pair_shape(lab: NDArray[np.int32], slices: list, i: int, j: int, height: NDArray,
                valid: NDArray[np.bool_], metres_per_pixel: float,
                ) -> tuple[float, float, float, float, float]:
    """Solidity of the union of regions i and j and of each, the cosine between their mean
    surface normals within 3 pixels of their shared boundary, and the smaller of the two
    normals' vertical components."""
    si, sj = slices[i - 1], slices[j - 1]
    rs = slice(min(si[0].start, sj[0].start), max(si[0].stop, sj[0].stop))
    cs = slice(min(si[1].start, sj[1].start), max(si[1].stop, sj[1].stop))
    sub = lab[rs, cs]
    mi, mj = sub == i, sub == j
    near_i = mi & cv2.dilate(mj.view(np.uint8), np.ones((7, 7), np.uint8)).view(bool)
    near_j = mj & cv2.dilate(mi.view(np.uint8), np.ones((7, 7), np.uint8)).view(bool)
    v = valid[rs, cs]
    gy, gx = np.gradient(height[rs, cs], np.float32(metres_per_pixel))
    normals = []
    for near in (near_i & v, near_j & v):
        if not near.any():
            return _solidity(mi | mj), _solidity(mi), _solidity(mj), 1.0, 0.0
        nv = np.array([-gx[near].mean(), -gy[near].mean(), 1.0])
        normals.append(nv / np.linalg.norm(nv))
    return (_solidity(mi | mj), _solidity(mi), _solidity(mj),
            float(normals[0] @ normals[1]), float(min(normals[0][2], normals[1][2])))

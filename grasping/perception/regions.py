"""Region operations of the geometric segmenter on a label image (0 = background): growing
labels over cut pixels, and merging regions that belong to one object."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components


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
    a = np.concatenate([lab[:, :-1].ravel(), lab[:-1, :].ravel()])
    b = np.concatenate([lab[:, 1:].ravel(), lab[1:, :].ravel()])
    sel = (a > 0) & (b > 0) & (a != b)
    if not sel.any():
        return lab
    lo, hi = np.minimum(a[sel], b[sel]).astype(np.int64), np.maximum(a[sel], b[sel])
    keys, contact = np.unique(lo * n + hi, return_counts=True)
    idx = np.flatnonzero(lab)
    flat = lab.ravel()[idx]
    cols = rgb.reshape(-1, 3)[idx].astype(np.float64)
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
    graph = coo_matrix((np.ones(ea.size), (ea, eb)), shape=(n, n))
    _, comp = connected_components(graph, directed=False)
    roots = comp.astype(np.int32) + 1
    roots[0] = 0
    return roots[lab]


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
        out = np.where(todo, grown, out)
    out[reg == 0] = 0
    return out.astype(np.int32)

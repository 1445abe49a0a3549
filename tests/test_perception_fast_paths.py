"""The fast paths of detection give the same results as the straightforward code they replace.

Each reference below is the earlier implementation (whole-image label and height maps, scipy's
graph components, fancy indexing, np.cross), kept here only to check that the faster code
decides and measures exactly the same: masks equal, grasps and scores equal.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from grasping.perception import DetectionConfig, detect, geometric, quality, regions
from grasping.perception.geometric import (
    GeometricSegmenter,
    GeometricSegmenterConfig,
    _min_height,
    table_noise,
)
from grasping.perception.plane import Plane, height_map, heights_crop, pixel_rays
from grasping.perception.regions import MergeParams, merge_regions
from grasping.perception.segmentation import Segmentation
from scenes.synthetic import make_scene
from teleograsp.core.errors import InvalidInputError
from teleograsp.core.frame import CameraIntrinsics
from teleograsp.core.transforms import check_transform, make_T, topdown_R


def _components_reference(ea: np.ndarray, eb: np.ndarray, n: int) -> np.ndarray:
    graph = coo_matrix((np.ones(ea.size), (ea, eb)), shape=(n, n))
    _, comp = connected_components(graph, directed=False)
    roots = comp.astype(np.int32) + 1
    roots[0] = 0
    return roots


@pytest.mark.parametrize("seed", range(20))
def test_relabel_matches_scipy_components(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 40))
    m = int(rng.integers(0, 2 * n))
    ea, eb = rng.integers(1, n, m), rng.integers(1, n, m)
    got = regions._relabel(ea, eb, n)
    assert got.dtype == np.int32
    np.testing.assert_array_equal(got, _components_reference(ea, eb, n))


def _merge_regions_reference(lab: np.ndarray, rgb: np.ndarray, cfg: MergeParams,
                             min_contact: int, min_area: int) -> np.ndarray:
    """merge_regions as first written (whole-image pairs, scipy components, fancy index)."""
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
    tmax, tmin = np.maximum(tot[i], tot[j]), np.minimum(tot[i], tot[j])
    same = (np.hypot(*(chroma[i] - chroma[j]).T) < cfg.merge_chroma) & (
        tmax < cfg.merge_intensity_ratio * tmin)
    dh = np.abs((hue[i] - hue[j] + 180.0) % 360.0 - 180.0)
    shade = (np.minimum(sat[i], sat[j]) > 0.25) & (dh < cfg.merge_hue_deg)
    merge = (contact >= min_contact) & (same | shade)
    src, dst, c2 = np.r_[i, j], np.r_[j, i], np.r_[contact, contact]
    small = cnt[src] < min_area
    src, dst, c2 = src[small], dst[small], c2[small]
    order = np.lexsort((-c2, src))
    src, dst = src[order], dst[order]
    first = np.r_[True, src[1:] != src[:-1]] if src.size else np.zeros(0, bool)
    ea, eb = np.r_[i[merge], src[first]], np.r_[j[merge], dst[first]]
    return _components_reference(ea, eb, n)[lab]


@pytest.mark.parametrize("seed", range(8))
def test_merge_regions_matches_reference(seed: int) -> None:
    rng = np.random.default_rng(seed)
    # Blocks of labels with a few colours (so some touching regions merge), holes of 0.
    lab = np.kron(rng.integers(0, 12, (12, 16)), np.ones((8, 8), np.int64)).astype(np.int32)
    palette = rng.integers(0, 256, (4, 3))
    rgb = palette[rng.integers(0, 4, 13)][lab].astype(np.uint8)
    rgb = np.clip(rgb + rng.integers(-6, 7, rgb.shape), 0, 255).astype(np.uint8)
    got = merge_regions(lab, rgb, MergeParams(), 4, 80)
    np.testing.assert_array_equal(got, _merge_regions_reference(lab, rgb, MergeParams(), 4, 80))


def test_height_map_subsets_match_the_whole_map() -> None:
    rng = np.random.default_rng(3)
    k = CameraIntrinsics(64, 48, 60.0, 61.0, 31.5, 23.5)
    depth = (0.4 + 0.1 * rng.random((48, 64))).astype(np.float32)
    n = np.array([0.05, -0.1, -1.0])
    plane = Plane(n / np.linalg.norm(n), 0.45, 1.0)
    full = height_map(depth, k, plane)
    for step in (2, 3, 6):
        np.testing.assert_array_equal(height_map(depth, k, plane, step), full[::step, ::step])
    rx, ry = pixel_rays(k)
    rs, cs = slice(5, 31), slice(7, 60)
    np.testing.assert_array_equal(heights_crop(depth[rs, cs], rx[:, cs], ry[rs, :], plane),
                                  full[rs, cs])


class _ReferenceSegmenter(GeometricSegmenter):
    """The full-resolution stage as first written: a whole-image label map, the whole height
    map, the plane test on every labelled pixel, every instance's median depth."""

    def _instances(self, lab, s, frame, plane, noise_px, min_area_z2, info):
        cfg = self.config
        depth, hw = frame.depth, frame.shape
        valid = depth > 0
        lab_full = np.zeros(hw, np.uint16)
        up = lab.astype(np.uint16).repeat(s, axis=0).repeat(s, axis=1)
        lab_full[: up.shape[0], : up.shape[1]] = up[: hw[0], : hw[1]]
        height = height_map(depth, frame.intrinsics, plane)
        assert table_noise(height, depth, valid, cfg.min_height, step=3 * s) == noise_px
        flat = lab_full.reshape(-1)
        sel = np.flatnonzero(flat)
        d_sel, h_sel = depth.reshape(-1)[sel], height.reshape(-1)[sel]
        not_fg = (d_sel > 0) & ((h_sel <= _min_height(d_sel, noise_px, cfg.noise_k_low, cfg))
                                | (h_sel >= cfg.max_height))
        flat[sel[not_fg]] = 0
        masks, boxes, scores = [], [], []
        for i, sl in enumerate(ndimage.find_objects(lab), start=1):
            if sl is None:
                continue
            sl = (slice(sl[0].start * s, min(hw[0], sl[0].stop * s)),
                  slice(sl[1].start * s, min(hw[1], sl[1].stop * s)))
            m = lab_full[sl] == i
            d = depth[sl][m]
            d = d[d > 0]
            z = float(np.median(d)) if d.size else 0.0
            if np.count_nonzero(m) < max(1.0, min_area_z2 / max(z * z, 1e-6)) or not d.size:
                continue
            full = np.zeros(hw, bool)
            full[sl] = m
            masks.append(full)
            rows, cols = np.flatnonzero(full.any(axis=1)), np.flatnonzero(full.any(axis=0))
            boxes.append((cols[0], rows[0], cols[-1] + 1, rows[-1] + 1))
            scores.append(0.5 + 0.5 * np.count_nonzero(full & valid) / np.count_nonzero(full))
        return Segmentation(np.asarray(masks, bool).reshape(-1, *hw), np.asarray(boxes, float),
                            np.asarray(scores), None, None, info)


@pytest.mark.parametrize("seed", range(4))
def test_segmenter_masks_match_whole_image_reference(seed: int) -> None:
    frame = make_scene(seed, 5, noise_std=0.002).frame
    fast = GeometricSegmenter().segment(frame)
    ref = _ReferenceSegmenter().segment(frame)
    assert len(fast) == len(ref) > 0
    np.testing.assert_array_equal(fast.masks, ref.masks)
    np.testing.assert_array_equal(fast.boxes, ref.boxes)
    np.testing.assert_array_equal(fast.scores, ref.scores)


def _collides_reference(model, R, t, w_open, w_contact, geo, cfg):
    """The collision check as first written (fancy indexing, both passes on every
    candidate, np.clip of the cells)."""
    u, part, pad, moving = quality._part_samples()
    hit = np.zeros(R.shape[0], bool)
    if R.shape[0] == 0:
        return hit
    Rt = np.transpose(R, (0, 2, 1)).astype(np.float32)
    t32 = t.astype(np.float32)
    for widths, sel in ((w_open, None), (w_contact, moving & ~pad)):
        boxes = quality._boxes_at(geo, widths)
        lo, size = boxes[:, :, 0].copy(), boxes[:, :, 1] - boxes[:, :, 0]
        if sel is None:
            lo[:, :2, 2] -= cfg.sweep
            size[:, :2, 2] += cfg.sweep
            pi, us = part, u
        else:
            pi, us = part[sel], u[sel]
        loc = lo[:, pi] + us[None] * size[:, pi]
        pw = np.matmul(loc.astype(np.float32), Rt) + t32[:, None, :]
        hq = model.heights(pw)
        fx = (pw[..., 0] - float(model.origin[0])) / model.cell
        fy = (pw[..., 1] - float(model.origin[1])) / model.cell
        ny, nx = model.height.shape
        inside = (fx >= 0) & (fx < nx) & (fy >= 0) & (fy < ny)
        ix = np.clip(fx.astype(np.intp), 0, nx - 1)
        iy = np.clip(fy.astype(np.intp), 0, ny - 1)
        bad = (hq < cfg.table_clearance) | (
            inside & (hq < model.height[iy, ix] - cfg.surface_tol))
        hit |= bad.any(axis=1)
    return hit


def _grasps(result) -> list:
    return [[(g.T_world_tcp, g.width, g.score, repr(g.info)) for g in d.candidates]
            + [d.rejection] for d in result.detections]


@pytest.mark.parametrize("seed", range(3))
def test_candidate_search_matches_reference_collision_check(
        seed: int, monkeypatch: pytest.MonkeyPatch) -> None:
    frame = make_scene(10 + seed, 5, noise_std=0.002).frame
    fast = detect(frame, config=DetectionConfig())
    monkeypatch.setattr(quality, "_collides", _collides_reference)
    ref = detect(frame, config=DetectionConfig())
    assert any(d.candidates for d in ref.detections)
    for a, b in zip(_grasps(fast), _grasps(ref), strict=True):
        assert len(a) == len(b)
        for x, y in zip(a, b, strict=True):
            if isinstance(x, tuple):
                np.testing.assert_array_equal(x[0], y[0])
                assert x[1:] == y[1:]
            else:
                assert x == y
    assert [d.mask.tobytes() for d in fast.detections] == [
        d.mask.tobytes() for d in ref.detections]


def test_topdown_R_is_the_cross_product_frame() -> None:
    for yaw in np.r_[np.linspace(-7.0, 7.0, 301), 0.0, -0.0, np.pi, -np.pi / 2]:
        x = np.array([np.cos(yaw), np.sin(yaw), 0.0])
        z = np.array([0.0, 0.0, -1.0])
        ref = np.stack([x, np.cross(z, x), z], axis=1)
        got = topdown_R(float(yaw))
        np.testing.assert_allclose(got, ref, rtol=0.0, atol=1e-15)  # libm vs numpy cos: 1 ulp
        assert np.array_equal(got == 0.0, ref == 0.0)


@pytest.mark.parametrize("bad, what", [
    (np.full((4, 4), np.nan), "NaN or inf"),
    (np.diag([1.0, 1.0, 2.0, 1.0]), "not orthonormal"),
    (np.diag([1.0, 1.0, -1.0, 1.0]), "not orthonormal"),
    (np.r_[np.eye(4)[:3], [[0.0, 0.0, 1.0, 1.0]]], "last row"),
    (np.eye(3), "4x4"),
])
def test_check_transform_still_names_what_is_wrong(bad: np.ndarray, what: str) -> None:
    with pytest.raises(InvalidInputError, match=what):
        check_transform(bad, "T_x")
    T = make_T(topdown_R(0.3), [0.1, 0.2, 0.3])
    np.testing.assert_array_equal(check_transform(T), T)


def _cores_reference(rgb, height, depth, valid, focal, cfg, cc, stats):
    """The cuts on the whole image at once, as first written."""
    return (cc > 0) & ~geometric._edge_maps(rgb, height, depth, valid, focal, cfg) & valid


@pytest.mark.parametrize("seed, wall_slope", [(0, 0.0), (1, 0.0), (2, 1.5), (3, 1.5)])
def test_cuts_per_foreground_part_match_whole_image(
        seed: int, wall_slope: float, monkeypatch: pytest.MonkeyPatch) -> None:
    frame = make_scene(20 + seed, 6, noise_std=0.002).frame
    cfg = GeometricSegmenterConfig(wall_slope=wall_slope)
    fast = GeometricSegmenter(cfg).segment(frame)
    monkeypatch.setattr(geometric, "_cores", _cores_reference)
    ref = GeometricSegmenter(cfg).segment(frame)
    assert len(fast) == len(ref) > 0
    np.testing.assert_array_equal(fast.masks, ref.masks)


def test_cross_rows_is_np_cross() -> None:
    rng = np.random.default_rng(5)
    for n in (0, 1, 7, 85):
        a, b = rng.normal(size=3), rng.normal(size=(n, 3))
        assert quality._cross_rows(a, b).tobytes() == np.cross(a[None], b).tobytes()


def _pinch_reference(c, s, size, top_z, cfg):
    """The edge pinches as first written: one 4 x 4 pose at a time."""
    from teleograsp.core.transforms import rot_y

    long_ = np.array([-s[1], s[0]])
    sides = ((s, 0.5 * size[1], 0.5 * size[0]), (-s, 0.5 * size[1], 0.5 * size[0]),
             (long_, 0.5 * size[0], 0.5 * size[1]), (-long_, 0.5 * size[0], 0.5 * size[1]))
    out = []
    for tilt in cfg.pinch_tilts_deg:
        Ry = rot_y(-np.deg2rad(tilt))
        for e, half_e, half_edge in sides:
            R = topdown_R(float(np.arctan2(e[1], e[0]))) @ Ry
            edge_dir = np.array([-e[1], e[0]])
            for f in cfg.pinch_along:
                if f != 0.0 and half_edge < 0.03:
                    continue
                corner = np.r_[c + half_e * e + f * (half_edge - 0.015) * edge_dir, top_z]
                for depth in cfg.pinch_depths:
                    T = np.eye(4)
                    T[:3, :3] = R
                    T[:3, 3] = corner + depth * R[:, 2]
                    out.append(T)
    return np.asarray(out)


@pytest.mark.parametrize("seed", range(6))
def test_edge_pinches_match_one_pose_at_a_time(seed: int) -> None:
    from grasping.perception.candidates import CandidateConfig, candidate_poses

    rng = np.random.default_rng(seed)
    c = rng.uniform(-0.2, 0.4, 2)
    s = rng.normal(size=2)
    s /= np.linalg.norm(s)
    size = np.sort(rng.uniform(0.02, 0.2, 2))[::-1]
    cfg = CandidateConfig()
    P, kinds = candidate_poses(c, s, size, 0.05, 0.01, 0.03, cfg, topdown=False, pinch=True)
    assert set(kinds) == {"pinch"}
    s_unit = s / max(1e-12, float(np.linalg.norm(s)))  # as candidate_poses normalises it
    assert P.tobytes() == _pinch_reference(c, s_unit, size, 0.01 + 0.05, cfg).tobytes()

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
from teleograsp.core.transforms import check_transform, make_T, rot_y, topdown_R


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


def _model(seed: int) -> quality.CloudModel:
    rng = np.random.default_rng(seed)
    pts = np.c_[rng.uniform(0.3, 0.5, (600, 2)), rng.uniform(0.0, 0.08, 600)]
    return quality.build_model(pts, np.array([0.0, 0.0, 1.0, 0.0]))


@pytest.mark.parametrize("seed", range(4))
def test_flat_cells_match_the_fields_fancy_indexing(seed: int) -> None:
    model = _model(seed)
    rng = np.random.default_rng(10 + seed)
    p = rng.uniform(0.25, 0.55, (7, 11, 3)).astype(np.float32)  # some outside the field
    iy, ix, inside = model.lookup(p)
    cell, inside_c = model.cells(p)
    np.testing.assert_array_equal(inside_c, inside)
    assert np.take(model.height.ravel(), cell).tobytes() == model.height[iy, ix].tobytes()
    for field in (model.normals, model.wall_normals):
        got = np.take(field.reshape(-1, 3), cell, axis=0)
        assert got.tobytes() == field[iy, ix].tobytes()


def _contact_normals_reference(model, iy, ix, hq, ci, ri, k, k_out):
    """The contact normals as first written: fancy indexing of the 2-D fields."""
    cy, cx = iy[ci, ri, k], ix[ci, ri, k]
    h_out = model.height[iy[ci, ri, k_out], ix[ci, ri, k_out]]
    through_wall = (h_out < hq[ci, ri, k])[..., None]
    return np.where(through_wall, model.wall_normals[cy, cx], model.normals[cy, cx])


@pytest.mark.parametrize("seed", range(4))
def test_contact_normals_match_fancy_indexing(seed: int) -> None:
    model = _model(seed)
    rng = np.random.default_rng(20 + seed)
    p = rng.uniform(0.28, 0.52, (6, 12, 29, 3)).astype(np.float32)
    iy, ix, _ = model.lookup(p)
    cell, _ = model.cells(p)
    hq = model.heights(p)
    ci, ri = np.arange(6)[:, None], np.arange(12)[None, :]
    k = rng.integers(0, 29, (6, 12))
    k_out = np.clip(k + rng.choice([-1, 1], (6, 12)), 0, 28)
    got = quality._contact_normals(model, cell, hq, ci, ri, k, k_out)
    ref = _contact_normals_reference(model, iy, ix, hq, ci, ri, k, k_out)
    assert got.tobytes() == ref.tobytes()


def test_evaluate_names_a_reason_for_every_rejection() -> None:
    frame = make_scene(12, 5, noise_std=0.002).frame
    calls = []
    real = quality.evaluate

    def spy(*args, **kwargs):
        ev = real(*args, **kwargs)
        calls.append(ev)
        return ev

    from grasping.perception import candidates

    mp = pytest.MonkeyPatch()
    mp.setattr(candidates, "evaluate", spy)
    try:
        detect(frame, config=DetectionConfig())
    finally:
        mp.undo()
    assert calls
    for ev in calls:
        assert set(ev.reason) <= set(quality.REASONS)
        for q, r in zip(ev.quality, ev.reason, strict=True):
            assert (q > 0.0) == (r == "")


def _grow_labels_reference(lab, region, iterations=4):
    """grow_labels as first written (np.where for each dilation)."""
    import cv2

    out = lab.astype(np.uint16)
    ker = np.ones((3, 3), np.uint8)
    for _ in range(iterations):
        todo = (out == 0) & region
        if not todo.any():
            break
        out = np.where(todo, cv2.dilate(out, ker), out)
    out[~region] = 0
    return out.astype(np.int32)


@pytest.mark.parametrize("seed", range(6))
def test_grow_labels_matches_np_where(seed: int) -> None:
    rng = np.random.default_rng(seed)
    lab = np.kron(rng.integers(0, 6, (10, 14)), np.ones((6, 6), np.int64)).astype(np.int32)
    lab[rng.random(lab.shape) < 0.3] = 0  # cut pixels to hand out
    grown = np.asarray(ndimage.binary_dilation(lab > 0, iterations=2), bool)
    region = grown & (rng.random(lab.shape) < 0.9)
    np.testing.assert_array_equal(regions.grow_labels(lab, region),
                                  _grow_labels_reference(lab, region))


def _table_noise_reference(height, depth, valid, band, step=3):
    """table_noise as first written (the median always computed)."""
    h, z = height[::step, ::step], depth[::step, ::step]
    on = valid[::step, ::step] & (np.abs(h) < band)
    if not on.any():
        return 0.0
    z_sq = np.square(z[on])
    r = h[on] / z_sq
    c = float(np.sqrt(np.mean(np.square(r))))
    if 4.0 * c * float(np.median(z_sq)) < band:
        r = r[np.abs(r) < 4.0 * c]
        c = float(np.sqrt(np.mean(np.square(r)))) if r.size else c
    return c


@pytest.mark.parametrize("noise", [1e-4, 4e-4, 6e-4, 8e-4, 2e-3])
@pytest.mark.parametrize("seed", range(3))
def test_table_noise_matches_the_median_rule(noise: float, seed: int) -> None:
    rng = np.random.default_rng(seed)
    depth = rng.uniform(0.3, 0.9, (60, 80)).astype(np.float32)  # the median decides some
    depth[rng.random(depth.shape) < 0.1] = 0.0
    height = (noise * rng.standard_normal(depth.shape)).astype(np.float32)
    for band in (0.0025, 0.004):
        got = table_noise(height, depth, depth > 0, band)
        assert got == _table_noise_reference(height, depth, depth > 0, band)


def _valid_share_reference(d, s):
    import cv2

    vf = cv2.threshold(d, 0.0, 1.0, cv2.THRESH_BINARY)[1]
    return cv2.resize(vf, (d.shape[1] // s, d.shape[0] // s), interpolation=cv2.INTER_AREA)


@pytest.mark.parametrize("s", [2, 3, 4])
def test_downsampled_depth_matches_inter_area_of_the_valid_mask(s: int) -> None:
    import cv2

    frame = make_scene(30 + s, 4, noise_std=0.002).frame
    rng = np.random.default_rng(s)
    depth = frame.depth.copy()
    depth[rng.random(depth.shape) < 0.2] = 0.0  # holes, some whole blocks
    depth[100:140, 200:260] = 0.0
    from teleograsp.core.frame import RGBDFrame

    f = RGBDFrame(frame.rgb, depth, frame.intrinsics, frame.T_world_camera)
    got, _, _ = geometric._downsample(f, s)
    h, w = (depth.shape[0] // s) * s, (depth.shape[1] // s) * s
    d = f.depth[:h, :w]
    size = (w // s, h // s)
    dsum = cv2.resize(d, size, interpolation=cv2.INTER_AREA)
    ref = np.asarray(dsum / np.maximum(_valid_share_reference(d, s), np.float32(1e-6)),
                     np.float32)
    v_s = (ref > 0).astype(np.float32)
    nsum, ncount = cv2.blur(ref, (3, 3)), cv2.blur(v_s, (3, 3))
    holes = (v_s == 0) & (ncount >= 3.0 / 9.0)
    ref[holes] = nsum[holes] / ncount[holes]
    assert got.tobytes() == ref.tobytes()


def _keypoint_depths_reference(frame, mask, uv, radius, fallback):
    """keypoint_depths as first written: one window at a time."""
    from grasping.perception.initial_grasp import fast_median

    h, w = mask.shape
    out = np.full(len(uv), fallback)
    for i, (u, v) in enumerate(np.asarray(uv)):
        u0, v0 = int(round(u)), int(round(v))
        sl = (slice(max(0, v0 - radius), min(h, v0 + radius + 1)),
              slice(max(0, u0 - radius), min(w, u0 + radius + 1)))
        d = frame.depth[sl]
        vals = d[mask[sl] & (d > 0)]
        if vals.size:
            out[i] = fast_median(vals)
    return out


@pytest.mark.parametrize("seed", range(6))
def test_keypoint_depths_match_one_window_at_a_time(seed: int) -> None:
    from grasping.perception.initial_grasp import keypoint_depths

    frame = make_scene(40 + seed, 3, noise_std=0.002).frame
    rng = np.random.default_rng(seed)
    h, w = frame.shape
    mask = np.zeros((h, w), bool)
    mask[100:300, 150:420] = rng.random((200, 270)) < 0.7
    # Inside, on the mask's edge, at the image's borders and corners (clipped windows), far
    # from the mask (no depth: the fallback), half-way pixels (round half to even).
    uv = np.r_[rng.uniform([150, 100], [420, 300], (6, 2)), [[0.0, 0.0], [w - 1.0, h - 1.0],
               [2.5, 200.0], [300.5, 99.5], [10.0, 10.0], [419.6, 299.4], [639.2, 3.7]]]
    for radius in (0, 1, 4):
        got = keypoint_depths(frame, mask, uv, radius, 0.123)
        ref = _keypoint_depths_reference(frame, mask, uv, radius, 0.123)
        assert got.tobytes() == ref.tobytes()
        nan = keypoint_depths(frame, mask, uv, radius, np.nan)  # the fallback left to fill
        np.testing.assert_array_equal(np.isnan(nan), ref == 0.123)


@pytest.mark.parametrize("seed", range(6))
def test_components_boxes_and_areas_match_opencv_statistics(seed: int) -> None:
    import cv2

    rng = np.random.default_rng(seed)
    img = (ndimage.uniform_filter(rng.random((120, 160)), 5) > 0.55).astype(np.uint8)
    img[rng.random(img.shape) < 0.01] = 1  # single pixels
    n, lab, stats, _ = cv2.connectedComponentsWithStats(img, connectivity=4)
    n2, lab2 = cv2.connectedComponents(img, connectivity=4)
    assert n2 == n
    np.testing.assert_array_equal(lab2, lab)
    lab2 = np.asarray(lab2, np.int32)
    for c, box in enumerate(ndimage.find_objects(lab2), start=1):
        rows, cols = box
        assert (cols.start, rows.start, cols.stop - cols.start, rows.stop - rows.start) == tuple(
            int(v) for v in stats[c, :4])
    area = np.bincount(lab2[img > 0], minlength=n)
    np.testing.assert_array_equal(area[1:], stats[1:, cv2.CC_STAT_AREA])


def _topdown_reference(c, s, size, top_z, table_z, paper_depth, cfg):
    """The top-down candidates as first written inside candidate_poses."""
    from robots.xarm6 import constants as C

    long_ = np.array([-s[1], s[0]])
    yaw0 = float(np.arctan2(s[1], s[0]))
    yaws = yaw0 + np.deg2rad(np.asarray(cfg.yaw_offsets_deg, float))
    x = np.stack([np.cos(yaws), np.sin(yaws)], axis=1)
    along = np.stack([-x[:, 1], x[:, 0]], axis=1)
    half_along = 0.5 * (np.abs(along @ long_) * size[0] + np.abs(along @ s) * size[1])
    across = np.abs(x @ long_) * size[0] + np.abs(x @ s) * size[1]
    fits = across <= C.GRIPPER_STROKE
    yaw_ok = fits if fits.any() else np.ones_like(fits)
    fr = np.asarray(cfg.along_fractions, float)
    keep_f = ((fr[None, :] == 0.0) | (half_along[:, None] >= 0.025)) & yaw_ok[:, None]
    depth = np.maximum(0.008, paper_depth + np.asarray(cfg.depth_offsets, float))
    z = np.maximum(top_z - depth, table_z + 0.004)
    keep = np.broadcast_to(keep_f[:, :, None], (yaws.size, fr.size, depth.size)) & (
        (fr[None, :, None] == 0.0) | (np.arange(depth.size)[None, None, :] == 0))
    yi, fi, di = np.nonzero(keep)
    xy = c + (fr[fi] * np.maximum(0.0, half_along[yi] - 0.012))[:, None] * along[yi]
    T = np.zeros((yi.size, 4, 4))
    T[:, 3, 3] = 1.0
    T[:, 0, 0], T[:, 1, 0] = x[yi, 0], x[yi, 1]
    T[:, 0, 1], T[:, 1, 1] = x[yi, 1], -x[yi, 0]
    T[:, 2, 2] = -1.0
    T[:, :2, 3] = xy
    T[:, 2, 3] = z[di]
    return T


@pytest.mark.parametrize("seed", range(8))
def test_topdown_candidates_match_reference(seed: int) -> None:
    from grasping.perception.candidates import CandidateConfig, candidate_poses

    rng = np.random.default_rng(seed)
    c, s = rng.uniform(-0.2, 0.4, 2), rng.normal(size=2)
    s /= np.linalg.norm(s)
    size = np.sort(rng.uniform(0.01, 0.25, 2))[::-1]
    cfg = CandidateConfig()
    P, kinds = candidate_poses(c, s, size, 0.05, 0.01, 0.03, cfg)
    s_unit = s / max(1e-12, float(np.linalg.norm(s)))  # as candidate_poses normalises it
    td = _topdown_reference(c, s_unit, size, 0.01 + 0.05, 0.01, 0.03, cfg)
    assert kinds[: td.shape[0]] == ["topdown"] * td.shape[0]
    assert P[: td.shape[0]].tobytes() == td.tobytes()
    pinch, pk = candidate_poses(c, s, size, 0.05, 0.01, 0.03, cfg, topdown=False)
    assert P[td.shape[0]:].tobytes() == pinch.tobytes() and kinds[td.shape[0]:] == pk


def _table_lack_reference(model, T_world_tcp, width, qcfg):
    """table_lack as first written: one grasp at a time."""
    from grasping.perception.candidates import TABLE_NOISE
    from robots.xarm6.gripper import gripper_geometry

    geo = gripper_geometry()
    w_pick = np.minimum(np.asarray(width, np.float64) + qcfg.open_margin, qcfg.max_width)
    T = np.asarray(T_world_tcp, np.float64)
    lack = np.empty(len(T))
    for i in range(len(T)):
        corners = geo.corners_at(float(w_pick[i])) @ T[i, :3, :3].T + T[i, :3, 3]
        lack[i] = qcfg.table_clearance + TABLE_NOISE - float(model.heights(corners).min())
    return lack


@pytest.mark.parametrize("seed", range(4))
def test_table_lack_matches_one_grasp_at_a_time(seed: int) -> None:
    from grasping.perception.candidates import CandidateConfig, candidate_poses, table_lack

    model = _model(seed)
    rng = np.random.default_rng(50 + seed)
    s = rng.normal(size=2)
    P, _ = candidate_poses(rng.uniform(0.35, 0.45, 2), s, np.array([0.12, 0.06]), 0.05, 0.0,
                           0.02, CandidateConfig(), topdown=True, pinch=True)
    # Openings across the whole stroke, tabulated ones and beyond it (clipped) included.
    geo_w = quality.gripper_geometry().widths
    w = np.r_[rng.uniform(0.0, 0.09, P.shape[0] - 3), geo_w[0], geo_w[-1], 0.2]
    qcfg = quality.QualityConfig()
    got = table_lack(model, P, w, qcfg)
    assert got.tobytes() == _table_lack_reference(model, P, w, qcfg).tobytes()
    assert table_lack(model, P[:0], w[:0], qcfg).shape == (0,)
    for k in range(3):  # one grasp at a time, as the refined candidates are checked
        one = table_lack(model, P[k:k + 1], w[k:k + 1], qcfg)
        assert one.tobytes() == got[k:k + 1].tobytes()


def _refine_reference(points_world, T, width, cfg):
    """_refine as first written (the points' offset from the TCP by broadcasting)."""
    R, t = T[:3, :3], T[:3, 3]
    p = (points_world - t) @ R
    sel = (np.abs(p[:, 1]) <= 0.0145) & (p[:, 2] > -0.05) & (p[:, 2] < 0.003) & (
        np.abs(p[:, 0]) < 0.5 * width)
    if np.count_nonzero(sel) < 5:
        return T, width
    x = p[sel, 0]
    lo, hi = float(x.min()), float(x.max())
    w = float(min(width, hi - lo + cfg.width_margin))
    shift = 0.5 * (lo + hi)
    if abs(shift) + 0.5 * w > 0.5 * width:
        return T, width
    T2 = T.copy()
    T2[:3, 3] = t + shift * R[:, 0]
    return T2, w


@pytest.mark.parametrize("seed", range(6))
def test_refine_matches_reference(seed: int) -> None:
    """All candidates at once, each on the x-sorted slice of the cloud within its band's reach
    (top-down and tilted, openings across the stroke): the same poses and openings as each on
    the whole cloud."""
    from grasping.perception.candidates import SortedCloud, _refine

    rng = np.random.default_rng(60 + seed)
    # Small blocks (1-4 cm) about the candidates: the openings narrow onto them.
    blocks = [np.r_[0.3 + 0.1 * (k % 3), 0.3 + 0.1 * (k // 3), 0.0]
              + rng.uniform(-0.5, 0.5, (400, 3)) * rng.uniform(0.01, 0.04, 3) + [0, 0, 0.02]
              for k in range(6)]
    pts = np.concatenate(blocks)
    cfg = quality.QualityConfig()
    Ts, ws = [], []
    for k, yaw in enumerate(rng.uniform(-np.pi, np.pi, 8)):
        xy = blocks[k % len(blocks)].mean(axis=0)[:2] + rng.uniform(-0.005, 0.005, 2)
        T = make_T(topdown_R(float(yaw)), [*xy, 0.01])
        Ts.append(T)
        tilted = T.copy()
        tilted[:3, :3] = T[:3, :3] @ rot_y(float(rng.uniform(-1.2, 1.2)))
        Ts.append(tilted)
        ws += [0.08, float(rng.uniform(0.01, 0.085))]
    far = make_T(topdown_R(0.3), [0.9, 0.9, 0.03])  # no point near: unchanged
    T_all, w_all = np.stack([*Ts, far]), np.array([*ws, 0.05])
    got, w = _refine(SortedCloud.of(pts), T_all, w_all, cfg)
    assert got.shape == T_all.shape and w.shape == w_all.shape
    changed = 0
    for k in range(len(T_all)):
        ref, w_ref = _refine_reference(pts, T_all[k], float(w_all[k]), cfg)
        assert got[k].tobytes() == ref.tobytes() and w[k] == w_ref
        changed += w_ref != w_all[k]
    assert changed >= 4  # the test reaches the narrowing
    assert got[-1].tobytes() == far.tobytes() and w[-1] == 0.05


@pytest.mark.parametrize("shape", [(7, 12, 29), (5, 536), (1, 3), (0, 4)])
def test_add_per_row_is_the_broadcast_sum(shape: tuple[int, ...]) -> None:
    rng = np.random.default_rng(len(shape) + shape[-1])
    p = rng.normal(size=(*shape, 3)).astype(np.float32)
    t = rng.normal(size=(shape[0], 3)).astype(np.float32)
    ref = p + t.reshape(shape[0], *([1] * (len(shape) - 1)), 3)
    quality._add_per_row(p, t)
    assert p.tobytes() == ref.tobytes()


def _collision_samples_reference(geo, widths, sweep):
    """The gripper's samples (C, P, 3) in the TCP frame as first gathered: fancy indexing of
    every part's box per sample."""
    u, part, _, _ = quality._part_samples()
    boxes = quality._boxes_at(geo, widths)
    lo, size = boxes[:, :, 0].copy(), boxes[:, :, 1] - boxes[:, :, 0]
    lo[:, :2, 2] -= sweep
    size[:, :2, 2] += sweep
    return lo[:, part] + u[None] * size[:, part]


@pytest.mark.parametrize("seed", range(4))
def test_collides_matches_the_reference_check(seed: int) -> None:
    """The repeat-gathered samples and the tiled offset: the same hits, candidate by candidate,
    as the check first written (fancy indexing, broadcast sums)."""
    _, part, _, _ = quality._part_samples()
    assert np.all(np.diff(part) >= 0)  # grouped by part, in order (np.repeat relies on it)
    model = _model(seed)
    rng = np.random.default_rng(70 + seed)
    geo = quality.gripper_geometry()
    cfg = quality.QualityConfig()
    n = 60
    R = np.stack([topdown_R(float(y)) @ rot_y(float(a)) for y, a in
                  zip(rng.uniform(-np.pi, np.pi, n), rng.uniform(-0.8, 0.8, n))])
    t = np.c_[rng.uniform(0.3, 0.5, (n, 2)), rng.uniform(0.0, 0.12, n)]
    w_open = rng.uniform(0.0, 0.09, n)
    w_contact = np.minimum(w_open, rng.uniform(0.0, 0.09, n))
    got = quality._collides(model, R, t, w_open, w_contact, geo, cfg)
    ref = _collides_reference(model, R, t, w_open, w_contact, geo, cfg)
    np.testing.assert_array_equal(got, ref)
    assert 0 < got.sum() < n  # both outcomes reached
    # The samples themselves, as the check forms them.
    u, part, _, _ = quality._part_samples()
    boxes = quality._boxes_at(geo, w_open)
    lo, size = boxes[:, :, 0].copy(), boxes[:, :, 1] - boxes[:, :, 0]
    lo[:, :2, 2] -= cfg.sweep
    size[:, :2, 2] += cfg.sweep
    counts = np.bincount(part, minlength=lo.shape[1])
    loc = np.repeat(size, counts, axis=1)
    loc *= u
    loc += np.repeat(lo, counts, axis=1)
    ref_loc = _collision_samples_reference(geo, w_open, cfg.sweep)
    assert loc.tobytes() == ref_loc.tobytes()


@pytest.mark.parametrize("n", [0, 1, 5, 3000])
def test_transform_points_is_the_broadcast_sum(n: int) -> None:
    from teleograsp.core.transforms import transform_points

    rng = np.random.default_rng(n)
    T = make_T(topdown_R(float(rng.uniform(-3, 3))) @ rot_y(0.4), rng.normal(size=3))
    p = rng.normal(size=(n, 3))
    assert transform_points(T, p).tobytes() == (p @ T[:3, :3].T + T[:3, 3]).tobytes()
    strided = np.r_[p, p][::2]  # a row-strided view, as detect passes its subsample
    got = transform_points(T, strided)
    assert got.tobytes() == (strided @ T[:3, :3].T + T[:3, 3]).tobytes()


@pytest.mark.parametrize("shape,frac", [((48, 64), 0.0), ((48, 64), 0.01), ((31, 17), 0.6),
                                        ((5, 1), 1.0), ((0, 4), 0.5)])
def test_pixel_indices_are_np_nonzero(shape: tuple[int, int], frac: float) -> None:
    from teleograsp.core.frame import pixel_indices

    rng = np.random.default_rng(shape[0])
    m = rng.random(shape) < frac
    for a in (m, m[::2, 1::3], np.asfortranarray(m)):  # views and layouts as callers pass
        rows, cols = pixel_indices(a)
        ref_r, ref_c = np.nonzero(a)
        assert rows.dtype == ref_r.dtype and cols.dtype == ref_c.dtype
        np.testing.assert_array_equal(rows, ref_r)
        np.testing.assert_array_equal(cols, ref_c)
    with pytest.raises(InvalidInputError, match="pixel_indices"):
        pixel_indices(np.ones(4, bool))

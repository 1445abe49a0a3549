"""The default segmenter: geometry and colour, no learned weights.

Steps, all vectorised (OpenCV / numpy, no loop over pixels):

1. fit the table plane (RANSAC on a downsampled cloud, :mod:`grasping.perception.plane`);
2. foreground = pixels standing above the table's depth noise (``noise_k`` times its standard
   deviation, measured on the table in this frame and grown as depth squared, as a stereo
   camera's does; at most ``min_height``), with the pixels above ``noise_k_low`` deviations
   that touch them (hysteresis), below ``max_height`` and farther than ``min_range`` from the
   camera (the gripper's own fingers, if in view, are nearer than that and dropped); an
   object so thin that colour edges cover all of it keeps its pixels as its own region;
3. cut the foreground along depth discontinuities (height jumps between neighbours) and colour
   edges (chromaticity), so that touching objects of different height or colour part;
4. connected components of what is left (the cores); the cut pixels are handed to the
   neighbouring cores (dilation confined to the foreground);
5. merge touching regions of one colour (an object cut by its own folds) or of one hue (its
   lit top and shaded side), and slivers into their neighbour;
6. merge the fragments of one object by geometry alone
   (:func:`grasping.perception.regions.merge_fragments`: a container's inside, a tool's shaft at
   its handle, a boundary the surface runs on across, a convex union; two flat blocks side by
   side stay apart);
7. back at full resolution, re-test every pixel with depth against the plane (at the noise
   of one pixel, measured the same way: noisier than a block), drop instances
   whose metric area (pixels times their footprint at the instance's depth) is below
   ``min_object_area``, and score each instance from its quality (share with depth, fill of its
   box, cut by the border).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from grasping.perception.plane import (
    Plane,
    PlaneFitConfig,
    fit_table_plane,
    height_map,
    heights_crop,
    pixel_rays,
)
from grasping.perception.regions import (
    FragmentParams,
    MergeParams,
    grow_labels,
    merge_fragments,
    merge_regions,
)
from grasping.perception.segmentation import Segmentation, Segmenter
from teleograsp.core.frame import CameraIntrinsics, RGBDFrame


@dataclass(frozen=True)
class GeometricSegmenterConfig:
    """Settings of :class:`GeometricSegmenter` (lengths in metres, areas in pixels at 640x480).

    Attributes:
        plane: the table-plane fit.
        min_height: greatest least height above the plane of an object pixel: the noise-aware
            threshold (``noise_k``) is never stricter than this.
        noise_k: an object pixel stands more than this many standard deviations of the
            table's depth noise above the plane (the noise measured in this frame, on the
            table's pixels of the 1 / ``stride`` image, as ``sigma = c z^2``); 0 = the fixed
            ``min_height`` alone. A lying 2.4 mm screw stands about 2 mm above the table at
            0.45 m, where the D435i's noise is about 0.3 mm on a 2 x 2 block.
        noise_k_low: pixels more than this many deviations above the plane are object pixels
            too when connected to one above ``noise_k`` (hysteresis: noise pulls some pixels of
            a thin object below the high threshold; alone, on the table, they stay out).
        min_height_floor: least threshold, whatever the measured noise (a frame without
            noise, a rendered one, would otherwise take every pixel above the plane).
        max_height: greatest height (taller is the robot, not an object on the table).
        min_range: pixels nearer the camera than this are the robot's own parts (the xArm
            fingertips are about 0.14 m in front of the wrist camera).
        depth_jump: neighbours whose heights differ by more than this (plus ``depth_jump_rel``
            times the depth) are cut apart.
        depth_jump_rel: range-proportional part of the depth-jump threshold.
        chroma_edge: chromaticity step (0..1 units per pixel, Sobel of the blurred image) that
            cuts two regions apart.
        intensity_edge: intensity step (0..255 per pixel) that cuts two regions apart; 0 = off
            (the default: the shaded side and the lit top of one object differ in intensity,
            not in chromaticity).
        min_area: cores smaller than this (pixels, scaled by image area) are merged into their
            neighbour (a sliver cut off by edges).
        min_object_area: instances whose area on the image, seen at their median depth, is
            smaller than this (m^2) are dropped (at 0.45 m from a 640x480 D435i about 27
            pixels; a camera moved nearer asks for more pixels of the same object).
        open_kernel: size of the morphological opening that removes speckle from the foreground.
        wall_slope: surfaces steeper than this (height over horizontal run) are walls, where
            colour edges do not cut (see :func:`_edge_maps`); 0 (default) = colour cuts
            everywhere. Setting it (e.g. 1.5) keeps many-coloured objects whole (toy car, doll)
            but then touching objects of different colours merge where a side meets the other
            object; the default keeps them apart and splits many-coloured objects into parts.
        merge_chroma: touching regions whose mean chromaticity differs by less than this are
            merged (one object cut by self-occlusion); 0 = no colour merges at all.
        merge_intensity_ratio: ... and whose mean intensities differ by less than this factor.
        merge_hue_deg: touching saturated regions whose hues differ by less than this (degrees)
            are merged (shading of one object).
        merge_min_contact: regions merge only if they touch along at least this many
            (full-resolution) pixels.
        stride: the instance split runs on every ``stride``-th pixel (2: 320x240 for 640x480).
        fragments: when touching regions are fragments of one object, by geometry (depth and
            normal continuity across their boundary, convexity of the union, a container's
            inside): :func:`grasping.perception.regions.merge_fragments`; None (the default
            until the benchmark shows it helps: on the twin it changed a screwdriver's
            demonstrated-grasp transfer from held to missed, ``tests/test_pick_path.py``) = no
            such merge. ``FragmentParams()`` turns it on.
    """

    plane: PlaneFitConfig = field(default_factory=PlaneFitConfig)
    min_height: float = 0.0025
    noise_k: float = 5.0
    noise_k_low: float = 3.0
    min_height_floor: float = 0.0005
    max_height: float = 0.32
    min_range: float = 0.16
    depth_jump: float = 0.008
    depth_jump_rel: float = 0.01
    chroma_edge: float = 0.05
    intensity_edge: float = 0.0
    min_area: int = 60
    min_object_area: float = 1.5e-5
    open_kernel: int = 1
    wall_slope: float = 0.0
    merge_chroma: float = 0.03
    merge_intensity_ratio: float = 1.6
    merge_hue_deg: float = 15.0
    merge_min_contact: int = 8
    stride: int = 2
    fragments: FragmentParams | None = None


def _edge_maps(rgb: NDArray[np.uint8], height: NDArray[np.float32], depth: NDArray[np.float32],
               valid: NDArray[np.bool_], focal: float,
               cfg: GeometricSegmenterConfig) -> NDArray[np.bool_]:
    """(H, W) bool: the cuts between instances.

    A cut is a depth discontinuity (only pairs of pixels that both have depth are compared: a
    hole is not an edge) or a colour edge (chromaticity) away from walls. Walls are surfaces
    steeper than ``wall_slope``: the sides of objects, where the lit top turns into the shaded
    side and where the parts of a many-coloured object (a toy car's wheels, a doll's limbs) meet;
    colour edges there are ignored. ``focal`` is the focal length (pixels) of the image given,
    for the metric slope."""
    thr = cfg.depth_jump + cfg.depth_jump_rel * depth
    dx = (np.abs(np.diff(height, axis=1)) > thr[:, 1:]) & valid[:, 1:] & valid[:, :-1]
    dy = (np.abs(np.diff(height, axis=0)) > thr[1:, :]) & valid[1:, :] & valid[:-1, :]
    edge = np.zeros(height.shape, bool)
    edge[:, 1:] |= dx
    edge[:, :-1] |= dx
    edge[1:, :] |= dy
    edge[:-1, :] |= dy
    # Colour: chromaticity (shading-invariant) and, optionally, intensity gradients.
    r, g, b = (c.astype(np.float32) for c in cv2.split(cv2.GaussianBlur(rgb, (3, 3), 0)))
    s = r + g + b + 1.0  # (numpy's sum over a last axis of 3 is several times slower)
    colour = np.zeros(height.shape, bool)
    for ch in (r / s, g / s):
        grad = np.abs(cv2.Sobel(ch, cv2.CV_32F, 1, 0, ksize=3)) + np.abs(
            cv2.Sobel(ch, cv2.CV_32F, 0, 1, ksize=3))
        colour |= grad > 4.0 * cfg.chroma_edge  # a 3x3 Sobel weighs a unit step by 4
    if cfg.intensity_edge > 0:
        inten = s / 3.0
        grad = np.abs(cv2.Sobel(inten, cv2.CV_32F, 1, 0, ksize=3)) + np.abs(
            cv2.Sobel(inten, cv2.CV_32F, 0, 1, ksize=3))
        colour |= grad > 4.0 * cfg.intensity_edge
    if cfg.wall_slope > 0:
        vf = valid.astype(np.float32)
        hb = cv2.blur(height * vf, (3, 3)) / np.maximum(cv2.blur(vf, (3, 3)), 1e-3)
        gx = np.abs(cv2.Sobel(hb, cv2.CV_32F, 1, 0, ksize=1))  # central difference, 2 px
        gy = np.abs(cv2.Sobel(hb, cv2.CV_32F, 0, 1, ksize=1))
        wall = np.maximum(gx, gy) * (0.5 * focal) > cfg.wall_slope * np.maximum(depth, 1e-3)
        wall = cv2.dilate((wall & valid).view(np.uint8), np.ones((5, 5), np.uint8)).view(bool)
        colour &= ~wall
    return edge | colour


class GeometricSegmenter(Segmenter):
    """Table-plane + connectivity + colour-edge segmenter (see the module docstring).

    The instance split runs at ``1 / stride`` resolution (pixel-exact subsampling); the labels are
    then brought back to full resolution, where every pixel with depth is re-tested against the
    plane, so mask outlines stay full-resolution where the depth is known.

    Set ``debug_log`` to a list to have the fragment merge append one dict of features per
    pair of touching regions (for tuning :class:`~grasping.perception.regions.FragmentParams`).
    """

    def __init__(self, config: GeometricSegmenterConfig | None = None) -> None:
        self.config = config or GeometricSegmenterConfig()
        self.debug_log: list[dict] | None = None  # set to a list to record the merge features

    def segment(self, frame: RGBDFrame) -> Segmentation:
        cfg = self.config
        depth = frame.depth
        hw = frame.shape
        n_valid = cv2.countNonZero(depth)  # a frame's depth is >= 0 (0 = no return)
        if n_valid < 0.05 * depth.size:
            return Segmentation.empty(
                hw, f"depth image has almost no valid pixels ({n_valid} of {depth.size})")
        plane = fit_table_plane(depth, frame.intrinsics, cfg.plane)
        if plane is None:
            return Segmentation.empty(hw, "no table plane found in the depth image")
        info = {"plane_normal_camera": plane.normal.tolist(), "plane_offset": plane.offset,
                "plane_inlier_fraction": plane.inlier_fraction}
        s = max(1, cfg.stride)
        k = frame.intrinsics
        depth_s, rgb_s, k_s = _downsample(frame, s)
        valid_s = depth_s > 0
        height_s = height_map(depth_s, k_s, plane)
        noise_c = table_noise(height_s, depth_s, valid_s, cfg.min_height)
        info["table_noise_sigma_per_m2"] = noise_c
        fg = _foreground(height_s, depth_s, valid_s, noise_c, cfg)
        if cfg.open_kernel > 1:
            ker = np.ones((cfg.open_kernel, cfg.open_kernel), np.uint8)
            fg = cv2.morphologyEx(fg.view(np.uint8), cv2.MORPH_OPEN, ker).view(bool)
        # Close small depth holes inside objects (missing depth is not an edge).
        fg = cv2.morphologyEx(fg.view(np.uint8), cv2.MORPH_CLOSE,
                              np.ones((3, 3), np.uint8)).view(bool)
        if not fg.any():
            return Segmentation.empty(hw, "nothing stands above the table plane", info)
        # Components without OpenCV's statistics (several times slower than the labels): the
        # boxes from find_objects, the areas from a count of the labelled pixels.
        n_fg, cc = cv2.connectedComponents(fg.view(np.uint8), connectivity=4)
        cc_fg = np.asarray(cc, np.int32)
        parts = ndimage.find_objects(cc_fg)
        # The heights where there is depth, 0 elsewhere (= np.where(valid_s, height_s, 0)).
        height_v = np.asarray(cv2.copyTo(height_s, valid_s.view(np.uint8),
                                         np.zeros_like(height_s)), np.float32)  # (no copy)
        core = _cores(rgb_s, height_v, depth_s, valid_s,
                      0.5 * (k_s.fx + k_s.fy), cfg, cc_fg, parts)
        min_area_s = max(2, int(cfg.min_area * depth.size / (640 * 480) / (s * s)))
        n_core, lab_cc = cv2.connectedComponents(core.view(np.uint8), connectivity=4)
        lab = np.ascontiguousarray(lab_cc, np.int32)
        at = np.flatnonzero(core)  # the labelled pixels
        on = lab.reshape(-1)[at]
        tiny = np.bincount(on, minlength=n_core) < 2  # single pixels: noise
        drop = tiny[on]
        if drop.any():
            lab.reshape(-1)[at[drop]] = 0
        lab = _with_coreless(lab, n_fg, cc_fg)
        if not (lab > 0).any():
            return Segmentation.empty(hw, "no object region large enough above the table", info)
        lab = grow_labels(lab, fg)
        lab = merge_regions(lab, rgb_s, _merge_params(cfg), max(2, cfg.merge_min_contact // s),
                            min_area_s)
        if cfg.fragments is not None:
            d_sub = depth_s[::8, ::8]
            mpp = float(np.median(d_sub[d_sub > 0])) / (0.5 * (k_s.fx + k_s.fy))
            lab = merge_fragments(lab, height_s, valid_s, cfg.fragments,
                                  max(2, cfg.merge_min_contact // s), mpp, rgb_s,
                                  self.debug_log)
        # Back to full resolution; where depth is known, the plane test decides the outline
        # (per instance, on its box: a pixel's test is its own, wherever it is run).
        # One pixel is noisier than a block: its own noise, measured the same way, decides.
        step = 3 * s
        d_step = depth[::step, ::step]
        noise_px = table_noise(height_map(depth, k, plane, step), d_step, d_step > 0,
                               cfg.min_height, step=1)
        # Least pixels of an instance: min_object_area seen at depth z covers
        # min_object_area (f / z)^2 pixels.
        px_per_m2 = float(k.fx * k.fy)
        return self._instances(lab, s, frame, plane, noise_px, cfg.min_object_area * px_per_m2,
                               info)

    def _instances(self, lab: NDArray[np.integer], s: int, frame: RGBDFrame, plane: Plane,
                   noise_px: float, min_area_z2: float, info: dict) -> Segmentation:
        """The instances at full resolution: each label of the 1 / ``s`` image ``lab``, its
        pixels brought up and re-tested against the plane where they have depth (too near it
        at one pixel's noise ``noise_px``, or too high, and they leave), kept when its area
        at its median depth is at least ``min_area_z2 / z^2`` pixels, scored."""
        cfg = self.config
        depth = frame.depth
        hw = depth.shape
        rx, ry = pixel_rays(frame.intrinsics)
        slices = []
        for i, sl_lo in enumerate(ndimage.find_objects(lab), start=1):
            if sl_lo is None:
                continue
            rs = slice(sl_lo[0].start * s, min(hw[0], sl_lo[0].stop * s))
            cs = slice(sl_lo[1].start * s, min(hw[1], sl_lo[1].stop * s))
            up = (lab[sl_lo] == i).repeat(s, axis=0).repeat(s, axis=1)
            m = up[: rs.stop - rs.start, : cs.stop - cs.start]
            d = depth[rs, cs]
            h = heights_crop(d, rx[:, cs], ry[rs, :], plane)
            out = (d > 0) & ((h <= _min_height(d, noise_px, cfg.noise_k_low, cfg))
                             | (h >= cfg.max_height))
            slices.append((i, (rs, cs), m & ~out))
        keep_l, boxes_l, masks_l, area_l, valid_l = [], [], [], [], []
        for i, sl, m in slices:  # one box crop per instance, not the whole image
            area = int(np.count_nonzero(m))
            d = depth[sl][m]
            d = d[d > 0]
            if not d.size:
                continue
            # The median depth decides only a small instance: one large enough at its
            # nearest depth (the median is no nearer) is kept without it.
            z = float(d.min())
            if area < max(1.0, min_area_z2 / max(z * z, 1e-6)):
                z = float(np.median(d))
                if area < max(1.0, min_area_z2 / max(z * z, 1e-6)):
                    continue
            rows = np.flatnonzero(m.any(axis=1))
            cols = np.flatnonzero(m.any(axis=0))
            r0, r1 = sl[0].start + rows[0], sl[0].start + rows[-1] + 1
            c0, c1 = sl[1].start + cols[0], sl[1].start + cols[-1] + 1
            m = m[rows[0]:rows[-1] + 1, cols[0]:cols[-1] + 1]
            tight = (slice(r0, r1), slice(c0, c1))
            keep_l.append(i)
            boxes_l.append((c0, r0, c1, r1))
            masks_l.append((tight, m))
            area_l.append(area)
            valid_l.append(int(d.size))  # the mask's pixels with depth
        if not keep_l:
            return Segmentation.empty((hw[0], hw[1]),
                                      "no object region large enough above the table", info)
        boxes = np.asarray(boxes_l, np.float64)
        masks = np.zeros((len(keep_l), hw[0], hw[1]), bool)
        for j, (sl, m) in enumerate(masks_l):
            masks[j][sl] = m
        area = np.asarray(area_l, np.float64)
        fill = area / ((boxes[:, 2] - boxes[:, 0]) * (boxes[:, 3] - boxes[:, 1]))
        valid_frac = np.asarray(valid_l, np.float64) / area
        border = ((boxes[:, 0] <= 0) | (boxes[:, 1] <= 0) | (boxes[:, 2] >= hw[1])
                  | (boxes[:, 3] >= hw[0]))
        # Mask confidence: the share of the mask with depth. Box confidence: how well the mask
        # fills its box (relative to a disc, 0.785; a mask spread thinly over its box is likely
        # two things), halved when the box is cut by the image border.
        scores = 0.5 + 0.5 * valid_frac
        box_scores = (0.5 + 0.5 * np.minimum(1.0, fill / 0.785)) * np.where(border, 0.5, 1.0)
        return Segmentation(masks, boxes, scores, box_scores, None, info)


EDGE_MARGIN = 5
"""Pixels of context around a foreground part for its cuts (:func:`_edge_maps` looks at most
4 pixels away: blur, slope and the walls' 5 x 5 dilation)."""


def _cores(rgb: NDArray[np.uint8], height: NDArray[np.float32], depth: NDArray[np.float32],
           valid: NDArray[np.bool_], focal: float, cfg: GeometricSegmenterConfig,
           cc: NDArray[np.int32], parts: list[tuple[slice, slice] | None]
           ) -> NDArray[np.bool_]:
    """(H, W) bool: the foreground pixels with depth that no cut covers (``fg & ~edge &
    valid``), the cuts computed on each connected part of the foreground (labels ``cc``,
    boxes ``parts`` = ``ndimage.find_objects(cc)``) within ``EDGE_MARGIN`` pixels
    around it: a part's pixels lie that far inside its crop (or on the image's own border),
    so their cuts are those of the whole image, on a fraction of its pixels."""
    core = np.zeros(cc.shape, bool)
    h_img, w_img = cc.shape
    m = EDGE_MARGIN
    for c, box in enumerate(parts, start=1):
        if box is None:
            continue
        rows, cols = box
        sl = (slice(max(0, rows.start - m), min(h_img, rows.stop + m)),
              slice(max(0, cols.start - m), min(w_img, cols.stop + m)))
        edge = _edge_maps(rgb[sl], height[sl], depth[sl], valid[sl], focal, cfg)
        core[sl] |= (cc[sl] == c) & ~edge & valid[sl]
    return core


def _with_coreless(lab: NDArray[np.int32], n: int, cc: NDArray[np.int32]) -> NDArray[np.int32]:
    """``lab`` plus, as new labels, the connected parts of the foreground (``n`` labels ``cc``,
    4-connected) that hold no label: an object so thin that colour edges cover all of it (a
    lying screw's shaft is 1 to 2 pixels wide at the instance split's resolution) has no core,
    yet it stands above the table."""
    if n <= 1:
        return lab
    cc = np.asarray(cc, np.int32)
    held = np.zeros(n, bool)
    held[cc[lab > 0]] = True
    held[0] = True
    if held.all():
        return lab
    new_id = np.zeros(n, np.int32)
    free = np.flatnonzero(~held)
    new_id[free] = int(lab.max()) + 1 + np.arange(free.size, dtype=np.int32)
    return np.where(lab > 0, lab, np.take(new_id, cc)).astype(np.int32)


def table_noise(height: NDArray[np.float32], depth: NDArray[np.float32],
                valid: NDArray[np.bool_], band: float, step: int = 3) -> float:
    """The table's depth noise in this frame, as ``c`` in ``sigma(z) = c z^2`` (1/m).

    Measured on the pixels within ``band`` of the plane (the table; objects stand higher) on
    every ``step``-th pixel, as the root mean square of ``h / z^2``, then again within four
    times that (so an object's foot inside the band weighs little). Not a median: depth
    quantised to 1 mm puts most pixels of a table seen square-on at one exact height, where a
    median absolute deviation reads almost no noise. The heights already hold the plane fit's
    own error, which the threshold must clear too.

    Args:
        height: (H, W) heights above the plane (m).
        depth: (H, W) depth (m), 0 = none.
        valid: (H, W) pixels with depth.
        band: heights within this of the plane count as the table.
        step: subsampling of the image for the estimate.

    Returns:
        ``c`` (1/m); 0 when no pixel is on the table.
    """
    h = height[::step, ::step]
    z = depth[::step, ::step]
    on = valid[::step, ::step] & (np.abs(h) < band)
    if not on.any():
        return 0.0
    z_sq = np.square(z[on])
    r = h[on] / z_sq
    c = float(np.sqrt(np.mean(np.square(r))))
    # 4 c median(z^2) < band: decided by the extremes of z^2 where they agree (they bound the
    # median), the median only in between.
    if 4.0 * c * float(z_sq.max()) < band:
        near = True
    elif 4.0 * c * float(z_sq.min()) >= band:
        near = False
    else:
        near = 4.0 * c * float(np.median(z_sq)) < band
    if near:
        r = r[np.abs(r) < 4.0 * c]
        c = float(np.sqrt(np.mean(np.square(r)))) if r.size else c
    return c


def _min_height(depth: NDArray[np.float32], noise_c: float, k: float,
                cfg: GeometricSegmenterConfig) -> NDArray[np.float32] | float:
    """Least height of an object pixel at each depth: ``k`` standard deviations of the table's
    noise there (``noise_c z^2``), between ``min_height_floor`` and ``min_height``."""
    if k <= 0:
        return cfg.min_height
    thr = np.float32(k * noise_c) * depth * depth
    return np.clip(thr, np.float32(cfg.min_height_floor), np.float32(cfg.min_height))


def _foreground(height: NDArray[np.float32], depth: NDArray[np.float32],
                valid: NDArray[np.bool_], noise_c: float,
                cfg: GeometricSegmenterConfig) -> NDArray[np.bool_]:
    """(H, W) bool: the object pixels, by hysteresis on the height above the plane.

    A pixel is foreground when it stands more than ``noise_k_low`` noise deviations above the
    table and is connected (4-neighbours) to one standing more than ``noise_k`` above it (and
    is below ``max_height``, farther than ``min_range``). The table's own noise rarely passes
    the high threshold and never as a connected patch of ``min_object_area``; the low one
    keeps a thin object's pixels that noise pulled down together (a lying screw's shaft
    would break into pieces)."""
    base = valid & (height < cfg.max_height) & (depth > cfg.min_range)
    high = base & (height > _min_height(depth, noise_c, cfg.noise_k, cfg))
    if cfg.noise_k <= 0 or cfg.noise_k_low >= cfg.noise_k:
        return high
    low = base & (height > _min_height(depth, noise_c, cfg.noise_k_low, cfg))
    n, cc = cv2.connectedComponents(low.view(np.uint8), connectivity=4)
    labels = np.asarray(cc, np.int32)
    seeded = np.zeros(n, bool)
    seeded[labels[high]] = True
    seeded[0] = False
    return np.take(seeded, labels)  # = seeded[labels], faster


def _merge_params(cfg: GeometricSegmenterConfig) -> MergeParams:
    return MergeParams(cfg.merge_chroma, cfg.merge_intensity_ratio, cfg.merge_hue_deg)


def _downsample(frame: RGBDFrame, s: int) -> tuple[NDArray[np.float32], NDArray[np.uint8],
                                                   CameraIntrinsics]:
    """Block-average ``s`` x ``s`` pixels: depth over the valid ones only (a block keeps a depth
    while any of its pixels has one), colour over all; then fill one-block holes from their
    valid neighbours. Returns depth (H/s, W/s), rgb and the matching intrinsics."""
    k = frame.intrinsics
    h, w = (k.height // s) * s, (k.width // s) * s
    k_s = k.scaled(1.0 / s, w // s, h // s)
    if s == 1:
        return frame.depth, frame.rgb, k_s
    d = frame.depth[:h, :w]
    size = (w // s, h // s)
    dsum = cv2.resize(d, size, interpolation=cv2.INTER_AREA)
    if s & (s - 1) == 0 and s <= 8:
        # The share of each block's pixels with depth from counts per block: INTER_AREA of
        # (d > 0) is k / s^2, exact in float32 for a power of two.
        v = (d > 0).view(np.uint8)
        count = np.zeros(size[::-1], np.uint8)
        for i in range(s):
            for j in range(s):
                count += v[i::s, j::s]
        vsum = count.astype(np.float32) * np.float32(1.0 / (s * s))
    else:
        vf = cv2.threshold(d, 0.0, 1.0, cv2.THRESH_BINARY)[1]  # (d > 0) as float32
        vsum = cv2.resize(vf, size, interpolation=cv2.INTER_AREA)
    depth_s = np.asarray(dsum / np.maximum(vsum, np.float32(1e-6)), np.float32)  # 0: no depth
    # Fill remaining one-block holes with the mean of their valid 3x3 neighbours.
    v_s = (depth_s > 0).astype(np.float32)
    nsum = cv2.blur(depth_s, (3, 3))
    ncount = cv2.blur(v_s, (3, 3))
    holes = (v_s == 0) & (ncount >= 3.0 / 9.0)
    depth_s[holes] = nsum[holes] / ncount[holes]
    rgb_s = np.asarray(cv2.resize(frame.rgb[:h, :w], size, interpolation=cv2.INTER_AREA),
                       np.uint8)
    return depth_s, rgb_s, k_s

"""Label-free grasp candidates and the one grasp quality: the gripper's geometry from the MJCF,
collision with the observed points and the table, points between the pads, antipodality, the
paper flag, and the edge pinch of a box wider than the stroke (no ground truth but the scene's
own boxes, used only to check)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from grasping.perception import DetectionConfig, GeometricSegmenter, detect, grasp_quality
from grasping.perception.candidates import search_grasps
from grasping.perception.initial_grasp import initial_grasp, mask_points
from grasping.perception.keypoints import compute_keypoints
from grasping.perception.quality import build_model, evaluate, learned_grasp_score
from robots.xarm6 import constants as C
from robots.xarm6.gripper import gripper_geometry
from scenes.synthetic import make_scene
from teleograsp.core.transforms import inv_T, make_T, rot_y, topdown_R

TABLE = np.array([0.0, 0.0, 1.0, 0.0])


def box_top_cloud(half_x: float, half_y: float, height: float, yaw: float = 0.0,
                  centre: tuple[float, float] = (0.4, 0.0), spacing: float = 0.003,
                  seed: int = 0) -> np.ndarray:
    """The top face of a box as a camera above would see it, (N, 3) world."""
    rng = np.random.default_rng(seed)
    xs = np.arange(-half_x, half_x + 1e-9, spacing)
    ys = np.arange(-half_y, half_y + 1e-9, spacing)
    g = np.stack(np.meshgrid(xs, ys, indexing="ij"), axis=-1).reshape(-1, 2)
    c, s = np.cos(yaw), np.sin(yaw)
    xy = g @ np.array([[c, s], [-s, c]]) + np.asarray(centre)
    z = height + rng.normal(0.0, 0.0005, len(xy))
    return np.c_[xy, z]


def topdown(x: float, y: float, z: float, yaw: float = 0.0) -> np.ndarray:
    return make_T(topdown_R(yaw), [x, y, z])


def test_a_good_topdown_grasp_scores_high_and_in_the_unit_interval() -> None:
    cloud = box_top_cloud(0.05, 0.02, 0.06)
    q = grasp_quality(cloud, None, topdown(0.4, 0.0, 0.03, yaw=np.pi / 2), 0.06, TABLE)
    assert 0.8 < q <= 1.0


def test_quality_is_always_in_the_unit_interval() -> None:
    rng = np.random.default_rng(1)
    cloud = np.concatenate([box_top_cloud(0.05, 0.02, 0.06),
                            box_top_cloud(0.03, 0.03, 0.03, centre=(0.47, 0.05))])
    model = build_model(cloud, TABLE)
    Ts = []
    for _ in range(300):
        R = topdown_R(rng.uniform(-np.pi, np.pi)) @ rot_y(rng.uniform(-1.2, 1.2))
        Ts.append(make_T(R, [0.4 + rng.normal(0, 0.04), rng.normal(0, 0.04),
                             rng.uniform(-0.01, 0.08)]))
    ev = evaluate(model, np.asarray(Ts), rng.uniform(0.0, 0.085, 300))
    assert np.all((ev.quality >= 0.0) & (ev.quality <= 1.0))
    assert np.all((ev.quality > 0) == (np.asarray(ev.reason) == ""))
    assert (ev.quality > 0).any() and (ev.quality == 0).any()


def test_a_grasp_through_the_table_is_rejected() -> None:
    cloud = box_top_cloud(0.05, 0.02, 0.06)
    model = build_model(cloud, TABLE)
    ok = evaluate(model, topdown(0.4, 0.0, 0.03, np.pi / 2)[None], np.array([0.06]))
    low = evaluate(model, topdown(0.4, 0.0, -0.005, np.pi / 2)[None], np.array([0.06]))
    assert ok.quality[0] > 0.5
    assert low.quality[0] == 0.0 and "table" in low.reason[0]


def test_a_grasp_through_the_points_is_rejected() -> None:
    cloud = box_top_cloud(0.05, 0.02, 0.06)
    model = build_model(cloud, TABLE)
    # Closing across the 40 mm side opened only 35 mm (a 15 mm grasp and the pick's 20 mm
    # margin): the pads come down on the top.
    narrow = evaluate(model, topdown(0.4, 0.0, 0.03, np.pi / 2)[None], np.array([0.015]))
    assert narrow.quality[0] == 0.0 and "observed points" in narrow.reason[0]
    # A 30 mm grasp: the pick opens it to 50 mm, over the 40 mm side, and closes on it.
    opened = evaluate(model, topdown(0.4, 0.0, 0.03, np.pi / 2)[None], np.array([0.03]))
    assert opened.quality[0] > 0.5
    # Closing across the 100 mm side: wider than the stroke.
    across_long = evaluate(model, topdown(0.4, 0.0, 0.03, 0.0)[None], np.array([0.06]))
    assert across_long.quality[0] == 0.0 and "stroke" in across_long.reason[0]
    # Too deep for the fingers: past the 40 mm pads the fingers and knuckles meet the top.
    ok = evaluate(model, topdown(0.4, 0.0, 0.025, np.pi / 2)[None], np.array([0.06]))
    deep = evaluate(model, topdown(0.4, 0.0, 0.005, np.pi / 2)[None], np.array([0.06]))
    assert ok.quality[0] > 0.5
    assert deep.quality[0] == 0.0 and "observed points" in deep.reason[0]


def test_points_between_the_pads_are_required() -> None:
    model = build_model(box_top_cloud(0.05, 0.02, 0.06), TABLE)
    beside = evaluate(model, topdown(0.4, 0.09, 0.03, np.pi / 2)[None], np.array([0.06]))
    assert beside.quality[0] == 0.0 and "nothing between" in beside.reason[0]


def test_antipodality_prefers_closing_across_parallel_walls() -> None:
    # A 40 mm cube: closing along a face normal beats closing along its diagonal (the walls
    # then meet the pads at 45 deg, inside the pads' 50 deg friction cone but worse).
    model = build_model(box_top_cloud(0.02, 0.02, 0.04), TABLE)
    Ts = np.stack([topdown(0.4, 0.0, 0.02, 0.0), topdown(0.4, 0.0, 0.02, np.pi / 4)])
    ev = evaluate(model, Ts, None, recentre=True)
    assert ev.antipodal[0] > 0.9 and 0.0 < ev.antipodal[1] < ev.antipodal[0] - 0.2


def test_recentring_moves_the_tcp_to_the_middle_of_the_solid() -> None:
    model = build_model(box_top_cloud(0.05, 0.02, 0.06), TABLE)
    ev = evaluate(model, topdown(0.4, 0.012, 0.03, np.pi / 2)[None], None, recentre=True)
    assert ev.quality[0] > 0.5
    assert abs(ev.T_world_tcp[0, 1, 3]) < 0.004
    assert ev.width[0] == pytest.approx(0.04 + 0.02, abs=0.008)


@pytest.fixture(scope="module")
def cracker_box():
    # A cracker box lying flat: 213 x 164 x 72 mm, wider than the stroke every way but up.
    return make_scene(0, 0, noise_std=0.002, extra_boxes=((0.0, 0.0, 0.3, 0.1065, 0.082, 0.036),))


def test_a_wide_flat_box_gets_a_tilted_grasp_whose_fingers_miss_the_cloud(cracker_box) -> None:
    sc = cracker_box
    paper = detect(sc.frame, config=DetectionConfig(candidates="paper"))
    assert len(paper.detections) == 1 and paper.grasps == []
    assert "stroke" in (paper.detections[0].rejection or "")
    r = detect(sc.frame, config=DetectionConfig(candidates="search"))
    (d,) = r.detections
    assert d.candidates and d.initial_grasp is d.candidates[0]
    g = d.initial_grasp
    assert 0.0 < g.score <= 1.0 and g.width <= C.GRIPPER_STROKE
    assert g.approach[2] > -0.95  # tilted: not straight down
    assert g.info["candidate"] == "pinch"
    # Independently of the check: no observed point deeper than the depth noise (2 mm) inside
    # any part of the open gripper, every part above the table, and the box's top edge
    # between the pads.
    T = sc.frame.T_world_camera
    p_world = d.points_camera @ T[:3, :3].T + T[:3, 3]
    p_tcp = p_world @ inv_T(g.T_world_tcp)[:3, :3].T + inv_T(g.T_world_tcp)[:3, 3]
    geo = gripper_geometry()
    for name, (lo, hi) in zip(geo.names, geo.boxes_at(g.width)):
        inside = np.all((p_tcp > lo + 0.002) & (p_tcp < hi - 0.002), axis=1)
        assert not inside.any(), f"observed points inside the {name}"
        corners = np.array([[a, b, c] for a in (lo[0], hi[0]) for b in (lo[1], hi[1])
                            for c in (lo[2], hi[2])])
        assert (corners @ g.T_world_tcp[:3, :3].T + g.T_world_tcp[:3, 3])[:, 2].min() > 0.0
    between = (np.abs(p_tcp[:, 0]) < g.width / 2) & (np.abs(p_tcp[:, 1]) < 0.0145) & (
        p_tcp[:, 2] > -0.05) & (p_tcp[:, 2] < 0.003)
    assert between.sum() >= 5


def test_the_paper_flag_reproduces_the_papers_initial_grasp() -> None:
    sc = make_scene(4, 5, noise_std=0.002)
    cfg = DetectionConfig(candidates="paper")
    r = detect(sc.frame, config=cfg)
    searched = detect(sc.frame, config=DetectionConfig(candidates="search"))
    seg = GeometricSegmenter(cfg.segmenter).segment(sc.frame)
    assert r.grasps and len(seg) == len(r.detections) and r.plane is not None
    for i, (d, ds) in enumerate(zip(r.detections, searched.detections)):
        # The paper's grasp computed by hand from the segmenter's mask: identical.
        assert seg.box_scores is not None
        kp = compute_keypoints(seg.masks[i], seg.boxes[i], float(seg.scores[i]),
                               float(seg.box_scores[i]))
        g, rej, _ = initial_grasp(sc.frame, seg.masks[i], seg.boxes[i], kp, r.plane,
                                  d.object_id, float(seg.scores[i]), cfg.grasp,
                                  mask_points(sc.frame, seg.masks[i], seg.boxes[i]))
        assert (g is None) == (d.initial_grasp is None) and rej == d.rejection
        assert d.candidates == (() if d.initial_grasp is None else (d.initial_grasp,))
        if g is not None:
            assert d.initial_grasp is not None
            np.testing.assert_array_equal(g.T_world_tcp, d.initial_grasp.T_world_tcp)
            assert g.width == d.initial_grasp.width and g.score == d.initial_grasp.score
            # The search keeps it as one candidate (and records it).
            assert ds.info["paper_grasp"]["width"] == g.width
            assert ds.candidates and all(0.0 < c.score <= 1.0 for c in ds.candidates)
            assert [c.score for c in ds.candidates] == sorted(
                (c.score for c in ds.candidates), reverse=True)


def test_learned_grasps_score_on_the_same_scale_with_a_bonus() -> None:
    cloud = box_top_cloud(0.05, 0.02, 0.06)
    T = topdown(0.4, 0.0, 0.03, np.pi / 2)
    q = grasp_quality(cloud, None, T, 0.06, TABLE)
    s_lo, q_lo = learned_grasp_score(cloud, T, 0.06, 0.71, 0.7)
    s_hi, q_hi = learned_grasp_score(cloud, T, 0.06, 0.95, 0.7)
    assert q_lo == q_hi == pytest.approx(q)
    assert q < s_lo <= s_hi <= 1.0
    bad = topdown(0.4, 0.0, -0.01, np.pi / 2)
    s_bad, q_bad = learned_grasp_score(cloud, bad, 0.06, 0.95, 0.7)
    assert q_bad == 0.0 and 0.0 < s_bad < q


def test_a_tool_wider_than_the_stroke_overall_is_grasped_by_its_handle() -> None:
    # A hammer-like tool lying flat: a 240 x 24 mm handle and a 50 x 100 mm head, 24 mm high.
    # Its outline's short side (100 mm) is wider than the stroke: the paper has no grasp; the
    # search along the object finds the handle.
    handle = box_top_cloud(0.12, 0.012, 0.024, centre=(0.40, 0.0))
    head = box_top_cloud(0.025, 0.05, 0.024, centre=(0.545, 0.0))
    cloud = np.concatenate([handle, head])
    model = build_model(cloud, TABLE)
    info = {"rect_centre": [0.4125, 0.0], "short_axis": [0.0, 1.0], "extent": [0.265, 0.10],
            "object_height": 0.024, "table_z": 0.0, "paper_depth": 0.0295}
    centre = np.r_[cloud[:, :2].mean(axis=0), 0.012]
    grasps, why = search_grasps(model.with_centre(centre), info, None, 0, cloud)
    assert grasps, why
    g = grasps[0]
    assert g.width < 0.06 and abs(g.position[1]) < 0.006  # across the 24 mm handle
    assert g.position[0] < 0.52  # on the handle, not the head
    assert 0.0 < g.score <= 1.0


def plate_cloud(centre: tuple[float, float] = (0.40, 0.02), r_base: float = 0.05,
                r_rim: float = 0.075, height: float = 0.017, seed: int = 0) -> np.ndarray:
    """A plate as a camera above sees it, (N, 3) world: a 4 mm base of radius ``r_base`` and
    a rim rising linearly to ``height`` at ``r_rim`` (150 mm across: wider than the stroke)."""
    rng = np.random.default_rng(seed)
    g = np.arange(-r_rim, r_rim + 1e-9, 0.003)
    xy = np.stack(np.meshgrid(g, g, indexing="ij"), axis=-1).reshape(-1, 2)
    r = np.linalg.norm(xy, axis=1)
    xy, r = xy[r <= r_rim], r[r <= r_rim]
    z = np.where(r <= r_base, 0.004,
                 np.maximum(0.004, height * (r - r_base) / (r_rim - r_base)))
    return np.c_[xy + np.asarray(centre), z + rng.normal(0.0, 0.0005, len(z))]


def parts_clear_of(cloud: np.ndarray, T_world_tcp: np.ndarray, width: float) -> None:
    """Independently of the check: no point deeper than 2 mm inside any part of the open
    gripper, and every part above the table."""
    T_tcp_world = inv_T(T_world_tcp)
    p_tcp = cloud @ T_tcp_world[:3, :3].T + T_tcp_world[:3, 3]
    geo = gripper_geometry()
    for name, (lo, hi) in zip(geo.names, geo.boxes_at(width)):
        inside = np.all((p_tcp > lo + 0.002) & (p_tcp < hi - 0.002), axis=1)
        assert not inside.any(), f"observed points inside the {name}"
        corners = np.array([[a, b, c] for a in (lo[0], hi[0]) for b in (lo[1], hi[1])
                            for c in (lo[2], hi[2])])
        assert (corners @ T_world_tcp[:3, :3].T + T_world_tcp[:3, 3])[:, 2].min() > 0.0


def test_a_plate_wider_than_the_stroke_gets_a_rim_grasp_across_its_wall() -> None:
    cloud = plate_cloud()
    c = np.array([0.40, 0.02])
    info = {"rect_centre": c.tolist(), "short_axis": [1.0, 0.0], "extent": [0.15, 0.15],
            "object_height": 0.017, "table_z": 0.0, "paper_depth": 0.013}
    model = build_model(cloud, TABLE)
    grasps, why = search_grasps(model.with_centre(np.r_[c, 0.008]), info, None, 0, cloud)
    assert grasps, why
    g = grasps[0]
    assert g.info["candidate"] == "rim" and 0.0 < g.score <= 1.0
    assert g.approach[2] < -0.999  # top-down
    radial = (g.position[:2] - c) / np.linalg.norm(g.position[:2] - c)
    x = g.T_world_tcp[:3, 0]
    assert abs(x[:2] @ radial) > 0.95  # the closing axis is radial
    # The pads straddle the rim: one outside the outline, one inside the plate.
    pads = [g.position + s * 0.5 * g.width * x for s in (-1.0, 1.0)]
    radii = sorted(float(np.linalg.norm(p[:2] - c)) for p in pads)
    assert radii[0] < 0.07 and radii[1] > 0.075
    assert g.width <= C.GRIPPER_STROKE
    parts_clear_of(cloud, g.T_world_tcp, g.width)


def test_a_ring_gets_a_chord_grasp_and_no_rim_grasp_whose_finger_misses_its_hole() -> None:
    # A ring 90 mm across, its hole 20 mm: a pad (14 x 29 mm) does not fit in the hole.
    rng = np.random.default_rng(2)
    g = np.arange(-0.045, 0.045 + 1e-9, 0.003)
    xy = np.stack(np.meshgrid(g, g, indexing="ij"), axis=-1).reshape(-1, 2)
    r = np.linalg.norm(xy, axis=1)
    xy = xy[(r <= 0.045) & (r >= 0.010)]
    cloud = np.c_[xy + [0.4, 0.0], 0.03 + rng.normal(0.0, 0.0005, len(xy))]
    info = {"rect_centre": [0.4, 0.0], "short_axis": [1.0, 0.0], "extent": [0.09, 0.09],
            "object_height": 0.03, "table_z": 0.0, "paper_depth": 0.026}
    model = build_model(cloud, TABLE)
    grasps, why = search_grasps(model.with_centre(np.r_[0.4, 0.0, 0.015]), info, None, 0,
                                cloud)
    assert all(gr.info["candidate"] != "rim" for gr in grasps)
    # A chord of the ring, off its centre, is narrower than the stroke: that is the grasp.
    assert grasps, why
    g = grasps[0]
    assert g.info["candidate"] == "chord" and g.approach[2] < -0.999
    x = g.T_world_tcp[:2, 0]
    off = g.position[:2] - [0.4, 0.0]
    assert 0.02 < abs(off @ np.array([-x[1], x[0]])) < 0.04
    for gr in grasps:
        parts_clear_of(cloud, gr.T_world_tcp, gr.width)


def test_rim_poses_lie_on_the_observed_outline_with_radial_closing_axes() -> None:
    from grasping.perception.candidates import CandidateConfig, rim_poses

    cloud = plate_cloud(centre=(0.0, 0.0))
    cfg = CandidateConfig()
    P = rim_poses(np.zeros(2), cloud, 0.017, 0.0, 0.0, cfg)
    assert P.shape == (cfg.rim_directions * len(cfg.rim_depths), 4, 4)
    r = np.linalg.norm(P[:, :2, 3], axis=1)
    np.testing.assert_allclose(r, 0.075 - cfg.rim_inset, atol=0.004)
    radial = P[:, :2, 3] / r[:, None]
    np.testing.assert_allclose(np.einsum("ci,ci->c", P[:, :2, 0], radial), 1.0, atol=1e-6)
    assert np.all(P[:, 2, 3] >= 0.005 - 1e-9) and np.all(P[:, 2, 2] == -1.0)
    tilted = rim_poses(np.zeros(2), cloud, 0.017, 0.0, 0.0,
                       CandidateConfig(rim_tilts_deg=(45.0,)))
    assert tilted.shape[0] == cfg.rim_directions
    np.testing.assert_allclose(tilted[:, 2, 0], -np.sqrt(0.5), atol=1e-9)  # down and out


def test_a_4cm_box_lying_flat_gets_an_edge_pinch_whose_lower_pad_misses_the_table() -> None:
    # A sugar box lying flat: 174 x 90 x 41 mm; the 18 mm-deep pinch puts the lower pad
    # into the table, the shallower one does not.
    cloud = box_top_cloud(0.087, 0.045, 0.041, centre=(0.35, 0.0))
    info = {"rect_centre": [0.35, 0.0], "short_axis": [0.0, 1.0], "extent": [0.174, 0.09],
            "object_height": 0.041, "table_z": 0.0, "paper_depth": 0.037}
    model = build_model(cloud, TABLE)
    grasps, why = search_grasps(model.with_centre(np.r_[0.35, 0.0, 0.02]), info, None, 0,
                                cloud)
    assert grasps, why
    g = grasps[0]
    assert g.info["candidate"] == "pinch" and g.approach[2] > -0.95
    parts_clear_of(cloud, g.T_world_tcp, g.width)


def test_tilted_grasps_whose_approach_points_back_at_the_base_rank_lower() -> None:
    from grasping.perception.candidates import reach_factor

    # At x = 0.6 m: approached from the near side (outward) vs from the far side (back).
    out = make_T(topdown_R(0.0) @ rot_y(np.deg2rad(45.0)), [0.6, 0.0, 0.03])
    back = make_T(topdown_R(np.pi) @ rot_y(np.deg2rad(45.0)), [0.6, 0.0, 0.03])
    down = topdown(0.6, 0.0, 0.03)
    assert out[0, 2] > 0.5 and back[0, 2] < -0.5
    f = reach_factor(np.stack([out, back, down]), 0.6)
    assert f[0] == pytest.approx(1.0) and f[2] == pytest.approx(1.0)
    assert f[1] == pytest.approx(1.0 - 0.6 * np.sqrt(0.5))


def test_when_no_candidate_passes_the_papers_grasp_is_kept_and_ranked_last() -> None:
    sc = make_scene(4, 5, noise_std=0.002)
    paper = detect(sc.frame, config=DetectionConfig(candidates="paper"))
    # A check no grasp can pass: 30 rays between the pads.
    strict = replace(DetectionConfig().quality, min_rays=30)
    r = detect(sc.frame, config=DetectionConfig(quality=strict))
    assert len(r.detections) == len(paper.detections) and paper.grasps
    for d, dp in zip(r.detections, paper.detections):
        assert (d.initial_grasp is None) == (dp.initial_grasp is None)
        if dp.initial_grasp is not None:
            g = d.initial_grasp
            assert g is not None and g.info["candidate"] == "paper_unchecked"
            np.testing.assert_array_equal(g.T_world_tcp, dp.initial_grasp.T_world_tcp)
            assert g.score == pytest.approx(0.1 * dp.initial_grasp.score)
            assert "search_rejection" in d.info
    off = replace(DetectionConfig().search, unchecked_paper=0.0)
    r0 = detect(sc.frame, config=DetectionConfig(quality=strict, search=off))
    assert r0.grasps == [] and all(d.rejection for d in r0.detections)


def test_a_thin_objects_paper_grasp_is_checked_and_comes_first_when_it_passes() -> None:
    from teleograsp.core.grasp import Grasp

    # A screwdriver's handle lying flat: 100 x 16 mm, 16 mm high; the paper's grasp a little
    # off its axis and yaw (its pre-check quality ranks it out of the searched few).
    def case(height: float) -> tuple[list[Grasp], str | None]:
        cloud = box_top_cloud(0.05, 0.008, height, centre=(0.42, 0.05), spacing=0.0015)
        info = {"rect_centre": [0.42, 0.05], "short_axis": [0.0, 1.0],
                "extent": [0.1, 0.016], "object_height": height, "table_z": 0.0,
                "paper_depth": height - 0.006}
        paper = Grasp(topdown(0.43, 0.05, 0.006 + (height - 0.016), yaw=np.pi / 2 + 0.2),
                      0.036, 0.95, 0, "initial")
        model = build_model(cloud, TABLE).with_centre(np.r_[0.42, 0.05, height / 2])
        return search_grasps(model, info, paper, 0, cloud)

    grasps, why = case(0.016)
    assert len(grasps) > 1, why
    assert grasps[0].info["candidate"] == "paper"
    assert grasps[0].score >= max(g.score for g in grasps[1:])
    # Not thin (40 mm high): the ranking is the quality's alone.
    tall, _ = case(0.04)
    assert [g.score for g in tall] == sorted((g.score for g in tall), reverse=True)
    assert tall[0].info["candidate"] != "paper"


def test_a_fragments_grasp_is_not_narrowed_onto_the_rest_of_the_frame() -> None:
    from grasping.perception.candidates import SearchItem, search_frame

    # One 100 x 60 mm box seen as two detections across y: a 40 mm part with a search item
    # and a 20 mm part without one (say, cut by the image border). Narrowed on its own points
    # the part's grasp would close a pad inside the other part; on the frame's points it
    # spans the whole box.
    part_a = box_top_cloud(0.05, 0.02, 0.06, centre=(0.4, 0.01), spacing=0.002)
    part_b = box_top_cloud(0.05, 0.009, 0.06, centre=(0.4, -0.02), spacing=0.002, seed=1)
    frame = np.concatenate([part_a, part_b])
    model = build_model(frame, TABLE)
    info = {"rect_centre": [0.4, 0.01], "short_axis": [0.0, 1.0], "extent": [0.1, 0.04],
            "object_height": 0.06, "table_z": 0.0, "paper_depth": 0.03}
    item = SearchItem(info, None, 0, part_a, np.r_[0.4, 0.01, 0.03])
    own, _ = search_frame(model, [item])[0]
    seen, why = search_frame(model, [item], points_world=frame)[0]
    assert seen, why
    g = seen[0]
    assert g.info["candidate"] == "topdown" and g.width >= 0.06 + 0.015, g
    assert abs(g.position[1]) < 0.003  # centred on the whole box
    parts_clear_of(frame, g.T_world_tcp, g.width)
    assert own and own[0].width < 0.06  # on its own points: a pad inside the other part


class _DroppingSegmenter:
    """The geometric segmenter with its smallest instance dropped (a sliver it lost)."""

    def segment(self, frame):  # noqa: ANN001, ANN201 - the Segmenter protocol
        from grasping.perception.segmentation import Segmentation

        seg = GeometricSegmenter().segment(frame)
        keep = np.argsort([-m.sum() for m in seg.masks])[:-1]
        assert seg.box_scores is not None
        return Segmentation(seg.masks[keep], seg.boxes[keep], seg.scores[keep],
                            seg.box_scores[keep], None, seg.info)


def test_solid_that_no_detection_claims_still_blocks_the_fingers() -> None:
    from grasping.perception.detect import unclaimed_points

    # A 100 x 40 x 40 mm box and, where a pad closing across it at its middle would go, a
    # 12 mm cube that the segmenter loses: the cube is still solid for the check.
    sc = make_scene(0, 0, noise_std=0.002, extra_boxes=(
        (0.0, 0.0, 0.0, 0.05, 0.02, 0.02), (0.0, 0.047, 0.0, 0.006, 0.006, 0.015)))
    frame, cube = sc.frame, sc.gt_masks[1]
    full = detect(frame)
    assert len(full.detections) == 2
    res = detect(frame, _DroppingSegmenter())
    assert len(res.detections) == 1 and res.plane is not None and res.solid is not None
    rest = unclaimed_points(frame, [d.mask for d in res.detections], res.plane, 0.004, 0.32)
    p_cube = frame.points_world(cube)
    rest_w = rest @ frame.T_world_camera[:3, :3].T + frame.T_world_camera[:3, 3]
    assert len(rest_w) > 20
    assert np.abs(rest_w[:, :2] - [0.0, 0.047]).max() < 0.006 + 0.004  # the cube, no more
    d = res.detections[0]
    assert d.candidates, d.rejection
    for g in d.candidates:
        parts_clear_of(p_cube, g.T_world_tcp, g.width + C.GRIPPER_OPEN_MARGIN)


def test_a_learned_grasp_is_checked_against_the_neighbours_in_the_frames_solid() -> None:
    # A demonstration's grasp across a 40 mm box whose pad would land on the neighbour next to
    # it: on the object's own cloud it passes; on the frame's solid it is rejected.
    cloud = box_top_cloud(0.05, 0.02, 0.06)
    neighbour = box_top_cloud(0.008, 0.008, 0.05, centre=(0.4, 0.045), seed=1)
    solid = build_model(np.concatenate([cloud, neighbour]), TABLE)
    T = topdown(0.4, 0.0, 0.03, np.pi / 2)
    s_own, q_own = learned_grasp_score(cloud, T, 0.06, 0.95, 0.7)
    s_frame, q_frame = learned_grasp_score(cloud, T, 0.06, 0.95, 0.7, solid=solid)
    assert q_own > 0.5 and q_frame == 0.0 and s_frame < s_own
    clear = topdown(0.4 + 0.035, 0.0, 0.03, np.pi / 2)  # along the box, away from it
    assert learned_grasp_score(cloud, clear, 0.06, 0.95, 0.7, solid=solid)[1] > 0.0

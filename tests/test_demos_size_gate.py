"""The size-consistency gate: a demonstration teaches only objects of a plausible size."""

from __future__ import annotations

import numpy as np
import pytest

from grasping.demos.analysis import (
    AnalysisConfig,
    ObjectView,
    adjust,
    similarity_index,
    size_consistent_matches,
    size_mismatch,
)
from grasping.demos.geometry import object_shape
from teleograsp.core.errors import InvalidInputError
from teleograsp.core.transforms import make_T, topdown_R
from tests.demos_fixtures import demo_for, disc_cloud, initial_for, rim_grasp

T_START = make_T(topdown_R(0.0), [0.30, 0.0, 0.35])


def _plate_demo(radius: float, seed: int = 0):
    pts = disc_cloud(radius, seed=seed)
    return demo_for(pts, rim_grasp([0.35, 0, 0], 0.95 * radius, z=0.014), label="plate")


@pytest.fixture(scope="module")
def big_plate():
    return _plate_demo(0.10)


def test_a_much_smaller_object_keeps_its_initial_grasp(big_plate):
    small = disc_cloud(0.035, seed=2, centre=(0.38, 0.02))  # radius ratio 0.35
    view = ObjectView(0, small, T_START, initial_for(small))
    matches = similarity_index(np.array([0.97]), [big_plate])
    out = adjust(view, matches)
    assert out.rule == "initial" and out.grasp is not None
    assert view.initial_grasp is not None
    np.testing.assert_array_equal(out.grasp.T_world_tcp, view.initial_grasp.T_world_tcp)
    assert "radius ratio 0.3" in out.grasp.info["size_gate"]["plate"]
    # the raw index is still reported, for measurement
    assert out.grasp.info["similarity_per_label"]["plate"] == pytest.approx(0.97)
    # without an initial grasp nothing is learned either
    none = adjust(ObjectView(0, small, T_START, None), matches)
    assert none.rule == "none" and none.grasp is None
    # with the gate off (the paper as written) the plate demo is applied
    paper = adjust(view, matches, AnalysisConfig(max_size_ratio=None, max_proportion_change=None))
    assert paper.rule == "demonstrated"


def test_a_plausible_size_change_still_learns(big_plate):
    pts = disc_cloud(0.075, seed=3, centre=(0.36, -0.02))  # ratio 0.75: a smaller plate
    out = adjust(ObjectView(0, pts, T_START, initial_for(pts)),
                 similarity_index(np.array([0.8]), [big_plate]))
    assert out.rule == "pseudo" and out.grasp is not None
    assert "size_gate" not in out.grasp.info
    assert out.grasp.info["size_ratio"] == pytest.approx(0.75, rel=0.05)


def test_the_index_takes_the_most_similar_size_consistent_demo(big_plate):
    small_plate = _plate_demo(0.04, seed=5)
    obj = disc_cloud(0.045, seed=4, centre=(0.37, 0.0))
    matches = similarity_index(np.array([0.95, 0.8]), [big_plate, small_plate])
    assert matches["plate"].demo is big_plate
    kept, gated = size_consistent_matches(matches, object_shape(obj), 2.0)
    assert kept["plate"].demo is small_plate
    assert kept["plate"].similarity == pytest.approx(0.8)
    assert set(gated) == {"plate"}
    out = adjust(ObjectView(0, obj, T_START, initial_for(obj)), matches)
    assert out.rule == "pseudo" and out.grasp is not None
    assert out.grasp.info["demo_id"] == small_plate.demo_id
    assert out.grasp.info["similarity"] == pytest.approx(0.8)


def test_height_counts_too_and_bad_ratios_raise(big_plate):
    tall = disc_cloud(0.10, seed=6, height=0.015 * 2.5)
    assert "height ratio 2.50" in str(size_mismatch(big_plate, object_shape(tall), 2.0))
    assert size_mismatch(big_plate, object_shape(tall), None) is None
    with pytest.raises(InvalidInputError, match="must be >= 1"):
        size_mismatch(big_plate, object_shape(tall), 0.5)


def test_an_object_of_other_proportions_is_not_a_scaled_copy(big_plate):
    # 0.6 of the radius, 1.5 times the height: a puck, not a small plate (proportions x2.5)
    puck = disc_cloud(0.06, seed=7, height=0.015 * 1.5)
    why = size_mismatch(big_plate, object_shape(puck), 2.0, 2.0)
    assert why is not None and "height ratio / radius ratio 2.5" in why
    assert size_mismatch(big_plate, object_shape(puck), 2.0, None) is None
    # a uniformly scaled copy passes
    small = disc_cloud(0.06, seed=8, height=0.015 * 0.6)
    assert size_mismatch(big_plate, object_shape(small), 2.0, 1.1) is None
    out = adjust(ObjectView(0, puck, T_START, initial_for(puck)),
                 similarity_index(np.array([0.95]), [big_plate]))
    assert out.rule == "initial" and out.grasp is not None
    assert "plate" in out.grasp.info["size_gate"]

"""The five key points, their confidences, and the minimum-area rectangle's axes."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from grasping.perception import compute_keypoints, keypoint_confidences
from grasping.perception.initial_grasp import fold_yaw
from grasping.perception.keypoints import min_area_rect_axes
from grasping.perception.segmentation import boxes_from_masks
from teleograsp.core.errors import InvalidInputError


def rotated_rect_mask(cx: float, cy: float, long_: float, short: float, angle: float,
                      shape=(240, 320)) -> np.ndarray:
    """Filled rectangle, long side at ``angle`` (rad) from the image u axis."""
    pts = cv2.boxPoints(((cx, cy), (long_, short), np.rad2deg(angle)))
    m = np.zeros(shape, np.uint8)
    cv2.fillPoly(m, [np.round(pts).astype(np.int32)], (1,))
    return m.astype(bool)


@given(st.floats(0, 1), st.floats(0, 1))
def test_confidences_follow_the_papers_rule(cm: float, cb: float) -> None:
    c = keypoint_confidences(cm, cb)
    assert c.shape == (5,)
    assert c.sum() == pytest.approx(1.0)
    assert c[0] == pytest.approx(cm / 2) and c[1] == pytest.approx(cb / 2)
    assert c[2] == pytest.approx(c[3]) and c[3] == pytest.approx(c[4])
    assert np.all(c >= 0)


def test_confidences_clip_out_of_range_input() -> None:
    np.testing.assert_allclose(keypoint_confidences(3.0, -1.0), [0.5, 0.0, 1 / 6, 1 / 6, 1 / 6])


@settings(max_examples=40, deadline=None)
@given(st.floats(-np.pi, np.pi), st.floats(30, 80), st.floats(8, 25))
def test_rect_short_axis_of_a_rotated_rectangle(angle: float, long_: float, short: float) -> None:
    m = rotated_rect_mask(160, 120, long_, short, angle)
    v, u = np.nonzero(m)
    _, size, short_axis = min_area_rect_axes(np.stack([u, v], 1))
    assert size[0] >= size[1]
    assert size[0] == pytest.approx(long_, abs=2.5) and size[1] == pytest.approx(short, abs=2.5)
    true_short = np.array([-np.sin(angle), np.cos(angle)])
    err = np.arccos(min(1.0, abs(float(short_axis @ true_short))))
    assert np.rad2deg(err) < 4.0


def test_keypoints_of_a_rectangle() -> None:
    m = rotated_rect_mask(160, 120, 60, 20, np.deg2rad(30))
    box = boxes_from_masks(m[None])[0]
    kp = compute_keypoints(m, box, 0.8, 0.6)
    np.testing.assert_allclose(kp.conf, [0.4, 0.3, 0.1, 0.1, 0.1])
    np.testing.assert_allclose(kp.uv[0], [160, 120], atol=1.0)  # centre of mass
    np.testing.assert_allclose(kp.uv[1], [160, 120], atol=1.5)  # nearest to the box centre
    for p in kp.uv[1:]:
        assert m[int(round(p[1])), int(round(p[0]))], "key points lie on the mask"
    # The two outline points across the short side are ~20 px apart, symmetric about the COM.
    assert np.linalg.norm(kp.uv[2] - kp.uv[3]) == pytest.approx(20, abs=3)
    np.testing.assert_allclose((kp.uv[2] + kp.uv[3]) / 2, kp.uv[0], atol=2.0)
    # The far outline point lies ~30 px along the long side.
    assert np.linalg.norm(kp.uv[4] - kp.uv[0]) == pytest.approx(30, abs=3)


def test_nearest_point_of_a_ring_lies_on_the_ring() -> None:
    m = np.zeros((100, 100), np.uint8)
    cv2.circle(m, (50, 50), 30, (1,), 6)  # the box centre is in the hole
    mask = m.astype(bool)
    kp = compute_keypoints(mask, boxes_from_masks(mask[None])[0], 1.0, 1.0)
    u, v = np.round(kp.uv[1]).astype(int)
    assert mask[v, u]
    assert np.hypot(u - 50, v - 50) == pytest.approx(27, abs=3)


def test_empty_mask_raises() -> None:
    with pytest.raises(InvalidInputError, match="empty"):
        compute_keypoints(np.zeros((10, 10), bool), np.array([0, 0, 10, 10]), 1, 1)


@given(st.floats(-20, 20))
def test_fold_yaw_range_and_equivalence(y: float) -> None:
    f = fold_yaw(y)
    assert -np.pi / 2 < f <= np.pi / 2
    # Same closing line: differ by a multiple of pi.
    k = (y - f) / np.pi
    assert k == pytest.approx(round(k), abs=1e-6)

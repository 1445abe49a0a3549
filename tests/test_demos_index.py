"""``DemoIndex``: the similarity index and the size gate in arrays give what the plain
per-demonstration loops give (``similarity_index`` then ``size_consistent_matches``)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from grasping.demos.analysis import similarity_index, size_consistent_matches
from grasping.demos.demo_index import DemoIndex
from grasping.demos.geometry import object_shape
from teleograsp.core.errors import InvalidInputError
from tests.demos_fixtures import demo_for, disc_cloud, rim_grasp


@pytest.fixture(scope="module")
def demos():
    out = []
    for k, r in enumerate([0.03, 0.05, 0.08, 0.12, 0.05, 0.02, 0.1, 0.06]):
        pts = disc_cloud(r, seed=k)
        if k % 3 == 1:  # taller objects: the height ratio and the proportion bound matter
            pts = pts * np.array([1.0, 1.0, 3.0])
        d = demo_for(pts, rim_grasp([0.35, 0, 0], 0.9 * r, z=0.012), label=f"kind{k % 3}")
        out.append(dataclasses.replace(d, demo_id=f"d{k}"))
    return out


def _plain(sims, demos, shape, ratio, prop):
    raw = similarity_index(sims, demos)
    kept, gated = size_consistent_matches(raw, shape, ratio, prop)
    return raw, kept, gated


def _key(m):
    return {k: (v.label, v.similarity, v.demo.demo_id) for k, v in m.items()}


@pytest.mark.parametrize("bounds", [(2.0, 2.0), (2.0, None), (None, 1.5), (None, None),
                                    (1.2, 1.1)])
def test_matches_equal_the_plain_loops(demos, bounds) -> None:
    index = DemoIndex(demos)
    rng = np.random.default_rng(0)
    n_gated = n_dropped = 0
    for trial in range(40):
        obj = disc_cloud(float(rng.uniform(0.015, 0.15)), seed=100 + trial)
        obj = obj * np.array([1.0, 1.0, float(rng.uniform(0.5, 4.0))])
        shape = object_shape(obj)
        sims = np.round(rng.uniform(0.3, 1.0, len(demos)), 1)  # ties within labels
        raw, kept, gated = index.matches(sims, shape, *bounds)
        p_raw, p_kept, p_gated = _plain(sims, demos, shape, *bounds)
        assert _key(raw) == _key(p_raw) and list(raw) == list(p_raw)
        assert _key(kept) == _key(p_kept) and list(kept) == list(p_kept)
        assert gated == p_gated
        n_gated += bool(gated)
        n_dropped += len(kept) < len(raw)
    if bounds != (None, None):  # the gate acted, down to whole labels left out
        assert n_gated > 0 and n_dropped > 0


def test_bad_input_is_refused_as_the_plain_functions_refuse(demos) -> None:
    index = DemoIndex(demos)
    shape = object_shape(disc_cloud(0.05, seed=9))
    with pytest.raises(InvalidInputError, match="similarities for"):
        index.matches(np.zeros(3), shape, 2.0)
    with pytest.raises(InvalidInputError, match="NaN or inf"):
        index.matches(np.full(len(demos), np.nan), shape, 2.0)
    with pytest.raises(InvalidInputError, match="must be >= 1"):
        index.matches(np.zeros(len(demos)), shape, 0.5)

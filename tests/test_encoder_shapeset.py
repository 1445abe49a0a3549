"""Shape set: wrist-camera views are geometrically right, the build is deterministic, the split
is by object type."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import trimesh

from grasping.encoder import procedural
from grasping.encoder.render import ViewConfig, look_at_T_world_camera, render_view, resample
from grasping.encoder.shapeset import ShapeSet, ShapeSetConfig, build_shapeset, split_types
from grasping.encoder.sources import kind_of, merge_kinds, procedural_types, pybullet_types

SMOKE = replace(ShapeSetConfig.smoke(), max_types=8, instances=2, views=2)


def test_top_view_of_a_box_sees_its_top_face() -> None:
    box = trimesh.creation.box([0.1, 0.08, 0.04])  # top face at z = 0.02
    T = look_at_T_world_camera(np.array([0.0, 0.0, 0.45]), np.zeros(3))
    pts = render_view(box, T, np.random.default_rng(0), ViewConfig(noise=False))
    assert len(pts) > 500
    # Camera looks straight down from 0.45 m: every hit is on the top face, 0.43 m away.
    np.testing.assert_allclose(pts[:, 2], 0.43, atol=1e-6)
    assert np.ptp(pts[:, 0]) == pytest.approx(0.1, abs=0.01) or \
        np.ptp(pts[:, 0]) == pytest.approx(0.08, abs=0.01)


def test_partial_view_is_one_sided_and_noisy_with_noise() -> None:
    sphere = trimesh.creation.icosphere(3, 0.05)
    T = look_at_T_world_camera(np.array([0.4, 0.0, 0.0]), np.zeros(3))
    exact = render_view(sphere, T, np.random.default_rng(0), ViewConfig(noise=False))
    noisy = render_view(sphere, T, np.random.default_rng(0), ViewConfig(noise=True))
    # Only the near hemisphere is visible: depths within [0.35, 0.4].
    assert exact[:, 2].min() >= 0.35 - 1e-3 and exact[:, 2].max() <= 0.40 + 1e-3
    r = np.linalg.norm(exact - [0, 0, 0.4], axis=1)
    np.testing.assert_allclose(r, 0.05, atol=2e-3)  # on the (faceted) sphere
    assert len(noisy) < len(exact)  # grazing returns dropped
    assert np.std(np.linalg.norm(noisy - [0, 0, 0.4], axis=1)) > np.std(r)


def test_resample_exact_count() -> None:
    rng = np.random.default_rng(0)
    for m in (10, 512, 2000):
        out = resample(rng.normal(size=(m, 3)), 512, rng)
        assert out.shape == (512, 3)


def test_generators_rest_on_table_with_sane_size() -> None:
    rng = np.random.default_rng(0)
    for name, (_, gen) in procedural.GENERATORS.items():
        m = gen(rng)
        assert m.bounds[0][2] == pytest.approx(0.0, abs=1e-9), name
        assert 0.008 < np.max(m.extents) < 0.3, name


def test_pybullet_types_load() -> None:
    types = pybullet_types(n_random=2, seed=0)
    assert any(t.name == "duck" for t in types)
    assert sum(t.name.startswith("random_") for t in types) == 2
    m = types[0].make(np.random.default_rng(0))
    assert len(m.faces) > 0 and m.bounds[0][2] == pytest.approx(0.0, abs=1e-9)


def test_kinds_merge_across_sources() -> None:
    assert kind_of("bowl_large") == "bowl" and kind_of("random_blob_017") == "random_017"
    types = procedural_types()
    bowl = next(t for t in types if t.name == "bowl")
    fake = replace(bowl, name="bowl_small", source="library")
    merged = merge_kinds([*types, fake])
    assert len(merged) == len(types)
    assert next(t for t in merged if t.name == "bowl").source == "library+procedural"


def test_split_is_by_type_and_stratified() -> None:
    cats = ["a"] * 8 + ["b"] * 4 + ["c"] * 2
    held = split_types(cats, 0.25, seed=0)
    assert held[:8].sum() == 2 and held[8:12].sum() == 1 and held[12:].sum() == 0
    np.testing.assert_array_equal(held, split_types(cats, 0.25, seed=0))


def test_build_is_deterministic_and_round_trips(tmp_path: Path) -> None:
    a = build_shapeset(SMOKE, progress=False)
    b = build_shapeset(SMOKE, progress=False)
    np.testing.assert_array_equal(a.points, b.points)
    n_types = len(a.type_names)
    assert a.points.shape == (n_types * 2 * 3, SMOKE.points, 3)
    assert set(a.view_idx.tolist()) == {-1, 0, 1}
    # Train and held-out clouds never share a type.
    assert not set(a.type_idx[a.heldout]) & set(a.type_idx[~a.heldout])
    assert a.heldout.any() and (~a.heldout).any()
    # Partial views lie in front of the wrist camera, within its range.
    part = a.points[a.view_idx >= 0]
    assert part[..., 2].min() > 0.15 and part[..., 2].max() < 0.75
    path = tmp_path / "s.npz"
    a.save(path)
    c = ShapeSet.load(path)
    np.testing.assert_allclose(c.points, a.points, atol=1e-4)
    assert c.type_names == a.type_names and c.meta["config"]["seed"] == 0
    other = build_shapeset(replace(SMOKE, seed=1), progress=False)
    assert not np.allclose(other.points, a.points)

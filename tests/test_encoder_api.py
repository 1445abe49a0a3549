"""The shipped encoder: loads offline, unit embeddings, calibrated similarity, bad input, and
retrieval on held-out object types well above chance."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from grasping.encoder import (
    Calibration,
    PointCloudEncoder,
    load_default_encoder,
    normalize_cloud,
    similarity,
    similarity_matrix,
)
from grasping.encoder.api import DEFAULT_WEIGHTS, load_encoder
from grasping.encoder.evaluate import encoder_raw_sim, retrieval_sets, top1_accuracy
from grasping.encoder.shapeset import ShapeSetConfig, build_shapeset
from grasping.encoder.sources import all_types
from teleograsp.core.errors import InvalidInputError, ModelWeightsError


@pytest.fixture(scope="module")
def enc() -> PointCloudEncoder:
    return load_default_encoder()


def _cloud(seed: int, n: int = 400) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.normal(size=(n, 3)) * [0.05, 0.03, 0.01] + [0.0, 0.0, 0.45]


def test_shipped_weights_are_small_and_documented() -> None:
    assert DEFAULT_WEIGHTS.stat().st_size < 5_000_000
    enc = load_encoder(DEFAULT_WEIGHTS)
    assert "train-encoder" in enc.meta["command"] and enc.meta["calibration"]
    assert load_default_encoder() is load_default_encoder()  # cached


def test_embed_unit_vectors_and_similarity_range(enc: PointCloudEncoder) -> None:
    clouds = [_cloud(i, 200 + 100 * i) for i in range(5)]
    e = enc.embed(clouds)
    assert e.shape == (5, enc.dim)
    np.testing.assert_allclose(np.linalg.norm(e, axis=1), 1.0, atol=1e-5)
    s = enc.similarity_matrix(e, e)
    assert s.shape == (5, 5) and np.all(s <= 1) and np.all(s >= -1)
    np.testing.assert_allclose(np.diag(s), 1.0, atol=1e-4)
    # Clouds or embeddings give the same matrix; embeddings are translation/scale invariant.
    np.testing.assert_allclose(enc.similarity_matrix(clouds, clouds), s, atol=1e-5)
    moved = [3.0 * c + [1.0, -2.0, 0.5] for c in clouds]
    np.testing.assert_allclose(enc.embed(moved), e, atol=1e-4)
    assert similarity(clouds[0], clouds[1]) == pytest.approx(float(s[0, 1]), abs=1e-5)
    assert similarity_matrix(e[:2], e).shape == (2, 5)


@pytest.mark.parametrize(("cloud", "match"), [
    (np.random.default_rng(0).normal(size=(5, 3)), "need at least"),
    (np.full((100, 3), np.nan), "finite points"),
    (np.ones((100, 3)), "equal"),
    (np.random.default_rng(0).normal(size=(100, 3)) * 1e12, "exceed"),
    (np.zeros((100, 2)), "shape"),
])
def test_bad_input_raises_or_is_low_confidence(enc: PointCloudEncoder, cloud: np.ndarray,
                                               match: str) -> None:
    with pytest.raises(InvalidInputError, match=match):
        enc.embed([_cloud(0), cloud])
    with pytest.raises(InvalidInputError):
        enc.similarity(cloud, _cloud(1))
    e = enc.embed([_cloud(0), cloud], invalid="low")
    assert np.all(e[1] == 0) and np.linalg.norm(e[0]) == pytest.approx(1.0, abs=1e-5)
    s = enc.similarity_matrix(e, e)
    assert np.all(np.isfinite(s))
    assert s[1, 0] == -1.0 and s[0, 1] == -1.0 and s[1, 1] == -1.0


def test_nan_embeddings_and_single_array_rejected(enc: PointCloudEncoder) -> None:
    bad = np.full((2, enc.dim), np.nan, np.float32)
    with pytest.raises(InvalidInputError, match="NaN"):
        enc.similarity_matrix(bad, bad)
    with pytest.raises(InvalidInputError, match="list"):
        enc.embed(_cloud(0))  # type: ignore[arg-type]
    assert normalize_cloud(_cloud(0))[2] > 0


def test_calibration_is_monotone_and_bounded() -> None:
    cal = Calibration(0.3, 0.6)
    x = np.linspace(-1, 1, 201)
    y = cal.apply(x)
    assert np.all(np.diff(y) > 0) and y[0] == -1 and y[-1] == 1
    assert cal.apply(0.3) == pytest.approx(0.7) and cal.apply(0.6) == pytest.approx(0.9)
    assert cal.apply(np.nan) == -1.0 and cal.apply(5.0) == 1.0
    with pytest.raises(InvalidInputError):
        Calibration(0.8, 0.5)


def test_missing_weights_raise(tmp_path) -> None:
    with pytest.raises(ModelWeightsError, match="missing"):
        load_encoder(tmp_path / "nope.pt")


def test_retrieval_on_heldout_types_beats_chance(enc: PointCloudEncoder) -> None:
    """A small fresh build of types the shipped model never trained on."""
    trained = set(enc.meta["train_types"])
    cfg = replace(ShapeSetConfig(), seed=123, instances=3, views=3)
    types = [t for t in all_types(cfg.n_random, 0, use_library=False) if t.name not in trained]
    types = [t for t in types if not t.name.startswith("random_")][:6] + \
        [t for t in types if t.name.startswith("random_")][:2]
    assert len(types) >= 6
    ss = build_shapeset(cfg, progress=False, types=types, heldout=np.ones(len(types), bool))
    q, lib = retrieval_sets(ss, ss.type_heldout, 2, 1)
    acc = top1_accuracy(encoder_raw_sim(enc, ss, q, lib), ss, q, lib)
    chance = 1.0 / len(types)
    assert acc["top1_type"] > max(3 * chance, 0.6), acc

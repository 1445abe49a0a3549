"""A tiny SimCLR run on the smoke shape set: steps, checkpoints, resume, final evaluation."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path
from typing import Literal

import numpy as np
import pytest
import torch

from grasping.encoder.model import ContrastiveModel, ModelConfig
from grasping.encoder.shapeset import ShapeSetConfig, build_shapeset
from grasping.encoder.train import TrainConfig, train
from teleograsp.core.errors import InvalidInputError, ModelWeightsError


@pytest.fixture(scope="module")
def smoke_shapes(tmp_path_factory: pytest.TempPathFactory) -> Path:
    cfg = replace(ShapeSetConfig.smoke(), max_types=10, instances=3, views=3)
    path = tmp_path_factory.mktemp("shapes") / "smoke.npz"
    build_shapeset(cfg, progress=False).save(path)
    return path


@pytest.mark.parametrize("arch", ["pointnet", "dgcnn"])
def test_models_are_permutation_invariant(arch: Literal["pointnet", "dgcnn"]) -> None:
    torch.manual_seed(0)
    model = ContrastiveModel(ModelConfig(arch, width=8, projection_dim=16, k=4)).eval()
    x = torch.randn(3, 64, 3)
    h, z = model(x)
    assert h.shape == (3, 32) and z.shape == (3, 16)
    h2, _ = model(x[:, torch.randperm(64)])
    torch.testing.assert_close(h, h2, atol=1e-5, rtol=1e-5)


def _cfg(shapes: Path, out: Path, epochs: int, resume: bool = False,
         stop_after: int | None = None) -> TrainConfig:
    return TrainConfig(seed=0, epochs=epochs, steps_per_epoch=2, batch_size=8, points=128,
                       stop_after=stop_after,
                       threads=1, shapes_path=shapes, out_dir=out, resume=resume,
                       progress=False, evaluate=False, model=ModelConfig(width=8,
                                                                          projection_dim=16))


def test_train_resume_and_evaluate(smoke_shapes: Path, tmp_path: Path) -> None:
    # Straight through 2 epochs vs interrupted after 1 epoch + resume: the same weights.
    _, meta_a = train(_cfg(smoke_shapes, tmp_path / "a", 2))
    train(_cfg(smoke_shapes, tmp_path / "b", 2, stop_after=1))
    state = torch.load(tmp_path / "b" / "last.pt", weights_only=True)
    assert state["epoch"] == 1
    _, meta_b = train(_cfg(smoke_shapes, tmp_path / "b", 2, resume=True))
    assert [h["epoch"] for h in meta_b["history"]] == [1, 2]
    wa = torch.load(tmp_path / "a" / "encoder.pt", weights_only=True)
    wb = torch.load(tmp_path / "b" / "encoder.pt", weights_only=True)
    for k in wa:
        torch.testing.assert_close(wa[k], wb[k], atol=1e-5, rtol=1e-4)
    assert all(np.isfinite(h["loss"]) for h in meta_a["history"])
    with pytest.raises(InvalidInputError, match="schedule"):
        train(_cfg(smoke_shapes, tmp_path / "b", 3, resume=True))
    (tmp_path / "b" / "last.pt").write_bytes(b"truncated")  # a broken checkpoint is named
    with pytest.raises(ModelWeightsError, match="last.pt is not a readable weights file"):
        train(_cfg(smoke_shapes, tmp_path / "b", 2, resume=True))

    # The final evaluation writes the calibration, the figures and the plot.
    cfg = replace(_cfg(smoke_shapes, tmp_path / "c", 1), evaluate=True)
    enc, meta = train(cfg)
    saved = json.loads((tmp_path / "c" / "encoder.json").read_text())
    assert saved["command"] and saved["train_config"]["epochs"] == 1
    cal = saved["calibration"]
    assert -1 < cal["raw_r"] < cal["raw_l"] < 1
    ev = saved["evaluation"]
    for m in ("encoder", "descriptor", "chamfer"):
        assert 0.0 <= ev[m]["top1_type"] <= 1.0
    assert (tmp_path / "c" / "similarity.png").stat().st_size > 1000
    assert ev["objects_per_s_1thread"] > 0
    assert meta["evaluation"]["queries"] == ev["queries"]
    e = enc.embed([np.random.default_rng(0).normal(size=(50, 3))])
    # embed_from="auto" picked h (32-d) or z (16-d) on train-type retrieval, and says which.
    assert saved["embed_from"] == enc.embed_from in ("h", "z")
    assert e.shape == (1, 32 if enc.embed_from == "h" else 16)
    np.testing.assert_allclose(np.linalg.norm(e, axis=1), 1.0, atol=1e-5)

"""The one weights loader (``grasping.encoder.weights``): the shipped point-cloud encoder and
Table III's image encoders load through it, round-trip through its saver, and every way a
file can be wrong is a ModelWeightsError that names the file."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch

from grasping.encoder.api import DEFAULT_WEIGHTS, load_default_encoder, load_encoder
from grasping.encoder.weights import load_weights, meta_path, read_meta, read_state
from teleograsp.bench.ablation import (
    ImageEncoder,
    encoder_path,
    load_image_encoder,
    save_encoder,
)
from teleograsp.core.errors import ModelWeightsError


def _copy(src: Path, dest_dir: Path) -> Path:
    dest = dest_dir / src.name
    shutil.copyfile(src, dest)
    shutil.copyfile(meta_path(src), meta_path(dest))
    return dest


def test_shipped_encoder_loads_the_same_from_a_copy(tmp_path: Path) -> None:
    copy = load_encoder(_copy(DEFAULT_WEIGHTS, tmp_path))
    ref = load_default_encoder()
    cloud = np.random.default_rng(0).normal(size=(300, 3)) * [0.03, 0.02, 0.01]
    np.testing.assert_array_equal(copy.embed([cloud]), ref.embed([cloud]))
    assert copy.calibration == ref.calibration


def test_image_encoder_round_trips_through_the_saver(tmp_path: Path) -> None:
    enc = load_image_encoder(encoder_path("rgb"))
    path = tmp_path / "sub" / "crop_encoder_rgb.pt"
    save_encoder(enc, path, {"note": "round trip"})
    back = load_image_encoder(path)
    assert json.loads(meta_path(path).read_text())["note"] == "round trip"
    crops = np.random.default_rng(1).uniform(0, 1, (2, 3, 64, 64)).astype(np.float32)
    np.testing.assert_array_equal(back.embed(crops), enc.embed(crops))
    assert back.calibration == enc.calibration and back.channels == 3


@pytest.mark.parametrize("loader, src", [(load_encoder, DEFAULT_WEIGHTS),
                                         (load_image_encoder, encoder_path("rgbd"))])
def test_every_broken_file_is_named(tmp_path: Path, loader, src: Path) -> None:
    w = _copy(src, tmp_path)
    side = meta_path(w)
    good_meta = side.read_text()

    side.unlink()  # the sidecar missing
    with pytest.raises(ModelWeightsError, match=re.escape(str(side))):
        loader(w)
    side.write_text("{not json")
    with pytest.raises(ModelWeightsError, match=re.escape(str(side))):
        loader(w)
    side.write_text("[1, 2]")
    with pytest.raises(ModelWeightsError, match="JSON object"):
        loader(w)
    meta = json.loads(good_meta)
    meta.pop("calibration" if "channels" in meta else "points")  # a field the build needs
    side.write_text(json.dumps(meta))
    with pytest.raises(ModelWeightsError, match=re.escape(f"{side}: field")):
        loader(w)
    side.write_text(good_meta)

    w.write_bytes(b"not a torch file")
    with pytest.raises(ModelWeightsError, match=re.escape(f"{w} is not a readable weights file")):
        loader(w)
    torch.save({"something": torch.zeros(3)}, w)
    with pytest.raises(ModelWeightsError, match=re.escape(f"{w} do not match the network")):
        loader(w)
    w.unlink()
    with pytest.raises(ModelWeightsError, match=re.escape(f"{w} missing")):
        loader(w)


def test_image_weights_of_the_other_input_do_not_load(tmp_path: Path) -> None:
    """RGB weights under an RGB-D sidecar: the first convolution does not fit."""
    w = _copy(encoder_path("rgb"), tmp_path)
    meta = json.loads(meta_path(w).read_text())
    meta_path(w).write_text(json.dumps({**meta, "channels": 4}))
    with pytest.raises(ModelWeightsError, match="do not match the network"):
        load_image_encoder(w)
    meta_path(w).write_text(json.dumps({**meta, "channels": 5}))
    with pytest.raises(ModelWeightsError, match="malformed"):
        load_image_encoder(w)


def test_the_loader_reads_any_encoder_with_a_model(tmp_path: Path) -> None:
    src = load_image_encoder(encoder_path("rgbd"))
    w = tmp_path / "x.pt"
    save_encoder(src, w, {})
    assert read_meta(w)["channels"] == 4
    assert set(read_state(w)) == set(src.model.state_dict())
    built = load_weights(w, lambda m: ImageEncoder(type(src.model)(int(m["channels"])), 4,
                                                   src.calibration))
    for k, v in src.model.state_dict().items():
        assert torch.equal(built.model.state_dict()[k], v)

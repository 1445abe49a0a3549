"""The contrastive point-cloud encoder (SimCLR on point clouds) and its similarity index.

    from grasping.encoder import load_default_encoder
    enc = load_default_encoder()                       # shipped weights, no network
    E = enc.embed([cloud_a, cloud_b])                  # (2, D) unit vectors
    S = enc.similarity_matrix(E, library_embeddings)   # (2, L) calibrated, in [-1, 1]

Stages: ``grasping build-shapes`` (shapeset.py) -> ``grasping train-encoder`` (train.py) ->
``grasping eval-encoder`` (evaluate.py). torch loads when the encoder is first used.
"""

from __future__ import annotations

import importlib
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from grasping.encoder.augment import normalize_cloud as normalize_cloud
from grasping.encoder.calibration import T_ROTATION as T_ROTATION
from grasping.encoder.calibration import T_TRANSLATION as T_TRANSLATION
from grasping.encoder.calibration import Calibration as Calibration

if TYPE_CHECKING:
    from grasping.encoder.api import PointCloudEncoder as PointCloudEncoder
    from grasping.encoder.api import load_default_encoder as load_default_encoder
    from grasping.encoder.api import load_encoder as load_encoder

# torch loads on first use of these, not on ``import grasping.encoder.<stage>`` (a stage's
# ``--help`` stays fast).
_FROM_API = ("PointCloudEncoder", "load_default_encoder", "load_encoder")


def __getattr__(name: str) -> Any:
    if name in _FROM_API:
        return getattr(importlib.import_module("grasping.encoder.api"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def similarity(cloud_a: ArrayLike, cloud_b: ArrayLike) -> float:
    """Calibrated similarity index in [-1, 1] of two (N, 3) clouds (the shipped encoder)."""
    from grasping.encoder.api import load_default_encoder

    return load_default_encoder().similarity(cloud_a, cloud_b)


def similarity_matrix(query: Sequence[ArrayLike] | NDArray,
                      library: Sequence[ArrayLike] | NDArray) -> NDArray[np.float64]:
    """(B, L) calibrated similarity of B clouds or embeddings against L (the shipped encoder)."""
    from grasping.encoder.api import load_default_encoder

    return load_default_encoder().similarity_matrix(query, library)


__all__ = ["T_ROTATION", "T_TRANSLATION", "Calibration", "PointCloudEncoder",
           "load_default_encoder", "load_encoder", "normalize_cloud", "similarity",
           "similarity_matrix"]

"""The encoder as the grasp engine uses it: embed clouds, compare them, one calibrated index.

    enc = load_default_encoder()              # the shipped weights, no network
    E = enc.embed([cloud_a, cloud_b])          # (2, D) unit vectors
    S = enc.similarity_matrix(E, library_E)    # (2, L) calibrated similarity in [-1, 1]
    s = enc.similarity(cloud_a, cloud_b)       # float in [-1, 1]

Similarities are the cosine of the embeddings passed through the shipped calibration (see
``calibration.py``), so the paper's thresholds t_r = 0.7 and t_l = 0.9 apply to them directly.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Literal, Protocol

import numpy as np
import torch
from numpy.typing import ArrayLike, NDArray

from grasping.encoder.augment import prepare
from grasping.encoder.calibration import Calibration
from grasping.encoder.config import DEFAULT_WEIGHTS  # re-exported here too
from grasping.encoder.model import ContrastiveModel, ModelConfig
from grasping.encoder.weights import load_weights
from teleograsp.core.errors import InvalidInputError


@dataclass
class EncoderInfo:
    """What the weights file says about itself."""

    model: ModelConfig
    points: int
    embed_from: Literal["h", "z"]
    calibration: Calibration
    meta: dict


class HasCloud(Protocol):
    """An object that carries its cloud: a detection or a demonstration."""

    @property
    def points_camera(self) -> NDArray: ...


class PointCloudEncoder:
    """A trained contrastive model in eval mode plus its input size and calibration.

    It is the grasp engine's default :class:`grasping.demos.engine.ObjectEncoder`
    (:meth:`embed_detections`, :meth:`embed_demonstrations`, :meth:`similarity_matrix`).
    """

    def __init__(self, model: ContrastiveModel, points: int, embed_from: Literal["h", "z"] = "h",
                 calibration: Calibration | None = None, meta: dict | None = None,
                 canonical: bool = False) -> None:
        self.model = model.eval()
        self.canonical = canonical
        self.points = int(points)
        self.embed_from: Literal["h", "z"] = embed_from
        self.calibration = calibration or Calibration()
        self.meta = meta or {}

    @property
    def dim(self) -> int:
        cfg = self.model.cfg
        return cfg.feature_dim if self.embed_from == "h" else cfg.projection_dim

    def embed(self, clouds: Sequence[ArrayLike], invalid: Literal["raise", "low"] = "raise",
              batch_size: int = 256) -> NDArray[np.float32]:
        """Embed clouds (each (N_i, 3), any frame, metres) into (B, D) unit vectors.

        Each cloud is normalised (centre, unit radius), resampled to ``self.points``
        deterministically and, if the model was trained so, rotated into its principal axes.
        A cloud that cannot be encoded (fewer than 8 finite points, all points equal,
        coordinates beyond 1e4 m) raises InvalidInputError naming its index, or with
        ``invalid="low"`` gets the zero vector, whose similarity to anything is -1.
        """
        if isinstance(clouds, np.ndarray) and clouds.ndim == 2:
            raise InvalidInputError("embed takes a list of (N, 3) clouds; wrap a single cloud "
                                    "in a list")
        prepared = np.zeros((len(clouds), self.points, 3), np.float32)
        ok = np.zeros(len(clouds), bool)
        for i, c in enumerate(clouds):
            try:
                # seed 0 for every cloud: its embedding never depends on its batch position
                prepared[i], _ = prepare(c, self.points, seed=0, canonical=self.canonical)
                ok[i] = True
            except InvalidInputError as exc:
                if invalid == "raise":
                    raise InvalidInputError(f"clouds[{i}]: {exc}") from exc
        out = np.zeros((len(clouds), self.dim), np.float32)
        idx = np.flatnonzero(ok)
        with torch.inference_mode():
            for s in range(0, len(idx), batch_size):
                sel = idx[s:s + batch_size]
                h, z = self.model(torch.from_numpy(prepared[sel]))
                e = h if self.embed_from == "h" else z
                out[sel] = torch.nn.functional.normalize(e, dim=1).numpy()
        return out

    def embed_detections(self, frame: object, detections: Sequence[HasCloud]
                         ) -> NDArray[np.float32]:
        """(B, D) embeddings of detected objects' clouds (``points_camera``); the frame is not
        needed. A cloud that cannot be encoded gets the zero vector (``invalid="low"``)."""
        del frame
        return self.embed([d.points_camera for d in detections], invalid="low")

    def embed_demonstrations(self, demos: Sequence[HasCloud]) -> NDArray[np.float32]:
        """(L, D) embeddings of demonstrated objects' clouds, as :meth:`embed_detections`."""
        return self.embed([d.points_camera for d in demos], invalid="low")

    def raw_similarity_matrix(self, query: Sequence[ArrayLike] | NDArray,
                              library: Sequence[ArrayLike] | NDArray) -> NDArray[np.float64]:
        """Cosine similarity (B, L) before calibration; zero embeddings give -1."""
        q, lib = self._as_embeddings(query, "query"), self._as_embeddings(library, "library")
        s = q.astype(np.float64) @ lib.astype(np.float64).T
        bad = (np.linalg.norm(q, axis=1) < 0.5)[:, None] | (np.linalg.norm(lib, axis=1) < 0.5)[None]
        return np.where(bad, -1.0, np.clip(s, -1.0, 1.0))

    def similarity_matrix(self, query: Sequence[ArrayLike] | NDArray,
                          library: Sequence[ArrayLike] | NDArray) -> NDArray[np.float64]:
        """Calibrated similarity index (B, L) in [-1, 1].

        Args:
            query: (B, D) embeddings from :meth:`embed`, or a list of B clouds.
            library: (L, D) embeddings, or a list of L clouds.
        """
        return self.calibration.apply(self.raw_similarity_matrix(query, library))

    def similarity(self, cloud_a: ArrayLike, cloud_b: ArrayLike) -> float:
        """Calibrated similarity index of two clouds, in [-1, 1]."""
        return float(self.similarity_matrix([cloud_a], [cloud_b])[0, 0])

    def _as_embeddings(self, x: Sequence[ArrayLike] | NDArray, what: str) -> NDArray[np.float32]:
        if isinstance(x, np.ndarray) and x.ndim == 2 and x.shape[1] == self.dim \
                and x.shape[1] != 3:
            e = x.astype(np.float32)
            if not np.all(np.isfinite(e)):
                raise InvalidInputError(f"{what} embeddings contain NaN or inf")
            n = np.linalg.norm(e, axis=1, keepdims=True)
            return np.where(n > 1e-6, e / np.maximum(n, 1e-12), 0.0).astype(np.float32)
        return self.embed(list(x))


def load_encoder(weights: Path = DEFAULT_WEIGHTS) -> PointCloudEncoder:
    """Load an encoder from ``weights`` (.pt) and its sidecar ``.json`` (config, calibration),
    through the one weights loader (:func:`grasping.encoder.weights.load_weights`).

    Raises:
        ModelWeightsError: a file missing or wrong, naming it.
    """
    def build(meta: dict) -> PointCloudEncoder:
        cal = Calibration.from_dict(meta["calibration"]) if meta.get("calibration") else None
        return PointCloudEncoder(ContrastiveModel(ModelConfig(**meta["model"])),
                                 int(meta["points"]), meta.get("embed_from", "h"), cal, meta,
                                 canonical=bool(meta.get("canonical", False)))

    return load_weights(weights, build, what="encoder weights",
                        remedy="train them with `grasping train-encoder` (nothing is downloaded)")


@lru_cache(maxsize=1)
def load_default_encoder() -> PointCloudEncoder:
    """The shipped encoder (cached: one load per process)."""
    return load_encoder(DEFAULT_WEIGHTS)

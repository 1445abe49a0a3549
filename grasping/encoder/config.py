"""The encoder's settings that do not need torch: the network shape and where the shipped
weights lie. The command-line configs (``train-encoder``, ``eval-encoder``) are built from these
without importing torch, so their ``--help`` is fast; torch loads when a command runs."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Literal

WEIGHTS_DIR = Path(__file__).resolve().parent / "weights"
DEFAULT_WEIGHTS = WEIGHTS_DIR / "encoder.pt"


@dataclass(frozen=True)
class ModelConfig:
    """Network shape."""

    arch: Literal["pointnet", "dgcnn"] = "pointnet"  # encoder f: PointNet or DGCNN
    width: int = 32  # first layer channels; then 2w, 4w; h has 4w dimensions
    projection_dim: int = 128  # dimensions of the projector output z
    k: int = 16  # DGCNN neighbours

    @property
    def feature_dim(self) -> int:
        return 4 * self.width

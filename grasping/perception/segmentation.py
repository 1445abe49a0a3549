"""The segmenter interface: an RGB-D frame in, instance masks with boxes and confidences out."""

from __future__ import annotations

import abc
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from teleograsp.core.errors import InvalidInputError
from teleograsp.core.frame import RGBDFrame


@dataclass(frozen=True)
class Segmentation:
    """Instance segmentation of one frame.

    Attributes:
        masks: (K, H, W) bool, one mask per instance.
        boxes: (K, 4) float64 ``x0, y0, x1, y1`` pixel boxes (inclusive-exclusive).
        scores: (K,) float64 mask confidences in [0, 1].
        box_scores: (K,) float64 box confidences in [0, 1] (a detector's box score; the
            geometric segmenter derives one from the box's fill). Defaults to ``scores``.
        reason: why there are no instances, when K = 0 for a known cause.
        info: free-form details (e.g. the fitted table plane), JSON-serialisable.
    """

    masks: NDArray[np.bool_]
    boxes: NDArray[np.float64]
    scores: NDArray[np.float64]
    box_scores: NDArray[np.float64] | None = None
    reason: str | None = None
    info: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        masks = np.asarray(self.masks, dtype=bool)
        if masks.ndim != 3:
            raise InvalidInputError(f"masks must be (K, H, W), got shape {masks.shape}")
        k = masks.shape[0]
        boxes = np.asarray(self.boxes, dtype=np.float64).reshape(-1, 4) if k else np.zeros((0, 4))
        scores = np.asarray(self.scores, dtype=np.float64).reshape(-1)
        box_scores = scores if self.box_scores is None else np.asarray(
            self.box_scores, dtype=np.float64).reshape(-1)
        for name, arr in (("boxes", boxes), ("scores", scores), ("box_scores", box_scores)):
            if arr.shape[0] != k:
                raise InvalidInputError(f"{name} has {arr.shape[0]} rows for {k} masks")
            if not np.all(np.isfinite(arr)):
                raise InvalidInputError(f"{name} contains NaN or inf")
        object.__setattr__(self, "masks", masks)
        object.__setattr__(self, "boxes", boxes)
        object.__setattr__(self, "scores", np.clip(scores, 0.0, 1.0))
        object.__setattr__(self, "box_scores", np.clip(box_scores, 0.0, 1.0))

    def __len__(self) -> int:
        return int(self.masks.shape[0])

    @classmethod
    def empty(cls, shape: tuple[int, int], reason: str,
              info: dict[str, Any] | None = None) -> Segmentation:
        """No instances in an (H, W) image, with the reason."""
        return cls(np.zeros((0, *shape), bool), np.zeros((0, 4)), np.zeros(0), None, reason,
                   dict(info or {}))


def boxes_from_masks(masks: NDArray[np.bool_]) -> NDArray[np.float64]:
    """Tight ``x0, y0, x1, y1`` boxes (K, 4) of (K, H, W) masks (x1, y1 exclusive)."""
    out = np.zeros((masks.shape[0], 4))
    for i, m in enumerate(masks):
        rows = np.flatnonzero(m.any(axis=1))
        cols = np.flatnonzero(m.any(axis=0))
        if rows.size:
            out[i] = (cols[0], rows[0], cols[-1] + 1, rows[-1] + 1)
    return out


class Segmenter(abc.ABC):
    """Turns an RGB-D frame into instance masks. Implementations must not read simulator
    ground truth: only the frame."""

    @abc.abstractmethod
    def segment(self, frame: RGBDFrame) -> Segmentation:
        """Segment ``frame`` into object instances.

        Args:
            frame: the RGB-D frame (depth 0 = missing).

        Returns:
            The instances; an empty :class:`Segmentation` with ``reason`` when there is none.
        """

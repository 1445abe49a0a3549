"""FastSAM (the paper's segmenter) behind the optional ``fastsam`` extra (``ultralytics``).

Used only when pointed at a weights file on disk; nothing is ever downloaded. Get the weights
(``FastSAM-s.pt`` or ``FastSAM-x.pt``) from the FastSAM project's releases
(https://github.com/CASIA-IVA-Lab/FastSAM) on a machine with network access, copy the file here,
and install the extra: ``pip install 'teleograsp[fastsam]'``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from grasping.perception.segmentation import Segmentation, Segmenter, boxes_from_masks
from teleograsp.core.errors import ModelWeightsError
from teleograsp.core.frame import RGBDFrame

HOW_TO_GET_WEIGHTS = (
    "download FastSAM-s.pt (or FastSAM-x.pt) from the FastSAM releases "
    "(https://github.com/CASIA-IVA-Lab/FastSAM) on a machine with network access, copy it to "
    "this machine and pass its path; install the extra with pip install 'teleograsp[fastsam]'. "
    "Without them, use the default GeometricSegmenter (no weights needed)")


@dataclass(frozen=True)
class FastSAMConfig:
    """FastSAM settings.

    Attributes:
        weights: path of the ``.pt`` weights file on disk (required).
        imgsz: network input size.
        conf: confidence threshold.
        iou: NMS IoU threshold.
        device: torch device string (``"cpu"``, ``"cuda:0"``).
        max_area_fraction: masks covering more of the image than this (the table) are dropped.
    """

    weights: Path
    imgsz: int = 640
    conf: float = 0.4
    iou: float = 0.9
    device: str = "cpu"
    max_area_fraction: float = 0.3


class FastSAMSegmenter(Segmenter):
    """Everything-mode FastSAM on the RGB image; depth is not used.

    Raises:
        ModelWeightsError: the weights file does not exist, ``ultralytics`` is not installed, or
            the file is not FastSAM weights. The message says how to get them.
    """

    def __init__(self, config: FastSAMConfig) -> None:
        self.config = config
        path = Path(config.weights).expanduser()
        if not path.is_file():
            raise ModelWeightsError(f"FastSAM weights not found at {path}: {HOW_TO_GET_WEIGHTS}")
        try:
            from ultralytics import FastSAM  # type: ignore[import-not-found]
        except ImportError as e:
            raise ModelWeightsError(
                f"FastSAM needs the optional 'ultralytics' package ({e}): {HOW_TO_GET_WEIGHTS}"
            ) from e
        try:
            self._model: Any = FastSAM(str(path))
        except Exception as e:  # ultralytics raises many kinds for a bad file
            raise ModelWeightsError(f"{path} is not usable FastSAM weights ({e}): "
                                    f"{HOW_TO_GET_WEIGHTS}") from e

    def segment(self, frame: RGBDFrame) -> Segmentation:
        cfg = self.config
        h, w = frame.shape
        results = self._model(frame.rgb[..., ::-1].copy(), device=cfg.device, retina_masks=True,
                              imgsz=cfg.imgsz, conf=cfg.conf, iou=cfg.iou, verbose=False)
        res = results[0] if results else None
        if res is None or res.masks is None or len(res.masks) == 0:
            return Segmentation.empty((h, w), "FastSAM found no segments")
        masks = res.masks.data.cpu().numpy() > 0.5
        if masks.shape[1:] != (h, w):
            import cv2

            masks = np.stack([cv2.resize(m.astype(np.uint8), (w, h),
                                         interpolation=cv2.INTER_NEAREST) > 0 for m in masks])
        scores = res.boxes.conf.cpu().numpy().astype(np.float64)
        keep = masks.reshape(len(masks), -1).mean(axis=1) <= cfg.max_area_fraction
        if not keep.any():
            return Segmentation.empty((h, w), "FastSAM found only background segments")
        masks, scores = masks[keep], scores[keep]
        # FastSAM reports one confidence per segment; it serves as mask and box confidence.
        return Segmentation(masks, boxes_from_masks(masks), scores, scores)

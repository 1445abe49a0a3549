"""A monotone map from raw cosine similarity to the similarity index the thresholds expect.

The paper's thresholds (rotation t_r = 0.7, translation t_l = 0.9) assume that above 0.9 sits
almost only the same kind of object and above 0.7 objects of similar shape. A SimCLR encoder's raw
cosines need not fall that way, so :class:`Calibration` is a piecewise-linear increasing map
through (-1, -1), (raw_r, 0.7), (raw_l, 0.9), (1, 1), fitted on *train* types:

- raw_l: the raw cosine exceeded by only ``fpr_l`` (1 %) of different-type pairs;
- raw_r: the raw cosine exceeded by only ``fpr_r`` (5 %) of different-category pairs.

Being monotone it changes no ranking (retrieval accuracy is untouched), and it keeps [-1, 1].
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from teleograsp.core.errors import InvalidInputError

T_ROTATION = 0.7
"""The paper's rotation threshold t_r: above it a demonstration's grasp orientation applies.
The one definition: :class:`grasping.demos.analysis.AnalysisConfig` defaults to it."""
T_TRANSLATION = 0.9
"""The paper's translation threshold t_l: above it the demonstrated grasp pose applies."""


@dataclass(frozen=True)
class Calibration:
    """Raw cosines that map to t_r (:data:`T_ROTATION`) and t_l (:data:`T_TRANSLATION`);
    the identity map when they equal them."""

    raw_r: float = T_ROTATION
    raw_l: float = T_TRANSLATION

    def __post_init__(self) -> None:
        if not -1.0 < self.raw_r < self.raw_l < 1.0:
            raise InvalidInputError(f"calibration needs -1 < raw_r < raw_l < 1, got "
                                    f"raw_r={self.raw_r}, raw_l={self.raw_l}")

    def apply(self, raw: ArrayLike) -> NDArray[np.float64]:
        """Calibrated similarity, same shape as ``raw``, in [-1, 1]; NaN never passes through
        (NaN input maps to -1, the least similar)."""
        r = np.nan_to_num(np.asarray(raw, dtype=np.float64), nan=-1.0)
        out = np.interp(np.clip(r, -1.0, 1.0), [-1.0, self.raw_r, self.raw_l, 1.0],
                        [-1.0, T_ROTATION, T_TRANSLATION, 1.0])
        return out

    def to_dict(self) -> dict[str, float]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> Calibration:
        return cls(float(d["raw_r"]), float(d["raw_l"]))


def fit_calibration(sim: NDArray, same_type: NDArray[np.bool_], same_category: NDArray[np.bool_],
                    fpr_l: float = 0.01, fpr_r: float = 0.05) -> Calibration:
    """Fit raw_r, raw_l from pair similarities (any shape, flattened) and their labels."""
    s = np.asarray(sim, np.float64).ravel()
    st = np.asarray(same_type, bool).ravel()
    sc = np.asarray(same_category, bool).ravel()
    if s.shape != st.shape or s.shape != sc.shape:
        raise InvalidInputError("sim, same_type and same_category must have the same size")
    diff_type, diff_cat = s[~st], s[~sc]
    if len(diff_type) == 0 or len(diff_cat) == 0:
        raise InvalidInputError("calibration needs different-type and different-category pairs")
    raw_l = float(np.clip(np.quantile(diff_type, 1 - fpr_l), -0.9, 0.98))
    raw_r = float(np.clip(np.quantile(diff_cat, 1 - fpr_r), -0.95, raw_l - 0.01))
    return Calibration(raw_r, raw_l)

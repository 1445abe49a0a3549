"""The grasp value type shared by the whole project."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from teleograsp.core.errors import InvalidInputError
from teleograsp.core.transforms import R_to_quat_wxyz, check_transform, make_T, quat_wxyz_to_R

# Where a grasp came from. "initial" = the 4-DoF grasp from segmentation key points;
# "pseudo" = a demonstration's orientation at a pseudo grasp pose (i_s > t_r);
# "demonstrated" = the demonstrated grasp carried with the object (i_s > t_l);
# "orientation-only" = demonstration orientation, no initial grasp existed;
# "centroid" / "oracle-topdown" = benchmark baselines.
PROVENANCES = ("initial", "pseudo", "demonstrated", "orientation-only", "centroid",
               "oracle-topdown", "manual")


@dataclass(frozen=True)
class Grasp:
    """A parallel-jaw grasp.

    Attributes:
        T_world_tcp: (4, 4) TCP pose at the grasp: z = approach, x = closing axis.
        width: opening (m) the fingers need before closing.
        score: confidence in [0, 1].
        object_id: index of the detected object it belongs to (-1 if none).
        provenance: which rule produced it (see ``PROVENANCES``).
        info: free-form details (similarity, label, key points), JSON-serialisable.
        waypoints: (M, 4, 4) ``T_world_tcp`` from the start pose to this grasp when the grasp
            came from a demonstration (its approach, shaped like the demonstrated one: the
            pick runs through them), else None.
    """

    T_world_tcp: NDArray[np.float64]
    width: float
    score: float = 1.0
    object_id: int = -1
    provenance: str = "initial"
    info: dict[str, Any] = field(default_factory=dict)
    waypoints: NDArray[np.float64] | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "T_world_tcp", check_transform(self.T_world_tcp, "T_world_tcp"))
        if self.waypoints is not None:
            W = np.asarray(self.waypoints, dtype=np.float64)
            if W.ndim != 3 or W.shape[1:] != (4, 4) or len(W) == 0:
                raise InvalidInputError(f"grasp waypoints must be (M, 4, 4), got {W.shape}")
            W = np.stack([check_transform(T, f"grasp waypoint {i}") for i, T in enumerate(W)])
            object.__setattr__(self, "waypoints", W)

    def with_(self, **changes: Any) -> Grasp:
        """A copy with some fields changed (``object_id``, ``score``, ``info``, ...)."""
        from dataclasses import replace

        return replace(self, **changes)

    @property
    def position(self) -> NDArray[np.float64]:
        return self.T_world_tcp[:3, 3].copy()

    @property
    def approach(self) -> NDArray[np.float64]:
        return self.T_world_tcp[:3, 2].copy()

    @property
    def yaw(self) -> float:
        """Angle of the closing axis about world z (meaningful for top-down grasps)."""
        x = self.T_world_tcp[:3, 0]
        return float(np.arctan2(x[1], x[0]))

    def pregrasp(self, distance: float = 0.15) -> NDArray[np.float64]:
        """TCP pose ``distance`` metres back along the approach direction."""
        T = self.T_world_tcp.copy()
        T[:3, 3] -= distance * T[:3, 2]
        return T

    def to_dict(self) -> dict[str, Any]:
        return {
            "position": self.position.tolist(),
            "quat_wxyz": R_to_quat_wxyz(self.T_world_tcp[:3, :3]).tolist(),
            "yaw": self.yaw,
            "width": float(self.width),
            "score": float(self.score),
            "object_id": int(self.object_id),
            "provenance": self.provenance,
            "info": self.info,
            "waypoints": None if self.waypoints is None else self.waypoints.tolist(),
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Grasp:
        T = make_T(quat_wxyz_to_R(d["quat_wxyz"]), d["position"])
        W = d.get("waypoints")
        return cls(T, float(d["width"]), float(d.get("score", 1.0)), int(d.get("object_id", -1)),
                   str(d.get("provenance", "initial")), dict(d.get("info", {})),
                   None if W is None else np.asarray(W, dtype=np.float64))

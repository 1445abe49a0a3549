"""``GraspEngine``: one RGB-D frame + the demonstration library -> a final grasp per object.

    engine = GraspEngine(DemoLibrary("~/demos"))
    result = engine.propose(frame)                  # EngineResult
    for obj in result.objects:
        obj.grasp, obj.waypoints, obj.rule, obj.similarity_per_label, obj.detection.mask

Stages (each timed in ``EngineResult.timings``, seconds): ``detection`` (segmentation, key points,
initial grasps), ``embed`` (the encoder over every detected object in one batch), ``similarity``
(against the library's embeddings, cached until the library changes), ``analysis`` (the paper's
rules, :mod:`grasping.demos.analysis`, with IK reachability checks) and ``total``.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from grasping.demos.analysis import (
    Adjustment,
    AnalysisConfig,
    LabelMatch,
    ObjectView,
    adjust,
)
from grasping.demos.demo_index import DemoIndex
from grasping.demos.geometry import MIN_POINTS, check_cloud, object_shape
from grasping.demos.library import DemoLibrary
from grasping.perception.detect import DetectionConfig
from robots.kinematics import Kinematics
from robots.xarm6 import constants as C
from teleograsp.core.errors import InvalidInputError
from teleograsp.core.frame import RGBDFrame
from teleograsp.core.grasp import Grasp
from teleograsp.core.transforms import transform_points

if TYPE_CHECKING:
    from grasping.demos.demonstration import Demonstration
    from grasping.perception.detect import Detection
    from robots.cell_calibration import CellCalibration

# Rules whose grasp carries the demonstration's approach shape (``Grasp.waypoints``).
LEARNED_RULES = ("pseudo", "demonstrated", "orientation-only")


class ObjectEncoder(Protocol):
    """What the engine needs of an encoder: embed a batch of detected objects, embed the
    library's demonstrations, and compare the two into a calibrated similarity index on the
    scale of the thresholds (``AnalysisConfig.t_r`` / ``t_l``).

    An encoder reads whatever input it was trained on: the point-cloud encoder
    (:class:`grasping.encoder.api.PointCloudEncoder`) each object's ``points_camera``, an image
    encoder (Table III's RGB / RGB-D crops, :class:`teleograsp.bench.ablation.ImageEncoder`)
    the frame around each detection's box and each demonstration's own frame.
    """

    def embed_detections(self, frame: RGBDFrame, detections: Sequence[Detection]) -> NDArray:
        """(B, D) embeddings of the B ``detections`` seen in ``frame``."""
        ...

    def embed_demonstrations(self, demos: Sequence[Demonstration]) -> NDArray:
        """(L, D) embeddings of the L demonstrated objects."""
        ...

    def similarity_matrix(self, query: NDArray, library: NDArray) -> NDArray:
        """(B, L) calibrated similarity index of (B, D) and (L, D) embeddings, in [-1, 1]."""
        ...


@dataclass(frozen=True)
class EngineConfig:
    """Settings of the engine, nested on the command lines of ``webteleop``, the grasp
    service (``--handler engine``) and ``grasping bench``: ``--engine.detection.min-score 0.2``,
    ``--engine.analysis.t-r 0.75``.

    Attributes:
        detection: segmentation, key points and the initial grasp
            (:func:`grasping.perception.detect.detect`; its segmenter settings are used when
            the engine has no segmenter of its own).
        analysis: the demonstration analysis (thresholds t_r, t_l, the size gate, the table).
        check_reachability: IK-check every learned candidate before choosing it.
        ik_max_iters: IK iterations of that check.
    """

    detection: DetectionConfig = field(default_factory=DetectionConfig)
    analysis: AnalysisConfig = field(default_factory=AnalysisConfig)
    check_reachability: bool = True
    ik_max_iters: int = 40


@dataclass(frozen=True)
class ObjectResult:
    """One object: its detection (mask, key points, initial grasp), the final grasp and why."""

    detection: Detection
    grasp: Grasp | None
    waypoints: NDArray[np.float64] | None
    rule: str
    label: str | None
    similarity: float | None
    similarity_per_label: dict[str, float]
    candidates: list[dict[str, Any]]

    @property
    def object_id(self) -> int:
        return int(self.detection.object_id)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready (no mask or points)."""
        return {"object_id": self.object_id, "rule": self.rule, "label": self.label,
                "similarity": self.similarity, "similarity_per_label": self.similarity_per_label,
                "grasp": None if self.grasp is None else self.grasp.to_dict(),
                "num_waypoints": 0 if self.waypoints is None else len(self.waypoints),
                "detection": self.detection.to_dict(), "candidates": self.candidates}


@dataclass(frozen=True)
class EngineResult:
    """Everything :meth:`GraspEngine.propose` found in one frame."""

    objects: list[ObjectResult]
    timings: dict[str, float]
    T_world_tcp_start: NDArray[np.float64]
    reason: str | None = None

    @property
    def grasps(self) -> list[Grasp]:
        """The final grasps, best score first."""
        gs = [o.grasp for o in self.objects if o.grasp is not None]
        return sorted(gs, key=lambda g: -g.score)

    def to_dict(self) -> dict[str, Any]:
        return {"objects": [o.to_dict() for o in self.objects], "reason": self.reason,
                "timings_ms": {k: 1000.0 * v for k, v in self.timings.items()}}


def start_pose_from_frame(frame: RGBDFrame, T_link6_camera: NDArray | None = None
                          ) -> NDArray[np.float64]:
    """``T_world_tcp`` when the wrist camera took ``frame``, through the eye-in-hand pose
    ``T_link6_camera`` (4, 4; default: the twin's ``C.T_LINK6_CAMERA``, or a cell's
    :attr:`robots.cell_calibration.CellCalibration.T_link6_camera`)."""
    return C.T_world_tcp_from_camera(frame.T_world_camera, T_link6_camera)


class GraspEngine:
    """Perception + encoder + library + the paper's rules.

    Args:
        library: the demonstrations (may be empty: then every grasp is the initial one).
        encoder: an :class:`ObjectEncoder`; defaults to the shipped point-cloud encoder
            (loaded only once a demonstration exists).
        segmenter: passed to :func:`grasping.perception.detect.detect` (default geometric).
        kinematics: IK for the reachability check (default :class:`XArm6Kinematics`, built on
            first use; ``EngineConfig.check_reachability=False`` skips the check).
        calibration: the cell's calibration (:class:`robots.cell_calibration.CellCalibration`,
            from ``teleograsp-calibrate``): its ``T_link6_camera`` turns a frame's camera pose
            into the start TCP pose and its ``table_z`` replaces the analysis's table height.
            None = the twin's constants.
    """

    def __init__(self, library: DemoLibrary, encoder: ObjectEncoder | None = None,
                 segmenter: Any = None, kinematics: Kinematics | None = None,
                 config: EngineConfig | None = None,
                 calibration: CellCalibration | None = None) -> None:
        if not isinstance(library, DemoLibrary):
            raise InvalidInputError(f"library must be a DemoLibrary, got {type(library).__name__}")
        self.library = library
        self.segmenter = segmenter
        self.config = config or EngineConfig()
        self.T_link6_camera: NDArray[np.float64] = C.T_LINK6_CAMERA
        if calibration is not None:
            from robots.cell_calibration import CellCalibration as _Cal

            if not isinstance(calibration, _Cal):
                raise InvalidInputError(f"calibration must be a CellCalibration, got "
                                        f"{type(calibration).__name__}")
            self.T_link6_camera = np.asarray(calibration.T_link6_camera, dtype=np.float64)
            self.config = dataclasses.replace(self.config, analysis=dataclasses.replace(
                self.config.analysis, table_z=float(calibration.table_z)))
        self._encoder = encoder
        self._kinematics = kinematics
        self._cache_key: tuple[int, int] | None = None
        self._lib_embeddings: NDArray | None = None
        self._lib_demos: list = []
        self._index: DemoIndex | None = None
        self._index_of: list | None = None

    @property
    def encoder(self) -> ObjectEncoder:
        if self._encoder is None:
            from grasping.encoder.api import load_default_encoder

            self._encoder = load_default_encoder()
        return self._encoder

    @property
    def kinematics(self) -> Kinematics:
        if self._kinematics is None:
            from robots.xarm6.kinematics import XArm6Kinematics

            self._kinematics = XArm6Kinematics()
        return self._kinematics

    def library_embeddings(self) -> tuple[NDArray, list]:
        """(L, D) embeddings of the library's clouds and the L demonstrations, recomputed only
        when the library changed."""
        key = (id(self.library), self.library.version)
        if key != self._cache_key or self._lib_embeddings is None:
            demos = self.library.list()
            emb = (self.encoder.embed_demonstrations(demos) if demos
                   else np.zeros((0, 1), np.float32))
            self._lib_embeddings, self._lib_demos, self._cache_key = emb, demos, key
        return self._lib_embeddings, self._lib_demos

    def demo_index(self) -> DemoIndex:
        """The library's :class:`DemoIndex` (similarity index and size gate in arrays), rebuilt
        only when the library changed."""
        _, demos = self.library_embeddings()
        if self._index is None or self._index_of is not demos:  # a new list: a changed library
            self._index, self._index_of = DemoIndex(demos), demos
        return self._index

    def _reachable(self, q_init: NDArray | None):
        kin, iters = self.kinematics, self.config.ik_max_iters

        def check(T: NDArray) -> bool:
            if kin.reach_error(T) is not None:
                return False
            return bool(kin.ik(T, q_init, max_iters=iters).converged)

        return check

    def propose(self, frame: RGBDFrame, q_start: ArrayLike | None = None,
                T_world_tcp_start: NDArray | None = None) -> EngineResult:
        """Detect every object in ``frame`` and give each its final grasp and waypoints.

        Args:
            frame: the RGB-D frame at the start (detection) pose.
            q_start: arm joints (6,) at capture, the IK warm start (default: home).
            T_world_tcp_start: TCP pose at capture (default: from the frame's camera pose).
        """
        from grasping.perception.detect import detect

        if not isinstance(frame, RGBDFrame):
            raise InvalidInputError(f"frame must be an RGBDFrame, got {type(frame).__name__}")
        t0 = time.perf_counter()
        det = detect(frame, self.segmenter, self.config.detection)
        t1 = time.perf_counter()
        T_start = (start_pose_from_frame(frame, self.T_link6_camera) if T_world_tcp_start is None
                   else np.asarray(T_world_tcp_start, dtype=np.float64))
        usable = [d for d in det.detections if len(d.points_camera) >= MIN_POINTS]
        sims = np.zeros((len(usable), 0))
        demos: list = []
        t2 = t3 = t1
        if len(self.library) and usable:
            lib_emb, demos = self.library_embeddings()
            t2 = time.perf_counter()
            q_emb = self.encoder.embed_detections(frame, usable)
            t3 = time.perf_counter()
            sims = np.asarray(self.encoder.similarity_matrix(q_emb, lib_emb), dtype=np.float64)
        t4 = time.perf_counter()
        reach = None
        if self.config.check_reachability:
            reach = self._reachable(None if q_start is None else np.asarray(q_start, float))
        by_id = {d.object_id: i for i, d in enumerate(usable)}
        acfg = self.config.analysis
        index = self.demo_index() if demos else None
        objects: list[ObjectResult] = []
        for d in det.detections:
            i = by_id.get(d.object_id)
            matches: dict[str, LabelMatch] = {}
            if i is None:
                adj = Adjustment(d.object_id, d.initial_grasp, None,
                                 "initial" if d.initial_grasp is not None else "none", None, None)
            else:
                pts_world = transform_points(frame.T_world_camera, d.points_camera)
                view = ObjectView(d.object_id, pts_world, T_start, d.initial_grasp, d.mask, frame,
                                  det.solid)
                shape = gate = None
                if index is not None:  # the index and the size gate over the library in arrays
                    shape = object_shape(check_cloud(pts_world, f"object {d.object_id} cloud"),
                                         acfg.table_z)
                    matches, kept, gated = index.matches(sims[i], shape, acfg.max_size_ratio,
                                                         acfg.max_proportion_change)
                    gate = (kept, gated)
                adj = adjust(view, matches, acfg, reach, shape, gate)
            grasp = adj.grasp
            if grasp is not None and adj.rule in LEARNED_RULES and adj.waypoints is not None:
                grasp = grasp.with_(waypoints=adj.waypoints)  # the pick runs the shaped approach
            objects.append(ObjectResult(d, grasp, adj.waypoints, adj.rule, adj.label,
                                        adj.similarity,
                                        {k: m.similarity for k, m in matches.items()},
                                        adj.candidates))
        t5 = time.perf_counter()
        timings = {"detection": t1 - t0, "library": t2 - t1, "embed": t3 - t2,
                   "similarity": t4 - t3, "analysis": t5 - t4, "total": t5 - t0}
        timings.update({f"detection_{k}": v for k, v in det.timings.items()})
        return EngineResult(objects, timings, T_start, det.reason)

"""Search: one RGB-D frame -> detected objects and their proposed grasps, ranked the way Execute
runs them. The operator app's Search button, the grasp service and the benchmark all call these,
so the benchmark measures what the operator gets.

Two searchers: :func:`detect_searcher` (segmentation key points -> the initial 4-DoF grasp of
each object) and :func:`engine_searcher` (the same detection, then the demonstration-adjusted
6-DoF grasps of :class:`grasping.demos.engine.GraspEngine`, with the shaped approach in
``Grasp.waypoints``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from grasping.frame import RGBDFrame
from grasping.grasp import Grasp


@dataclass(frozen=True)
class SearchResult:
    """What Search found in one frame.

    Attributes:
        detections: the detected objects (``grasping.perception.Detection``), index = object id.
        grasps: proposed grasps (``Grasp.object_id`` = detection index). For each object its
            final grasp comes first (initial or demonstration-adjusted: ``Grasp.provenance``,
            the rule in ``info["rule"]``), then alternatives shown beside it (its initial grasp
            when a demonstration replaced it).
        reason: why nothing was found, or None.
        timings: stage timings (s).
    """

    detections: list[Any]
    grasps: list[Grasp]
    reason: str | None = None
    timings: dict[str, float] = field(default_factory=dict)

    def grasps_for(self, index: int) -> list[Grasp]:
        """The grasps of detection ``index``, the one Execute runs first."""
        return [g for g in self.grasps if g.object_id == index]

    def ranked(self) -> list[Grasp]:
        """The grasp Execute runs for each object, best first (score, then detection order)."""
        return rank_for_execution(self.grasps)


def rank_for_execution(grasps: list[Grasp]) -> list[Grasp]:
    """Each object's first grasp, sorted by score (highest first; ties keep list order)."""
    first: dict[int, Grasp] = {}
    for g in grasps:
        first.setdefault(int(g.object_id), g)
    return sorted(first.values(), key=lambda g: -float(g.score))


Searcher = Callable[[RGBDFrame, NDArray[np.float64]], SearchResult]
"""``(frame, q_at_capture) -> SearchResult``."""


def _renumber(grasp: Grasp, index: int) -> Grasp:
    """The grasp with ``object_id`` set to the detection's index in the result's list."""
    return grasp if grasp.object_id == index else grasp.with_(object_id=index)


def detect_searcher(detect: Callable[[RGBDFrame], Any] | None = None) -> Searcher:
    """Search by detection alone: each detection's initial grasp."""
    if detect is None:
        from grasping.perception.detect import detect as default_detect

        detect = default_detect
    fn = detect

    def search(frame: RGBDFrame, q: NDArray[np.float64]) -> SearchResult:
        del q
        res = fn(frame)
        dets = list(res.detections)
        grasps = [_renumber(d.initial_grasp, i) for i, d in enumerate(dets)
                  if d.initial_grasp is not None]
        return SearchResult(dets, grasps, getattr(res, "reason", None),
                            dict(getattr(res, "timings", {}) or {}))
    return search


def engine_searcher(engine: Any) -> Searcher:
    """Search with a :class:`grasping.demos.engine.GraspEngine`: for every object the final
    grasp (initial, pseudo, demonstrated or orientation-only: ``Grasp.provenance``) and also its
    initial grasp when the engine adjusted it, so the scene shows both."""

    def search(frame: RGBDFrame, q: NDArray[np.float64]) -> SearchResult:
        res = engine.propose(frame, q_start=np.asarray(q, dtype=np.float64))
        dets = [o.detection for o in res.objects]
        grasps: list[Grasp] = []
        for i, o in enumerate(res.objects):
            init = getattr(o.detection, "initial_grasp", None)
            if o.grasp is not None:
                info = {**o.grasp.info, "rule": o.rule, "label": o.label,
                        "similarity": o.similarity}
                grasps.append(o.grasp.with_(object_id=i, info=info))
            if init is not None and (o.grasp is None or o.grasp.provenance != "initial"):
                grasps.append(_renumber(init, i))
        return SearchResult(dets, grasps, res.reason, dict(res.timings))
    return search

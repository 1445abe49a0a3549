"""The two :data:`~webteleop.ports.Searcher` s behind the Search button: detection alone (initial
4-DoF grasps from the segmentation key points) and the grasp engine (the same detection, then the
demonstration-adjusted 6-DoF grasps)."""

from __future__ import annotations

from typing import Any, Callable

import numpy as np
from numpy.typing import NDArray

from grasping.frame import RGBDFrame
from grasping.grasp import Grasp
from webteleop.ports import Searcher, SearchResult


def _renumber(grasp: Grasp, index: int) -> Grasp:
    """The grasp with ``object_id`` set to the detection's index in the session's list."""
    if grasp.object_id == index:
        return grasp
    return Grasp(grasp.T_world_tcp, grasp.width, grasp.score, index, grasp.provenance,
                 dict(grasp.info))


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
                g = o.grasp
                grasps.append(Grasp(g.T_world_tcp, g.width, g.score, i, g.provenance, info))
            if init is not None and (o.grasp is None or o.grasp.provenance != "initial"):
                grasps.append(_renumber(init, i))
        return SearchResult(dets, grasps, res.reason, dict(res.timings))
    return search

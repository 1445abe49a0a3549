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

from teleograsp.core.frame import RGBDFrame
from teleograsp.core.grasp import Grasp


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
    frames: list[RGBDFrame] = field(default_factory=list)
    view_of: list[int] = field(default_factory=list)

    def frame_of(self, index: int) -> RGBDFrame | None:
        """The frame detection ``index`` was seen in (its mask is in that image), if known."""
        if not self.frames:
            return None
        k = self.view_of[index] if index < len(self.view_of) else 0
        return self.frames[k]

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

# A second look: an object without a grasp that the image border cuts, or that has fewer
# depth points than this, gets a picture from straight above it before "no grasp" stands.
BORDER_PX = 2
SECOND_LOOKS = 2  # most second pictures per Search
LOOK_MIN_POINTS = 60
LOOK_RADIUS = 0.06  # m: a second-view detection with a grasp this close to the looked-at point
LOOK_TOUCH = 0.015  # m: ... or with observed points this close to it (xy) counts as the object
LookOver = Callable[[NDArray[np.float64]], "tuple[RGBDFrame, NDArray[np.float64]] | None"]


def look_targets(result: SearchResult, frame: RGBDFrame, table_z: float = 0.0
                 ) -> list[NDArray[np.float64]]:
    """World points (3,) over which a second picture may find a better grasp
    (:func:`look_plan`'s points)."""
    return [p for _, p in look_plan(result, frame, table_z)]


def look_plan(result: SearchResult, frame: RGBDFrame, table_z: float = 0.0
              ) -> list[tuple[int, NDArray[np.float64]]]:
    """``(detection index, world point (3,))`` of the objects a second picture may help, most
    needed first: those without a grasp whose mask touches the image border or that have too
    few depth points, then those whose grasp was found on a mask the border cuts (a tall can
    at the edge of the view, whose top is half out of it: its grasp rests on part of it). The
    point is the mask's centroid ray met with a plane 2 cm above the table (depth may be
    missing)."""
    with_grasp = {g.object_id for g in result.grasps}
    need: list[tuple[int, NDArray[np.float64]]] = []
    recheck: list[tuple[int, NDArray[np.float64]]] = []
    for i, d in enumerate(result.detections):
        m = np.asarray(d.mask, bool)
        b = BORDER_PX
        cut = bool(m[:b].any() or m[-b:].any() or m[:, :b].any() or m[:, -b:].any())
        has = i in with_grasp
        if not m.any() or not (cut or (not has and len(d.points_camera) < LOOK_MIN_POINTS)):
            continue
        v, u = np.nonzero(m)
        K = frame.intrinsics
        ray = K.rays(u.mean(), v.mean())
        R, o = frame.T_world_camera[:3, :3], frame.T_world_camera[:3, 3]
        r = R @ ray
        if abs(r[2]) < 1e-6:
            continue
        t = (table_z + 0.02 - o[2]) / r[2]
        if t > 0:
            (recheck if has else need).append((i, o + t * r))
    return need + recheck


def merge_view(first: SearchResult, second: SearchResult, centre: NDArray,
               radius: float = LOOK_RADIUS, touch: float = LOOK_TOUCH,
               replaces: int | None = None) -> SearchResult:
    """``first`` plus the detections of ``second`` (another view) that have a grasp and are
    the looked-at object: a grasp within ``radius`` (world xy) of ``centre``, or observed
    points within ``touch`` of it (a plate's rim grasp lies its radius away from the point
    looked at), renumbered after ``first``'s. When some are kept, ``first``'s grasps of
    detection ``replaces`` (the object looked at, seen whole now) are dropped."""
    frames = first.frames or []
    view = len(frames)
    dets, grasps = list(first.detections), list(first.grasps)
    view_of = list(first.view_of) or [0] * len(dets)
    c = np.asarray(centre, dtype=np.float64)[:2]
    T_world_camera = second.frames[0].T_world_camera if second.frames else None

    def touches(k: int) -> bool:
        pts = np.asarray(getattr(second.detections[k], "points_camera", np.zeros((0, 3))))
        if T_world_camera is None or pts.size == 0:
            return False
        xy = pts @ T_world_camera[:2, :3].T + T_world_camera[:2, 3]
        return bool(np.min(np.sum((xy - c) ** 2, axis=1)) <= touch * touch)

    near = {g.object_id for g in second.grasps if np.linalg.norm(g.position[:2] - c) <= radius}
    keep = sorted(k for k in {g.object_id for g in second.grasps} if k in near or touches(k))
    if keep and replaces is not None:
        grasps = [g for g in grasps if g.object_id != replaces]
    for k in keep:
        new = len(dets)
        dets.append(second.detections[k])
        view_of.append(view)
        grasps += [g.with_(object_id=new, info={**g.info, "second_look": True})
                   for g in second.grasps if g.object_id == k]
    timings = dict(first.timings)
    for key, v in second.timings.items():
        timings[key] = timings.get(key, 0.0) + v
    return SearchResult(dets, grasps, first.reason, timings, [*frames, *second.frames], view_of)


def search_with_second_looks(frame: RGBDFrame, q: NDArray[np.float64], searcher: Searcher,
                             look_over: LookOver | None, max_looks: int = SECOND_LOOKS
                             ) -> SearchResult:
    """``searcher`` on ``frame``, then up to ``max_looks`` second pictures
    (:func:`look_plan`): ``look_over(point)`` moves the wrist camera over the point and
    returns (frame, joints), or None when the arm cannot look from there."""
    res = searcher(frame, q)
    res = SearchResult(res.detections, res.grasps, res.reason, res.timings, [frame],
                       [0] * len(res.detections))
    if look_over is None or max_looks <= 0:
        return res
    for i, p in look_plan(res, frame)[:max_looks]:
        got = look_over(p)
        if got is None:
            continue
        f2, q2 = got
        second = searcher(f2, q2)
        second = SearchResult(second.detections, second.grasps, second.reason, second.timings,
                              [f2], [0] * len(second.detections))
        res = merge_view(res, second, p, replaces=i)
    return res


def _renumber(grasp: Grasp, index: int) -> Grasp:
    """The grasp with ``object_id`` set to the detection's index in the result's list."""
    return grasp if grasp.object_id == index else grasp.with_(object_id=index)


GraspReach = Callable[[Grasp, NDArray[np.float64]], bool]
"""``(grasp, q_at_capture) -> whether the arm can reach its pre-grasp and the grasp``."""


def ik_reach(pregrasp_distance: float | None = None) -> GraspReach:
    """The planner's own IK (:meth:`~robots.xarm6.kinematics.XArm6Kinematics.solve_or_raise`,
    its retries included) on a grasp's pre-grasp from the capture joints, then on the grasp
    from there: what :meth:`GraspPlanner.plan_pick` solves before anything moves."""
    from robots.xarm6 import constants as C
    from robots.xarm6.kinematics import XArm6Kinematics
    from teleograsp.core.errors import UnreachableError

    kin = XArm6Kinematics()
    back = C.PREGRASP_DISTANCE if pregrasp_distance is None else pregrasp_distance

    def reach(grasp: Grasp, q: NDArray[np.float64]) -> bool:
        try:
            q_pre = kin.solve_or_raise(grasp.pregrasp(back), q, what="pre-grasp")
            kin.solve_or_raise(grasp.T_world_tcp, q_pre, what="grasp")
        except UnreachableError:
            return False
        return True

    return reach


def reachable_first(result: SearchResult, q: NDArray[np.float64],
                    reach: GraspReach) -> SearchResult:
    """Each object whose first grasp is an initial one the arm cannot reach (no joint solution
    for its pre-grasp or for it, from the joints ``q`` at capture) gets in its place the first
    of its detection's checked candidates that it can reach, so Execute is not offered a grasp
    the planner must refuse (a tilted pinch whose pre-grasp lies by the arm's base). When none
    is reachable the grasps stay as they are, and the planner says why."""
    grasps = list(result.grasps)
    first: dict[int, int] = {}
    for k, g in enumerate(grasps):
        first.setdefault(int(g.object_id), k)
    for oid, k in first.items():
        g = grasps[k]
        if g.provenance != "initial" or g.waypoints is not None or reach(g, q):
            continue
        det = result.detections[oid] if 0 <= oid < len(result.detections) else None
        for c in getattr(det, "candidates", ()):
            if np.array_equal(c.T_world_tcp, g.T_world_tcp) or not reach(c, q):
                continue
            keep = {key: g.info[key] for key in ("rule", "label", "similarity") if key in g.info}
            grasps[k] = _renumber(c, oid).with_(
                info={**c.info, **keep, "replaces_unreachable": g.info.get("candidate")})
            break
    return SearchResult(result.detections, grasps, result.reason, result.timings,
                        result.frames, result.view_of)


def _reach(reach: GraspReach | bool) -> GraspReach | None:
    if reach is True:
        return ik_reach()
    return None if reach is False else reach


def detect_searcher(detect: Callable[[RGBDFrame], Any] | None = None,
                    reach: GraspReach | bool = True) -> Searcher:
    """Search by detection alone: each detection's initial grasp, reachable first
    (:func:`reachable_first`; ``reach``: True = the planner's IK, False = as detected)."""
    check = _reach(reach)
    if detect is None:
        from grasping.perception.detect import detect as default_detect

        detect = default_detect
    fn = detect

    def search(frame: RGBDFrame, q: NDArray[np.float64]) -> SearchResult:
        res = fn(frame)
        dets = list(res.detections)
        grasps = [_renumber(d.initial_grasp, i) for i, d in enumerate(dets)
                  if d.initial_grasp is not None]
        out = SearchResult(dets, grasps, getattr(res, "reason", None),
                           dict(getattr(res, "timings", {}) or {}))
        return out if check is None else reachable_first(out, q, check)
    return search


def engine_searcher(engine: Any, reach: GraspReach | bool = True) -> Searcher:
    """Search with a :class:`grasping.demos.engine.GraspEngine`: for every object the final
    grasp (initial, pseudo, demonstrated or orientation-only: ``Grasp.provenance``) and also its
    initial grasp when the engine adjusted it, so the scene shows both; an initial grasp the
    arm cannot reach gives way to a reachable candidate (:func:`reachable_first`, ``reach`` as
    for :func:`detect_searcher`)."""
    check = _reach(reach)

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
        out = SearchResult(dets, grasps, res.reason, dict(res.timings))
        return out if check is None else reachable_first(out, np.asarray(q, np.float64), check)
    return search

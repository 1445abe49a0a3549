"""Search offers Execute a grasp the arm can reach (:func:`grasping.search.reachable_first`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from grasping.search import SearchResult, ik_reach, reachable_first
from teleograsp.core.grasp import Grasp
from teleograsp.core.transforms import make_T, topdown_R


@dataclass
class _Det:
    candidates: tuple[Grasp, ...]


def _grasp(x: float, score: float, provenance: str = "initial", kind: str = "topdown") -> Grasp:
    return Grasp(make_T(topdown_R(0.0), [x, 0.0, 0.02]), 0.05, score, 0, provenance,
                 {"candidate": kind})


def _reach_beyond(x_min: float):
    return lambda g, q: bool(g.position[0] >= x_min)


def test_an_unreachable_first_grasp_gives_way_to_the_first_reachable_candidate() -> None:
    a, b, c = _grasp(0.10, 0.9, kind="pinch"), _grasp(0.20, 0.8), _grasp(0.30, 0.7)
    res = SearchResult([_Det((a, b, c))], [a])
    out = reachable_first(res, np.zeros(6), _reach_beyond(0.15))
    assert len(out.grasps) == 1 and np.allclose(out.grasps[0].T_world_tcp, b.T_world_tcp)
    assert out.grasps[0].info["replaces_unreachable"] == "pinch"
    assert out.ranked()[0].position[0] == 0.20


def test_nothing_reachable_or_a_learned_grasp_stays_as_it_was() -> None:
    a, b = _grasp(0.10, 0.9), _grasp(0.12, 0.8)
    res = SearchResult([_Det((a, b))], [a])
    assert reachable_first(res, np.zeros(6), _reach_beyond(0.5)).grasps[0] is a
    learned = _grasp(0.10, 0.9, provenance="pseudo")
    res = SearchResult([_Det((a, b))], [learned])
    assert reachable_first(res, np.zeros(6), _reach_beyond(0.11)).grasps[0] is learned


def test_the_planners_ik_tells_a_grasp_by_the_base_from_one_in_front() -> None:
    reach = ik_reach()
    q = np.zeros(6)
    assert reach(_grasp(0.40, 1.0), q)
    # A 45 deg grasp pointing away from the base whose pre-grasp lies above the base.
    R = topdown_R(0.0) @ np.array([[np.cos(np.pi / 4), 0, np.sin(np.pi / 4)], [0, 1, 0],
                                   [-np.sin(np.pi / 4), 0, np.cos(np.pi / 4)]])
    by_base = Grasp(make_T(R, [0.12, 0.0, 0.03]), 0.03, 1.0, 0, "initial", {})
    assert not reach(by_base, q)

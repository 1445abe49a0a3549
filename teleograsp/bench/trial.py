"""The pick loop of one trial, deciding exactly as the product does.

One pass = capture at the detection pose, ask the method for its grasps, execute them in the
method's order through the product's pick (:func:`teleograsp.bench.execute.run_attempt`). After a
pick that the *gripper* reports as holding something (what a real cell knows), the scene has
changed: the loop re-captures and asks again, skipping grasps within ``SAME_SPOT`` of a spot
already tried in this pass (the method's own positions, no ground truth). ``max_attempts`` passes
(2: one retry of whatever is still proposed after a re-capture). Ground truth is read only by
the :class:`~teleograsp.bench.scoring.Scorer`, after each attempt, to say which object it was aimed
at and whether that object was lifted and held; a grasp on a fragment of an object is an attempt
on that object, a grasp on no object an attempt on none.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from teleograsp.bench.execute import run_attempt
from teleograsp.bench.methods import Method, Proposal, Proposals
from teleograsp.bench.records import AttemptRecord
from teleograsp.bench.scoring import MATCH_MIN_FRACTION, Scorer
from teleograsp.bench.world import World

SAME_SPOT = 0.03  # m: within one pass a grasp this close to one already tried is not repeated
MAX_ATTEMPTS_PER_PASS = 20  # a runaway guard (a method proposing ever new spots)


@dataclass
class SceneResult:
    """Every attempt of a trial and the per-capture stage timings (s)."""

    attempts: list[AttemptRecord] = field(default_factory=list)
    captures: list[dict[str, float]] = field(default_factory=list)


def run_scene(world: World, method: Method, max_attempts: int = 2,
              top_only: bool = False) -> SceneResult:
    """Run the pick loop on ``world``.

    Args:
        world: the built scene (arm at the detection pose).
        method: see :mod:`teleograsp.bench.methods`.
        max_attempts: passes (1: one picture and what it proposes; 2: a re-capture and a retry).
        top_only: execute only the method's top-ranked grasp of the first picture (Tables II and
            III: one attempt per trial).
    """
    scene = world.scene
    names, types, lib = scene.object_names, scene.object_types, scene.library
    scorer = Scorer(world)
    tries = [0] * len(names)
    out = SceneResult()
    seen_without: dict[int, str] = {}  # object -> why a detection of it had no grasp (record)

    def capture() -> Proposals:
        frame, t_cap = world.capture()
        props = method(world, frame)
        out.captures.append({"capture": t_cap, **props.timings})
        for mask, _why in props.without_grasp:
            t, _ = scorer.attribute(mask, frame.stamp)
            if t >= 0:
                seen_without.setdefault(t, "no_grasp")
        return props

    for _ in range(1 if top_only else max_attempts):
        queue: list[Proposal] = capture().ranked
        if top_only:
            queue = queue[:1]
        tried: list[np.ndarray] = []
        while queue and len(tried) < MAX_ATTEMPTS_PER_PASS:
            p = queue.pop(0)
            tried.append(p.grasp.position)
            oc = run_attempt(world, p, scorer)
            obj = oc.target
            if obj >= 0:
                tries[obj] += 1
            info = {"match_fraction": oc.match_fraction, **oc.info,
                    "rule": p.grasp.info.get("rule", p.grasp.provenance)}
            if obj >= 0 and oc.match_fraction < MATCH_MIN_FRACTION:
                info["merged"] = True
            out.attempts.append(AttemptRecord(
                names[obj] if obj >= 0 else "", lib.get(types[obj]).category if obj >= 0 else "",
                max(tries[obj], 1) if obj >= 0 else 1, True, oc.success, oc.failure,
                p.grasp.to_dict(), names[oc.picked] if oc.picked >= 0 else "", oc.lift_height,
                {"planning": oc.planning, "execution": oc.execution}, oc.sim_time, info))
            if top_only:
                break
            if info.get("pick", {}).get("outcome") == "held":  # the scene changed: look again
                queue = [q for q in capture().ranked
                         if all(np.linalg.norm(q.grasp.position - t) > SAME_SPOT for t in tried)]
    for i in range(len(names)):
        if tries[i] == 0:
            why = seen_without.get(i, "not_detected")
            out.attempts.append(AttemptRecord(names[i], lib.get(types[i]).category, 1, False,
                                              False, why))
    return out

"""The pick loop of one trial: capture at the detection pose, propose, execute every grasp;
then (object-centric) re-capture and retry every object not picked yet."""

from __future__ import annotations

from dataclasses import dataclass, field

from grasping.bench.execute import ExecConfig, execute_grasp
from grasping.bench.methods import Proposal, Proposer
from grasping.bench.records import AttemptRecord
from grasping.bench.world import MATCH_MIN_FRACTION, World


@dataclass
class SceneResult:
    """Every attempt of a trial and the per-capture stage timings (s)."""

    attempts: list[AttemptRecord] = field(default_factory=list)
    captures: list[dict[str, float]] = field(default_factory=list)


def _targets(world: World, props: list[Proposal]) -> tuple[list[int], list[float], set[int]]:
    masks = [p.mask for p in props if p.mask is not None]
    if len(masks) != len(props):  # the oracle names its targets itself
        visible = {p.target for p in props if p.target >= 0}
        return [p.target for p in props], [1.0] * len(props), visible
    return world.match(masks)


def run_scene(world: World, proposer: Proposer, max_attempts: int = 2,
              exec_config: ExecConfig | None = None,
              only: set[int] | None = None) -> SceneResult:
    """Run the pick loop on ``world``.

    Args:
        world: the built scene (arm at the detection pose).
        proposer: the method (see :mod:`grasping.bench.methods`).
        max_attempts: passes (1: one picture, one attempt per detected object; 2: a re-capture
            and a retry of every object not picked).
        only: the objects that count (indices); others are distractors and not attempted.
    """
    names = world.scene.object_names
    types = world.scene.object_types
    lib = world.scene.library
    n = len(names)
    counted = set(range(n)) if only is None else set(only)
    tries = [0] * n
    picked: set[int] = set()
    seen: dict[int, str] = {}  # object -> why it had no grasp ("no_grasp" / "merged")
    out = SceneResult()

    def category(i: int) -> str:
        return lib.get(types[i]).category

    for _ in range(max_attempts):
        left = [i for i in counted if i not in picked and tries[i] < max_attempts
                and world.on_table(i)]
        if not left:
            break
        frame, t_cap = world.capture()
        props, timings = proposer(world, frame)
        out.captures.append({"capture": t_cap, **timings})
        targets, fracs, _visible = _targets(world, props)
        def score(k: int) -> float:
            g = props[k].grasp
            return -1.0 if g is None else g.score

        order = sorted(range(len(props)), key=lambda k: -score(k))
        done_now: set[int] = set()
        for k in order:
            p, tgt, frac = props[k], targets[k], fracs[k]
            if tgt >= 0 and (tgt not in counted or tgt in picked or tgt in done_now
                             or tries[tgt] >= max_attempts or not world.on_table(tgt)):
                continue
            if tgt >= 0 and frac < MATCH_MIN_FRACTION:
                seen.setdefault(tgt, "merged")
            if p.grasp is None:
                if tgt >= 0:
                    seen[tgt] = "no_grasp"
                continue
            if tgt < 0 and only is not None:
                continue
            oc = execute_grasp(world.arm, world.scene, world.planner, p.grasp, tgt,
                               world.q_detection, exec_config)
            obj = tgt if tgt >= 0 else oc.picked
            if obj >= 0:
                tries[obj] += 1
                done_now.add(obj)
            if oc.picked >= 0:
                picked.add(oc.picked)
            failure = oc.failure
            if failure == "none" and obj < 0:
                failure = "wrong_object"
            out.attempts.append(AttemptRecord(
                names[obj] if obj >= 0 else "", category(obj) if obj >= 0 else "",
                min(max(tries[obj], 1), 2) if obj >= 0 else 1, True, failure == "none", failure,
                p.grasp.to_dict(), names[oc.picked] if oc.picked >= 0 else "", oc.lift_height,
                {"planning": oc.planning, "execution": oc.execution}, oc.sim_time,
                {"match_fraction": frac, **oc.info, **p.info}))
    for i in sorted(counted):
        if tries[i] == 0:
            why = seen.get(i, "not_detected")
            out.attempts.append(AttemptRecord(names[i], category(i), 1, False, False, why))
    return out

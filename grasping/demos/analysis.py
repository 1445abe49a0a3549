"""The paper's demonstration analysis: similarity index, pseudo grasps and the two thresholds.

For one detected object (its world-frame cloud, its initial grasp if any) and its similarity to
every demonstration:

- Similarity index ``i_s`` per label = the maximum over that label's demonstrations; the label
  with the largest ``i_s`` (and its best demonstration) is the one that may be learned.
- ``i_s <= t_r`` (0.7): nothing changes; the initial grasp is the final grasp ("initial").
- ``t_r < i_s <= t_l`` (0.9): orientation learned. Four pseudo grasps: the demonstrated grasp's
  offset from the demonstrated object's centre, its horizontal part scaled by the size ratio
  (detected / demonstrated radius, :class:`~grasping.demos.geometry.ObjectShape`) and its height
  above the table by the height ratio, turned by ``k * 90`` degrees (k = 0..3) about the vertical
  through the new object's centre and placed there; the grasp orientation turned with it. The
  first one that lies on the object's mask (projected into the image), clears the table and is
  reachable wins ("pseudo"); when none passes every check, the initial grasp is kept (with
  ``info["fallback"]`` saying why), or without one the pseudo grasp that passes most checks.
- ``i_s > t_l`` (0.9): translation learned too. The object's planar motion from the demonstration
  to now is estimated (:func:`~grasping.demos.geometry.estimate_planar_motion`: centroid, yaw by
  ICP, size ratio) and the demonstrated grasp is moved with it ("demonstrated"); if that pose fails
  a check, the pseudo grasps are used instead.
- No initial grasp for the object: only orientation is learned, whatever ``i_s > t_r`` is: the
  pseudo grasp rule, labelled "orientation-only".

Size consistency (our addition; the paper's thresholds and rules above stay as written): only
demonstrations whose object is plausibly of this object's size and proportions take part in the
similarity index (:func:`~grasping.demos.transfer.size_mismatch`, the reasons in
``Grasp.info["size_gate"]``, the raw index per label still in ``info["similarity_per_label"]``);
when none is, the object keeps its initial grasp (rule "initial"). See
:mod:`grasping.demos.transfer` for why and for the bounds.

Demonstrations never hurt (our addition too): a learned grasp that the geometric check of
:mod:`grasping.perception.quality` rejects does not replace an initial grasp that passed it
(the candidate search's; the paper's unchecked key-point grasp is replaced as the paper says).

Waypoints: the initial trajectory split into M points, M = the demonstration's waypoint count,
shaped like it (:mod:`grasping.demos.trajectory`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from grasping.demos.demonstration import Demonstration
from grasping.demos.geometry import ObjectShape, PlanarMotion, check_cloud, object_shape
from grasping.demos.registration import PlanarModel, estimate_planar_motion, planar_model
from grasping.demos.trajectory import initial_waypoints, shaped_waypoints
from grasping.demos.transfer import size_mismatch
from grasping.encoder.calibration import T_ROTATION, T_TRANSLATION
from grasping.perception.quality import CloudModel, learned_grasp_score
from grasping.planning.clearance import clears_table
from robots.xarm6 import constants as C
from teleograsp.core.errors import InvalidInputError
from teleograsp.core.frame import RGBDFrame
from teleograsp.core.grasp import Grasp
from teleograsp.core.transforms import inv_T

Array = NDArray[np.float64]
Reachability = Callable[[NDArray], bool]


@dataclass(frozen=True)
class AnalysisConfig:
    """Thresholds and checks of the demonstration analysis.

    ``t_r`` / ``t_l`` default to the paper's thresholds as the encoders' calibration defines
    them (:data:`grasping.encoder.calibration.T_ROTATION`, ``T_TRANSLATION``: the similarity
    index is calibrated to put them where the paper's meaning holds).
    """

    t_r: float = T_ROTATION
    t_l: float = T_TRANSLATION
    num_pseudo: int = 4
    table_z: float = C.TABLE_Z
    table_clearance: float = 0.002
    mask_tolerance_px: int = 6
    pregrasp_distance: float = C.PREGRASP_DISTANCE
    # The size and proportion gate (our addition). The paper as written needs BOTH set to None
    # (``AnalysisConfig.paper()``, ``grasping bench --rules paper``); one alone keeps half of it.
    max_size_ratio: float | None = 2.0
    max_proportion_change: float | None = 2.0  # (height ratio / radius ratio), either way

    @classmethod
    def paper(cls) -> AnalysisConfig:
        """The paper's rules as written: no size or proportion gate."""
        return cls(max_size_ratio=None, max_proportion_change=None)


@dataclass(frozen=True)
class LabelMatch:
    """The similarity index of one label and the demonstration that gave it."""

    label: str
    similarity: float
    demo: Demonstration
    candidates: tuple[tuple[float, Demonstration], ...] = ()  # every (similarity, demo) of label


def similarity_index(similarities: NDArray, demos: Sequence[Demonstration]) -> dict[str,
                                                                                    LabelMatch]:
    """Per label, the maximum similarity over its demonstrations.

    Args:
        similarities: (L,) similarity of one object to each of the L ``demos``.
    """
    s = np.asarray(similarities, dtype=np.float64).reshape(-1)
    if s.shape[0] != len(demos):
        raise InvalidInputError(f"{s.shape[0]} similarities for {len(demos)} demonstrations")
    if not np.all(np.isfinite(s)):
        raise InvalidInputError("similarities contain NaN or inf")
    per_label: dict[str, list[tuple[float, Demonstration]]] = {}
    for sim, demo in zip(s, demos):
        per_label.setdefault(demo.label, []).append((float(sim), demo))
    out: dict[str, LabelMatch] = {}
    for label, cands in per_label.items():
        best_sim, best_demo = cands[0]
        for sim, demo in cands[1:]:
            if sim > best_sim:
                best_sim, best_demo = sim, demo
        out[label] = LabelMatch(label, best_sim, best_demo, tuple(cands))
    return out


def size_consistent_matches(matches: dict[str, LabelMatch], shape: ObjectShape,
                            max_ratio: float | None, max_proportion: float | None = None
                            ) -> tuple[dict[str, LabelMatch], dict[str, str]]:
    """The similarity index per label over the size-consistent demonstrations only.

    Returns:
        (matches whose best demonstration is the most similar size-consistent one, label -> why
        a demonstration of that label was left out, for each label that lost its best one).
    """
    out: dict[str, LabelMatch] = {}
    gated: dict[str, str] = {}
    for label, m in matches.items():
        cands = m.candidates or ((m.similarity, m.demo),)
        ok = []
        for sim, demo in cands:
            why = size_mismatch(demo, shape, max_ratio, max_proportion)
            if why is None:
                ok.append((sim, demo))
            elif demo is m.demo:
                gated[label] = f"demo {demo.demo_id} (similarity {sim:.3f}): {why}"
        if ok:
            sim, demo = max(ok, key=lambda c: c[0])
            out[label] = LabelMatch(label, sim, demo, tuple(ok))
    return out, gated


@dataclass(frozen=True)
class ObjectView:
    """What the analysis knows of one detected object.

    Attributes:
        points_world: (N, 3) the object's cloud, world frame.
        T_world_tcp_start: (4, 4) TCP pose at capture (the trajectory's start).
        initial_grasp: the 4-DoF initial grasp, or None when perception had none.
        mask: (H, W) bool segmentation mask in ``frame`` (None: the mask check is skipped).
        frame: the frame the mask belongs to (for projecting candidates into it).
        solid: the frame's observed solid (``DetectionResult.solid``): the learned grasp is
            checked against it, neighbours included, as the initial grasps were (None: against
            ``points_world`` alone).
    """

    object_id: int
    points_world: Array
    T_world_tcp_start: Array
    initial_grasp: Grasp | None = None
    mask: NDArray[np.bool_] | None = None
    frame: RGBDFrame | None = None
    solid: CloudModel | None = None


@dataclass(frozen=True)
class Adjustment:
    """The final grasp of one object, its waypoints and why.

    ``rule`` is one of "initial", "pseudo", "demonstrated", "orientation-only", "none" (no
    initial grasp and nothing learned); ``candidates`` lists every pose tried with its checks.
    """

    object_id: int
    grasp: Grasp | None
    waypoints: Array | None
    rule: str
    label: str | None
    similarity: float | None
    candidates: list[dict[str, Any]] = field(default_factory=list)


def pseudo_grasp_poses(demo: Demonstration, points_world: NDArray | ObjectShape, num: int = 4,
                       table_z: float = C.TABLE_Z) -> list[Array]:
    """The ``num`` pseudo grasps (4, 4) for an object with cloud ``points_world`` (N, 3) (or
    its :class:`ObjectShape`)."""
    old = demo.planar.shape
    new = (points_world if isinstance(points_world, ObjectShape)
           else object_shape(points_world, table_z))
    out = []
    for k in range(num):
        m = PlanarMotion(centre_old=old.centre, centre_new=new.centre, yaw=2 * np.pi * k / num,
                         scale=new.radius / old.radius, height_ratio=new.height / old.height)
        out.append(m.apply_T(demo.T_world_tcp_grasp))
    return out


def demonstrated_grasp_pose(demo: Demonstration, points_world: NDArray | PlanarModel,
                            table_z: float = C.TABLE_Z) -> tuple[Array, PlanarMotion]:
    """The demonstrated grasp moved with the object (and scaled about its centre)."""
    motion = estimate_planar_motion(demo.planar, points_world, table_z)
    return motion.apply_T(demo.T_world_tcp_grasp), motion


def on_mask(p_world: NDArray, mask: NDArray[np.bool_], frame: RGBDFrame, tol_px: int) -> bool:
    """Whether a world point projects into the image within ``tol_px`` pixels of the mask."""
    p = inv_T(frame.T_world_camera) @ np.append(np.asarray(p_world, dtype=np.float64), 1.0)
    if p[2] <= 1e-6:
        return False
    uv = frame.intrinsics.project(p[:3])
    u, v = int(round(uv[0])), int(round(uv[1]))
    h, w = mask.shape
    u0, u1, v0, v1 = max(u - tol_px, 0), min(u + tol_px + 1, w), max(v - tol_px, 0), min(
        v + tol_px + 1, h)
    return u0 < u1 and v0 < v1 and bool(mask[v0:v1, u0:u1].any())


def _check(T: Array, width: float, view: ObjectView, cfg: AnalysisConfig,
           reachable: Reachability | None) -> dict[str, bool]:
    checks = {"clears_table": clears_table(T, width, cfg.table_z, cfg.table_clearance)}
    if view.mask is not None and view.frame is not None:
        checks["on_mask"] = on_mask(T[:3, 3], view.mask, view.frame, cfg.mask_tolerance_px)
    if reachable is not None and checks["clears_table"]:
        checks["reachable"] = bool(reachable(T))
    elif reachable is not None:
        checks["reachable"] = False
    return checks


def _pick_pseudo(demo: Demonstration, view: ObjectView, shape: ObjectShape,
                 cfg: AnalysisConfig, reachable: Reachability | None,
                 log: list[dict[str, Any]]) -> tuple[Array, int, bool]:
    poses = pseudo_grasp_poses(demo, shape, cfg.num_pseudo, cfg.table_z)
    best_k, best_n = 0, -1
    for k, T in enumerate(poses):
        checks = _check(T, demo.grasp_width, view, cfg, reachable)
        log.append({"kind": "pseudo", "k": k, "position": T[:3, 3].tolist(), "checks": checks})
        n = sum(checks.values())
        if n == len(checks):
            return T, k, True
        if n > best_n:
            best_k, best_n = k, n
    return poses[best_k], best_k, False


def _checked(grasp: Grasp | None) -> bool:
    """Whether an initial grasp passed the candidate search's geometric check (its quality is
    its score); the paper's key-point grasp (``candidates="paper"``) and the search's unchecked
    fallback did not."""
    return grasp is not None and grasp.info.get("candidate") not in (None, "paper_unchecked")


def adjust(view: ObjectView, matches: dict[str, LabelMatch], config: AnalysisConfig | None = None,
           reachable: Reachability | None = None, shape: ObjectShape | None = None,
           gate: tuple[dict[str, LabelMatch], dict[str, str]] | None = None) -> Adjustment:
    """Apply the paper's rules to one object (see the module docstring).

    Args:
        view: the detected object.
        matches: the similarity index per label (:func:`similarity_index`); may be empty.
        reachable: optional IK check of a grasp pose (4, 4) -> bool.
        shape: the object's ``object_shape(view.points_world, config.table_z)`` when the
            caller has it already.
        gate: ``size_consistent_matches(matches, shape, ...)`` with the config's bounds when
            the caller has it already (:class:`grasping.demos.demo_index.DemoIndex`).
    """
    cfg = config or AnalysisConfig()
    check_cloud(view.points_world, f"object {view.object_id} cloud")
    sims = {lab: m.similarity for lab, m in matches.items()}
    if shape is None:
        shape = object_shape(view.points_world, cfg.table_z)
    if gate is None:
        gate = size_consistent_matches(matches, shape, cfg.max_size_ratio,
                                       cfg.max_proportion_change)
    matches, gated = gate
    best = max(matches.values(), key=lambda m: m.similarity, default=None)
    init = view.initial_grasp
    base_info: dict[str, Any] = {"similarity_per_label": sims, "label": None, "similarity": None}
    if gated:
        base_info["size_gate"] = gated
    if best is not None:
        base_info.update(label=best.label, similarity=best.similarity, demo_id=best.demo.demo_id)
    if best is None or best.similarity <= cfg.t_r:
        if init is None:
            return Adjustment(view.object_id, None, None, "none",
                              None if best is None else best.label,
                              None if best is None else best.similarity)
        g = replace(init, object_id=view.object_id, provenance="initial",
                    info={**init.info, **base_info, "rule": "initial"})
        W = initial_waypoints(view.T_world_tcp_start, g.T_world_tcp, cfg.pregrasp_distance)
        return Adjustment(view.object_id, g, W, "initial", g.info.get("label"),
                          g.info.get("similarity"))
    demo, log = best.demo, []
    info = {**base_info, "t_r": cfg.t_r, "t_l": cfg.t_l}
    T_final: Array | None = None
    rule = "pseudo" if init is not None else "orientation-only"
    if init is not None and best.similarity > cfg.t_l:
        model = planar_model(view.points_world, cfg.table_z, shape=shape)
        T_demo, motion = demonstrated_grasp_pose(demo, model, cfg.table_z)
        checks = _check(T_demo, demo.grasp_width, view, cfg, reachable)
        log.append({"kind": "demonstrated", "position": T_demo[:3, 3].tolist(),
                    "checks": checks})
        info.update(motion={"yaw": motion.yaw, "scale": motion.scale,
                            "height_ratio": motion.height_ratio, "rms": motion.rms})
        if all(checks.values()):
            T_final, rule = T_demo, "demonstrated"
        else:
            info["fallback"] = "demonstrated grasp failed " + ", ".join(
                k for k, v in checks.items() if not v)
    if T_final is None:
        T_final, k, ok = _pick_pseudo(demo, view, shape, cfg, reachable, log)
        info["pseudo_index"] = k
        if not ok and init is not None:  # no pseudo grasp passes: keep the initial one
            g = replace(init, object_id=view.object_id, provenance="initial",
                        info={**init.info, **info, "rule": "initial",
                              "fallback": "no pseudo grasp passed every check"})
            W = initial_waypoints(view.T_world_tcp_start, g.T_world_tcp, cfg.pregrasp_distance)
            return Adjustment(view.object_id, g, W, "initial", best.label, best.similarity, log)
    info["rule"] = rule
    info["size_ratio"] = shape.radius / demo.planar.shape.radius
    # One score scale (grasping.perception.quality): the grasp's geometric quality on the
    # frame's observed solid (as the initial grasps were checked: a neighbour blocks it too)
    # plus a bonus for the similarity, so a learned grasp that applies ranks above initial
    # grasps of the same quality.
    score, info["geometric_quality"] = learned_grasp_score(
        view.points_world, T_final, demo.grasp_width, best.similarity, cfg.t_r, cfg.table_z,
        solid=view.solid)
    if info["geometric_quality"] <= 0.0 and _checked(init):
        # Demonstrations never hurt: a learned grasp the check rejects (the fingers would
        # meet the observed points or the table) does not replace an initial grasp that
        # passed the same check.
        assert init is not None
        g = replace(init, object_id=view.object_id, provenance="initial",
                    info={**init.info, **info, "rule": "initial",
                          "fallback": f"the {rule} grasp failed the geometric check"})
        W = initial_waypoints(view.T_world_tcp_start, g.T_world_tcp, cfg.pregrasp_distance)
        return Adjustment(view.object_id, g, W, "initial", best.label, best.similarity, log)
    g = Grasp(T_final, demo.grasp_width, score, view.object_id, rule, info)
    W = shaped_waypoints(view.T_world_tcp_start, T_final, demo.waypoints)
    return Adjustment(view.object_id, g, W, rule, best.label, best.similarity, log)

"""Scoring from simulator ground truth: the only place the benchmark reads the true scene,
besides the ``oracle-*`` baseline and the scripted demonstrator (who points at the object the
way a person would, see :mod:`teleograsp.bench.demonstrator`).

Nothing here is fed back into a decision of the pick loop (:mod:`teleograsp.bench.trial`): the
loop executes what the method proposes in the method's order, and only *after* each attempt does
a :class:`Scorer` say which object the grasp was aimed at (the true object covering most of the
executed detection's mask, in the ground-truth segmentation of the frame it was proposed from)
and which object, if any, was lifted >= 10 cm and still held 2 s later.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np
from numpy.typing import NDArray

from robots.xarm6 import constants as C
from scenes.tabletop import TabletopScene
from teleograsp.bench.world import World
from teleograsp.core.frame import RGBDFrame
from teleograsp.core.transforms import R_to_quat_wxyz

LIFT_SUCCESS = 0.10  # m, the object's lowest point above the table
MATCH_MIN_FRACTION = 0.5  # a mask is "merged" when its best object covers less than this
MIN_VISIBLE_PIXELS = 30  # an object counts as visible with this many pixels


def gripper_geoms(model: mujoco.MjModel) -> NDArray[np.int64]:
    """Geom ids of the gripper (every body below ``link6``)."""
    link6 = model.body("link6").id
    below = []
    for b in range(model.nbody):
        p = b
        while p not in (0, link6):
            p = model.body_parentid[p]
        if p == link6 and b != link6:
            below.append(b)
    return np.flatnonzero(np.isin(model.geom_bodyid, below)).astype(np.int64)


def touching(scene: TabletopScene, grip: NDArray[np.int64]) -> set[int]:
    """Indices of the objects in contact with a gripper geom now."""
    d, go = scene.data, scene.geom_object
    out: set[int] = set()
    gset = set(grip.tolist())
    for c in d.contact[: d.ncon]:
        g1, g2 = int(c.geom1), int(c.geom2)
        if g1 in gset and go[g2] >= 0:
            out.add(int(go[g2]))
        elif g2 in gset and go[g1] >= 0:
            out.add(int(go[g1]))
    return out


def lowest_points(scene: TabletopScene) -> NDArray[np.float64]:
    """(N,) lowest point of each object above the table (m)."""
    return scene.object_aabbs()[:, 0, 2] - C.TABLE_Z


def object_truth(world: World) -> list[dict]:
    """Name, type, category, position and orientation of every object (for the record)."""
    poses = world.scene.object_poses()
    lib = world.scene.library
    out = []
    for name, typ in zip(world.scene.object_names, world.scene.object_types):
        T = poses[name]
        out.append({"name": name, "type": typ, "category": lib.get(typ).category,
                    "position": np.round(T[:3, 3], 4).tolist(),
                    "quat_wxyz": np.round(R_to_quat_wxyz(T[:3, :3]), 4).tolist()})
    return out


def surface_world(world: World, index: int, n: int = 3000) -> NDArray[np.float64]:
    """(n, 3) points on object ``index``'s surface at its true pose (oracle / demonstrator)."""
    name = world.scene.object_names[index]
    T = world.scene.object_poses()[name]
    pts = world.scene.library.get(world.scene.object_types[index]).sample_surface(n)
    return pts @ T[:3, :3].T + T[:3, 3]


def on_table(world: World, index: int) -> bool:
    """Whether object ``index`` is still on the table (not picked and parked, not fallen off)."""
    p = world.scene.object_positions()[index]
    hx, hy = world.scene.config.table_half
    return bool(abs(p[0] - 0.35) <= hx and abs(p[1]) <= hy and -0.05 < p[2] < 0.6)


def match_masks(world: World, masks: list[NDArray[np.bool_]]
                ) -> tuple[list[int], list[float], set[int]]:
    """The true object covering most of each mask (-1: none), the fraction of the mask it covers,
    and the objects visible now (ground-truth segmentation of the current view)."""
    return _match(world.camera.segmentation(), len(world.scene.object_names), masks)


def _match(seg: NDArray, n: int, masks: list[NDArray[np.bool_]]
           ) -> tuple[list[int], list[float], set[int]]:
    visible = {i for i in range(n) if int((seg == i).sum()) >= MIN_VISIBLE_PIXELS}
    out, frac = [], []
    for m in masks:
        ids = seg[np.asarray(m, bool)]
        ids = ids[ids >= 0]
        if len(ids) == 0:
            out.append(-1)
            frac.append(0.0)
            continue
        counts = np.bincount(ids, minlength=n)
        best = int(counts.argmax())
        out.append(best)
        frac.append(float(counts[best] / max(int(np.asarray(m, bool).sum()), 1)))
    return out, frac, visible


def park(scene: TabletopScene, index: int) -> None:
    """Take a picked object out of the workspace (the pick-and-place's drop-off bin): parked
    far from the table, out of collision, weightless. Scene management after scoring."""
    m, d = scene.model, scene.data
    b = int(scene.object_body_ids[index])
    geoms = m.geom_bodyid == b
    m.geom_contype[geoms] = 0
    m.geom_conaffinity[geoms] = 0
    m.body_gravcomp[b] = 1.0
    j = m.body_jntadr[b]
    qa, va = m.jnt_qposadr[j], m.jnt_dofadr[j]
    d.qpos[qa:qa + 7] = [-1.5 + 0.3 * index, 2.0, 0.5, 1.0, 0.0, 0.0, 0.0]
    d.qvel[va:va + 6] = 0.0
    mujoco.mj_forward(m, d)


@dataclass
class AttemptScore:
    """The scorer's verdict on one executed attempt."""

    target: int  # the object the grasp was aimed at (-1: none)
    match_fraction: float
    failure: str  # a key of teleograsp.bench.records.FAILURES
    picked: int  # the object lifted and held (-1: none)
    lift_height: float
    info: dict = field(default_factory=dict)


class Scorer:
    """Ground-truth bookkeeping of one trial (see the module docstring)."""

    def __init__(self, world: World) -> None:
        self.world = world
        self.grip = gripper_geoms(world.scene.model)
        self._seg: dict[float, NDArray] = {}  # frame stamp -> its true segmentation
        self._low0 = np.zeros(0)
        self._pos0 = np.zeros((0, 3))
        self._low_lift = np.zeros(0)
        self._contact: set[int] = set()
        self._held_now: set[int] = set()
        self._last: float | None = None
        world.capture_hooks[:] = [self._on_capture]  # one scorer per world

    @property
    def n(self) -> int:
        return len(self.world.scene.object_names)

    def _on_capture(self, frame: RGBDFrame) -> None:
        """Remember the true segmentation of each frame the world captures (attribution later:
        a mask is matched in the view it was seen in)."""
        seg = self.world.camera.segmentation()
        self._seg[float(frame.stamp)] = seg
        self._last = float(frame.stamp)

    def attribute(self, mask: NDArray[np.bool_] | None,
                  stamp: float | None = None) -> tuple[int, float]:
        """The object a detection mask covers most in the frame it was seen in (``stamp``;
        default the last one), and the fraction."""
        key = self._last if stamp is None else float(stamp)
        seg = None if key is None else self._seg.get(key)
        if mask is None or seg is None:
            return -1, 0.0
        t, f, _ = _match(seg, self.n, [mask])
        return t[0], f[0]

    def before(self) -> None:
        """Called right before an attempt moves the arm."""
        self._low0 = lowest_points(self.world.scene)
        self._pos0 = self.world.scene.object_positions().copy()
        self._contact, self._held_now = set(), set()
        self._low_lift = self._low0.copy()

    def on_stage(self, stage: str) -> None:
        """``execute_pick``'s stage callback: the contacts at the close, the heights after the
        lift, the hold."""
        if stage == "close":
            self._contact = touching(self.world.scene, self.grip)
        elif stage == "lift":
            self._low_lift = lowest_points(self.world.scene)
        elif stage == "held":
            self._held_now = touching(self.world.scene, self.grip)
            self._low_hold = lowest_points(self.world.scene)
            self._score_hold()

    def _score_hold(self) -> None:
        low0, low_lift, low_hold = self._low0, self._low_lift, self._low_hold
        # Only objects this attempt raised count: ones already off the table (picked earlier and
        # parked, resting on something high) would otherwise read as "lifted".
        self._lifted = [i for i in range(len(low0))
                        if low0[i] < LIFT_SUCCESS and low_lift[i] >= LIFT_SUCCESS]
        self._held = [i for i in self._lifted
                      if low_hold[i] >= LIFT_SUCCESS and i in self._held_now]
        for i in self._held:  # the drop-off: out of the scene before the arm retreats
            park(self.world.scene, i)

    def verdict(self, target: int, fraction: float, width_open: float,
                width_closed: float) -> AttemptScore:
        """After the attempt: what happened to ``target`` (and to the scene)."""
        held = getattr(self, "_held", [])
        lifted = getattr(self, "_lifted", [])
        contact = self._contact
        pushed = np.linalg.norm(self.world.scene.object_positions()[:, :2] - self._pos0[:, :2],
                                axis=1) if len(self._pos0) else np.zeros(self.n)
        picked = (target if target in held else held[0]) if held else -1
        if target < 0 and held:  # a mask over no object that still picked one: that one
            target = picked
        if held and target in held:
            failure = "none"
        elif held:
            failure = "wrong_object"
        elif lifted:
            failure = "slipped"
        elif target >= 0 and target in contact and width_closed >= width_open - 0.004:
            failure = "blocked"
        elif target >= 0 and target in contact:
            failure = "not_lifted"
        elif target >= 0 and pushed[target] > 0.02:
            failure = "collision"
        else:
            failure = "missed"
        lift_h = float(self._low_hold[target]) if target >= 0 and hasattr(self, "_low_hold") \
            else 0.0
        info = {"contact": sorted(contact),
                "pushed_mm": float(1000 * pushed[target]) if target >= 0 else None}
        self._held, self._lifted = [], []
        return AttemptScore(target, fraction, failure, picked, lift_h, info)

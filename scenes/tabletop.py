"""A tabletop scene: the xArm6 on a table (top at z = 0, world = robot base frame), N library
objects at random non-overlapping poses in front of it, settled by physics, a fixed ZED-like
user camera and lights. Built with MjSpec, seeded, cheap enough for benchmarks.

    scene = TabletopScene.build(TabletopConfig(n_objects=5, seed=3))
    scene.model, scene.data            # live MuJoCo model and data (objects at rest)
    scene.object_names, scene.object_body_ids
    scene.object_poses()               # ground truth, for scoring only

Ground truth (poses, per-pixel segmentation via :mod:`scenes.cameras`) is for scoring and
"oracle" baselines only; perception never reads it.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import mujoco
import numpy as np
from numpy.typing import NDArray

from scenes.config import TabletopConfig
from scenes.library import ObjectLibrary
from scenes.placement import Placement, choose_objects, place_objects
from scenes.stage import TABLE_GEOM, USER_CAMERA, base_spec, look_at_quat
from teleograsp.core.transforms import make_T

__all__ = ["TABLE_GEOM", "USER_CAMERA", "Placement", "TabletopConfig", "TabletopScene",
           "look_at_quat"]


@dataclass
class TabletopScene:
    """A built, settled scene.

    Attributes:
        model, data: the compiled model and its live data.
        library: the object library the objects came from.
        config: what it was built from.
        object_names: instance names (body names) ``obj<i>_<type>``, in placement order.
        object_types: the library type of each object.
        object_body_ids: (N,) body ids.
        settle_steps: physics steps the settling took.
        settled: whether every object came to rest within ``config.settle_time``.
        requested: how many objects were asked for; ``len(object_names)`` is how many were
            placed (fewer only when random objects did not fit, see ``TabletopConfig.redraws``).
    """

    model: mujoco.MjModel
    data: mujoco.MjData
    config: TabletopConfig
    object_names: list[str]
    object_types: list[str]
    object_body_ids: NDArray[np.int64]
    library: ObjectLibrary
    settle_steps: int = 0
    settled: bool = False
    requested: int = 0
    _geom_object: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, np.int64),
                                            repr=False)
    _qpos_rest: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0), repr=False)

    @classmethod
    def build(cls, config: TabletopConfig | None = None,
              library: ObjectLibrary | None = None) -> TabletopScene:
        """Build, compile and settle a scene.

        Raises:
            InvalidInputError: a negative count, a bad range, or explicit ``config.objects``
                that do not fit on the table (the message says how many were placed). Random
                objects that do not fit are redrawn, then placed fewer, with a warning.
            UnknownObjectError: a name in ``config.objects`` is not in the library.
            MeshLoadError: an object's mesh does not load.
        """
        cfg = config or TabletopConfig()
        lib = library or _default_library()
        rng = np.random.default_rng(cfg.seed)
        specs = choose_objects(cfg, lib, rng)
        random = cfg.objects is None
        placements = place_objects(cfg, specs, rng, allow_fewer=random)
        for _ in range(cfg.redraws if random else 0):
            if len(placements) == len(specs):
                break
            specs_again = choose_objects(cfg, lib, rng)
            again = place_objects(cfg, specs_again, rng, allow_fewer=True)
            if len(again) > len(placements):
                specs, placements = specs_again, again
        if len(placements) < len(specs):
            warnings.warn(f"tabletop seed {cfg.seed}: placed {len(placements)} of the "
                          f"{len(specs)} objects asked for (the others do not fit in "
                          f"x{cfg.x_range} y{cfg.y_range} after {cfg.redraws} redraws)",
                          stacklevel=2)
        spec = base_spec(cfg)
        names = []
        for i, p in enumerate(placements):
            name = f"obj{i}_{p.spec.name}"
            body = spec.worldbody.add_body(name=name, pos=p.pos.tolist(), quat=p.quat.tolist())
            body.add_freejoint(name=f"{name}_free")
            p.spec.add_to(spec, body)
            names.append(name)
        _extend_keyframes(spec, placements)
        model = spec.compile()
        data = mujoco.MjData(model)
        body_ids = np.array([model.body(n).id for n in names], dtype=np.int64)
        geom_object = np.full(model.ngeom, -1, dtype=np.int64)
        for i, b in enumerate(body_ids):
            geom_object[model.geom_bodyid == b] = i
        scene = cls(model, data, cfg, names, [p.spec.name for p in placements], body_ids, lib,
                    requested=len(specs), _geom_object=geom_object)
        scene._settle()
        return scene

    # --- physics -----------------------------------------------------------------------
    def _settle(self) -> None:
        m, d = self.model, self.data
        if m.nkey > 0:
            mujoco.mj_resetDataKeyframe(m, d, 0)
        else:
            mujoco.mj_resetData(m, d)
        mujoco.mj_forward(m, d)
        dofs = self._object_dofs()
        max_steps = int(np.ceil(self.config.settle_time / m.opt.timestep))
        check, calm_needed = 10, 5  # at rest = slow at 5 checks in a row (0.1 s)
        steps = calm = 0
        self.settled = len(dofs) == 0
        while steps < max_steps and not self.settled:
            mujoco.mj_step(m, d, nstep=check)
            steps += check
            slow = bool(np.max(np.abs(d.qvel[dofs])) < self.config.settle_speed)
            calm = calm + 1 if slow else 0
            self.settled = calm >= calm_needed
        self.settle_steps = steps
        d.qvel[:] = 0.0
        d.qacc_warmstart[:] = 0.0
        d.time = 0.0
        mujoco.mj_forward(m, d)
        self._qpos_rest = d.qpos.copy()
        if m.nkey > 0:
            m.key_qpos[0] = d.qpos  # the home keyframe now holds the settled objects
        self.clear_warnings()

    def _object_dofs(self) -> NDArray[np.int64]:
        m = self.model
        out = []
        for b in self.object_body_ids:
            j = m.body_jntadr[b]
            out.extend(range(m.jnt_dofadr[j], m.jnt_dofadr[j] + 6))
        return np.array(out, dtype=np.int64)

    def reset(self) -> None:
        """Put every object back to its settled pose (arm at its initial pose), zero velocity."""
        d = self.data
        mujoco.mj_resetData(self.model, d)
        if self.model.nkey > 0:
            mujoco.mj_resetDataKeyframe(self.model, d, 0)
        d.qpos[:] = self._qpos_rest
        mujoco.mj_forward(self.model, d)

    def clear_warnings(self) -> None:
        """Zero MuJoCo's warning counters (the model test checks they stay zero)."""
        for w in self.data.warning:
            w.number = 0

    def warnings(self) -> dict[str, int]:
        """MuJoCo warnings raised since the last :meth:`clear_warnings`, by name."""
        out = {}
        for i, w in enumerate(self.data.warning):
            if w.number > 0:
                out[mujoco.mjtWarning(i).name] = int(w.number)
        return out

    # --- ground truth (scoring only) --------------------------------------------------------
    def object_poses(self) -> dict[str, NDArray[np.float64]]:
        """Ground-truth ``T_world_object`` (4, 4) per object name. For scoring only."""
        d = self.data
        return {n: make_T(d.xmat[b].reshape(3, 3), d.xpos[b])
                for n, b in zip(self.object_names, self.object_body_ids)}

    def object_positions(self) -> NDArray[np.float64]:
        """(N, 3) ground-truth body origins (world). For scoring only."""
        return self.data.xpos[self.object_body_ids].copy()

    def object_aabbs(self) -> NDArray[np.float64]:
        """(N, 2, 3) world axis-aligned bounds (min, max) of each object's visible surface, from
        its library mesh at the current pose. For scoring only."""
        out = np.zeros((len(self.object_names), 2, 3))
        for i, (t, T) in enumerate(zip(self.object_types, self.object_poses().values())):
            v = self.library.get(t).trimesh().vertices @ T[:3, :3].T + T[:3, 3]
            out[i] = (v.min(axis=0), v.max(axis=0))
        return out

    @property
    def geom_object(self) -> NDArray[np.int64]:
        """(ngeom,) object index of each geom (-1 = not an object): maps MuJoCo segmentation
        ids to objects."""
        return self._geom_object


_LIBRARY: list[ObjectLibrary] = []


def _default_library() -> ObjectLibrary:
    if not _LIBRARY:
        _LIBRARY.append(ObjectLibrary.default())
    return _LIBRARY[0]


def _extend_keyframes(spec: mujoco.MjSpec, placements: list[Placement]) -> None:
    extra = []
    for p in placements:
        extra += list(p.pos) + list(p.quat)
    for key in spec.keys:
        if len(key.qpos):
            key.qpos = list(key.qpos) + extra
        if len(key.qvel):
            key.qvel = list(key.qvel) + [0.0] * (6 * len(placements))

"""``TrialParams``: the typed settings of one benchmark trial task (what a runner needs).

Every field has the default the runners used when the old ``params`` dict lacked the key, so a
task built from a dict of the old keys (``TrialTask(..., {"kind": "plate"})``) runs as before;
an unknown key is refused.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any

from grasping.demos.engine import EngineConfig
from teleograsp.core.errors import InvalidInputError


@dataclass(frozen=True)
class TrialParams:
    """What one trial task runs with (picklable: tasks travel to the pool's processes).

    Attributes:
        objects_dir: the user's object folder (resolved), None = the built-in library.
        render_width: wrist-camera image width (pixels).
        objects_per_scene: objects of a normal scene.
        max_attempts: attempts per object in a normal scene.
        demo_dirs: demonstration library folders the engine methods load.
        rules: the analysis rules, ``default`` or ``paper``.
        kind: the hard kind of a Table II/III trial or a demonstration.
        num_demos: demonstrations per kind of a Table II/III trial (recorded only).
        test_set: ``transfer`` (never-demonstrated instances) or ``seen``.
        similarity: the ablation's encoder input (``pointcloud``, ``rgb``, ``rgbd``).
        cache: where the ablation's image encoders are trained (the user's objects only).
        index: the demonstration's number within its kind.
        root: the folder the demonstrations are recorded under.
        placement_error: the scripted operator's placement error (m, std per axis).
        engine: the grasp engine's settings (``grasping bench --engine.*``); ``rules`` =
            ``paper`` turns its analysis's size gate off on top.
    """

    objects_dir: str | None = None
    render_width: int = 640
    objects_per_scene: int = 0
    max_attempts: int = 2
    demo_dirs: tuple[str, ...] = ()
    rules: str = "default"
    kind: str = ""
    num_demos: int | None = None
    test_set: str = "transfer"
    similarity: str = "pointcloud"
    cache: str | None = None
    index: int = 0
    root: str = ""
    placement_error: float = 0.003
    engine: EngineConfig = field(default_factory=EngineConfig)

    def __post_init__(self) -> None:
        object.__setattr__(self, "demo_dirs", tuple(str(d) for d in self.demo_dirs))

    @classmethod
    def from_dict(cls, params: dict[str, Any]) -> TrialParams:
        """The old dict form; a key that is no field is refused, naming it."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(params) - known)
        if unknown:
            raise InvalidInputError(f"unknown trial params {unknown}; known: {sorted(known)}")
        return cls(**params)

    def engine_config(self) -> EngineConfig:
        """The engine settings of this trial under its ``rules`` (``paper``: no size or
        proportion gate, :meth:`grasping.demos.analysis.AnalysisConfig.paper`)."""
        if self.rules != "paper":
            return self.engine
        from dataclasses import replace

        return replace(self.engine, analysis=replace(
            self.engine.analysis, max_size_ratio=None, max_proportion_change=None))

"""Typed settings of the benchmark; the dataclass is the CLI (``grasping bench --help``)."""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Annotated, Literal

import tyro

from grasping.demos.engine import EngineConfig
from teleograsp.core.errors import InvalidInputError

Experiment = Literal["normal", "demos", "ablation", "all"]
Size = Literal["smoke", "full"]
Rules = Literal["default", "paper", "both"]
NORMAL_METHODS: tuple[str, ...] = ("ours", "ours+demos", "centroid", "oracle-topdown")
HARD_KINDS: tuple[str, ...] = ("plate", "bowl", "mustard_bottle", "screw", "screwdriver")
ABLATION_INPUTS: tuple[str, ...] = ("pointcloud", "rgb", "rgbd")


@dataclass(frozen=True)
class SizeDefaults:
    """How much each experiment runs at a size (``--trials`` overrides the trial counts)."""

    normal_scenes: int
    objects_per_scene: int
    demo_trials: int
    demo_counts: tuple[int, ...]
    demo_kinds: tuple[str, ...]
    ablation_trials: int
    ablation_kinds: tuple[str, ...]


SIZES: dict[str, SizeDefaults] = {
    "smoke": SizeDefaults(normal_scenes=2, objects_per_scene=3, demo_trials=1, demo_counts=(0, 3),
                          demo_kinds=("plate", "screwdriver"), ablation_trials=1,
                          ablation_kinds=("screwdriver",)),
    # Table I: 20 x 5 = 100 objects per method; Table II: 20 trials per kind and count.
    "full": SizeDefaults(normal_scenes=20, objects_per_scene=5, demo_trials=20,
                         demo_counts=(0, 1, 2, 3, 5), demo_kinds=HARD_KINDS, ablation_trials=10,
                         ablation_kinds=HARD_KINDS),
}


@dataclass(frozen=True)
class BenchConfig:
    """The simulated benchmark: the paper's Tables I (normal), II (demos), III (ablation).

    Attributes:
        experiment: which experiment to run (``all`` runs demos, normal, ablation); on the
            command line it is the subcommand (``grasping bench normal``), not an option.
        size: ``smoke`` (CI, minutes) or ``full`` (the tables for people).
        trials: trials per cell (normal: scenes; demos/ablation: trials per object and
            condition); default from ``size``.
        seed: base seed; every trial's scene comes from (seed, experiment, trial) only.
        workers: processes running trials in parallel (results do not depend on it).
        objects: a folder of the user's own meshes (subfolder name = category) to use instead
            of the built-in library.
        out: output folder (results.jsonl, results.json, tables, plots); re-running resumes.
        cache: where the recorded demonstration libraries go (default ``OUT/cache``).
        objects_per_scene: objects per normal scene; default from ``size``.
        methods: methods of the normal experiment.
        placement_error: the scripted operator's placement error (m, std per axis).
        max_attempts: attempts per object (2 = one retry after a re-capture).
        render_width: wrist-camera image width (pixels; height 3/4 of it).
        rules: the demonstration analysis: ``default`` (with the size and proportion gate),
            ``paper`` (the paper's rules as written; methods named ``.../paper``) or ``both``.
        quiet: no progress output.
        kinds: the hard kinds Tables II and III run (default: all the size's); the
            demonstrations stay those of every kind and each trial keeps the scene it has in
            the full run, so a kind's figures are the full run's.
        engine: the grasp engine's settings (``--engine.detection.*``, ``--engine.analysis.*``)
            for ``ours`` (its detection settings), ``ours+demos`` and Tables II and III;
            ``--rules paper`` turns the analysis's size gate off on top of them.
    """

    experiment: tyro.conf.Suppress[Experiment] = "all"
    size: Size = "smoke"
    trials: int | None = None
    seed: int = 0
    workers: int = 1
    objects: Path | None = None
    out: Path = Path("bench_results")
    cache: Path | None = None
    objects_per_scene: int | None = None
    methods: tuple[str, ...] = NORMAL_METHODS
    placement_error: float = 0.003
    max_attempts: int = 2
    render_width: int = 640
    rules: Rules = "default"
    quiet: bool = False
    kinds: tuple[str, ...] | None = None
    engine: Annotated[EngineConfig, tyro.conf.AvoidSubcommands] = EngineConfig()

    def __post_init__(self) -> None:
        if self.trials is not None and self.trials < 1:
            raise InvalidInputError(f"--trials must be >= 1, got {self.trials}")
        if self.workers < 1:
            raise InvalidInputError(f"--workers must be >= 1, got {self.workers}")
        if self.objects_per_scene is not None and not 1 <= self.objects_per_scene <= 10:
            raise InvalidInputError(
                f"--objects-per-scene must be in 1..10, got {self.objects_per_scene}")
        unknown = [m for m in self.methods if m not in NORMAL_METHODS]
        if unknown:
            raise InvalidInputError(f"unknown methods {unknown}; known: {list(NORMAL_METHODS)}")
        bad = [k for k in self.kinds or () if k not in HARD_KINDS]
        if bad:
            raise InvalidInputError(f"unknown --kinds {bad}; known: {list(HARD_KINDS)}")
        if self.objects is not None and not Path(self.objects).is_dir():
            raise InvalidInputError(f"--objects {self.objects} is not a folder")
        if not 0.0 <= self.placement_error <= 0.05:
            raise InvalidInputError(
                f"--placement-error must be in [0, 0.05] m, got {self.placement_error}")
        if self.max_attempts not in (1, 2):
            raise InvalidInputError(f"--max-attempts must be 1 or 2, got {self.max_attempts}")
        if not 160 <= self.render_width <= 1280:
            raise InvalidInputError(f"--render-width must be in 160..1280, got {self.render_width}")

    @property
    def defaults(self) -> SizeDefaults:
        return SIZES[self.size]

    @property
    def normal_scenes(self) -> int:
        return self.trials or self.defaults.normal_scenes

    @property
    def demo_trials(self) -> int:
        return self.trials or self.defaults.demo_trials

    @property
    def ablation_trials(self) -> int:
        return self.trials or self.defaults.ablation_trials

    @property
    def scene_objects(self) -> int:
        return self.objects_per_scene or self.defaults.objects_per_scene

    @property
    def cache_dir(self) -> Path:
        return Path(self.cache) if self.cache is not None else Path(self.out) / "cache"

    def with_(self, **changes: object) -> BenchConfig:
        return replace(self, **changes)  # type: ignore[arg-type]

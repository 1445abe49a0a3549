"""Trial records: what one benchmark trial did and how it ended, JSON-serialisable.

A *trial* is one scene (``normal``) or one object placement (``demos``, ``ablation``) run by one
method. It holds one :class:`AttemptRecord` per grasp attempt, plus objects the perception never
found (``attempted=False``, failure ``segmentation``), so every object is accounted for.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

from teleograsp.core.errors import InvalidInputError

# Why an attempt failed; the first word groups them for the reports.
FAILURES: dict[str, str] = {
    "none": "success",
    "not_detected": "segmentation",  # object never segmented (no attempt made)
    "merged": "segmentation",  # the mask covered several objects or missed most of one
    "no_grasp": "grasp_pose",  # detected, but no grasp proposed
    "unreachable": "planning",  # IK / workspace refused the grasp or its pregrasp
    "missed": "grasp_pose",  # fingers closed on nothing
    "blocked": "grasp_pose",  # fingers landed on the object (opening too narrow / misplaced)
    "wrong_object": "grasp_pose",  # lifted an object other than the target
    "not_lifted": "physics",  # contact at close, object not lifted 10 cm
    "slipped": "physics",  # lifted, dropped during the 2 s hold
    "collision": "physics",  # arm hit the table / knocked the object away before closing
    "crashed": "error",  # the method raised (e.g. missing weights); see the trial's info
}
FAILURE_GROUPS = ("segmentation", "grasp_pose", "planning", "physics", "error")


def failure_group(failure: str) -> str:
    """The group (segmentation, grasp_pose, planning, physics, success) of a failure code."""
    if failure not in FAILURES:
        raise InvalidInputError(
            f"unknown failure code {failure!r}; expected one of {list(FAILURES)}")
    return FAILURES[failure]


@dataclass
class AttemptRecord:
    """One grasp attempt (or one undetected object).

    Attributes:
        object_name: ground-truth name of the object the grasp was on, decided by scoring after
            the attempt ("" when it was on no object: a false detection, the table).
        category: its library category ("" when on no object).
        attempt: the attempt number on this object, 1, 2, 3, ... (a grasp on a fragment of an
            object is an attempt on that object, so one pass can give it several).
        attempted: False when no grasp was executed (object undetected / no grasp).
        success: lifted >= 10 cm above the table and still held 2 s later.
        failure: a key of :data:`FAILURES` ("none" on success).
        grasp: ``Grasp.to_dict()`` of the executed grasp, or None.
        picked: name of the object actually held at the end ("" if none).
        lift_height: m, the target's lowest point above the table after the lift.
        timings: seconds per stage (capture, segmentation, grasp, encoder, planning, execution).
        sim_time: simulated seconds this attempt's motion took.
    """

    object_name: str
    category: str
    attempt: int
    attempted: bool
    success: bool
    failure: str
    grasp: dict[str, Any] | None = None
    picked: str = ""
    lift_height: float = 0.0
    timings: dict[str, float] = field(default_factory=dict)
    sim_time: float = 0.0
    info: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        failure_group(self.failure)
        if self.success != (self.failure == "none"):
            raise InvalidInputError(
                f"attempt on {self.object_name!r}: success={self.success} but failure="
                f"{self.failure!r}")
        if isinstance(self.attempt, bool) or not isinstance(self.attempt, int) \
                or self.attempt < 1:
            raise InvalidInputError(f"attempt must be an integer >= 1, got {self.attempt!r}")

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> AttemptRecord:
        return cls(**d)


@dataclass
class TrialRecord:
    """One trial of one method.

    Attributes:
        experiment: ``normal``, ``demos`` or ``ablation``.
        method: e.g. ``ours``, ``centroid``, ``ours+demos``, ``demos-2``, ``ablation-rgbd``.
        seed: the run's base seed.
        trial: trial index within (experiment, method).
        trial_seed: the seed the scene was built from (same for every method of a trial).
        objects: ground truth of the scene: ``{name, category, position, quat_wxyz}`` each.
        attempts: every attempt, in order.
        timings: per-stage totals in wall seconds.
        sim_time: simulated seconds of robot motion.
        wall_time: wall seconds the trial took.
        info: experiment details (number of demos, object kind, encoder input, errors).
    """

    experiment: str
    method: str
    seed: int
    trial: int
    trial_seed: int
    objects: list[dict[str, Any]]
    attempts: list[AttemptRecord]
    timings: dict[str, float] = field(default_factory=dict)
    sim_time: float = 0.0
    wall_time: float = 0.0
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def key(self) -> tuple[str, str, int, int]:
        return (self.experiment, self.method, self.seed, self.trial)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> TrialRecord:
        d = dict(d)
        try:
            d["attempts"] = [AttemptRecord.from_dict(a) for a in d["attempts"]]
            return cls(**d)
        except (KeyError, TypeError) as e:
            raise InvalidInputError(f"not a trial record ({e}): keys {sorted(d)}") from e

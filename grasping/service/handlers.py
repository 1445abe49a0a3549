"""What the grasp service runs: a callable ``frame -> grasps``.

Any of these shapes is accepted as the handler's result, so ``grasping.perception.detect`` works
now and the demonstration ``GraspEngine`` later, unchanged:

- ``list[Grasp]``;
- an object with a ``grasps`` attribute (``DetectionResult``, an engine result), optionally
  ``to_dict()`` for details;
- a dict with ``"grasps"`` (list of ``Grasp``) and any JSON-serialisable details.

The detections behind the grasps (``result.detections``, or ``result.objects[i].detection`` for
an engine result) travel too, so a remote Search shows the same masks as a local one. A handler
that takes a ``q`` argument also gets the arm's joints at capture (the engine's IK seed).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any, Callable

from teleograsp.core.errors import InvalidInputError
from teleograsp.core.frame import RGBDFrame
from teleograsp.core.grasp import Grasp

if TYPE_CHECKING:
    from grasping.demos.engine import EngineConfig
    from grasping.perception.detect import DetectionConfig

GraspHandler = Callable[[RGBDFrame], Any]


def normalize_result(out: Any) -> tuple[list[Grasp], dict[str, Any]]:
    """A handler's result -> (grasps, JSON-serialisable details)."""
    if isinstance(out, dict):
        grasps, info = out.get("grasps", []), {k: v for k, v in out.items() if k != "grasps"}
    elif isinstance(out, (list, tuple)):
        grasps, info = list(out), {}
    elif hasattr(out, "grasps"):
        grasps = list(out.grasps)
        info = out.to_dict() if hasattr(out, "to_dict") else {}
        info.pop("grasps", None)
    else:
        raise InvalidInputError(f"grasp handler returned {type(out).__name__}; expected a list "
                                "of Grasp, a result with .grasps, or a dict with 'grasps'")
    bad = [type(g).__name__ for g in grasps if not isinstance(g, Grasp)]
    if bad:
        raise InvalidInputError(f"grasp handler returned non-Grasp items: {bad[:3]}")
    return grasps, info


def extract_detections(out: Any) -> list[Any]:
    """The detections of a handler's result (empty for a bare list of grasps)."""
    if isinstance(out, dict):
        return list(out.get("detections", []))
    if hasattr(out, "detections"):
        return list(out.detections)
    if hasattr(out, "objects"):
        return [o.detection for o in out.objects]
    return []


class EngineHandler:
    """The demonstration grasp engine (``grasping.demos.engine.GraspEngine``) over a library
    folder (None: in memory, filled by the operator's app over ``demos/add``):
    ``(frame, q) -> EngineResult``. ``calibration`` is the cell's calibration file (the wrist
    camera's mount and the table plane; None: the twin's constants); ``config`` the engine's
    settings (None: the defaults)."""

    def __init__(self, demos_dir: str | None = None, calibration: str | None = None,
                 config: EngineConfig | None = None) -> None:
        from grasping.demos import DemoLibrary
        from grasping.demos.engine import GraspEngine
        from robots.cell_calibration import CellCalibration
        from robots.xarm6.kinematics import XArm6Kinematics

        cal = None if calibration is None else CellCalibration.load(calibration)
        self.library = DemoLibrary(demos_dir)
        self.engine = GraspEngine(self.library, kinematics=XArm6Kinematics(), config=config,
                                  calibration=cal)
        self.__name__ = "engine"

    def __call__(self, frame: RGBDFrame, q: Any = None) -> Any:
        return self.engine.propose(frame, q_start=q)


def perception_handler(config: DetectionConfig | None = None) -> GraspHandler:
    """Segmentation + key points + initial 4-DoF grasps (``grasping.perception.detect``),
    with the detection settings ``config`` (None: the defaults)."""
    from grasping.perception.detect import detect

    if config is None:
        return detect
    settings = config

    def perception(frame: RGBDFrame) -> Any:
        return detect(frame, None, settings)

    return perception


def transport_probe(frame: RGBDFrame) -> list[Grasp]:
    """No grasps, at once: serving it measures the transport and codec alone (benchmarks)."""
    return []


def load_handler(spec: str, demos_dir: str | None = None,
                 calibration: str | None = None,
                 engine: EngineConfig | None = None) -> GraspHandler:
    """``"perception"`` (with ``engine.detection``), ``"engine"`` (over ``demos_dir``, with the
    cell's ``calibration`` file and the settings ``engine``) or ``"package.module:callable"``
    (a factory taking no arguments is called once if it is marked ``make_handler``)."""
    if spec == "perception":
        return perception_handler(None if engine is None else engine.detection)
    if spec == "engine":
        return EngineHandler(demos_dir, calibration, engine)
    mod_name, _, attr = spec.partition(":")
    if not attr:
        raise InvalidInputError(
            f"handler must be 'perception', 'engine' or 'module:callable', got {spec!r}")
    try:
        obj = getattr(importlib.import_module(mod_name), attr)
    except (ImportError, AttributeError) as e:
        raise InvalidInputError(f"cannot load grasp handler {spec!r}: {e}") from e
    if getattr(obj, "make_handler", False):
        obj = obj()
    if not callable(obj):
        raise InvalidInputError(f"grasp handler {spec!r} is not callable")
    return obj

"""One typed ``EngineConfig`` (detection + analysis + the reachability check) reaches the
engine from each command line that builds one: ``webteleop``, the grasp service and
``grasping bench`` (``--engine.detection.min-score`` and friends), and the benchmark's trial
settings are a typed ``TrialParams`` whose defaults are the old dict's."""

from __future__ import annotations

import numpy as np
import pytest
import tyro

from grasping.demos.analysis import AnalysisConfig
from grasping.demos.engine import EngineConfig, GraspEngine
from grasping.demos.library import DemoLibrary
from grasping.perception.detect import DetectionConfig
from robots.xarm6.twin import detection_pose_joints
from scenes.synthetic import make_scene
from teleograsp.bench.params import TrialParams
from teleograsp.bench.pool import TrialTask
from teleograsp.core.errors import InvalidInputError

# A mask score is at most 1: this keeps no detection at all, so its effect is unmistakable.
DROP_ALL = ["--engine.detection.min-score", "1.01"]


@pytest.fixture(scope="module")
def frame():
    return make_scene(3, 3).frame


def test_engine_uses_its_detection_settings(frame) -> None:
    lib = DemoLibrary(None)
    found = GraspEngine(lib, config=EngineConfig(check_reachability=False)).propose(frame)
    assert len(found.objects) >= 1
    none = GraspEngine(lib, config=EngineConfig(
        detection=DetectionConfig(min_score=1.01), check_reachability=False)).propose(frame)
    assert none.objects == []


def test_engine_config_defaults_are_the_parts_defaults() -> None:
    cfg = EngineConfig()
    assert cfg.detection == DetectionConfig() and cfg.analysis == AnalysisConfig()
    assert cfg.check_reachability is True and cfg.ik_max_iters == 40


def test_grasp_service_cli_engine_settings_reach_the_handlers(frame) -> None:
    from grasping.service.cli import GraspServiceCli
    from grasping.service.handlers import load_handler

    cli = tyro.cli(GraspServiceCli, args=["--handler", "engine", *DROP_ALL,
                                          "--engine.analysis.t-r", "0.75"])
    assert cli.engine.detection.min_score == 1.01 and cli.engine.analysis.t_r == 0.75
    handler = load_handler(cli.handler, cli.demos, cli.calibration, cli.engine)
    assert handler.engine.config == cli.engine  # type: ignore[attr-defined]
    assert handler(frame).objects == []
    perception = load_handler("perception", engine=cli.engine)
    assert perception(frame).detections == []
    assert len(load_handler("perception")(frame).detections) >= 1  # the defaults find some
    assert tyro.cli(GraspServiceCli, args=[]).engine == EngineConfig()


def test_webteleop_cli_engine_settings_reach_the_twin_rigs_search() -> None:
    from webteleop.cli import WebteleopConfig
    from webteleop.wiring import build_twin_rig

    cfg = tyro.cli(WebteleopConfig, args=["--num-objects", "2", *DROP_ALL])
    assert cfg.engine.detection.min_score == 1.01
    assert tyro.cli(WebteleopConfig, args=[]).engine == EngineConfig()
    rig = build_twin_rig(cfg.seed, cfg.num_objects, None, engine=cfg.engine)
    try:
        rig.arm.move_to_joints(detection_pose_joints())
        shot = rig.wrist_camera.capture()
        from grasping.perception.detect import detect

        assert len(detect(shot).detections) >= 1  # the objects are in view
        assert rig.searcher(shot, rig.arm.get_state().q).detections == []
    finally:
        rig.close()


def test_bench_engine_settings_reach_every_engine_method(frame, tmp_path) -> None:
    from teleograsp.bench import experiments, runners
    from teleograsp.bench.store import ResultsStore
    from teleograsp.cli.grasping import parse

    cfg = parse(["bench", "normal", "--methods", "ours", "ours+demos", "--out",
                 str(tmp_path), *DROP_ALL]).command
    assert cfg.engine.detection.min_score == 1.01
    tasks = experiments.normal_tasks(cfg, ResultsStore(tmp_path / "results.jsonl"))
    assert {t.method for t in tasks} == {"ours", "ours+demos"}
    q = detection_pose_joints()
    for task in tasks[:2]:
        assert task.params.engine == cfg.engine
        method = runners.method_for(task)
        assert method.searcher(frame, q).detections == [], task.method  # type: ignore[union-attr]


def test_trial_params_keep_the_old_defaults_and_refuse_unknown_keys() -> None:
    old = TrialTask("normal", "ours", 0, 1, {"objects_per_scene": 3, "render_width": 320})
    assert old.params == TrialParams(objects_per_scene=3, render_width=320)
    p = TrialParams()
    assert (p.render_width, p.max_attempts, p.rules, p.test_set, p.similarity, p.num_demos,
            p.placement_error, p.demo_dirs) == (640, 2, "default", "transfer", "pointcloud",
                                                None, 0.003, ())
    assert p.engine_config() == EngineConfig()
    assert TrialParams(rules="paper").engine_config().analysis == AnalysisConfig.paper()
    tuned = TrialParams(rules="paper", engine=EngineConfig(analysis=AnalysisConfig(t_r=0.8)))
    assert tuned.engine_config().analysis == AnalysisConfig(
        t_r=0.8, max_size_ratio=None, max_proportion_change=None)
    with pytest.raises(InvalidInputError, match="rule"):
        TrialTask("normal", "ours", 0, 1, {"rule": "paper"})
    assert np.isfinite(p.placement_error)


def test_similarity_thresholds_have_one_owner() -> None:
    """t_r / t_l are defined once (the calibration's targets) and the analysis reads them:
    the calibration maps its fitted raw cosines exactly onto the analysis's thresholds."""
    from grasping.encoder.calibration import T_ROTATION, T_TRANSLATION, Calibration

    cfg = AnalysisConfig()
    assert (cfg.t_r, cfg.t_l) == (T_ROTATION, T_TRANSLATION) == (0.7, 0.9)
    assert (AnalysisConfig.paper().t_r, AnalysisConfig.paper().t_l) == (cfg.t_r, cfg.t_l)
    cal = Calibration(raw_r=0.3, raw_l=0.6)
    assert np.allclose(cal.apply([0.3, 0.6]), [cfg.t_r, cfg.t_l])

"""The benchmark harness without physics: records, the resumable store, seeding, metrics,
tables, plots and the process pool."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from teleograsp.bench.config import BenchConfig
from teleograsp.bench.metrics import OVERALL, dominant_failure, summarize, timing_summary
from teleograsp.bench.plots import plot_categories, plot_demos
from teleograsp.bench.pool import TrialTask, run_tasks
from teleograsp.bench.records import AttemptRecord, TrialRecord, failure_group
from teleograsp.bench.seeding import trial_seed
from teleograsp.bench.store import ResultsStore
from teleograsp.bench.tables import table_demos, table_failures, table_normal, table_timing
from teleograsp.core.errors import InvalidInputError


def _attempt(name: str, cat: str, ok: bool, attempt: int = 1, failure: str | None = None,
             attempted: bool = True, sim: float = 10.0) -> AttemptRecord:
    return AttemptRecord(name, cat, attempt, attempted, ok, "none" if ok else (failure or "missed"),
                         timings={"capture": 0.01, "planning": 0.2}, sim_time=sim)


def _record(method: str, trial: int, attempts: list[AttemptRecord], objects: list[tuple[str, str]],
            experiment: str = "normal", info: dict | None = None) -> TrialRecord:
    return TrialRecord(experiment, method, 0, trial, trial_seed(0, experiment, trial),
                       [{"name": n, "category": c} for n, c in objects], attempts,
                       info=info or {})


def test_attempt_record_checks_consistency() -> None:
    with pytest.raises(InvalidInputError, match="success=True"):
        AttemptRecord("a", "toy", 1, True, True, "missed")
    with pytest.raises(InvalidInputError, match="unknown failure"):
        AttemptRecord("a", "toy", 1, True, False, "bad-code")
    with pytest.raises(InvalidInputError, match="attempt must be"):
        AttemptRecord("a", "toy", 0, True, True, "none")
    assert AttemptRecord("a", "toy", 3, True, True, "none").attempt == 3  # fragments: 3rd try
    assert failure_group("slipped") == "physics"
    assert failure_group("not_detected") == "segmentation"


def test_store_roundtrip_resume_and_torn_line(tmp_path: Path) -> None:
    path = tmp_path / "r.jsonl"
    store = ResultsStore(path)
    r0 = _record("ours", 0, [_attempt("a", "toy", True)], [("a", "toy")])
    r1 = _record("ours", 1, [_attempt("b", "food", False, failure="slipped")], [("b", "food")])
    store.add(r0)
    store.add(r1)
    with path.open("a") as f:
        f.write('{"experiment": "normal", "meth')  # a crash mid-line
    again = ResultsStore(path)
    assert len(again) == 2 and again.skipped_lines == [3]
    assert again.get(r1.key).attempts[0].failure == "slipped"
    assert again.get(r0.key).to_dict() == r0.to_dict()
    assert again.missing([r0.key, ("normal", "ours", 0, 2)]) == [("normal", "ours", 0, 2)]
    with pytest.raises(InvalidInputError, match="no trial"):
        again.get(("x", "y", 0, 0))


def test_seeds_depend_on_experiment_and_trial_only() -> None:
    assert trial_seed(3, "normal", 5) == trial_seed(3, "normal", 5)
    seeds = {trial_seed(3, "normal", t) for t in range(50)}
    assert len(seeds) == 50
    assert trial_seed(3, "normal", 5) != trial_seed(4, "normal", 5)
    assert trial_seed(3, "normal", 5) != trial_seed(3, "demos", 5)
    assert trial_seed(3, "normal", 5, "noise") != trial_seed(3, "normal", 5)


def test_metrics_attempt_and_object_centric() -> None:
    # Scene 0: a picked first time; b missed then picked; c never detected.
    r0 = _record("ours", 0, [
        _attempt("a", "toy", True),
        _attempt("b", "food", False, failure="missed"),
        _attempt("c", "toy", False, failure="not_detected", attempted=False),
        _attempt("b", "food", True, attempt=2),
    ], [("a", "toy"), ("b", "food"), ("c", "toy")])
    # Scene 1: d slips twice.
    r1 = _record("ours", 1, [_attempt("d", "food", False, failure="slipped"),
                             _attempt("d", "food", False, attempt=2, failure="slipped")],
                 [("d", "food")])
    s = summarize([r0, r1])["ours"]
    assert (s.attempt[OVERALL].hits, s.attempt[OVERALL].total) == (2, 5)
    assert (s.object[OVERALL].hits, s.object[OVERALL].total) == (2, 4)
    assert s.attempt["toy"].rate == 1.0 and s.attempt["food"].rate == 0.25
    assert s.object["toy"].rate == 0.5 and s.object["food"].rate == 0.5
    assert s.failure_groups == {"grasp_pose": 1, "segmentation": 1, "physics": 2}
    assert dominant_failure(s) == "physics"
    t = timing_summary([r0, r1])
    assert t.attempts == 5 and t.successes == 2
    assert t.sim_time_per_attempt == pytest.approx(10.0)
    assert t.picks_per_hour_sim == pytest.approx(2 / (50.0 / 3600.0))
    assert t.stage_mean["planning"] == pytest.approx(0.2)


def test_tables_and_plots(tmp_path: Path) -> None:
    recs = [_record(m, 0, [_attempt("a", "toy", ok)], [("a", "toy")])
            for m, ok in (("ours", True), ("centroid", False))]
    sums = summarize(recs)
    t1 = table_normal(sums, ["toy", "food"], ["ours", "centroid"])
    lines = t1.splitlines()
    assert len(lines) == 2 + 4 + 2  # and the paper's two rows for ours
    assert lines[0].count("|") == 6  # method, metric, toy, food, overall
    assert "100.0% (1/1, 20.7–100.0)" in lines[2] and "0.0% (0/1, 0.0–79.3)" in lines[4]
    assert "n/a" in lines[2] and lines[6].startswith("| paper (real arm): ours |")
    demo_recs = [_record(f"demos-{k}", k, [_attempt("p", "household", k > 0)], [("p", "household")],
                         experiment="demos", info={"kind": "plate"}) for k in (0, 3)]
    dsum = summarize(demo_recs, key="kind")
    t2 = table_demos(dsum, ["plate"], [0, 3])
    assert "| plates | 0.0% (0/1, 0.0–79.3) | 100.0% (1/1, 20.7–100.0) |" in t2
    assert "missed: 1" in table_failures(sums)
    assert "picks / h" in table_timing({"ours": timing_summary(recs)})
    p1 = plot_categories(sums, ["toy"], ["ours", "centroid"], tmp_path / "a.png", "t")
    p2 = plot_demos(dsum, ["plate"], [0, 3], tmp_path / "b.png")
    for p in (p1, p2):
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_config_rejects_bad_values(tmp_path: Path) -> None:
    with pytest.raises(InvalidInputError, match="--workers"):
        BenchConfig(workers=0)
    with pytest.raises(InvalidInputError, match="unknown methods"):
        BenchConfig(methods=("ours", "magic"))
    with pytest.raises(InvalidInputError, match="not a folder"):
        BenchConfig(objects=tmp_path / "nope")
    assert BenchConfig(size="full").normal_scenes == 20
    assert BenchConfig(size="full", trials=3).demo_trials == 3


def square_runner(task: TrialTask) -> TrialRecord:
    """A trivial picklable runner: success iff the trial's seed is even (deterministic)."""
    s = trial_seed(task.seed, task.experiment, task.trial)
    ok = bool(np.random.default_rng(s).integers(2))
    return _record(task.method, task.trial, [_attempt("o", "toy", ok)], [("o", "toy")])


def test_pool_results_do_not_depend_on_workers(tmp_path: Path) -> None:
    tasks = [TrialTask("normal", "ours", 0, t) for t in range(6)]
    s1 = ResultsStore(tmp_path / "one.jsonl")
    run_tasks(tasks, square_runner, s1, workers=1, quiet=True)
    s2 = ResultsStore(tmp_path / "two.jsonl")
    run_tasks(tasks[:2], square_runner, s2, workers=1, quiet=True)
    new = run_tasks(tasks, square_runner, s2, workers=2, quiet=True)  # resumes: 4 left
    assert len(new) == 4
    a = [json.dumps(r.to_dict(), sort_keys=True) for r in s1]
    b = [json.dumps(r.to_dict(), sort_keys=True) for r in s2]
    assert a == b


def test_cli_refuses_demos_without_hard_objects(tmp_path: Path, capsys) -> None:
    import trimesh

    from teleograsp.bench.cli import main

    (tmp_path / "objs" / "toy").mkdir(parents=True)
    trimesh.creation.box((0.03, 0.05, 0.04)).export(tmp_path / "objs" / "toy" / "block.obj")
    rc = main(["demos", "--objects", str(tmp_path / "objs"), "--out", str(tmp_path / "o"),
               "--quiet"])
    assert rc == 2
    assert "none of the hard kinds" in capsys.readouterr().err


def test_table_iii_rows_differ_only_in_the_encoder(monkeypatch) -> None:
    """The point-cloud, RGB and RGB-D rows run the same engine settings through the same
    method (second looks included); only the encoder the engine is given changes."""
    import grasping.demos.engine as engine_mod
    from grasping.demos.engine import EngineConfig
    from teleograsp.bench import ablation
    from teleograsp.bench.methods import SearchMethod
    from teleograsp.bench.runners import _engine_method

    made: list[tuple[object, EngineConfig]] = []

    class Recorder:
        def __init__(self, library, encoder=None, config=None, **kw) -> None:
            made.append((encoder, config))

    monkeypatch.setattr(engine_mod, "GraspEngine", Recorder)
    monkeypatch.setattr(ablation, "load_image_encoder", lambda path: f"image:{path.name}")
    cfg = EngineConfig(ik_max_iters=17)
    methods = [_engine_method.__wrapped__((), sim, None, cfg)
               for sim in ("pointcloud", "rgb", "rgbd")]
    assert all(type(m) is SearchMethod and m.engine for m in methods)
    assert len({m.second_looks for m in methods}) == 1
    assert [c for _, c in made] == [cfg, cfg, cfg]
    assert made[0][0] is None and str(made[1][0]).endswith("rgb.pt")
    assert str(made[2][0]).endswith("rgbd.pt")


def test_kinds_run_some_hard_kinds_on_the_full_runs_scenes(tmp_path: Path) -> None:
    from teleograsp.bench.experiments import demonstration_tasks, demos_tasks

    with pytest.raises(InvalidInputError, match="--kinds"):
        BenchConfig(kinds=("screws",))
    full = BenchConfig(size="full", out=tmp_path)
    only = full.with_(kinds=("screw",))
    store = ResultsStore(tmp_path / "results.jsonl")
    every = [(t.method, t.trial) for t in demos_tasks(full, store) if t.params.kind == "screw"]
    some = demos_tasks(only, store)
    assert {t.params.kind for t in some} == {"screw"}
    assert [(t.method, t.trial) for t in some] == every  # same trials, same scenes
    assert len(demonstration_tasks(only)) == len(demonstration_tasks(full))

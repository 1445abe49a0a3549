"""``grasping bench all --size smoke``: the whole benchmark at its smallest, end to end on the
MuJoCo twin (real contact physics), checked for shape and sanity."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from teleograsp.bench.cli import main
from teleograsp.bench.config import BenchConfig
from teleograsp.bench.experiments import (
    ablation_tasks,
    demonstration_tasks,
    demos_tasks,
    normal_tasks,
)
from teleograsp.bench.store import ResultsStore

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def smoke(tmp_path_factory: pytest.TempPathFactory) -> Path:
    os.environ.setdefault("MUJOCO_GL", "egl")
    out = tmp_path_factory.mktemp("bench")
    assert main(["all", "--size", "smoke", "--seed", "0", "--out", str(out), "--quiet"]) == 0
    return out


def test_every_trial_is_recorded(smoke: Path) -> None:
    cfg = BenchConfig(experiment="all", size="smoke", out=smoke)
    store = ResultsStore(smoke / "results.jsonl")
    expected = [t.key for t in demonstration_tasks(cfg) + normal_tasks(cfg, store)
                + demos_tasks(cfg, store) + ablation_tasks(cfg, store)]
    assert store.missing(expected) == []
    assert store.skipped_lines == []
    for rec in store.select("normal"):
        names = {o["name"] for o in rec.objects}
        assert len(names) == cfg.scene_objects
        # every object is accounted for: attempted, or a recorded reason why not
        assert names <= {a.object_name for a in rec.attempts} | {""}
        for a in rec.attempts:
            if a.attempted:
                assert a.grasp is not None and a.sim_time > 0
                assert {"planning", "execution"} <= set(a.timings)


def test_results_json_is_sane(smoke: Path) -> None:
    res = json.loads((smoke / "results.json").read_text())
    normal = res["normal"]
    assert set(normal) == {"ours", "ours+demos", "centroid", "oracle-topdown"}
    for m, s in normal.items():
        for rates in (s["attempt"], s["object"]):
            for r in rates.values():
                assert 0 <= r["hits"] <= r["total"]
                assert r["rate"] is None or 0.0 <= r["rate"] <= 1.0, m
        if s["attempt"].get("overall", {}).get("total"):
            assert s["timing"]["sim_time_per_attempt"] > 0
    oracle = normal["oracle-topdown"]["attempt"]["overall"]["rate"]
    centroid = normal["centroid"]["attempt"]["overall"]["rate"]
    # The upper reference beats the naive baseline (up to one attempt's worth of physics
    # noise in a scene this small) and does pick things up, by contact physics.
    n = normal["centroid"]["attempt"]["overall"]["total"]
    assert oracle >= centroid - 1.0 / max(n, 1)
    assert oracle >= 0.5
    assert set(res["demos"]) == {"demos-0", "demos-3", "demos-3-seen"}
    # The method works: on this fixed seed ``ours`` picks about as many objects as the naive
    # centroid baseline (within 2 of the 6 objects: the smoke size's noise) and most of them.
    ours = normal["ours"]["object"]["overall"]
    cen = normal["centroid"]["object"]["overall"]
    assert ours["total"] == cen["total"] == 6
    assert ours["hits"] >= cen["hits"] - 2 and ours["hits"] >= 3, (ours, cen)
    assert set(res["ablation"]) == {"ablation-pointcloud", "ablation-rgb", "ablation-rgbd"}
    assert len(res["demonstrations"]) == 6
    assert any("demo_id" in d for d in res["demonstrations"])


def test_no_trial_crashed_when_the_encoder_is_shipped(smoke: Path) -> None:
    from grasping.encoder.api import DEFAULT_WEIGHTS

    store = ResultsStore(smoke / "results.jsonl")
    crashed = [r.key for r in store if "error" in r.info]
    if not DEFAULT_WEIGHTS.is_file():  # the point-cloud encoder is not trained yet
        assert all(r.method in ("ours+demos", "demos-3", "ablation-pointcloud") for r in
                   (store.get(k) for k in crashed))
        pytest.skip("point-cloud encoder weights not shipped: ours+demos trials record a crash")
    assert crashed == []


def test_tables_and_plots_written(smoke: Path) -> None:
    t1 = (smoke / "normal.md").read_text()
    assert "| method | metric |" in t1 and "oracle-topdown" in t1 and "picks / h" in t1
    assert "| object | 0 demos | 3 demos |" in (smoke / "demos.md").read_text()
    assert "| input |" in (smoke / "ablation.md").read_text()
    for png in ("normal_categories.png", "demos_vs_count.png", "ablation.png"):
        assert (smoke / png).read_bytes()[:4] == b"\x89PNG"


def test_rerun_resumes_without_new_trials(smoke: Path) -> None:
    def done() -> dict:
        return {r.key: r.to_dict() for r in ResultsStore(smoke / "results.jsonl")
                if "error" not in r.info}

    before = done()
    assert main(["all", "--size", "smoke", "--seed", "0", "--out", str(smoke), "--quiet"]) == 0
    assert done() == before  # finished trials are kept; only crashed ones are re-run

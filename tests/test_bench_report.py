"""Benchmark statistics and reports without physics: Wilson intervals, the paper's metric
definitions on the record format of the honest pick loop, the Table II layout (transfer,
demonstrated instance, paper rules), report generation from a store, ``grasping bench report``
and the README updater."""

from __future__ import annotations

import importlib.util
import json
import math
import shutil
import sys
from pathlib import Path
from types import ModuleType

import pytest

from teleograsp.bench.cli import main as bench_main
from teleograsp.bench.metrics import (
    NO_OBJECT,
    OVERALL,
    DemosMethod,
    Rate,
    demos_method,
    parse_demos_method,
    summarize,
    wilson_interval,
)
from teleograsp.bench.plots import plot_categories, plot_demos
from teleograsp.bench.records import AttemptRecord, TrialRecord
from teleograsp.bench.report import (
    TUNING_SEEDS,
    headline_tables,
    readme_block,
    seed_sentence,
    write_reports_from,
)
from teleograsp.bench.seeding import trial_seed
from teleograsp.bench.store import ResultsStore
from teleograsp.bench.tables import (
    PAPER_RULES_HEADING,
    PAPER_TABLE1,
    PAPER_TABLE2,
    table_demos,
    table_failure_codes,
    table_normal,
)
from teleograsp.core.errors import InvalidInputError

REPO = Path(__file__).resolve().parent.parent


def _att(name: str, cat: str, ok: bool, attempt: int = 1, failure: str = "missed",
         attempted: bool = True) -> AttemptRecord:
    return AttemptRecord(name, cat, attempt, attempted, ok, "none" if ok else failure,
                         grasp={"score": 0.5} if attempted else None,
                         timings={"planning": 0.002, "execution": 0.5} if attempted else {},
                         sim_time=8.0 if attempted else 0.0)


def _trial(experiment: str, method: str, trial: int, attempts: list[AttemptRecord],
           objects: list[tuple[str, str, str]], seed: int = 11,
           info: dict | None = None) -> TrialRecord:
    return TrialRecord(experiment, method, seed, trial, trial_seed(seed, experiment, trial),
                       [{"name": n, "type": t, "category": c} for n, t, c in objects], attempts,
                       sim_time=8.0 * sum(a.attempted for a in attempts), wall_time=2.0,
                       info={"captures": [{"capture": 0.1, "segmentation": 0.01,
                                           "grasp": 0.005}], **(info or {})})


def _synthetic_store(path: Path, seed: int = 11) -> ResultsStore:
    """Every experiment in the record format of the honest loop, ``/paper`` and ``-seen``
    methods included; outcomes vary by method so the tables differ."""
    store = ResultsStore(path)
    objs = [("obj0_mug", "mug", "household"), ("obj1_duck", "duck", "toy"),
            ("obj2_screw_small", "screw_small", "hardware")]
    methods = ("ours", "ours+demos", "ours+demos/paper", "centroid", "oracle-topdown")
    for mi, m in enumerate(methods):
        for t in range(2):
            atts = [_att("obj0_mug", "household", mi % 2 == 0),
                    _att("", "", False, failure="missed"),  # a false detection
                    _att("obj1_duck", "toy", False, failure="blocked"),
                    _att("obj1_duck", "toy", False, attempt=2, failure="not_lifted"),
                    _att("obj1_duck", "toy", True, attempt=3),  # third try: not object-centric
                    _att("obj2_screw_small", "hardware", False, failure="no_grasp",
                         attempted=False)]
            info = {"placed": 3, "requested": 5} if t == 1 else {}
            store.add(_trial("normal", m, t, atts, objs, seed, info))
    kinds = {"plate": ("plate_large", "household"), "screw": ("screw_small", "hardware")}
    for k in (0, 1, 3):
        for seen in (False, True):
            for paper in (False, True):
                if seen and k != 3:
                    continue
                m = demos_method(k, seen, paper)
                for ki, (kind, (typ, cat)) in enumerate(kinds.items()):
                    for t in range(2):
                        ok = k > 0 and (t == 0 or not paper)
                        name = f"obj0_{typ}"
                        a = (_att(name, cat, ok, failure="not_lifted") if k else
                             _att(name, cat, False, failure="no_grasp", attempted=False))
                        store.add(_trial("demos", m, ki * 1000 + t, [a], [(name, typ, cat)],
                                         seed, {"kind": kind, "instance": typ, "num_demos": k,
                                                "test_set": "seen" if seen else "transfer",
                                                "rules": "paper" if paper else "default"}))
    for inp in ("pointcloud", "rgb"):
        for t in range(2):
            a = _att("obj0_plate_large", "household", inp == "pointcloud" or t == 0)
            store.add(_trial("ablation", f"ablation-{inp}", t, [a],
                             [("obj0_plate_large", "plate_large", "household")], seed,
                             {"kind": "plate", "instance": "plate_large", "num_demos": 3}))
    store.add(TrialRecord("demonstrations", "operator", seed, 0, 1,
                          [{"name": "obj0_plate_large", "type": "plate_large",
                            "category": "household"}], [], wall_time=3.0,
                          info={"kind": "plate", "instance": "plate_large", "index": 0,
                                "waypoints": 5, "grasp_kind": "rim",
                                "placement_error_mm": [1.0, -2.0, 0.5]}))
    return store


# --- statistics --------------------------------------------------------------------------

@pytest.mark.parametrize(("hits", "total", "lo", "hi"), [
    (0, 10, 0.0, 0.2775), (10, 10, 0.7225, 1.0), (74, 100, 0.6463, 0.8160),
    (5, 10, 0.2366, 0.7634), (1, 1, 0.2065, 1.0)])
def test_wilson_interval_known_values(hits: int, total: int, lo: float, hi: float) -> None:
    got = wilson_interval(hits, total)
    assert got == pytest.approx((lo, hi), abs=1e-4)
    assert got[0] <= hits / total <= got[1]


def test_wilson_interval_always_holds_the_rate() -> None:
    # Exactly, also at 0 and 1 (rounding once put 0 a hair below lo: negative error bars).
    for n in range(1, 120):
        for h in range(n + 1):
            lo, hi = wilson_interval(h, n)
            assert 0.0 <= lo <= h / n <= hi <= 1.0, (h, n)
    assert wilson_interval(0, 7)[0] == 0.0 and wilson_interval(7, 7)[1] == 1.0


def test_wilson_interval_empty_and_rate_format() -> None:
    assert all(math.isnan(x) for x in wilson_interval(0, 0))
    assert Rate().fmt() == "n/a" and Rate().to_dict()["lo"] is None
    r = Rate(74, 100)
    assert r.fmt() == "74.0% (74/100, 64.6–81.6)"
    d = r.to_dict()
    assert (d["hits"], d["total"]) == (74, 100)
    assert d["lo"] == pytest.approx(0.6463, abs=1e-4) and d["hi"] == pytest.approx(0.8160, 1e-3)
    # The interval narrows as the count grows (same rate).
    assert Rate(740, 1000).interval()[1] - Rate(740, 1000).interval()[0] < 0.1 < (
        r.interval()[1] - r.interval()[0])


def test_attempt_numbers_above_two_are_valid_and_bad_ones_named() -> None:
    assert AttemptRecord("a", "toy", 5, True, True, "none").attempt == 5
    for bad in (0, -1, True, 1.5):
        with pytest.raises(InvalidInputError, match="attempt must be an integer >= 1"):
            AttemptRecord("a", "toy", bad, True, True, "none")  # type: ignore[arg-type]


def test_object_centric_counts_only_the_first_two_attempts() -> None:
    objs = [("a", "a_t", "toy"), ("b", "b_t", "food"), ("c", "c_t", "toy")]
    rec = _trial("normal", "ours", 0, [
        _att("a", "toy", False), _att("a", "toy", False, attempt=2),
        _att("a", "toy", True, attempt=3),  # a: picked only at the third attempt
        _att("b", "food", False), _att("b", "food", True, attempt=2),  # b: second attempt
        _att("c", "toy", False, failure="not_detected", attempted=False)], objs)
    s = summarize([rec])["ours"]
    assert (s.object[OVERALL].hits, s.object[OVERALL].total) == (1, 3)
    assert (s.object["toy"].hits, s.object["toy"].total) == (0, 2)
    assert (s.object["food"].hits, s.object["food"].total) == (1, 1)
    assert (s.attempt[OVERALL].hits, s.attempt[OVERALL].total) == (2, 5)
    assert s.failures["not_detected"] == 1


def test_attempts_on_no_object_count_against_attempt_centric() -> None:
    rec = _trial("normal", "ours", 0, [
        _att("a", "toy", True), _att("", "", False, failure="missed"),
        _att("", "", False, failure="missed")], [("a", "a_t", "toy")])
    s = summarize([rec])["ours"]
    assert (s.attempt[OVERALL].hits, s.attempt[OVERALL].total) == (1, 3)
    assert (s.attempt["toy"].hits, s.attempt["toy"].total) == (1, 1)
    assert "" not in s.attempt  # no "no object" column in Table I
    assert s.object[OVERALL].rate == 1.0
    assert s.failure_categories["missed"] == {NO_OBJECT: 2}
    assert s.failure_types["missed"] == {NO_OBJECT: 2}
    assert "no object 2" in table_failure_codes({"ours": s})
    t1 = table_normal({"ours": s}, ["toy"], ["ours"])
    assert "no object" not in t1 and "33.3% (1/3, " in t1


def test_per_trial_scores_the_top_ranked_attempt() -> None:
    info = {"kind": "plate"}
    objs = [("p", "plate_large", "household")]
    recs = [
        # the top-ranked grasp is on a fragment / false detection and fails: a failure
        _trial("demos", "demos-3", 0, [_att("", "", False), _att("p", "household", True)],
               objs, info=info),
        _trial("demos", "demos-3", 1, [_att("p", "household", True)], objs, info=info),
        _trial("demos", "demos-3", 2, [_att("p", "household", False, failure="no_grasp",
                                            attempted=False)], objs, info=info),
        _trial("demos", "demos-3", 3, [_att("p", "household", False, failure="crashed",
                                            attempted=False)], objs, info=info)]
    s = summarize(recs, key="kind", per_trial=True)["demos-3"]
    assert (s.attempt["plate"].hits, s.attempt["plate"].total) == (1, 3)
    assert s.failures == {"missed": 1, "no_grasp": 1, "crashed": 1}
    assert s.failure_categories["missed"] == {NO_OBJECT: 1}


def test_demos_method_names_round_trip() -> None:
    assert parse_demos_method("demos-3-seen/paper") == DemosMethod(3, True, True)
    assert parse_demos_method("demos-5") == DemosMethod(5, False, False)
    assert parse_demos_method("ablation-rgb") is None and parse_demos_method("demos-x") is None
    for k in (0, 1, 2, 3, 5):
        for seen in (False, True):
            for paper in (False, True):
                p = parse_demos_method(demos_method(k, seen, paper))
                assert p == DemosMethod(k, seen, paper)


# --- tables ------------------------------------------------------------------------------

def test_table_demos_has_transfer_then_seen_columns_and_a_paper_table(tmp_path: Path) -> None:
    store = _synthetic_store(tmp_path / "r.jsonl")
    sums = summarize(store.select("demos"), key="kind", per_trial=True)
    t2 = table_demos(sums, ["plate", "screw"])
    head = t2.splitlines()[0]
    assert head == ("| object | 0 demos | 1 demo | 3 demos | 3 demos, demonstrated instance |")
    rows = {line.split(" | ")[0].lstrip("| "): line for line in t2.splitlines()[2:]}
    assert set(rows) == {"plates", "small screws", OVERALL}
    assert rows["plates"].count("100.0% (2/2, 34.2–100.0)") == 3
    assert "0.0% (0/2, 0.0–65.8)" in rows["plates"]
    assert "100.0% (4/4, " in rows[OVERALL]
    paper = table_demos(sums, ["plate", "screw"], paper=True)
    assert "50.0% (1/2, 9.5–90.5)" in paper.splitlines()[2]  # paper rules: one of two
    assert "demonstrated instance" in paper.splitlines()[0]
    assert table_demos(sums, ["plate"], counts=[0]).splitlines()[0] == "| object | 0 demos |"


def test_table_normal_shows_paper_rules_row_and_the_papers_figures(tmp_path: Path) -> None:
    store = _synthetic_store(tmp_path / "r.jsonl")
    sums = summarize(store.select("normal"))
    methods = ["ours", "ours+demos", "ours+demos/paper", "centroid"]
    t1 = table_normal(sums, ["hardware", "toy", "household"], methods)
    labels = [line.split(" | ")[0].lstrip("| ") for line in t1.splitlines()[2:]]
    assert labels.count("ours+demos/paper") == 2
    assert labels.count("paper (real arm): ours") == 2
    assert labels.count("paper (real arm): ours+demos") == 2
    assert f"{PAPER_TABLE1['ours'][OVERALL][0]:.1f}%" in t1 and "98.7%" in t1
    assert "paper (real arm): centroid" not in t1  # the paper has no such row


# --- reports -----------------------------------------------------------------------------

def test_reports_from_a_store_end_to_end(tmp_path: Path) -> None:
    out = tmp_path / "bench"
    store = _synthetic_store(out / "results.jsonl")
    (out / "commands.jsonl").write_text(json.dumps(
        {"command": "grasping bench all --size full --seed 11", "seed": 11, "wall_s": 600.0,
         "cpus": 2}) + "\n")
    files = write_reports_from(store, out, 11)
    assert all(Path(p).resolve().is_relative_to(tmp_path.resolve()) for p in files.values())
    assert {"readme", "json", "normal_md", "demos_md", "ablation_md", "normal_png",
            "demos_png", "ablation_png"} <= set(files)
    for key in ("normal_png", "demos_png", "ablation_png"):
        assert files[key].read_bytes()[:4] == b"\x89PNG"
    readme = files["readme"].read_text()
    assert "grasping bench all --size full --seed 11" in readme and "10.0 min wall" in readme
    assert seed_sentence(11) in readme and "seeds 0, 1, 2, 3, 4, 5 and 7" in readme
    assert "| ours+demos/paper | attempt-centric |" in readme
    assert "3 demos, demonstrated instance" in readme and PAPER_RULES_HEADING in readme
    assert "## Failure analysis" in readme and "no object" in readme
    assert "dominant group **" in readme and "picks / h (sim)" in readme
    assert "1 scene(s) could place fewer objects than asked (trial 1: 3/5)" in readme
    assert "up to 3 attempts on one object" in readme
    assert "## Demonstrations" in readme and "| plate | 0 | plate_large | 5 | rim |" in readme
    res = json.loads(files["json"].read_text())
    assert res["seed"] == 11 and res["tuning_seeds"] == list(TUNING_SEEDS)
    overall = res["normal"]["ours"]["attempt"][OVERALL]
    assert (overall["hits"], overall["total"]) == (4, 10)
    assert overall["lo"] == pytest.approx(wilson_interval(4, 10)[0])
    assert res["normal"]["ours"]["object"][OVERALL]["hits"] == 2  # the duck's 3rd try not
    assert set(res["demos"]) >= {"demos-3-seen", "demos-3/paper", "demos-0"}
    assert len(res["trials"]) == len(store)
    with pytest.raises(InvalidInputError, match="no trial of seed 5"):
        write_reports_from(store, out, 5)


def test_tuning_seed_is_flagged() -> None:
    assert "not held out" in seed_sentence(TUNING_SEEDS[0])
    assert "not held out" not in seed_sentence(123)


def test_bench_report_regenerates_without_running_trials(tmp_path: Path,
                                                         capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "bench"
    _synthetic_store(out / "results.jsonl")
    assert bench_main(["report", "--out", str(out), "--quiet"]) == 0
    first = {p.name: p.read_bytes() for p in out.iterdir() if p.suffix in (".md", ".json")}
    assert {"README.md", "results.json", "normal.md", "demos.md", "ablation.md"} <= set(first)
    (out / "README.md").write_text("stale")
    assert bench_main(["report", "--out", str(out), "--seed", "11", "--quiet"]) == 0
    assert (out / "README.md").read_bytes() == first["README.md"]
    assert ResultsStore(out / "results.jsonl").missing([("normal", "ours", 11, 0)]) == []
    # errors name what was wrong, no traceback
    assert bench_main(["report", "--out", str(tmp_path / "nope"), "--quiet"]) == 2
    assert "neither" in capsys.readouterr().err
    store = ResultsStore(out / "results.jsonl")
    store.add(_trial("normal", "ours", 0, [_att("a", "toy", True)], [("a", "a_t", "toy")],
                     seed=12))
    (out / "commands.jsonl").unlink(missing_ok=True)
    assert bench_main(["report", "--out", str(out), "--quiet"]) == 2
    assert "holds seeds [11, 12]; pass --seed" in capsys.readouterr().err
    assert bench_main(["report", "--out", str(out), "--seed", "3", "--quiet"]) == 2
    assert "no trial of seed 3" in capsys.readouterr().err


def test_bench_report_from_a_shipped_results_json(tmp_path: Path) -> None:
    # docs/bench ships results.json (every trial) but not results.jsonl: report from it.
    out = tmp_path / "run"
    _synthetic_store(out / "results.jsonl")
    (out / "commands.jsonl").write_text(json.dumps(
        {"command": "grasping bench all --seed 11", "seed": 11, "wall_s": 60.0}) + "\n")
    assert bench_main(["report", "--out", str(out), "--quiet"]) == 0
    shipped = tmp_path / "shipped"
    shipped.mkdir()
    shutil.copy(out / "results.json", shipped / "results.json")
    assert bench_main(["report", "--out", str(shipped), "--quiet"]) == 0
    a = (out / "README.md").read_text().replace(str(out), "OUT")
    b = (shipped / "README.md").read_text().replace(str(shipped), "OUT")
    assert a == b and "grasping bench all --seed 11" in b
    ja, jb = (json.loads((d / "results.json").read_text()) for d in (out, shipped))
    assert ja == jb
    (shipped / "results.json").write_text("{}")
    assert bench_main(["report", "--out", str(shipped), "--quiet"]) == 2


def test_plots_draw_intervals(tmp_path: Path) -> None:
    store = _synthetic_store(tmp_path / "r.jsonl")
    sums = summarize(store.select("normal"))
    p1 = plot_categories(sums, ["toy"], ["ours", "centroid"], tmp_path / "a.png", "t")
    dsum = summarize(store.select("demos"), key="kind", per_trial=True)
    p2 = plot_demos(dsum, ["plate", "screw"], None, tmp_path / "b.png")
    p3 = plot_demos(dsum, ["plate"], [0, 3], tmp_path / "c.png")
    for p in (p1, p2, p3):
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


# --- README updater ----------------------------------------------------------------------

def _updater() -> ModuleType:
    spec = importlib.util.spec_from_file_location("update_readme_bench",
                                                  REPO / "scripts" / "update_readme_bench.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # dataclasses look their module up while the class is made
    spec.loader.exec_module(mod)
    return mod


def test_readme_updater_rewrites_only_the_marked_block(tmp_path: Path) -> None:
    out = tmp_path / "docs" / "bench"
    store = _synthetic_store(out / "results.jsonl")
    results = write_reports_from(store, out, 11, "grasping bench all --seed 11")["json"]
    readme = tmp_path / "README.md"
    shutil.copy(REPO / "README.md", readme)
    before = readme.read_text()
    mod = _updater()
    assert mod.main(mod.Config(results=results, readme=readme)) == 0
    after = readme.read_text()
    head, tail = before.split(mod.BEGIN)[0], before.split(mod.END)[1]
    assert after.startswith(head + mod.BEGIN) and after.endswith(mod.END + tail)
    block = after.split(mod.BEGIN)[1].split(mod.END)[0]
    assert "`MUJOCO_GL=egl grasping bench all --seed 11` (seed 11," in block
    assert "[docs/bench/README.md](docs/bench/README.md)" in block
    assert "| Table I, normal grasping (2 scenes × 3 objects) |" in block
    assert "40.0% (4/10, 16.8–68.7)" in block  # ours, attempt-centric, with its interval
    assert "78.2% / 98.2%" in block and "81.9% / 98.7%" in block
    assert "3 demos, demonstrated instance" in block and PAPER_RULES_HEADING in block
    p = PAPER_TABLE2["plate"]
    assert f"{p[0]:.0f} → {p[3]:.0f}%" in block
    assert headline_tables(store.select(seed=11)) in block
    assert mod.main(mod.Config(results=results, readme=readme)) == 0
    assert readme.read_text() == after  # idempotent
    assert readme_block(json.loads(results.read_text())) in after
    broken = tmp_path / "broken.md"
    broken.write_text("no markers here\n")
    assert mod.main(mod.Config(results=results, readme=broken)) == 2
    assert broken.read_text() == "no markers here\n"
    assert mod.main(mod.Config(results=tmp_path / "missing.json", readme=readme)) == 2
    (tmp_path / "bad.json").write_text(json.dumps({"trials": []}))
    assert mod.main(mod.Config(results=tmp_path / "bad.json", readme=readme)) == 2


def test_repository_readme_has_one_bench_block() -> None:
    text = (REPO / "README.md").read_text()
    mod = _updater()
    assert text.count(mod.BEGIN) == 1 and text.count(mod.END) == 1
    assert text.index(mod.BEGIN) < text.index(mod.END)

"""The ``grasping`` command is tyro subcommands all the way down (``grasping bench normal``),
and every documented command line parses to the config it parsed to before the subcommands:
the benchmark's experiment word was a positional value of ``BenchConfig``, the other stages
were parsed by their own module's ``tyro.cli``."""

from __future__ import annotations

from pathlib import Path

import pytest
import tyro

from grasping.demos.cli import Config as DemosConfig
from grasping.encoder.evaluate import EvalArgs
from grasping.encoder.shapeset import BuildArgs
from grasping.encoder.train import TrainConfig
from grasping.perception.cli import DetectArgs
from teleograsp.bench import cli as bench_cli
from teleograsp.bench.cli import ReportConfig
from teleograsp.bench.config import BenchConfig
from teleograsp.cli import grasping


def _bench_lines(objects: Path) -> list[tuple[list[str], BenchConfig | ReportConfig]]:
    """(the words after ``grasping bench``, what the pre-subcommand parser gave for them)."""
    return [
        (["all", "--size", "full", "--seed", "11", "--rules", "both", "--workers", "2",
          "--out", "/work/runs/full11b", "--quiet"],
         BenchConfig(experiment="all", size="full", seed=11, rules="both", workers=2,
                     out=Path("/work/runs/full11b"), quiet=True)),
        (["normal", "--size", "smoke"], BenchConfig(experiment="normal", size="smoke")),
        (["demos", "--trials", "5", "--seed", "1", "--objects", str(objects), "--out",
          "/tmp/bench"],
         BenchConfig(experiment="demos", trials=5, seed=1, objects=objects,
                     out=Path("/tmp/bench"))),
        (["ablation", "--trials", "1", "--render-width", "320"],
         BenchConfig(experiment="ablation", trials=1, render_width=320)),
        (["normal", "--methods", "ours", "centroid", "--max-attempts", "1"],
         BenchConfig(experiment="normal", methods=("ours", "centroid"), max_attempts=1)),
        ([], BenchConfig()),  # bare `grasping bench` = all
        (["--rules", "paper"], BenchConfig(experiment="all", rules="paper")),
        (["--size", "smoke", "--seed", "11", "--out", "/tmp/x", "--quiet"],
         BenchConfig(size="smoke", seed=11, out=Path("/tmp/x"), quiet=True)),
        (["report", "--out", "docs/bench"], ReportConfig(out=Path("docs/bench"))),
        (["report", "--out", "DIR", "--seed", "11", "--quiet"],
         ReportConfig(out=Path("DIR"), seed=11, quiet=True)),
    ]


def test_documented_bench_lines_parse_to_the_same_config(tmp_path: Path) -> None:
    for words, expected in _bench_lines(tmp_path):
        assert bench_cli.parse(words) == expected, words  # python -m teleograsp.bench.cli
        assert grasping.parse(["bench", *words]) == bench_cli.Bench(expected), words


# (subcommand, the words after it, the stage's own config class)
STAGE_LINES: list[tuple[str, list[str], type]] = [
    ("detect", ["--frame", "capture.npz"], DetectArgs),
    ("detect", ["--frame", "rgb.png", "--depth", "depth.png", "--camera", "camera.json",
                "--overlay", "out.png"], DetectArgs),
    ("detect", ["--scene-seed", "3", "--num-objects", "6"], DetectArgs),
    ("detect", ["--synthetic-seed", "3", "--num-objects", "6", "--no-noise"], DetectArgs),
    ("build-shapes", [], BuildArgs),
    ("build-shapes", ["--size", "smoke", "--out", "s.npz", "--rebuild"], BuildArgs),
    ("train-encoder", ["--out-dir", "/tmp/enc", "--max-minutes", "32"], TrainConfig),
    ("train-encoder", ["--resume", "--model.width", "64"], TrainConfig),
    ("eval-encoder", [], EvalArgs),
    ("eval-encoder", ["--fit-calibration", "--fpr-l", "0.003", "--fpr-r", "0.03"], EvalArgs),
    ("demos", ["list", "/tmp/demos"], DemosConfig),
    ("demos", ["remove", "/tmp/demos", "DEMO_ID"], DemosConfig),
    ("demos", ["export", "/tmp/demos", "demos.hdf5"], DemosConfig),
    ("demos", ["export", "/tmp/demos", "out_dir", "--format", "lerobot", "--fps", "10"],
     DemosConfig),
]


@pytest.mark.parametrize(("name", "words", "cls"), STAGE_LINES,
                         ids=[f"{n} {' '.join(w)}" for n, w, _ in STAGE_LINES])
def test_documented_stage_lines_parse_as_their_module_parses_them(
        name: str, words: list[str], cls: type) -> None:
    try:
        own = tyro.cli(cls, args=words)
    except SystemExit:  # a documented line the stage's config does not know: fix the list
        pytest.fail(f"grasping {name} {words}: not a valid line for {cls.__name__}")
    assert grasping.parse([name, *words]) == own


def test_help_at_each_level_names_the_subcommands(capsys: pytest.CaptureFixture[str]) -> None:
    assert grasping.main([]) == 0
    top = capsys.readouterr().out
    for name in grasping.SUBCOMMANDS:
        assert name in top
    with pytest.raises(SystemExit) as e:
        grasping.parse(["bench", "--help"])
    assert e.value.code == 0
    bench = capsys.readouterr().out
    assert "grasping bench" in bench and "(default: all)" in bench
    for word in ("normal", "demos", "ablation", "all", "report"):
        assert word in bench
    with pytest.raises(SystemExit):
        grasping.parse(["bench", "normal", "--help"])
    normal = capsys.readouterr().out
    assert "--size" in normal and "--rules" in normal and "--experiment" not in normal


def test_unknown_subcommand_and_bad_values_are_refused(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as e:
        grasping.parse(["bench", "tables"])
    assert e.value.code == 2
    # a value the config refuses is a message naming the option, not a traceback
    with pytest.raises(SystemExit) as e:
        grasping.main(["bench", "normal", "--workers", "0"])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert "--workers must be >= 1, got 0" in err and "dummy" not in err

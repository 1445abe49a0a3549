"""``grasping bench``: the simulated benchmark (the paper's Tables I, II, III on the twin).

A tyro subcommand per experiment (``normal``, ``demos``, ``ablation``, ``all``; a bare
``grasping bench [OPTIONS]`` is ``all``) and ``report``:

    grasping bench normal --size smoke
    grasping bench all --size full --workers 2 --out docs/bench
    grasping bench demos --trials 5 --seed 1 --objects my_meshes/ --out /tmp/bench
    grasping bench report --out docs/bench      # regenerate every report, run no trial

Re-running the same command resumes: trials already in ``OUT/results.jsonl`` are not re-run.
Each finished run is appended to ``OUT/commands.jsonl`` (command, seed, settings, wall time),
which the reports quote.
"""

from __future__ import annotations

import json
import os
import shlex
import sys
import time
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Annotated, Any, Union

import tyro

from teleograsp.bench.config import BenchConfig

REPORT = "report"


@dataclass(frozen=True)
class ReportConfig:
    """Regenerate every report of a results folder from its ``results.jsonl``, running no trial.

    Attributes:
        out: the results folder of a ``grasping bench`` run.
        seed: the seed to report (default: the only seed in the folder, else the last run's).
        quiet: no printed tables.
    """

    out: Path = Path("bench_results")
    seed: int | None = None
    quiet: bool = False


BenchCommand = Union[
    Annotated[BenchConfig, tyro.conf.subcommand(
        "normal", default=BenchConfig(experiment="normal"),
        description="Table I: random objects on the table, the methods side by side.")],
    Annotated[BenchConfig, tyro.conf.subcommand(
        "demos", default=BenchConfig(experiment="demos"),
        description="Table II: the hard objects after 0, 1, 2, 3 (5) demonstrations.")],
    Annotated[BenchConfig, tyro.conf.subcommand(
        "ablation", default=BenchConfig(experiment="ablation"),
        description="Table III: point cloud vs RGB vs RGB-D as the encoder's input.")],
    Annotated[BenchConfig, tyro.conf.subcommand(
        "all", default=BenchConfig(experiment="all"),
        description="demos, normal and ablation in one run (the default subcommand).")],
    Annotated[ReportConfig, tyro.conf.subcommand(
        REPORT, description="Regenerate every report of --out from its results, "
        "running no trial.")],
]
"""What ``grasping bench`` parses to: one experiment's settings, or a report request."""



@dataclass(frozen=True)
class Bench:
    """The simulated benchmark: an experiment (normal, demos, ablation, all: the default) or
    ``report``.

    Attributes:
        command: the experiment's settings, or the report request.
    """

    command: Annotated[BenchCommand, tyro.conf.arg(name="")] = BenchConfig()


DESCRIPTION = ("The simulated benchmark: the paper's Tables I (normal), II (demos), III "
               "(ablation) on the twin. Re-running a command resumes it.")


def bench_args(args: list[str]) -> list[str]:
    """The arguments tyro parses: a bare ``grasping bench --size smoke`` (options and no
    subcommand, as before the subcommands) means ``grasping bench all --size smoke``."""
    if args and args[0].startswith("-") and args[0] not in ("-h", "--help"):
        return ["all", *args]
    return list(args)


def parse(args: list[str], prog: str = "grasping bench") -> BenchConfig | ReportConfig:
    """Parse ``grasping bench`` arguments (subcommand first) into their config."""
    return tyro.cli(BenchCommand, args=bench_args(args),  # type: ignore[arg-type]
                    default=BenchConfig(), prog=prog, description=DESCRIPTION)


def record_run(out: Path, command: str, cfg: BenchConfig, wall_s: float) -> None:
    """Append one finished run to ``out/commands.jsonl``."""
    from teleograsp.bench.report import RUNS_FILE, config_dict
    from teleograsp.bench.store import _jsonable

    line = {"command": command, "seed": cfg.seed, "experiment": cfg.experiment,
            "size": cfg.size, "wall_s": round(wall_s, 1), "cpus": os.cpu_count(),
            "finished": datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
            "config": config_dict(cfg)}
    with (Path(out) / RUNS_FILE).open("a", encoding="utf-8") as f:
        f.write(json.dumps(line, default=_jsonable) + "\n")


def _previous(out: Path, seed: int) -> tuple[str, dict[str, Any], list[dict[str, Any]]]:
    """The command and settings of the last recorded run of ``seed`` in ``out``, and the runs
    (from ``commands.jsonl``, else from the ``results.json`` of a shipped folder)."""
    from teleograsp.bench.report import load_runs

    runs = load_runs(out)
    mine = [r for r in runs if r.get("seed") == seed]
    if mine:
        return str(mine[-1]["command"]), dict(mine[-1].get("config", {})), runs
    try:
        old = json.loads((out / "results.json").read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError):
        return "", {}, runs
    if not isinstance(old, dict) or old.get("seed", seed) != seed:
        return "", {}, runs
    kept = [r for r in old.get("runs", []) if isinstance(r, dict) and "command" in r]
    return str(old.get("command", "")), dict(old.get("config", {})), runs or kept


def report(rc: ReportConfig) -> int:
    """Write every report of ``rc.out`` from its records; 2 (and a message) when there are none."""
    from teleograsp.bench.records import TrialRecord
    from teleograsp.bench.report import (
        load_runs,
        print_summary,
        records_from_results,
        write_reports_from,
    )
    from teleograsp.bench.store import ResultsStore
    from teleograsp.core.errors import TeleograspError

    out = Path(rc.out)
    path = out / "results.jsonl"
    try:
        if path.is_file():
            store: ResultsStore | list[TrialRecord] = ResultsStore(path)
            if store.skipped_lines:
                print(f"grasping bench report: skipped unreadable lines {store.skipped_lines} "
                      f"of {path}", file=sys.stderr)
        elif (out / "results.json").is_file():  # a shipped folder keeps only results.json
            store = records_from_results(out / "results.json")
            print(f"grasping bench report: {path} not found; reporting the trials kept in "
                  f"{out / 'results.json'}", file=sys.stderr)
        else:
            print(f"grasping bench report: neither {path} nor {out / 'results.json'} found "
                  f"(run `grasping bench ... --out {out}` first)", file=sys.stderr)
            return 2
        seed = rc.seed
        if seed is None:
            seeds = sorted({r.seed for r in store if r.experiment != "demonstrations"}
                           or {r.seed for r in store})
            runs = load_runs(out)
            if len(seeds) == 1:
                seed = seeds[0]
            elif runs and runs[-1].get("seed") in seeds:
                seed = int(runs[-1]["seed"])
            else:
                print(f"grasping bench report: {path} holds seeds {seeds}; pass --seed",
                      file=sys.stderr)
                return 2
        command, config, runs = _previous(out, seed)
        files = write_reports_from(store, out, seed, command, config, runs)
    except TeleograspError as e:
        print(f"grasping bench report: {e}", file=sys.stderr)
        return 2
    if not rc.quiet:
        print_summary(files)
    return 0


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else list(argv)
    return execute(parse(args), args)


def execute(cfg: BenchConfig | ReportConfig, args: list[str]) -> int:
    """Run a parsed ``grasping bench`` command; ``args`` (as typed, after ``bench``) is the
    command line that ``commands.jsonl`` and the reports quote."""
    if isinstance(cfg, ReportConfig):
        return report(cfg)
    os.environ.setdefault("MUJOCO_GL", "egl")
    from teleograsp.bench.experiments import run
    from teleograsp.bench.report import print_summary, write_reports
    from teleograsp.core.errors import TeleograspError

    t0 = time.perf_counter()
    try:
        store = run(cfg)
    except TeleograspError as e:
        print(f"grasping bench: {e}", file=sys.stderr)
        return 2
    command = "grasping bench " + " ".join(shlex.quote(a) for a in args)
    record_run(Path(cfg.out), command, cfg, time.perf_counter() - t0)
    try:
        files = write_reports(cfg, store, command)
    except TeleograspError as e:
        print(f"grasping bench: {e}", file=sys.stderr)
        return 2
    if not cfg.quiet:
        print_summary(files)
        print(f"wall time: {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

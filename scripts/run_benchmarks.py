"""Run every benchmark script at one size and print their figures (``make bench``).

    python scripts/run_benchmarks.py --size smoke      # a few minutes
    python scripts/run_benchmarks.py --size full       # what the README's tables come from
    python scripts/run_benchmarks.py --only perception engine

Each script measures its own baseline in the same run (speeds are reported as ratios where it
matters); the figures are only comparable within one run on one machine.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import tyro

HERE = Path(__file__).resolve().parent
BENCHES = ("twin", "scenes", "perception", "encoder", "engine", "webteleop", "xr", "distributed",
           "stop")


@dataclass(frozen=True)
class Config:
    size: Literal["smoke", "full"] = "smoke"
    only: tuple[str, ...] = field(default_factory=tuple)
    """Subset of: twin scenes perception encoder engine webteleop xr distributed."""


def main(cfg: Config) -> int:
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    failed = []
    for name in cfg.only or BENCHES:
        if name not in BENCHES:
            print(f"unknown benchmark {name!r}; choose from {', '.join(BENCHES)}")
            return 2
        print(f"\n=== {name} ({cfg.size}) ===", flush=True)
        t0 = time.perf_counter()
        rc = subprocess.call([sys.executable, str(HERE / f"bench_{name}.py"), "--size", cfg.size],
                             env=env)
        print(f"=== {name}: exit {rc} in {time.perf_counter() - t0:.0f} s", flush=True)
        if rc:
            failed.append(name)
    if failed:
        print("failed:", ", ".join(failed))
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main(tyro.cli(Config)))

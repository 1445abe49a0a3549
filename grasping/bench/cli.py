"""``grasping bench``: the simulated benchmark (the paper's Tables I, II, III on the twin).

    grasping bench normal --size smoke
    grasping bench all --size full --workers 2 --out docs/bench
    grasping bench demos --trials 5 --seed 1 --objects my_meshes/ --out /tmp/bench

Re-running the same command resumes: trials already in ``OUT/results.jsonl`` are not re-run.
"""

from __future__ import annotations

import os
import shlex
import sys
import time

import tyro

from grasping.bench.config import BenchConfig


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else list(argv)
    cfg = tyro.cli(BenchConfig, args=args, prog="grasping bench",
                   description=__doc__.split("\n\n")[0] if __doc__ else None)
    os.environ.setdefault("MUJOCO_GL", "egl")
    from grasping.bench.experiments import run
    from grasping.bench.report import print_summary, write_reports
    from grasping.errors import TeleograspError

    t0 = time.perf_counter()
    try:
        store = run(cfg)
    except TeleograspError as e:
        print(f"grasping bench: {e}", file=sys.stderr)
        return 2
    command = "grasping bench " + " ".join(shlex.quote(a) for a in args)
    files = write_reports(cfg, store, command)
    if not cfg.quiet:
        print_summary(files)
        print(f"wall time: {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

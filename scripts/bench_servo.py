"""Benchmark: how steadily :class:`robots.servo.ServoStreamer` (the real arm's 100 Hz joint
stream, also the twin's Live arm) keeps its rate on this machine, with and without a CPU load.

For each condition the streamer runs for ``seconds`` towards a moving target with a send that
only records the time; printed: achieved rate against the configured one (a ratio), the median
and p95 interval, the worst gap. The load is ``workers`` processes spinning on the CPU, so the
loaded figure is against the idle baseline of the same run.

    python scripts/bench_servo.py --size smoke
    python scripts/bench_servo.py            # full
"""

from __future__ import annotations

import multiprocessing
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
import tyro

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from robots.servo import ServoLimits, ServoStreamer  # noqa: E402


@dataclass(frozen=True)
class Args:
    size: Literal["smoke", "full"] = "full"
    """smoke: 1 s per condition; full: 10 s."""
    rate_hz: float = 100.0
    """The stream's configured rate."""
    workers: int = 2
    """CPU-spinning processes for the loaded condition."""


def _spin(stop: multiprocessing.synchronize.Event) -> None:  # type: ignore[name-defined]
    x = 0.0
    while not stop.is_set():
        for i in range(10000):
            x += i * 1e-9


def run(seconds: float, rate_hz: float) -> dict[str, float]:
    stamps: list[float] = []
    streamer = ServoStreamer(lambda q: stamps.append(time.perf_counter()), np.zeros(6),
                             ServoLimits(rate_hz=rate_hz, watchdog_s=seconds + 1.0),
                             on_fault=lambda e: None)
    streamer.start()
    t_end = time.perf_counter() + seconds
    k = 0
    while time.perf_counter() < t_end:
        k += 1
        streamer.set_target(np.full(6, 0.2 * np.sin(0.5 * k * 0.02)))
        time.sleep(0.02)
    streamer.stop()
    dt = np.diff(np.asarray(stamps))
    return {"rate_ratio": (len(stamps) / seconds) / rate_hz,
            "median_ms": 1e3 * float(np.median(dt)), "p95_ms": 1e3 * float(np.percentile(dt, 95)),
            "max_ms": 1e3 * float(dt.max())}


def main(args: Args) -> None:
    seconds = 1.0 if args.size == "smoke" else 10.0
    idle = run(seconds, args.rate_hz)
    stop = multiprocessing.Event()
    procs = [multiprocessing.Process(target=_spin, args=(stop,), daemon=True)
             for _ in range(args.workers)]
    for p in procs:
        p.start()
    try:
        loaded = run(seconds, args.rate_hz)
    finally:
        stop.set()
        for p in procs:
            p.join(2.0)
    print(f"servo stream at {args.rate_hz:.0f} Hz for {seconds:.0f} s per condition")
    for name, r in (("idle", idle), (f"{args.workers} CPU spinners", loaded)):
        print(f"  {name:>16}: rate {r['rate_ratio']:.3f} x configured, interval median "
              f"{r['median_ms']:.2f} ms, p95 {r['p95_ms']:.2f} ms, worst {r['max_ms']:.1f} ms")
    print(f"  loaded / idle rate: {loaded['rate_ratio'] / idle['rate_ratio']:.3f}")


if __name__ == "__main__":
    main(tyro.cli(Args))

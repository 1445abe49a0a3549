"""Benchmark: Stop's round trip to a robot server (the twin, in its own process) while the
server decodes the largest messages it accepts.

Conditions (each: ``n`` Stops, one after another, from a RemoteArm):
1. idle: nothing else is sent (the baseline).
2. largest accepted: 4 senders keep the motion lane full of ``move_cartesian`` requests at
   the lane's limit (2 MiB; decoded, then refused by the arm's checks).
3. zlib bombs: 4 senders keep the motion lane full of ~1 MB requests that inflate to 1 GiB
   (decompression stops at the limit).

    python scripts/bench_stop.py --size smoke
    python scripts/bench_stop.py --size full
"""

from __future__ import annotations

import multiprocessing
import os
import struct
import sys
import threading
import time
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

os.environ.setdefault("MUJOCO_GL", "egl")
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np
import tyro

from robots.server import codec
from robots.server.client import RemoteArm
from robots.server.server import LANES
from robots.server.transport import open_session, robot_key
from tests.distributed_helpers import Procs, endpoint
from tests.helpers import free_port


@dataclass
class BenchConfig:
    size: Literal["smoke", "full"] = "smoke"
    """smoke: 30 Stops per condition; full: 200."""


def largest_move(max_bytes: int) -> bytes:
    """An uncompressed move_cartesian request just under ``max_bytes``: N (4, 4) waypoints."""
    n = (max_bytes - 4096) // 128
    wps = np.zeros((n, 4, 4))
    wps[:, :, :] = np.eye(4)
    return codec.pack({"speed": 0.1, "_timeout": 2.0}, {"waypoints": wps})


def zlib_bomb(expanded: int) -> bytes:
    z = zlib.compressobj(9)
    chunk = b"\0" * (1 << 20)
    body = b"".join(z.compress(chunk) for _ in range(expanded >> 20)) + z.flush()
    n = expanded // 128
    head = (f'{{"_compress":"zlib","_arrays":[{{"name":"waypoints","dtype":"<f8","shape":'
            f'[{n},4,4],"offset":0,"size":{n * 128}}}]}}').encode()
    return codec.MAGIC + struct.pack("<I", len(head)) + head + body


def stop_rtts(arm: RemoteArm, n: int) -> list[float]:
    out = []
    for _ in range(n):
        t0 = time.perf_counter()
        arm.stop()
        out.append(time.perf_counter() - t0)
        time.sleep(0.01)
    return out


def _flood_process(ep: str, kind: str, payload: bytes, halt: Any, answered: Any,
                   senders: int) -> None:
    """In its own process (so the senders do not share the timing client's interpreter):
    ``senders`` threads re-sending ``payload`` until ``halt`` is set; ``answered`` counts."""
    key = robot_key("xarm6", "cmd/move_cartesian")
    session = open_session(connect=[ep])
    answers: dict[str, int] = {}

    def run() -> None:
        while not halt.is_set():
            for r in session.get(key, payload=payload, timeout=10.0):
                msg = "no reply"
                if r.ok is not None:
                    h = codec.unpack(r.ok.payload.to_bytes())[0]
                    msg = str(h.get("message", "ok"))[:40]
                answers[msg] = answers.get(msg, 0) + 1
                with answered.get_lock():
                    answered.value += 1
    threads = [threading.Thread(target=run, daemon=True) for _ in range(senders)]
    for t in threads:
        t.start()
    halt.wait()
    for t in threads:
        t.join(15)
    session.close()
    top = sorted(answers.items(), key=lambda kv: -kv[1])[:2]
    print(f"    ({sum(answers.values())} {kind} requests answered: {top})", flush=True)


def stats(xs: list[float]) -> str:
    a = np.asarray(xs) * 1000.0
    return (f"median {np.median(a):7.2f} ms   p95 {np.percentile(a, 95):7.2f} ms   "
            f"max {a.max():7.2f} ms   (n={a.size})")


def main(cfg: BenchConfig) -> None:
    n = 30 if cfg.size == "smoke" else 200
    port = free_port()
    ep = endpoint(port)
    procs = Procs()
    try:
        procs.start("teleograsp.cli.robot_server", "--twin", "--listen", ep, "--frame-hz", "0",
                    "--state-hz", "0", "--no-realtime", ready="ready", timeout=120)
        arm = RemoteArm(ep, timeout=5.0)
        arm.connect()
        limit = LANES["motion"].max_bytes
        big, bomb = largest_move(limit), zlib_bomb(1 << 30)
        print(f"bench_stop ({cfg.size}): Stop round trip to a twin robot server process; "
              f"motion-lane limit {limit / 2**20:.0f} MiB; senders in a third process")
        base = stop_rtts(arm, n)
        print(f"  idle:                                   {stats(base)}")
        ctx = multiprocessing.get_context("spawn")
        for name, kind, payload in (
                (f"decoding {len(big) / 2**20:.1f} MiB requests", "largest", big),
                (f"zlib bombs ({len(bomb) / 1e6:.1f} MB -> 1 GiB)", "bomb", bomb)):
            halt, answered = ctx.Event(), ctx.Value("i", 0)
            proc = ctx.Process(target=_flood_process,
                               args=(ep, kind, payload, halt, answered, 4))
            proc.start()
            t_end = time.monotonic() + 60.0
            while answered.value < 8 and time.monotonic() < t_end:  # the lane is busy now
                time.sleep(0.05)
            under = stop_rtts(arm, n)
            halt.set()
            proc.join(30)
            if proc.is_alive():
                proc.kill()
            print(f"  {name:<40s}{stats(under)}   x{np.median(under) / np.median(base):.2f} "
                  f"of idle")
        print(f"  machine load average: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
        arm.disconnect()
    finally:
        procs.cleanup()


if __name__ == "__main__":
    main(tyro.cli(BenchConfig))

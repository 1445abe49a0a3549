"""Benchmark the distributed deployment on loopback (real separate processes).

1. Grasp request round trip for a 640x480 RGB-D frame: over Zenoh to a grasp service process
   vs the same handler called in-process (median, p95), for the perception handler and for a
   transport probe (no work: codec + transport alone).
2. Frame codecs: message size and encode + decode time per depth codec / compression.
3. Frames per second the robot server publishes to two subscribers.

    python scripts/bench_distributed.py --size smoke
    python scripts/bench_distributed.py --size full
"""

from __future__ import annotations

import os
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

os.environ.setdefault("MUJOCO_GL", "egl")
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np
import tyro

from grasping.perception.detect import detect
from grasping.service import RemoteGraspService
from grasping.service.handlers import transport_probe
from robots.server import RemoteCamera, codec
from scenes.synthetic import make_scene
from tests.distributed_helpers import Procs, endpoint
from tests.helpers import free_port


@dataclass
class BenchConfig:
    size: Literal["smoke", "full"] = "smoke"
    """smoke: a few requests and 2 s of publishing; full: 200 requests and 10 s."""


def stats(xs: list[float]) -> str:
    a = np.asarray(xs) * 1000.0
    return f"median {np.median(a):7.2f} ms   p95 {np.percentile(a, 95):7.2f} ms   (n={a.size})"


def time_calls(fn, n: int) -> list[float]:
    out = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return out


def bench_codecs(frame, n: int) -> None:
    print("\n== frame codecs (640x480, in-process encode + decode)")
    for depth_codec in ("u16", "f16", "f32"):
        for compress in ("none", "zlib"):
            msg = codec.encode_frame(frame, depth_codec, compress)
            ts = time_calls(lambda dc=depth_codec, c=compress:
                            codec.decode_frame(codec.encode_frame(frame, dc, c)), n)
            err = np.abs(codec.decode_frame(msg).depth - frame.depth).max()
            print(f"  {depth_codec:>3} {compress:>4}: {len(msg) / 1e6:6.3f} MB   "
                  f"depth err {err * 1000:.3f} mm   {stats(ts)}")


def bench_grasp_rtt(procs: Procs, frame, n: int) -> None:
    print("\n== grasp request round trip (640x480 RGB-D, u16 depth, no compression)")
    for name, spec, local in (("transport probe", "grasping.service.handlers:transport_probe",
                               transport_probe), ("perception", "perception", detect)):
        ep = endpoint(free_port())
        proc = procs.start("grasping.service", "--listen", ep, "--handler", spec)
        client = RemoteGraspService(ep, timeout=30.0)
        client.connect(timeout=20.0)
        for _ in range(3):
            client(frame)  # warm up
        remote, inproc = [], []
        for _ in range(n):  # interleaved, so both see the same machine load
            remote += time_calls(lambda c=client: c(frame), 1)
            inproc += time_calls(lambda f=local: f(frame), 1)
        print(f"  {name:>15} in-process : {stats(inproc)}")
        print(f"  {name:>15} over Zenoh : {stats(remote)}")
        over = 1000 * (np.median(remote) - np.median(inproc))
        ratio = (f"{np.median(remote) / np.median(inproc):.2f}x, "
                 if np.median(inproc) > 1e-3 else "")
        print(f"  {name:>15} remote / in-process (median): {ratio}overhead {over:.2f} ms")
        client.close()
        procs.kill(proc)


def bench_publish(procs: Procs, frame_path: Path, seconds: float) -> None:
    print("\n== robot server publishing to two subscribers (640x480 frames)")
    for compress in ("none", "zlib"):
        ep = endpoint(free_port())
        proc = procs.start("teleograsp.cli.robot_server", "--twin", "--frames", str(frame_path),
                           "--listen", ep, "--frame-hz", "1000", "--state-hz", "20",
                           "--compress", compress)
        cams = [RemoteCamera(ep), RemoteCamera(ep)]
        counts = [0, 0]
        lock = threading.Lock()

        def counter(i: int):
            def cb(_f):
                with lock:
                    counts[i] += 1
            return cb

        for i, c in enumerate(cams):
            c.connect()
            c.subscribe(counter(i))
        time.sleep(0.5)
        with lock:
            counts[:] = [0, 0]
        time.sleep(seconds)
        with lock:
            got = list(counts)
        fps = [c / seconds for c in got]
        print(f"  compress {compress:>4}: subscriber 1 {fps[0]:6.1f} fps, subscriber 2 "
              f"{fps[1]:6.1f} fps (server asked for 1000 Hz: as fast as it can)")
        for c in cams:
            c.disconnect()
        procs.kill(proc)


def main(argv: list[str] | None = None) -> int:
    cfg = tyro.cli(BenchConfig, args=argv)
    n, seconds = (10, 2.0) if cfg.size == "smoke" else (200, 10.0)
    scene = make_scene(0, 3, noise_std=0.002)  # D435i-like depth noise and edge holes
    frame = scene.frame
    print(f"frame {frame.rgb.shape[1]}x{frame.rgb.shape[0]}, {len(detect(frame).grasps)} objects "
          f"detected in-process; size {cfg.size}")
    procs = Procs()
    try:
        with tempfile.TemporaryDirectory() as tmp:
            frame_path = Path(tmp) / "frame.npz"
            frame.save_npz(frame_path)
            bench_codecs(frame, n)
            bench_grasp_rtt(procs, frame, n)
            bench_publish(procs, frame_path, seconds)
    finally:
        procs.cleanup()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

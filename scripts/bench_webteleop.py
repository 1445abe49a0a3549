"""Benchmark the operator app on the MuJoCo twin, server side.

1. Gizmo update -> mink IK solved -> preview arm pose queued to the browser: median and p95 wall
   (and CPU) over N updates (a browser connected, the update entering where a drag message would).
2. The live cloud as a browser sees it: updates per second of the app's own refresh loop, each a
   fresh twin render, beside the render time that bounds it (at most ``cloud_duty`` of a core).
3. Point-cloud delivery at 50k and 200k points: updates per second delivered to a websocket
   client on loopback (each sent once the previous arrived), with and without the render.
4. CPU use while idle (nobody touching anything): with no browser, and with one browser
   connected (the live cloud streaming at the configured rate).

The README pictures come from ``scripts/screenshots_webteleop.py OUTDIR``.

    python scripts/bench_webteleop.py --size smoke     # ~1 min
    python scripts/bench_webteleop.py --size full      # 1000 gizmo updates, ~3 min
"""

from __future__ import annotations

import os
import resource
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
import tyro

os.environ.setdefault("MUJOCO_GL", "egl")
HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from teleograsp.core.transforms import R_to_quat_wxyz, make_T, rot_x, rot_z  # noqa: E402
from tests.helpers import chromium_path, free_port, headless_chromium, poll  # noqa: E402
from webteleop.app import AppConfig, TeleopApp  # noqa: E402
from webteleop.drawing import cloud_from_frame  # noqa: E402
from webteleop.wiring import build_twin_rig, session_for  # noqa: E402


@dataclass(frozen=True)
class BenchConfig:
    """Attributes:
        size: smoke (quick) or full (1000 gizmo updates, longer idle windows).
        seed: scene seed.
    """

    size: Literal["smoke", "full"] = "smoke"
    seed: int = 0


def cpu_seconds() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def bench_gizmo(app: TeleopApp, viser_id: int, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Per-update wall latency (s) of a dragged gizmo, as the browser's drag message would
    enter, and the CPU time (s) the update thread spent (load-independent)."""
    s = app.session
    T0 = s.T_target
    rng = np.random.default_rng(0)
    out = np.empty(n)
    cpu = np.empty(n)
    for i in range(n):
        a = 2 * np.pi * i / 200
        d = np.array([0.05 * np.sin(a), 0.05 * np.cos(a) - 0.05, 0.03 * np.sin(2 * a)])
        R = T0[:3, :3] @ rot_z(0.2 * np.sin(a)) @ rot_x(0.1 * np.cos(a))
        T = make_T(R, T0[:3, 3] + d + rng.normal(0, 1e-4, 3))
        n_before = app.preview_updates
        t0, c0 = time.perf_counter(), time.thread_time()
        app.gizmo_moved(viser_id, T[:3, 3], R_to_quat_wxyz(T[:3, :3]))
        out[i], cpu[i] = time.perf_counter() - t0, time.thread_time() - c0
        assert app.preview_updates == n_before + 1, s.status
    return out, cpu


class WsCounter:
    """A websocket client speaking viser's subprotocol that only counts received bytes: the
    stand-in for a browser when timing delivery (a real browser's socket lives in a worker
    that playwright cannot observe)."""

    def __init__(self, port: int) -> None:
        import asyncio
        import threading

        import viser
        import websockets
        from websockets.typing import Origin, Subprotocol

        self.bytes = 0
        self._stop = threading.Event()

        proto = [Subprotocol(f"viser-v{viser.__version__}")]

        async def run() -> None:
            async with websockets.connect(f"ws://127.0.0.1:{port}", max_size=None,
                                          subprotocols=proto,  # the app's own page
                                          origin=Origin(f"http://localhost:{port}")) as ws:
                while not self._stop.is_set():
                    try:
                        m = await asyncio.wait_for(ws.recv(), 0.1)
                    except asyncio.TimeoutError:
                        continue
                    self.bytes += len(m)

        self._thread = threading.Thread(target=lambda: asyncio.run(run()), daemon=True)
        self._thread.start()

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)


def bench_cloud(app: TeleopApp, n_points: int, reps: int) -> dict[str, float]:
    """Capture, downsample and deliver ``n_points`` clouds one after another (each sent once
    the previous one has arrived at a websocket client on loopback)."""
    cam = app.user_camera
    assert cam is not None
    t0 = time.perf_counter()
    frame = cam.capture()
    t_capture = time.perf_counter() - t0
    valid = int(frame.valid.sum())
    rng = np.random.default_rng(0)
    base_pts, base_cols = cloud_from_frame(frame, min(valid, n_points), rng)
    k = int(np.ceil(n_points / len(base_pts)))  # a frame with fewer valid pixels: jittered copies
    pts = np.concatenate([base_pts + rng.normal(0, 1e-3, base_pts.shape).astype(np.float32)
                          for _ in range(k)])[:n_points]
    cols = np.concatenate([base_cols] * k)[:n_points]
    app.cloud_paused = True
    time.sleep(2.0 / app.config.cloud_hz)
    counter = WsCounter(app.port)
    poll(lambda: counter.bytes > 0, 10)
    time.sleep(1.0)
    t_down = []
    payload = n_points * (3 * 2 + 3)
    t_start = time.perf_counter()
    for i in range(reps):
        t0 = time.perf_counter()
        if valid >= n_points:
            cloud_from_frame(frame, n_points, rng)
        t_down.append(time.perf_counter() - t0)
        before = counter.bytes
        jitter = np.float32(1e-4 * (i + 1))
        with app.server.atomic():  # a fresh cloud: new points and new colours
            app.cloud.points = pts + jitter
            app.cloud.colors = cols if i % 2 else cols[::-1].copy()
        poll(lambda: counter.bytes - before >= payload, 30)
    per = (time.perf_counter() - t_start) / reps
    counter.close()
    app.cloud_paused = False
    down = float(np.median(t_down))
    return {"points": n_points, "valid_pixels": valid, "capture_ms": 1e3 * t_capture,
            "downsample_ms": 1e3 * down, "deliver_ms": 1e3 * (per - down),
            "rate_hz": 1.0 / per, "rate_hz_incl_capture": 1.0 / (per + t_capture),
            "bytes_per_update": payload}


def bench_live_cloud(app: TeleopApp, seconds: float) -> dict[str, float]:
    """The app's own live-cloud loop (fresh render, downsample, send) over ``seconds`` with a
    browser connected: its update rate and the render time bounding it."""
    app.capture_times.clear()
    n0, t0 = app.cloud_updates, time.perf_counter()
    time.sleep(seconds)
    rate = (app.cloud_updates - n0) / (time.perf_counter() - t0)
    render = float(np.median(app.capture_times)) if app.capture_times else float("nan")
    duty = min(max(app.config.cloud_duty, 0.05), 1.0)
    bound = min(app.config.cloud_hz, duty / render) if render > 0 else app.config.cloud_hz
    return {"rate_hz": rate, "render_ms": 1e3 * render, "bound_hz": bound,
            "target_hz": app.config.cloud_hz, "duty": duty}


def main(cfg: BenchConfig) -> None:
    full = cfg.size == "full"
    n_gizmo = 1000 if full else 200
    idle_s = 10.0 if full else 4.0
    t_build = time.perf_counter()
    rig = build_twin_rig(cfg.seed, 5)
    session = session_for(rig)
    app = TeleopApp(session, rig.user_camera, rig.wrist_camera, AppConfig(port=free_port()))
    print(f"twin + app built in {time.perf_counter() - t_build:.1f} s at {app.url}")
    exe = chromium_path()
    try:
        # --- idle CPU without any browser
        c0, w0 = cpu_seconds(), time.perf_counter()
        time.sleep(idle_s)
        idle_none = 100 * (cpu_seconds() - c0) / (time.perf_counter() - w0)
        if exe is None:
            print("chromium not found: browser-side parts skipped")
            return
        with headless_chromium(exe) as browser:
            page = browser.new_page(viewport={"width": 1400, "height": 900})
            page.goto(app.url)
            # The panel's own client handle drives the session (clicks in a starved headless
            # browser can take tens of seconds; the tests click for real).
            poll(lambda: len(app.panels) > 0, 180)
            viser_id = next(iter(app.panels))
            handle = app.panels[viser_id].handle
            handle.take_control()
            handle.initialize()
            poll(lambda: session.busy is None and "detection pose" in session.status, 90)
            # --- idle CPU with one browser connected (cloud streaming)
            c0, w0 = cpu_seconds(), time.perf_counter()
            time.sleep(idle_s)
            idle_one = 100 * (cpu_seconds() - c0) / (time.perf_counter() - w0)
            # --- gizmo latency
            lat, cpu = bench_gizmo(app, viser_id, n_gizmo)
            print(f"gizmo -> IK -> preview sent, {n_gizmo} updates: wall median "
                  f"{1e3 * np.median(lat):.2f} ms, p95 {1e3 * np.percentile(lat, 95):.2f} ms; "
                  f"CPU median {1e3 * np.median(cpu):.2f} ms, p95 "
                  f"{1e3 * np.percentile(cpu, 95):.2f} ms (aim < 10 ms); machine load "
                  f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
            # --- the live cloud, fresh renders
            r = bench_live_cloud(app, 20.0 if full else 8.0)
            print(f"live cloud: {r['rate_hz']:.2f} updates/s, each a fresh twin render of "
                  f"{r['render_ms']:.0f} ms (median); bound min({r['target_hz']:.0f} Hz, "
                  f"{r['duty']:.0%} of a core / render) = {r['bound_hz']:.2f} Hz")
            # --- point cloud sizes
            for n in (50_000, 200_000):
                r = bench_cloud(app, n, 10 if full else 4)
                print(f"point cloud {n // 1000}k points: {r['rate_hz']:.1f} updates/s delivered "
                      f"({r['bytes_per_update'] / 1e6:.2f} MB each: downsample "
                      f"{r['downsample_ms']:.1f} ms + deliver {r['deliver_ms']:.1f} ms); with a "
                      f"fresh render each time ({r['capture_ms']:.0f} ms, "
                      f"{r['valid_pixels']} valid px): {r['rate_hz_incl_capture']:.1f} Hz")
            print(f"CPU while idle: {idle_none:.1f}% of one core with no browser, "
                  f"{idle_one:.1f}% with one browser connected (cloud at "
                  f"{app.config.cloud_hz:.0f} Hz, {app.config.max_points // 1000}k points)")
    finally:
        session.stop()
        session.wait_idle(5.0)
        app.stop()
        rig.close()


if __name__ == "__main__":
    main(tyro.cli(BenchConfig))

"""Benchmark the WebXR bridge and page on loopback.

1. Gizmo pose -> TeleopSession (mink IK) -> preview back: median and p95 round trip over N
   updates, measured (a) in the page itself (headless chromium, the page's own websocket and
   handlers, rendering meanwhile), (b) from a plain Python websocket client, against (c) the
   session's ``set_target`` called directly in the same run (the IK alone: the bridge's
   overhead is the difference).
2. Point-cloud frames of ``--points`` points pushed at ``--cloud-hz``: the frames per second the
   page receives and applies, and its render rate with and without the stream (software GL:
   chromium ``--disable-gpu``; a headset's GPU renders far faster).
3. (full only) the twin's user camera: capture + downsample time per cloud frame (the server's
   own limit on the live cloud rate).

    python scripts/bench_xr.py --size smoke     # ~40 s
    python scripts/bench_xr.py --size full      # 500 updates per path, ~2 min
"""

from __future__ import annotations

import json
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import tyro

os.environ.setdefault("MUJOCO_GL", "egl")
HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from robots.xarm6.kinematics import XArm6Kinematics  # noqa: E402
from teleograsp.core.transforms import R_to_quat_wxyz  # noqa: E402
from tests.helpers import chromium_path, headless_chromium  # noqa: E402
from tests.test_webteleop_support import InstantArm  # noqa: E402
from tests.xr_browser_helpers import ensure_node_modules  # noqa: E402
from webteleop.session import SessionConfig, TeleopSession  # noqa: E402
from webteleop.xr import messages, start_bridge  # noqa: E402


@dataclass(frozen=True)
class BenchConfig:
    """Page timings depend on the CPU share software GL gets: the render loop and the socket
    share the page's main thread, so (a) includes waiting for the frame being drawn; (a')
    pauses rendering to time the pipeline itself.

    Attributes:
        size: smoke (100 updates, 4 s cloud windows) or full (500 updates, 10 s windows).
        points: points per cloud frame.
        cloud_hz: rate the server pushes cloud frames at.
        viewport: page size (pixels).
        antialias: multisampling on (software GL spends most of a frame on it; a headset's
            GPU does not).
    """

    size: Literal["smoke", "full"] = "smoke"
    points: int = 30_000
    cloud_hz: float = 30.0
    viewport: tuple[int, int] = (800, 480)
    antialias: bool = False


def path_offsets(n: int) -> np.ndarray:
    """A smooth (n, 3) controller path (m) around the start pose."""
    i = np.arange(n)
    return np.stack([0.04 * np.sin(i / 20), 0.03 * np.cos(i / 15) - 0.03, 0.02 * np.sin(i / 9)], 1)


def stats(ms: list[float]) -> str:
    a = np.asarray(ms)
    return f"median {np.median(a):6.2f} ms  p95 {np.percentile(a, 95):6.2f} ms  (n={len(a)})"


def direct_baseline(session: TeleopSession, n: int) -> list[float]:
    T0, out = session.T_target, []
    for d in path_offsets(n):
        T = T0.copy()
        T[:3, 3] += d
        t0 = time.perf_counter()
        session.set_target(T, "bench")
        out.append((time.perf_counter() - t0) * 1000)
    session.set_target(T0, "bench")
    return out


def python_client(url: str, session: TeleopSession, n: int, cookie: str = "") -> list[float]:
    from websockets.sync.client import connect

    T0, out = session.T_target, []
    q = R_to_quat_wxyz(T0[:3, :3]).tolist()
    with connect(url, additional_headers={"Cookie": cookie}) as ws:  # as the served page
        ws.send(json.dumps({"type": "take_control"}))
        for i, d in enumerate(path_offsets(n)):
            msg = {"type": "pose", "seq": i + 1, "position": (T0[:3, 3] + d).tolist(), "wxyz": q}
            t0 = time.perf_counter()
            ws.send(json.dumps(msg))
            while True:
                raw = ws.recv(timeout=10)
                if isinstance(raw, str) and '"preview"' in raw and json.loads(raw)["seq"] == i + 1:
                    break
            out.append((time.perf_counter() - t0) * 1000)
    return out


PAGE_RTT_JS = """async ([n, p0, wxyz, offsets]) => {
  const conn = teleo.conn, out = [];
  for (let i = 0; i < n; i++) {
    const want = conn.seq + 1, t0 = performance.now();
    await new Promise((resolve) => {
      const orig = conn.handlers.message;
      conn.handlers.message = (m) => {
        orig(m);
        if (m.type === 'preview' && m.seq === want) { conn.handlers.message = orig; resolve(); }
      };
      const d = offsets[i];
      conn.sendPose([p0[0] + d[0], p0[1] + d[1], p0[2] + d[2]], wxyz);
    });
    out.push(performance.now() - t0);
  }
  return out;
}"""


def page_rates(page: Any, seconds: float) -> tuple[float, float]:
    """(cloud frames/s, render frames/s) of the page over ``seconds``."""
    c0, r0 = page.evaluate("[teleo.stats.cloudFrames, teleo.stats.renderFrames]")
    t0 = time.perf_counter()
    time.sleep(seconds)
    c1, r1 = page.evaluate("[teleo.stats.cloudFrames, teleo.stats.renderFrames]")
    dt = time.perf_counter() - t0
    return (c1 - c0) / dt, (r1 - r0) / dt


def main(cfg: BenchConfig) -> None:
    n = 100 if cfg.size == "smoke" else 500
    window = 4.0 if cfg.size == "smoke" else 10.0
    kin = XArm6Kinematics()
    session = TeleopSession(InstantArm(XArm6Kinematics()), kin,
                            config=SessionConfig(simulate_rate_hz=0.0))
    bridge = start_bridge(session, port=0, max_points=cfg.points)
    url = f"ws://127.0.0.1:{bridge.port}/xr/ws"
    print(f"bench_xr ({cfg.size}): {n} gizmo updates, clouds of {cfg.points} points")
    try:
        direct = direct_baseline(session, n)
        print(f"  (c) session.set_target directly (IK alone):   {stats(direct)}")
        py = python_client(url, session, n, bridge.page_cookie())
        print(f"  (b) Python websocket client round trip:       {stats(py)}  "
              f"overhead x{np.median(py) / np.median(direct):.2f} of IK")
        why = ensure_node_modules()
        exe = chromium_path()
        if why is not None or exe is None:
            print(f"  page measurements skipped: {why or 'no chromium'}")
            return
        with headless_chromium(exe) as browser:
            page = browser.new_page(viewport={"width": cfg.viewport[0],
                                              "height": cfg.viewport[1]})
            page.goto(bridge.url + ("?aa=0" if not cfg.antialias else ""))
            page.wait_for_function("window.teleo && teleo.armLoaded && teleo.state.preview"
                                   " && teleo.state.control && teleo.state.control.you",
                                   timeout=60_000)
            T0 = session.T_target
            ms = page.evaluate(PAGE_RTT_JS, [n, T0[:3, 3].tolist(),
                                             R_to_quat_wxyz(T0[:3, :3]).tolist(),
                                             path_offsets(n).tolist()])
            print(f"  (a) page round trip (pose -> IK -> preview):  {stats(ms)}  "
                  f"{'under' if np.median(ms) < 20 else 'OVER'} the 20 ms aim (rendering)")
            page.evaluate("teleo.renderer.setAnimationLoop(null)")
            ms = page.evaluate(PAGE_RTT_JS, [n, T0[:3, 3].tolist(),
                                             R_to_quat_wxyz(T0[:3, :3]).tolist(),
                                             path_offsets(n).tolist()])
            page.evaluate("teleo.renderer.setAnimationLoop((t, f) => teleo.frame(t, f))")
            print(f"  (a') the same, page rendering paused:         {stats(ms)}  "
                  f"{'under' if np.median(ms) < 20 else 'OVER'} the 20 ms aim")
            _, idle_fps = page_rates(page, window / 2)
            rng = np.random.default_rng(0)
            pts = (rng.random((cfg.points, 3)) * [0.6, 0.8, 0.2] + [0.1, -0.4, 0.0]).astype(
                np.float32)
            cols = rng.integers(0, 255, (cfg.points, 3), dtype=np.uint8)
            frame = messages.cloud_frame(pts, cols)
            import threading

            stop = threading.Event()

            def push() -> None:
                while not stop.wait(1.0 / cfg.cloud_hz):
                    bridge.publish_cloud(frame)
            t = threading.Thread(target=push, daemon=True)
            t.start()
            time.sleep(0.5)
            cloud_fps, render_fps = page_rates(page, window)
            stop.set()
            t.join()
            print(f"  cloud {cfg.points} pts pushed at {cfg.cloud_hz:.0f} Hz: page applies "
                  f"{cloud_fps:5.1f} frames/s, renders {render_fps:5.1f} fps "
                  f"(no cloud: {idle_fps:5.1f} fps; software GL, {cfg.viewport[0]}x"
                  f"{cfg.viewport[1]}, antialias {'on' if cfg.antialias else 'off'})")
        if cfg.size == "full":
            from webteleop.drawing import cloud_from_frame
            from webteleop.wiring import build_twin_rig

            rig = build_twin_rig(0, 5)
            try:
                times = []
                for _ in range(5):
                    t0 = time.perf_counter()
                    cloud_from_frame(rig.user_camera.capture(), cfg.points,
                                     np.random.default_rng(0))
                    times.append((time.perf_counter() - t0) * 1000)
                print(f"  twin user camera capture + downsample: {stats(times)}")
            finally:
                rig.close()
    finally:
        bridge.stop()


if __name__ == "__main__":
    main(tyro.cli(BenchConfig))

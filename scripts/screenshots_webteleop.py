"""The README pictures of the operator app and of the headset page, on the MuJoCo twin.

The operator's page after Initialize, Search, an Execute and a second Search (the grasps coloured
by rule, the Execute result, the activity log), and the WebXR page in an emulated Quest 3
(IWER) after Search. viser's "Software WebGL rendering detected" notice of a headless browser is
hidden in the capture only. Writes ``webteleop.png`` and ``webxr.png`` into the folder given.

    python scripts/screenshots_webteleop.py /tmp/shots      # then copy them to docs/img/
"""

from __future__ import annotations

import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import tyro

os.environ.setdefault("MUJOCO_GL", "egl")
HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from tests.helpers import (  # noqa: E402
    chromium_path,
    free_port,
    headless_chromium,
    open_twin_app,
    poll,
)
from webteleop.app import AppConfig  # noqa: E402
from webteleop.wiring import build_twin_rig, session_for  # noqa: E402

# viser shows its notices (the software-WebGL one in a headless browser) through Mantine.
HIDE_NOTICES = (".mantine-Notifications-root, .mantine-Notification-root "
                "{ display: none !important; }")


@dataclass(frozen=True)
class ShotsConfig:
    """Attributes:
        out: folder the pictures are written to (created if missing).
        seed: scene seed.
        operator: take the operator page's picture.
        headset: take the headset (WebXR) page's picture (needs static/node_modules).
    """

    out: tyro.conf.Positional[Path]
    seed: int = 1
    operator: bool = True
    headset: bool = True


def wait_for(pred, timeout: float, what: str) -> None:
    if not poll(pred, timeout):
        raise SystemExit(f"screenshots: timed out after {timeout} s waiting for {what}")


def save_shot(page, path: Path, note: str = "") -> None:
    """Write ``page``'s picture to ``path``, say so (with ``note``) and close the page."""
    page.screenshot(path=str(path))
    print(f"screenshot: {path}{note}")
    page.close()


def operator_shot(browser, out: Path, seed: int) -> None:
    with open_twin_app(AppConfig(port=free_port(), cloud_hz=1.0, max_points=30_000),
                       seed=seed, num_objects=5, realtime=False) as (_, session, app):
        page = browser.new_page(viewport={"width": 1400, "height": 900})
        page.goto(app.url)
        wait_for(lambda: len(app.panels) > 0, 180, "the browser to connect")
        panel = next(iter(app.panels.values()))
        h = panel.handle
        h.take_control()
        for what, done in (("initialize", lambda: "detection pose" in session.status),
                           ("search", lambda: bool(session.detections)),
                           ("execute", lambda: session.last_pick[0] is not None),
                           ("search", lambda: bool(session.grasps))):
            getattr(h, what)()
            wait_for(lambda d=done: session.busy is None and d(), 300, what)
        T = session.T_target
        T[:3, 3] += (0.0, 0.05, 0.08)
        session.set_target(T, h.client_id)  # the preview and gizmo off the arm, in view
        app.wake_cloud()
        n = app.cloud_updates
        wait_for(lambda: app.cloud_updates > n, 60, "a fresh cloud")
        page.add_style_tag(content=HIDE_NOTICES)
        page.get_by_text("Last Execute:").first.wait_for(timeout=60_000)
        time.sleep(2.0)  # let the software renderer draw the last updates
        save_shot(page, out / "webteleop.png", f" ({session.last_pick[0].describe()})")


def headset_shot(browser, out: Path, seed: int) -> None:
    import numpy as np

    from tests.xr_browser_helpers import ensure_node_modules, enter_xr, set_controller, wait_frames
    from webteleop.drawing import cloud_from_frame
    from webteleop.xr import messages, start_bridge

    why = ensure_node_modules()
    if why is not None:
        print(f"headset picture skipped: {why}")
        return
    rig = build_twin_rig(seed, 3, realtime=False, noise=False)
    session = session_for(rig)
    bridge = start_bridge(session, port=0, cloud_camera=rig.user_camera, cloud_hz=0.5,
                          max_points=8000)
    try:
        page = browser.new_page(viewport={"width": 800, "height": 480})
        enter_xr(page, bridge.url + "?emulate=quest3&aa=0")
        session.initialize(wait=True)
        session.search(wait=True)
        page.wait_for_function("teleo.state.grasps.items.length > 0", timeout=60_000)
        pts, cols = cloud_from_frame(rig.user_camera.capture(), 30_000, np.random.default_rng(0))
        bridge.publish_cloud(messages.cloud_frame(pts, cols))
        page.wait_for_function("teleo.stats.cloudPoints > 8000", timeout=30_000)
        # near the default head pose: the panel on the left, the robot and the grasps ahead
        page.evaluate("xrEmulator.lookFrom(xrDevice, [-0.25, 1.6, 0.25], [0.0, 1.0, -0.7])")
        set_controller(page, "right", [0.2, 1.1, -0.45])
        set_controller(page, "left", [-0.15, 1.15, -0.35])
        wait_frames(page, 5)
        save_shot(page, out / "webxr.png")
    finally:
        bridge.stop()
        rig.close()


def main(cfg: ShotsConfig) -> None:
    exe = chromium_path()
    if exe is None:
        raise SystemExit("screenshots: Debian chromium not found (apt-get install -y chromium)")
    cfg.out.mkdir(parents=True, exist_ok=True)
    with headless_chromium(exe) as browser:
        if cfg.operator:
            operator_shot(browser, cfg.out, cfg.seed)
        if cfg.headset:
            headset_shot(browser, cfg.out, cfg.seed)


if __name__ == "__main__":
    main(tyro.cli(ShotsConfig))

"""``webteleop``: the operator app. With no hardware it builds a tabletop on the MuJoCo twin,
starts the viser server and prints the URL (and the access token when it listens beyond
loopback). Ctrl-C stops the arm and the server and frees the port.

    webteleop                                  # http://localhost:8080, twin, 5 objects
    webteleop --demos ~/demos --seed 3 --num-objects 8
    webteleop --host 0.0.0.0 --port 8443       # prints a token to enter in the browser
"""

from __future__ import annotations

import signal
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import tyro

from webteleop.control import needs_token, new_token


@dataclass(frozen=True)
class WebteleopConfig:
    """Start the teleoperation web app on the MuJoCo twin.

    Attributes:
        host: address to bind; anything but 127.0.0.1/localhost requires a token in the browser.
        port: TCP port of the web server.
        demos: demonstration library folder (created if missing); None keeps them in memory.
        seed: tabletop scene seed.
        num_objects: objects on the table.
        cloud_hz: point-cloud refresh rate (Hz).
        max_points: points per cloud update (downsampled).
        realtime: run the twin's physics no faster than wall-clock time.
    """

    host: str = "127.0.0.1"
    port: int = 8080
    demos: Path | None = None
    seed: int = 0
    num_objects: int = 5
    cloud_hz: float = 4.0
    max_points: int = 50_000
    realtime: bool = True


def run(cfg: WebteleopConfig, stop_event: threading.Event | None = None) -> None:
    """Build the twin, serve until ``stop_event`` is set (or SIGINT/SIGTERM), shut down."""
    from webteleop.app import AppConfig, TeleopApp
    from webteleop.wiring import build_twin_rig, session_for

    token = new_token() if needs_token(cfg.host) else None
    print(f"webteleop: building the twin (seed {cfg.seed}, {cfg.num_objects} objects) ...",
          flush=True)
    rig = build_twin_rig(cfg.seed, cfg.num_objects, cfg.demos, realtime=cfg.realtime)
    session = session_for(rig, token)
    app = TeleopApp(session, rig.user_camera, rig.wrist_camera,
                    AppConfig(host=cfg.host, port=cfg.port, cloud_hz=cfg.cloud_hz,
                              max_points=cfg.max_points))
    print(f"webteleop: open {app.url}", flush=True)
    if token is not None:
        print(f"webteleop: access token (enter it in the panel before taking control): {token}",
              flush=True)
    done = stop_event or threading.Event()
    if threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, lambda *_: done.set())
    try:
        while not done.wait(0.5):
            pass
    finally:
        print("webteleop: stopping", flush=True)
        session.stop(why="server shutting down")
        session.wait_idle(5.0)
        app.stop()
        rig.close()


def main(argv: Sequence[str] | None = None) -> None:
    run(tyro.cli(WebteleopConfig, args=argv))


if __name__ == "__main__":
    main()

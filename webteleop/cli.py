"""``webteleop``: the operator app. With no hardware it builds a tabletop on the MuJoCo twin,
starts the viser server and prints the URL (and the access token when it listens beyond
loopback). Ctrl-C stops the arm and the server and frees the port.

    webteleop                                  # http://localhost:8080, twin, 5 objects
    webteleop --demos ~/demos --seed 3 --num-objects 8
    webteleop --host 0.0.0.0 --port 8080 --xr-self-signed   # token + HTTPS headset page
    webteleop --robot-server tcp/10.0.0.2:7447 --grasp-service tcp/10.0.0.5:7448

The headset (WebXR) page is served by the same process on ``--xr-port`` (see docs/webxr.md).
"""

from __future__ import annotations

import logging
import signal
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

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
        xr_port: port of the WebXR headset page and its websocket (None = no headset page).
        xr_cert / xr_key: TLS certificate and key (PEM) for the headset page (WebXR needs a
            secure context beyond localhost).
        xr_self_signed: generate a self-signed certificate (needs the ``openssl`` CLI).
        robot_server: Zenoh endpoint of a robot server (e.g. ``tcp/10.0.0.2:7447``): drive its
            arm and cameras instead of an in-process twin.
        grasp_service: Zenoh endpoint of a remote grasp service; None = detection in process.
    """

    host: str = "127.0.0.1"
    port: int = 8080
    demos: Path | None = None
    seed: int = 0
    num_objects: int = 5
    cloud_hz: float = 4.0
    max_points: int = 50_000
    realtime: bool = True
    xr_port: int | None = 8443
    xr_cert: Path | None = None
    xr_key: Path | None = None
    xr_self_signed: bool = False
    robot_server: str | None = None
    grasp_service: str | None = None


def run(cfg: WebteleopConfig, stop_event: threading.Event | None = None) -> None:
    """Build the twin, serve until ``stop_event`` is set (or SIGINT/SIGTERM), shut down."""
    from webteleop.app import AppConfig, TeleopApp
    from webteleop.wiring import build_twin_rig, session_for

    token = new_token() if needs_token(cfg.host) else None
    rig: Any
    if cfg.robot_server is not None:
        from webteleop.remote import build_remote_rig

        print(f"webteleop: connecting to the robot server at {cfg.robot_server} ...", flush=True)
        rig = build_remote_rig(cfg.robot_server, cfg.grasp_service, cfg.demos)
    else:
        print(f"webteleop: building the twin (seed {cfg.seed}, {cfg.num_objects} objects) ...",
              flush=True)
        rig = build_twin_rig(cfg.seed, cfg.num_objects, cfg.demos, realtime=cfg.realtime)
        if cfg.grasp_service is not None:
            from grasping.service import RemoteGraspService
            from webteleop.remote import remote_searcher

            rig.searcher = remote_searcher(RemoteGraspService(cfg.grasp_service))
    session = session_for(rig, token)
    # One user-camera capture serves both the viser cloud and the headset cloud.
    cloud_camera = None
    if rig.user_camera is not None:
        from webteleop.xr.shared_camera import SharedCamera

        cloud_camera = SharedCamera(rig.user_camera, 0.25)
    app = TeleopApp(session, cloud_camera, rig.wrist_camera,
                    AppConfig(host=cfg.host, port=cfg.port, cloud_hz=cfg.cloud_hz,
                              max_points=cfg.max_points))
    xr = None
    xr_missing = None
    if cfg.xr_port is not None:
        from webteleop.xr import files, start_bridge

        if files.vendor_installed():
            xr = start_bridge(session, cfg.host, cfg.xr_port, cloud_camera=cloud_camera,
                              cert=cfg.xr_cert, key=cfg.xr_key, self_signed=cfg.xr_self_signed,
                              max_points=min(cfg.max_points, 30_000))
        else:  # never advertise a page that would answer 503
            xr_missing = (f"webteleop: headset (WebXR) page not served: its packages are not "
                          f"installed ({files.STATIC_DIR / 'node_modules'} is missing); run "
                          f"`cd {files.STATIC_DIR} && npm ci` and restart")
    banner(app.port, cfg.host, token, xr, xr_missing)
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
        if xr is not None:
            xr.stop()
        app.stop()
        rig.close()


def banner(port: int, host: str, token: str | None, xr: Any, xr_missing: str | None) -> None:
    """Print the addresses to open (each interface's for a wildcard binding, never
    ``0.0.0.0``), the headset page (or why there is none) and the access token."""
    from webteleop.netaddr import reachable_urls

    for url in reachable_urls(host, port):
        print(f"webteleop: open {url}", flush=True)
    if xr is not None:
        scheme = "https" if getattr(xr, "ssl", None) else "http"
        for url in reachable_urls(host, xr.port, scheme, "/xr/"):
            print(f"webteleop: headset (WebXR) page {url}", flush=True)
    elif xr_missing:
        print(xr_missing, flush=True)
    if token is not None:
        print(f"webteleop: access token (enter it in the panel before taking control): {token}",
              flush=True)


def main(argv: Sequence[str] | None = None) -> None:
    logging.basicConfig(level=logging.WARNING, format="%(asctime)s %(name)s %(message)s")
    logging.getLogger("webteleop").setLevel(logging.INFO)  # every action, who asked, the result
    run(tyro.cli(WebteleopConfig, args=argv))


if __name__ == "__main__":
    main()

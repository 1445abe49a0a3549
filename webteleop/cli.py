"""``webteleop``: the operator app. With no hardware it builds a tabletop on the MuJoCo twin,
starts the viser server and prints the URL (and the access token when it listens beyond
loopback). Ctrl-C stops the arm and the server and frees the port.

    webteleop                                  # http://localhost:8080, twin, 5 objects
    webteleop --demos ~/demos --seed 3 --num-objects 8
    webteleop --xr                             # also the headset page on :8443
    webteleop --host 0.0.0.0 --xr-self-signed  # token + HTTPS headset page
    webteleop --robot-server tcp/10.0.0.2:7447 --grasp-service tcp/10.0.0.5:7448

The headset (WebXR) page is served by the same process when asked for (``--xr``, or any other
``--xr-*`` option; see docs/webxr.md). Every port is chosen the same way: the one asked for, or
the next free one when another program holds it; the banner prints the addresses in use.
"""

from __future__ import annotations

import logging
import signal
import sys
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Sequence

import tyro

from grasping.demos.engine import EngineConfig
from teleograsp.core.errors import TeleograspError
from webteleop.control import needs_token, new_token


@dataclass(frozen=True)
class WebteleopConfig:
    """Start the teleoperation web app on the MuJoCo twin.

    Attributes:
        host: address to bind; anything but 127.0.0.1/localhost requires a token in the browser.
        port: TCP port of the web server (taken: the next free one).
        demos: demonstration library folder (created if missing); None keeps them in memory.
        seed: tabletop scene seed.
        num_objects: objects on the table.
        cloud_hz: point-cloud refresh rate (Hz).
        max_points: points per cloud update (downsampled).
        realtime: run the twin's physics no faster than wall-clock time.
        xr: also serve the WebXR headset page (implied by any other ``xr_*`` option).
        xr_port: port of the headset page and its websocket (None: 8443; taken: the next free
            one).
        xr_cert: TLS certificate (PEM) for the headset page (WebXR needs a secure context
            beyond localhost).
        xr_key: the certificate's private key (PEM).
        xr_self_signed: generate a self-signed certificate (needs the ``openssl`` CLI).
        robot_server: Zenoh endpoint of a robot server (e.g. ``tcp/10.0.0.2:7447``): drive its
            arm and cameras instead of an in-process twin.
        grasp_service: Zenoh endpoint of a remote grasp service; None = detection in process.
        calibration: a cell calibration file (``teleograsp-calibrate``): the session's safety
            workspace takes its table plane. None = the twin's constants.
        user_camera: with ``--robot-server``: the server's camera shown as the scene cloud
            (``user``: the fixed camera, ``none``: the wrist camera only).
        allow_origin: web origins (``scheme://host[:port]``) besides the app's own pages whose
            websockets may connect (e.g. a reverse proxy's address); any other ``Origin`` is
            refused.
        engine: the grasp engine's settings in this process (``--engine.detection.*``,
            ``--engine.analysis.*``; with ``--robot-server`` and no grasp service its
            detection settings); a ``--grasp-service`` uses its own.
    """

    host: str = "127.0.0.1"
    port: int = 8080
    demos: Path | None = None
    seed: int = 0
    num_objects: int = 5
    cloud_hz: float = 4.0
    max_points: int = 50_000
    realtime: bool = True
    xr: bool = False
    xr_port: int | None = None
    xr_cert: Path | None = None
    xr_key: Path | None = None
    xr_self_signed: bool = False
    robot_server: str | None = None
    grasp_service: str | None = None
    calibration: Path | None = None
    user_camera: str = "user"
    allow_origin: tuple[str, ...] = ()
    engine: Annotated[EngineConfig, tyro.conf.AvoidSubcommands] = EngineConfig()


XR_PORT = 8443
"""The headset page's port when ``--xr`` is given without ``--xr-port``."""


def wants_xr(cfg: WebteleopConfig) -> bool:
    """Whether ``cfg`` asks for the headset page (``--xr`` or any other headset option)."""
    return (cfg.xr or cfg.xr_port is not None or cfg.xr_self_signed or cfg.xr_cert is not None
            or cfg.xr_key is not None)


def banner(app_url: str, app_ports: tuple[int, int], xr_url: str | None = None,
           xr_ports: tuple[int, int] = (XR_PORT, XR_PORT), *, host: str = "127.0.0.1",
           xr_missing: str | None = None) -> list[str]:
    """The start-up lines: one per server, its address, and which port was asked for when a
    taken one moved. ``*_ports`` = (asked for, in use). A wildcard ``host`` (``0.0.0.0``) adds
    the same URL at each other interface's address (never ``0.0.0.0`` itself); ``xr_missing``
    says why there is no headset page when one was asked for."""
    from webteleop.addresses import other_urls

    def moved(ports: tuple[int, int]) -> str:
        asked, used = ports
        return "" if asked in (0, used) else f"  (port {asked} is taken)"

    lines = [f"open {app_url}{moved(app_ports)}"]
    lines += [f"  also {u}" for u in other_urls(app_url, host)]
    if xr_url is not None:
        lines.append(f"headset (WebXR) page {xr_url}{moved(xr_ports)}")
        lines += [f"  also {u}" for u in other_urls(xr_url, host)]
    elif xr_missing:
        lines.append(xr_missing)
    return lines


def run(cfg: WebteleopConfig, stop_event: threading.Event | None = None) -> None:
    """Build the twin, serve until ``stop_event`` is set (or SIGINT/SIGTERM), shut down."""
    from robots.cell_calibration import load_calibration
    from webteleop.app import AppConfig, TeleopApp
    from webteleop.state import SessionConfig
    from webteleop.wiring import build_twin_rig, session_for

    token = new_token() if needs_token(cfg.host) else None
    session_config = None
    if cfg.calibration is not None:
        try:
            cal = load_calibration(cfg.calibration)
        except TeleograspError as e:  # the message names the file and the field
            raise SystemExit(f"webteleop: {e}") from None
        session_config = SessionConfig(workspace=cal.workspace())
    rig: Any
    if cfg.robot_server is not None:
        from webteleop.remote import build_remote_rig

        print(f"webteleop: connecting to the robot server at {cfg.robot_server} ...", flush=True)
        rig = build_remote_rig(cfg.robot_server, cfg.grasp_service, cfg.demos,
                               user_camera=None if cfg.user_camera == "none" else cfg.user_camera,
                               detection=cfg.engine.detection)
    else:
        print(f"webteleop: building the twin (seed {cfg.seed}, {cfg.num_objects} objects) ...",
              flush=True)
        rig = build_twin_rig(cfg.seed, cfg.num_objects, cfg.demos, realtime=cfg.realtime,
                             engine=cfg.engine)
        if cfg.grasp_service is not None:
            from grasping.service import RemoteGraspService
            from webteleop.remote import remote_searcher

            rig.searcher = remote_searcher(RemoteGraspService(cfg.grasp_service))
    session = session_for(rig, token, session_config)
    # One user-camera capture serves both the viser cloud and the headset cloud.
    cloud_camera = None
    if rig.user_camera is not None:
        from webteleop.xr.shared_camera import SharedCamera

        cloud_camera = SharedCamera(rig.user_camera, 0.25)
    app = TeleopApp(session, cloud_camera, rig.wrist_camera,
                    AppConfig(host=cfg.host, port=cfg.port, cloud_hz=cfg.cloud_hz,
                              max_points=cfg.max_points, allow_origins=cfg.allow_origin))
    xr = None
    xr_port = XR_PORT if cfg.xr_port is None else cfg.xr_port
    xr_missing = None
    if wants_xr(cfg):
        from webteleop.xr import files, start_bridge

        if not files.vendor_installed():  # never advertise a page that would answer 503
            xr_missing = (f"headset (WebXR) page not served: its packages are not installed "
                          f"({files.STATIC_DIR / 'node_modules'} is missing); run "
                          f"`cd {files.STATIC_DIR} && npm ci` and restart")
        else:
            try:
                xr = start_bridge(session, cfg.host, xr_port, cloud_camera=cloud_camera,
                                  cert=cfg.xr_cert, key=cfg.xr_key,
                                  self_signed=cfg.xr_self_signed,
                                  max_points=min(cfg.max_points, 30_000),
                                  allow_origins=cfg.allow_origin)
            except BaseException:
                app.stop()
                rig.close()
                raise
    for line in banner(app.url, (cfg.port, app.port), None if xr is None else xr.url,
                       (xr_port, 0 if xr is None else xr.port), host=cfg.host,
                       xr_missing=xr_missing):
        print(f"webteleop: {line}", flush=True)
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
        if xr is not None:
            xr.stop()
        app.stop()
        rig.close()


def main(argv: Sequence[str] | None = None) -> None:
    from teleograsp.core.display import use_egl_without_display
    from teleograsp.core.text import printable

    use_egl_without_display()
    cfg = tyro.cli(WebteleopConfig, args=argv, prog="webteleop")
    logging.basicConfig(level=logging.WARNING, format="%(asctime)s %(name)s %(message)s")
    logging.getLogger("webteleop").setLevel(logging.INFO)  # every action, who asked, the result
    try:
        run(cfg)
    except TeleograspError as e:  # a bad library folder, a taken port, a bad --allow-origin
        print(f"webteleop: error: {printable(e, 600)}", file=sys.stderr)
        raise SystemExit(2) from None


if __name__ == "__main__":
    main()

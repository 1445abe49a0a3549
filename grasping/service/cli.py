"""``python -m grasping.service``: run the grasp service.

    python -m grasping.service --listen tcp/0.0.0.0:7448 --key-file ~/.teleograsp.key
    python -m grasping.service --handler engine --demos ~/demos            # the GraspEngine
    python -m grasping.service --handler engine --calibration cell.json   # a calibrated cell
    python -m grasping.service --handler mypkg.grasps:make_handler          # your own
"""

from __future__ import annotations

import logging
import signal
import sys
from dataclasses import dataclass
from typing import Annotated

import tyro

from grasping.demos.engine import EngineConfig
from grasping.service.handlers import load_handler
from grasping.service.service import GraspService, GraspServiceConfig
from teleograsp.core.errors import TeleograspError


@dataclass
class GraspServiceCli:
    """Answer grasp requests (RGB-D frames) with grasps over Zenoh."""

    listen: str = "tcp/127.0.0.1:7448"
    """Zenoh endpoint to listen on."""
    handler: str = "perception"
    """'perception' (segmentation + initial grasps), 'engine' (demonstrations) or
    'module:callable'."""
    demos: str | None = None
    """Demonstration library folder for the 'engine' handler (None: in memory). Either way the
    operator's app sends each demonstration it saves (webteleop --grasp-service)."""
    calibration: str | None = None
    """A cell calibration file (teleograsp-calibrate) for the 'engine' handler: the wrist
    camera's mount and the table plane (None: the twin's constants)."""
    name: str = "default"
    """The service's name in the key expressions."""
    key_file: str | None = None
    """Shared-key file; required to listen beyond loopback (clients find it through
    $TELEOGRASP_ZENOH_KEY_FILE)."""
    engine: Annotated[EngineConfig, tyro.conf.AvoidSubcommands] = EngineConfig()
    """The 'engine' handler's settings (--engine.detection.*, --engine.analysis.*); the
    'perception' handler takes the detection settings; a calibration's table plane replaces
    --engine.analysis.table-z."""


def main(argv: list[str] | None = None) -> int:
    cli = tyro.cli(GraspServiceCli, args=argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(message)s")
    try:
        service = GraspService(load_handler(cli.handler, cli.demos, cli.calibration,
                                            cli.engine),
                               GraspServiceConfig(listen=cli.listen, name=cli.name,
                                                  key_file=cli.key_file),
                               handler_name=cli.handler)
        service.start()
    except TeleograspError as e:
        print(f"grasp service: {e}", file=sys.stderr)
        return 1
    signal.signal(signal.SIGTERM, lambda *_: service._stop.set())
    print(f"grasp service ready on {cli.listen} (handler {cli.handler})", flush=True)
    try:
        service.serve_forever()
    except KeyboardInterrupt:
        pass
    return 0

"""The web app over the distributed deployment: the robot server's arm and cameras and the remote
grasp service, in the place of the in-process twin (``webteleop --robot-server ... --grasp-service
...``). The session, the panel and the app are unchanged: they get the same ports.

    rig = build_remote_rig("tcp/10.0.0.2:7447", "tcp/10.0.0.5:7448", demos_dir)
    session = session_for(rig, token)                      # webteleop.wiring.session_for
    app = TeleopApp(session, rig.user_camera, rig.wrist_camera, app_config)
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from grasping.service import RemoteGraspService
from robots.server import RemoteArm, RemoteCamera
from teleograsp.core.frame import RGBDFrame
from teleograsp.core.grasp import Grasp
from webteleop.demo_store import LibraryDemoStore
from webteleop.ports import Searcher, SearchResult


def remote_searcher(service: RemoteGraspService) -> Searcher:
    """Search through the grasp service: its detections (masks, key points, initial grasps) and
    grasps, each grasp's ``object_id`` = its detection's index. A service that does not answer
    raises ``ServiceUnavailableError`` (the session reports it; the arm is not moved)."""

    def search(frame: RGBDFrame, q: NDArray[np.float64]) -> SearchResult:
        reply = service.request(frame, q=np.asarray(q, dtype=np.float64))
        index = {d.object_id: i for i, d in enumerate(reply.detections)}
        grasps = []
        for g in reply.grasps:
            i = index.get(g.object_id, g.object_id)
            grasps.append(g if i == g.object_id else
                          Grasp(g.T_world_tcp, g.width, g.score, i, g.provenance, dict(g.info)))
        return SearchResult(list(reply.detections), grasps, reply.reason,
                            {**reply.timings, "round_trip": reply.round_trip_s})
    return search


@dataclass
class RemoteRig:
    """The parts of a session over a robot server and a grasp service (same attributes as
    ``webteleop.wiring.TwinRig`` that the session and the app use)."""

    arm: RemoteArm
    kinematics: Any
    wrist_camera: RemoteCamera
    user_camera: RemoteCamera | None
    searcher: Searcher
    demos: LibraryDemoStore
    grasp_service: RemoteGraspService | None

    def close(self) -> None:
        """Stop the arm, then close every connection."""
        try:
            self.arm.stop()
        finally:
            self.arm.disconnect()
            self.wrist_camera.disconnect()
            if self.user_camera is not None:
                self.user_camera.disconnect()
            if self.grasp_service is not None:
                self.grasp_service.close()


def build_remote_rig(robot_server: str, grasp_service: str | None = None,
                     demos_dir: Path | None = None, timeout: float = 5.0,
                     user_camera: str | None = "user") -> RemoteRig:
    """Connect to a robot server (and a grasp service; None = detection in this process).

    ``user_camera`` names the server's camera that gives the operator's scene cloud: ``user``
    (the twin's fixed camera, or on the real rig the second RealSense that ``teleograsp-robot-
    server --real --user-camera-serial ...`` serves, placed by the calibration), another served
    camera, or None for the wrist camera only. A server without that camera is not an error.

    Raises:
        ServiceUnavailableError: the robot server does not answer within ``timeout`` s. A grasp
            service that is down is not fatal here: Search reports it when pressed.
    """
    from robots.xarm6.kinematics import XArm6Kinematics
    from webteleop.search import detect_searcher

    arm = RemoteArm(robot_server, timeout=timeout)
    arm.connect()
    wrist = RemoteCamera(robot_server, camera="wrist", timeout=timeout)
    wrist.connect()
    user = None
    if user_camera is not None:
        user = RemoteCamera(robot_server, camera=user_camera, timeout=timeout)
        user.connect()
        try:
            user.capture()
        except Exception:  # the server has no such camera (a real rig without a second one)
            user.disconnect()
            user = None
    service = None
    if grasp_service is not None:
        service = RemoteGraspService(grasp_service, timeout=max(timeout, 10.0))
        searcher = remote_searcher(service)
    else:
        searcher = detect_searcher()
    return RemoteRig(arm, XArm6Kinematics(), wrist, user, searcher, LibraryDemoStore(demos_dir),
                     service)

"""The web app over the distributed deployment: the robot server's arm and cameras and the remote
grasp service, in the place of the in-process twin (``webteleop --robot-server ... --grasp-service
...``). The session, the panel and the app are unchanged: they get the same ports.

    rig = build_remote_rig("tcp/10.0.0.2:7447", "tcp/10.0.0.5:7448", demos_dir)
    session = session_for(rig, token)                      # webteleop.wiring.session_for
    app = TeleopApp(session, rig.user_camera, rig.wrist_camera, app_config)
"""

from __future__ import annotations

import logging
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from grasping.demos import DemoLibrary
from grasping.perception.detect import DetectionConfig
from grasping.service import RemoteGraspService
from robots.server import RemoteArm, RemoteCamera
from teleograsp.core.errors import InvalidInputError, TeleograspError
from teleograsp.core.frame import RGBDFrame
from webteleop.demo_store import LibraryDemoStore
from webteleop.ports import DemoDraft, Searcher, SearchResult

log = logging.getLogger(__name__)


class ServiceDemoStore(LibraryDemoStore):
    """The operator's demonstration library, mirrored into the grasp service's engine.

    The operator's side owns the library (``--demos DIR``, else memory): a demonstration saved in
    the app is stored here first, then sent to the service with its id and checksum
    (:meth:`RemoteGraspService.add_demo`), so the next Search already uses it. Delete removes it
    there too. :meth:`sync` (after every edit and before every Search) sends what the service
    lacks and removes what this side deleted, so a service that was down or restarted catches
    up; a service that cannot be reached never loses a demonstration here (it is only logged).
    Demonstrations the service held before are left alone.
    """

    def __init__(self, library: DemoLibrary | str | Path | None,
                 service: RemoteGraspService) -> None:
        super().__init__(library)
        self.service = service
        self._sent: set[str] = set()
        self._sync_lock = threading.Lock()
        self.last_sync_error: str | None = None
        self.service_keeps_demos = True  # False once it says its handler keeps none

    def add(self, draft: DemoDraft) -> str:
        demo_id = super().add(draft)
        self.sync()
        return demo_id

    def remove(self, name: str) -> None:
        super().remove(name)
        self.sync()

    def sync(self) -> bool:
        """Bring the service's library up to this one; False (and ``last_sync_error``) when the
        service could not be reached or refused (the reason is logged)."""
        with self._sync_lock:
            if not self.service_keeps_demos:
                return False
            try:
                remote = set(self.service.demo_ids())
                with self._lock:
                    local = {d.demo_id: d for d in self.library.list() if d.demo_id}
                for demo_id in sorted(local.keys() - remote):
                    self.service.add_demo(local[demo_id])
                    log.info("demonstration %s sent to the grasp service", demo_id)
                self._sent |= local.keys()
                for demo_id in sorted((self._sent - local.keys()) & remote):
                    self.service.remove_demo(demo_id)
                self._sent &= local.keys()
            except InvalidInputError as e:  # e.g. a 'perception' service: no library there
                self.service_keeps_demos = False
                self.last_sync_error = str(e)
                log.warning("demonstrations stay on this side: %s", e)
                return False
            except TeleograspError as e:
                self.last_sync_error = str(e)
                log.warning("demonstrations not synchronised with the grasp service: %s", e)
                return False
            self.last_sync_error = None
            return True


def remote_searcher(service: RemoteGraspService,
                    demos: ServiceDemoStore | None = None) -> Searcher:
    """Search through the grasp service: its detections (masks, key points, initial grasps) and
    grasps, each grasp's ``object_id`` = its detection's index. A service that does not answer
    raises ``ServiceUnavailableError`` (the session reports it; the arm is not moved).
    ``demos``: the operator's library, synchronised into the service before each request."""

    def search(frame: RGBDFrame, q: NDArray[np.float64]) -> SearchResult:
        if demos is not None:
            demos.sync()
        reply = service.request(frame, q=np.asarray(q, dtype=np.float64))
        index = {d.object_id: i for i, d in enumerate(reply.detections)}
        grasps = [g.with_(object_id=index.get(g.object_id, g.object_id)) for g in reply.grasps]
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
    demos: LibraryDemoStore  # a ServiceDemoStore with a grasp service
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
                     user_camera: str | None = "user",
                     detection: DetectionConfig | None = None) -> RemoteRig:
    """Connect to a robot server (and a grasp service; None = detection in this process).

    ``user_camera`` names the server's camera that gives the operator's scene cloud: ``user``
    (the twin's fixed camera, or on the real rig the second RealSense that ``teleograsp-robot-
    server --real --user-camera-serial ...`` serves, placed by the calibration), another served
    camera, or None for the wrist camera only. A server without that camera is not an error.
    ``detection``: the in-process detection's settings (``webteleop --engine.detection.*``;
    None: the defaults); a grasp service uses its own.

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
    demos: LibraryDemoStore
    if grasp_service is not None:
        service = RemoteGraspService(grasp_service, timeout=max(timeout, 10.0))
        demos = ServiceDemoStore(demos_dir, service)
        searcher = remote_searcher(service, demos)
    else:
        demos = LibraryDemoStore(demos_dir)
        searcher = detect_searcher()
        if detection is not None:
            from grasping.perception.detect import detect

            settings = detection
            searcher = detect_searcher(lambda frame: detect(frame, None, settings))
    return RemoteRig(arm, XArm6Kinematics(), wrist, user, searcher, demos, service)

"""``RemoteGraspService``: the grasp service as a local callable ``frame -> list[Grasp]``.

    grasp_fn = RemoteGraspService("tcp/10.0.0.5:7448")
    grasps = grasp_fn(frame)            # same shape as an in-process handler

No answer within ``timeout`` raises :class:`~teleograsp.core.errors.ServiceUnavailableError` with
the endpoint in the message; nothing else happens (the caller's arm is never touched here).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from grasping.perception.detect import Detection
from grasping.service.detections import decode_detections
from robots.server import codec
from robots.server.transport import check_endpoint, grasp_key, open_session, request
from teleograsp.core.errors import ServiceUnavailableError
from teleograsp.core.frame import RGBDFrame
from teleograsp.core.grasp import Grasp

if TYPE_CHECKING:
    from grasping.demos import Demonstration


@dataclass(frozen=True)
class GraspReply:
    """Grasps from the service plus its details (handler info, service timings, round trip)."""

    grasps: list[Grasp]
    info: dict[str, Any] = field(default_factory=dict)
    round_trip_s: float = 0.0
    detections: list[Detection] = field(default_factory=list)

    @property
    def reason(self) -> str | None:
        """Why nothing was found (the handler's ``reason``), if it said."""
        return self.info.get("info", {}).get("reason")

    @property
    def timings(self) -> dict[str, float]:
        """The handler's stage timings (s), when it reported them."""
        ms = self.info.get("info", {}).get("timings_ms", {}) or {}
        return {k: float(v) / 1000.0 for k, v in ms.items()}


class RemoteGraspService:
    """Client of a grasp service.

    Args:
        endpoint: the service's Zenoh endpoint, e.g. ``tcp/127.0.0.1:7448``.
        name: the service's name.
        timeout: seconds a request may take (the handler's run time included).
        depth_codec, compress: how frames travel (see :mod:`robots.server.codec`).
        session: an open Zenoh session to reuse (else one is opened on first use).
    """

    def __init__(self, endpoint: str, name: str = "default", timeout: float = 10.0,
                 depth_codec: str = "u16", compress: str = "none", session: Any = None) -> None:
        self.endpoint = check_endpoint(endpoint)
        self.name = name
        self.timeout = float(timeout)
        self.depth_codec, self.compress = depth_codec, compress
        self._session = session
        self._own = session is None

    def connect(self, timeout: float | None = None) -> dict[str, Any]:
        """Open the session and wait until the service answers a ping; returns its info."""
        if self._session is None:
            self._session = open_session(connect=[self.endpoint])
        wait = self.timeout if timeout is None else float(timeout)
        deadline = time.monotonic() + wait
        while True:
            try:
                return self.ping(min(1.0, wait))
            except ServiceUnavailableError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.05)

    def close(self) -> None:
        if self._own and self._session is not None:
            self._session.close()
        self._session = None

    def _call(self, leaf: str, payload: bytes, timeout: float) -> tuple[dict, dict]:
        if self._session is None:
            self._session = open_session(connect=[self.endpoint])
        key = grasp_key(self.name).replace("/request", f"/{leaf}")
        return request(self._session, key, payload, timeout, "grasp service", self.endpoint)

    def ping(self, timeout: float = 1.0) -> dict[str, Any]:
        return self._call("ping", b"", timeout)[0]

    def request(self, frame: RGBDFrame, q: Any = None) -> GraspReply:
        """Send ``frame`` (and the arm's joints ``q`` (6,) at capture, for the engine); the
        service's grasps in the handler's order, and its detections."""
        extra = {} if q is None else {"q": np.asarray(q, dtype=np.float64).tolist()}
        payload = codec.encode_frame(frame, self.depth_codec, self.compress,
                                     _timeout=self.timeout, **extra)
        t0 = time.perf_counter()
        header, arrays = self._call("request", payload, self.timeout)
        rtt = time.perf_counter() - t0
        grasps = [codec.grasp_from_dict(d) for d in header.get("grasps", [])]
        dets = decode_detections(header.get("detections", []), arrays)
        info = {k: v for k, v in header.items() if k not in ("grasps", "ok", "detections")}
        return GraspReply(grasps, info, rtt, dets)

    def __call__(self, frame: RGBDFrame) -> list[Grasp]:
        return self.request(frame).grasps

    # --- the service's demonstration library (the engine's) --------------------------------
    def demo_ids(self) -> list[str]:
        """The ids of the demonstrations the service's engine uses.

        Raises:
            InvalidInputError: the service's handler keeps no demonstrations.
            ServiceUnavailableError: the service does not answer.
        """
        header, _ = self._call("demos/list", codec.pack({"_timeout": self.timeout}),
                               self.timeout)
        return [str(d["demo_id"]) for d in header.get("demos", [])]

    def add_demo(self, demo: Demonstration) -> bool:
        """Send a stored demonstration (with its id and checksum); True if the service did not
        hold it yet. The service checks it as it checks a file and keeps it under its id."""
        from grasping.demos.storage import demo_to_message

        meta, data = demo_to_message(demo)
        payload = codec.pack({"meta": meta, "_timeout": self.timeout},
                             {"arrays": np.frombuffer(data, dtype=np.uint8)})
        return bool(self._call("demos/add", payload, self.timeout)[0].get("added"))

    def remove_demo(self, demo_id: str) -> bool:
        """Remove a demonstration from the service's library; True if it held it."""
        payload = codec.pack({"demo_id": demo_id, "_timeout": self.timeout})
        return bool(self._call("demos/remove", payload, self.timeout)[0].get("removed"))

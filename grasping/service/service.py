"""The grasp service: answers grasp requests (an RGB-D frame) with grasps, over Zenoh.

It runs wherever the compute is (the robot computer, or a GPU box when the robot's is too weak,
as in the paper): segmentation, the encoder and the engine all live behind one handler.
Requests are served one at a time on one worker (models are not re-entrant); a ``ping``
queryable reports the handler and the number of requests served.
"""

from __future__ import annotations

import inspect
import logging
import threading
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from grasping.service.detections import encode_detections
from grasping.service.handlers import GraspHandler, extract_detections, normalize_result
from robots.server import codec
from robots.server.transport import Lane, Queryables, Server, grasp_key, open_server
from teleograsp.core.errors import InvalidInputError

log = logging.getLogger(__name__)

LANES: dict[str, Lane] = {
    "grasp": Lane(max_bytes=32 << 20, max_pending=4, max_wait_s=30.0),
    "demos": Lane(max_bytes=64 << 20, max_pending=8, max_wait_s=30.0),
    "ping": Lane(max_bytes=4 << 10, max_pending=16),
}
"""The grasp service's lanes: requests carry a frame (up to 32 MiB, also after
decompression); a demonstration (its stored form, up to 64 MiB) travels on its own lane; a ping
is tiny and never waits behind a request."""


@dataclass(frozen=True)
class GraspServiceConfig:
    """Settings of :class:`GraspService`.

    Attributes:
        listen: Zenoh endpoint to listen on.
        name: the service's name in the key expressions.
        key_file: the shared-key file (None: ``$TELEOGRASP_ZENOH_KEY_FILE``, else no key,
            allowed only on loopback).
    """

    listen: str = "tcp/127.0.0.1:7448"
    name: str = "default"
    key_file: str | None = None


class GraspService(Server):
    """Serve ``handler(frame)`` on ``teleograsp/grasp/<name>/request``.

    A handler that keeps a demonstration library (``handler.library``, a
    :class:`~grasping.demos.DemoLibrary`: the engine's) also serves ``.../demos/list``,
    ``.../demos/add`` and ``.../demos/remove``, so the operator's demonstrations reach it as
    they are saved (:class:`~grasping.service.RemoteGraspService.add_demo`). A received
    demonstration is checked like a file read from disk (format, version, checksum, contents)
    and kept under its own id; the library (a folder with ``--demos DIR``) stores it.
    """

    def __init__(self, handler: GraspHandler, config: GraspServiceConfig | None = None,
                 handler_name: str = "") -> None:
        self.handler = handler
        self.config = config or GraspServiceConfig()
        self.handler_name = handler_name or getattr(handler, "__name__", type(handler).__name__)
        try:
            self._takes_q = "q" in inspect.signature(handler).parameters
        except (TypeError, ValueError):
            self._takes_q = False
        self._session: Any = None
        self._queryables: Queryables | None = None
        self._stop = threading.Event()
        self._lock = threading.Lock()  # the handler and library edits, one at a time
        self.requests_served = 0
        self.library = getattr(handler, "library", None)

    def start(self) -> None:
        cfg = self.config
        self._session, q = open_server(cfg.listen, cfg.key_file, "grasp service", LANES)
        self._queryables = q
        key = grasp_key(cfg.name)
        q.serve(key, self._answer, lane="grasp")
        q.serve(key.replace("/request", "/ping"), self._ping, lane="ping")
        for leaf, fn in (("list", self._demo_list), ("add", self._demo_add),
                         ("remove", self._demo_remove)):
            q.serve(key.replace("/request", f"/demos/{leaf}"), fn, lane="demos")

    def close(self) -> None:
        self._stop.set()
        if self._queryables is not None:
            self._queryables.close()
        if self._session is not None:
            self._session.close()
        self._session, self._queryables = None, None

    def _ping(self, header: dict, arrays: dict) -> bytes:
        return codec.ok(handler=self.handler_name, requests_served=self.requests_served,
                        demos=None if self.library is None else len(self.library))

    def _demo_library(self) -> Any:
        if self.library is None:
            raise InvalidInputError(f"the grasp service's handler {self.handler_name!r} keeps no "
                                    "demonstrations (run it with --handler engine)")
        return self.library

    def _demo_list(self, header: dict, arrays: dict) -> bytes:
        lib = self._demo_library()
        with self._lock:
            demos = lib.list()
        return codec.ok(demos=[{"demo_id": d.demo_id, "label": d.label} for d in demos])

    def _demo_add(self, header: dict, arrays: dict) -> bytes:
        from grasping.demos.storage import demo_from_message

        lib = self._demo_library()
        blob = arrays.get("arrays")
        if blob is None or blob.dtype != np.uint8 or blob.ndim != 1:
            raise InvalidInputError("demos/add needs the demonstration's arrays as one uint8 "
                                    "array named 'arrays'")
        meta = header.get("meta")
        demo = demo_from_message(meta, blob.tobytes(), f"demonstration "
                                 f"{meta.get('demo_id') if isinstance(meta, dict) else '?'}")
        with self._lock:
            if demo.demo_id in lib:
                return codec.ok(demo_id=demo.demo_id, added=False)
            lib.add(demo, keep_id=True)
        log.info("demonstration %s (%r) received; the library holds %d", demo.demo_id,
                 demo.label, len(lib))
        return codec.ok(demo_id=demo.demo_id, added=True)

    def _demo_remove(self, header: dict, arrays: dict) -> bytes:
        lib = self._demo_library()
        demo_id = header.get("demo_id")
        with self._lock:
            known = isinstance(demo_id, str) and demo_id in lib
            if known:
                lib.remove(demo_id)
        if known:
            log.info("demonstration %s removed; the library holds %d", demo_id, len(lib))
        return codec.ok(demo_id=demo_id, removed=known)

    def _answer(self, header: dict, arrays: dict) -> bytes:
        t0 = time.perf_counter()
        frame = codec.frame_from_message(header, arrays)
        q = header.get("q")
        t1 = time.perf_counter()
        with self._lock:
            if self._takes_q:
                q_arr = None if q is None else np.asarray(q, dtype=np.float64)
                out = self.handler(frame, q=q_arr)  # pyright: ignore[reportCallIssue]
            else:
                out = self.handler(frame)
        grasps, info = normalize_result(out)
        dets, det_arrays = encode_detections(extract_detections(out))
        t2 = time.perf_counter()
        self.requests_served += 1
        return codec.pack({"ok": True, "grasps": [codec.grasp_to_dict(g) for g in grasps],
                           "detections": dets, "info": info, "handler": self.handler_name,
                           "service_ms": {"decode": 1000 * (t1 - t0),
                                          "handler": 1000 * (t2 - t1)}}, det_arrays)

"""Plain HTTP(S) answers on the bridge's port: the page and its modules (:mod:`.files`), the
arm's mesh blob, and a redirect of ``/`` and ``/xr`` to ``/xr/``."""

from __future__ import annotations

from pathlib import Path

from websockets.datastructures import Headers
from websockets.http11 import Response

from webteleop.xr import files
from webteleop.xr.armview import ArmGeometry

MISSING_DEPS = ("The WebXR page's packages are not installed: run `make browser-deps` "
                "(or `cd static && npm ci`).\n")


def _response(status: int, reason: str, body: bytes, ctype: str,
              extra: tuple[tuple[str, str], ...] = ()) -> Response:
    headers = Headers([("Content-Type", ctype), ("Content-Length", str(len(body))),
                       ("Cache-Control", "no-cache"), ("X-Content-Type-Options", "nosniff"),
                       ("Connection", "close"), *extra])
    return Response(status, reason, headers, body)


def http_response(path: str, static_dir: Path, arm: ArmGeometry) -> Response:
    """The answer to a GET of ``path`` that is not the websocket."""
    if path in ("/", "/xr"):
        return _response(302, "Found", b"", "text/plain", (("Location", "/xr/"),))
    if not path.startswith("/xr/"):
        return _response(404, "Not Found", b"not found\n", "text/plain; charset=utf-8")
    rel = path[len("/xr/"):]
    if rel == "arm.bin":
        return _response(200, "OK", arm.mesh_blob(), "application/octet-stream")
    if rel in ("", "index.html") and not files.vendor_installed(static_dir):
        return _response(503, "Service Unavailable", MISSING_DEPS.encode(),
                         "text/plain; charset=utf-8")
    f = files.resolve(rel, static_dir)
    if f is None:
        return _response(404, "Not Found", b"not found\n", "text/plain; charset=utf-8")
    return _response(200, "OK", f.path.read_bytes(), f.content_type)

"""The files of the WebXR page, served over the bridge's own port under ``/xr/``.

Only these are reachable: the page's own files in ``static/`` (not its ``node_modules``), and
the browser builds of the npm packages the page imports (three.js and, for the emulator, iwer)
under ``/xr/vendor/<package>/``. Anything else, and any path that escapes those folders, is 404.
"""

from __future__ import annotations

import mimetypes
from dataclasses import dataclass
from pathlib import Path

STATIC_DIR = Path(__file__).resolve().parent / "static"
"""The page's folder inside the package: in the source tree a link to the top-level ``static/``
(``npm ci`` there installs ``node_modules``), in a wheel the page itself with the browser builds
of its packages (see ``[tool.setuptools.package-data]``)."""

VENDOR_TREES: dict[str, tuple[str, ...]] = {
    "three": ("build", "examples/jsm"),
    "iwer": ("build",),
}
PAGE_SUFFIXES = (".html", ".js", ".css", ".png", ".svg", ".json", ".ico")
CONTENT_TYPES = {".js": "text/javascript; charset=utf-8", ".html": "text/html; charset=utf-8",
                 ".css": "text/css; charset=utf-8", ".json": "application/json",
                 ".png": "image/png", ".svg": "image/svg+xml", ".ico": "image/x-icon"}


@dataclass(frozen=True)
class StaticFile:
    path: Path
    content_type: str


def _inside(root: Path, rel: str) -> Path | None:
    if "\\" in rel or "\x00" in rel:
        return None
    root = root.resolve()
    p = (root / rel).resolve()
    if p != root and root not in p.parents:
        return None
    return p if p.is_file() else None


def resolve(rel: str, static_dir: Path = STATIC_DIR) -> StaticFile | None:
    """The file for the URL path ``rel`` below ``/xr/`` (``""`` = the page), or None."""
    rel = rel.split("?", 1)[0].split("#", 1)[0].lstrip("/")
    if rel in ("", "index.html"):
        rel = "index.html"
    if rel.startswith("vendor/"):
        parts = rel.split("/", 2)
        if len(parts) < 3 or parts[1] not in VENDOR_TREES:
            return None
        pkg_root = static_dir / "node_modules" / parts[1]
        rest = parts[2]
        if not any(rest.startswith(t + "/") for t in VENDOR_TREES[parts[1]]):
            return None
        p = _inside(pkg_root, rest)
    else:
        if rel.startswith("node_modules/") or Path(rel).suffix not in PAGE_SUFFIXES \
                or rel in ("package.json", "package-lock.json"):
            return None
        p = _inside(static_dir, rel)
    if p is None:
        return None
    ctype = CONTENT_TYPES.get(p.suffix) or mimetypes.guess_type(p.name)[0] \
        or "application/octet-stream"
    return StaticFile(p, ctype)


def vendor_installed(static_dir: Path = STATIC_DIR) -> bool:
    """Whether ``npm ci`` has installed the page's packages."""
    return (static_dir / "node_modules" / "three" / "build" / "three.module.js").is_file()

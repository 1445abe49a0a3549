"""``DemoLibrary``: the demonstrations a grasp engine learns from, kept in a folder.

Layout (format version 1)::

    <root>/
      teleograsp-demos.json     format marker {"format": "teleograsp-demo-library", "version": 1}
      index.json                {"format", "version", "demos": [{"demo_id", "label", "created",
                                  "operator", "num_waypoints"}, ...]}  (a listing for people
                                  and tools; the folders are the truth)
      demos/<demo_id>/          one demonstration (see grasping.demos.storage)

Writes are atomic (a folder is built under a temporary name and renamed into place; the index is
replaced with ``os.replace``), so a crash mid-write loses nothing stored before and leaves no half
demonstration. Loading validates every folder; a corrupt or foreign one is reported in
:attr:`DemoLibrary.problems` by name and skipped. Demo ids are generated here, never derived from
labels, and labels are validated (no ``/``, ``..``), so no label can reach outside the folder.
One writer at a time per folder.
"""

from __future__ import annotations

import json
import logging
import os
import shutil
import time
import uuid
from dataclasses import replace
from pathlib import Path

from grasping.demos.demonstration import Demonstration, validate_label
from grasping.demos.storage import (
    fsync_dir,
    read_demo_folder,
    read_versioned_json,
    write_atomic,
    write_demo_folder,
)
from grasping.errors import DemoFormatError, InvalidInputError

log = logging.getLogger(__name__)

LIBRARY_FORMAT = "teleograsp-demo-library"
LIBRARY_VERSION = 1
MARKER_NAME = "teleograsp-demos.json"
INDEX_NAME = "index.json"
DEMOS_DIR = "demos"


def new_demo_id() -> str:
    """A fresh id: UTC time stamp + 8 random hex digits (sortable, file-name safe)."""
    return time.strftime("%Y%m%dT%H%M%S", time.gmtime()) + "-" + uuid.uuid4().hex[:8]


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


class DemoLibrary:
    """A set of demonstrations, in memory (``root=None``) or persisted under ``root``.

    Args:
        root: the library folder. Created (with its marker) when missing or empty; a folder that
            holds other files but no marker is refused.

    Attributes:
        problems: ``(path, message)`` for every folder that failed to load (skipped).
        version: increases on every add or remove (engines cache embeddings against it).

    Raises:
        DemoFormatError: ``root`` is a foreign folder, or a marker of another version.
    """

    def __init__(self, root: str | Path | None = None) -> None:
        self.root: Path | None = None if root is None else Path(root).expanduser().resolve()
        self._demos: dict[str, Demonstration] = {}
        self.problems: list[tuple[str, str]] = []
        self.version = 0
        if self.root is not None:
            self._open()

    # --- opening ------------------------------------------------------------------------
    def _open(self) -> None:
        root = self.root
        assert root is not None
        if root.exists() and not root.is_dir():
            raise DemoFormatError(f"{root}: not a folder")
        marker = root / MARKER_NAME
        if not marker.exists():
            if root.exists() and any(root.iterdir()):
                raise DemoFormatError(
                    f"{root}: not a teleograsp demonstration library (no {MARKER_NAME}); refusing "
                    "to write into a foreign folder")
            (root / DEMOS_DIR).mkdir(parents=True, exist_ok=True)
            write_atomic(marker, json.dumps(
                {"format": LIBRARY_FORMAT, "version": LIBRARY_VERSION}).encode())
            self._write_index()
            return
        read_versioned_json(marker, LIBRARY_FORMAT, LIBRARY_VERSION,
                            "a teleograsp demonstration library marker")
        self._load_all()

    def _load_all(self) -> None:
        assert self.root is not None
        demos_dir = self.root / DEMOS_DIR
        demos_dir.mkdir(exist_ok=True)
        for entry in sorted(demos_dir.iterdir()):
            if entry.name.startswith("."):
                self._clean_leftover(entry)
                continue
            if not entry.is_dir():
                self._problem(entry, "not a demonstration folder")
                continue
            try:
                demo = read_demo_folder(entry)
            except DemoFormatError as e:
                self._problem(entry, str(e))
                continue
            self._demos[demo.demo_id or entry.name] = demo
        listed = self._read_index_ids()
        for missing in sorted(set(listed) - set(self._demos)):
            if not any(p == str(demos_dir / missing) for p, _ in self.problems):
                self._problem(demos_dir / missing, "listed in index.json but missing")

    def _read_index_ids(self) -> list[str]:
        assert self.root is not None
        path = self.root / INDEX_NAME
        try:
            idx = json.loads(path.read_text())
            return [str(d["demo_id"]) for d in idx["demos"]]
        except FileNotFoundError:
            return []
        except (OSError, UnicodeDecodeError, json.JSONDecodeError, KeyError, TypeError) as e:
            self._problem(path, f"unreadable index ({e}); the folders are used instead")
            return []

    def _clean_leftover(self, entry: Path) -> None:
        """Remove a temporary folder or file left by a writer that died (its pid is gone)."""
        try:
            pid = int(entry.name.rsplit("-", 1)[-1])
        except ValueError:
            return
        if not _pid_alive(pid) or pid == os.getpid():
            shutil.rmtree(entry, ignore_errors=True) if entry.is_dir() else entry.unlink(True)
            log.info("removed %s left by an interrupted write", entry)

    def _problem(self, path: Path, message: str) -> None:
        self.problems.append((str(path), message))
        log.warning("demonstration library: skipped %s: %s", path, message)

    def _write_index(self) -> None:
        if self.root is None:
            return
        entries = [{"demo_id": d.demo_id, "label": d.label, "created": d.created,
                    "operator": d.operator, "num_waypoints": d.num_waypoints}
                   for d in self.list()]
        write_atomic(self.root / INDEX_NAME, json.dumps(
            {"format": LIBRARY_FORMAT, "version": LIBRARY_VERSION, "demos": entries},
            indent=1).encode())

    # --- editing ------------------------------------------------------------------------
    def add(self, demo: Demonstration) -> Demonstration:
        """Store ``demo`` under a new id; returns the stored copy (with ``demo_id`` set)."""
        if not isinstance(demo, Demonstration):
            raise InvalidInputError(f"expected a Demonstration, got {type(demo).__name__}")
        demo_id = new_demo_id()
        while demo_id in self._demos:
            demo_id = new_demo_id()
        stored = replace(demo, demo_id=demo_id)
        if self.root is not None:
            write_demo_folder(self.root / DEMOS_DIR, stored)
        self._demos[demo_id] = stored
        self.version += 1
        self._write_index()
        return stored

    def remove(self, demo_id: str) -> Demonstration:
        """Delete a demonstration by id (from disk too); returns it.

        Raises:
            InvalidInputError: no demonstration has that id.
        """
        if demo_id not in self._demos:
            raise InvalidInputError(f"no demonstration with id {demo_id!r}")
        demo = self._demos.pop(demo_id)
        if self.root is not None:
            demos_dir = self.root / DEMOS_DIR
            trash = demos_dir / f".trash-{demo_id}-{os.getpid()}"
            os.replace(demos_dir / demo_id, trash)
            fsync_dir(demos_dir)
            shutil.rmtree(trash, ignore_errors=True)
        self.version += 1
        self._write_index()
        return demo

    # --- reading ------------------------------------------------------------------------
    def get(self, demo_id: str) -> Demonstration:
        try:
            return self._demos[demo_id]
        except KeyError:
            raise InvalidInputError(f"no demonstration with id {demo_id!r}") from None

    def list(self, label: str | None = None) -> list[Demonstration]:
        """All demonstrations (or one label's), oldest first."""
        if label is not None:
            validate_label(label)
        out = [d for d in self._demos.values() if label is None or d.label == label]
        return sorted(out, key=lambda d: (d.created, d.demo_id or ""))

    def labels(self) -> list[str]:
        return sorted({d.label for d in self._demos.values()})

    def by_label(self) -> dict[str, list[Demonstration]]:
        """Demonstrations grouped by label (the paper's categories)."""
        groups: dict[str, list[Demonstration]] = {}
        for d in self.list():
            groups.setdefault(d.label, []).append(d)
        return groups

    def __len__(self) -> int:
        return len(self._demos)

    def __contains__(self, demo_id: object) -> bool:
        return demo_id in self._demos

    def __iter__(self):
        return iter(self.list())

    def __repr__(self) -> str:
        where = "memory" if self.root is None else str(self.root)
        return f"DemoLibrary({where}: {len(self)} demonstrations, {len(self.labels())} labels)"

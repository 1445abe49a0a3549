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
demonstration. Loading validates every folder in isolation (:func:`read_demo_folder`: sizes
before reading, no links, permissions, JSON depth, absurd coordinates); a bad one is reported in
:attr:`DemoLibrary.problems` by name and skipped, and the library opens. Demo ids are generated
here, never derived from labels, and labels are validated (no ``/``, ``..``), so no label can
reach outside the folder.

Several writers (processes) may share a folder: every change holds ``.lock`` (``flock``), and
the index is rebuilt from the folders on disk under it, so it lists exactly what is there. The
library removes only what it made itself: temporary entries named as it names them
(``.tmp-<demo id>-<pid>``, ``.trash-<demo id>-<pid>``, ``.<file>.tmp-<pid>``), owned by this
user, of a process that no longer runs. ``read_only=True`` (``grasping demos list``) writes
nothing at all.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import re
import shutil
import stat
import time
import uuid
from dataclasses import replace
from pathlib import Path
from typing import Any, Iterator

from grasping.demos.demonstration import Demonstration, validate_label
from grasping.demos.storage import DEMO_ID_RE, META_NAME, read_demo_folder, write_demo_folder
from teleograsp.core.errors import DemoFormatError, InvalidInputError, StorageError
from teleograsp.core.files import (
    MAX_META_BYTES,
    fsync_dir,
    read_regular_file,
    read_versioned_json,
    storage_error,
    write_atomic,
)

log = logging.getLogger(__name__)

LIBRARY_FORMAT = "teleograsp-demo-library"
LIBRARY_VERSION = 1
MARKER_NAME = "teleograsp-demos.json"
INDEX_NAME = "index.json"
DEMOS_DIR = "demos"
LOCK_NAME = ".lock"
_LEFTOVER_RE = re.compile(r"^\.(?:tmp|trash)-(\d{8}T\d{6}-[0-9a-f]{8})-(\d{1,7})$")
_ROOT_LEFTOVER_RE = re.compile(
    r"^\.(?:index\.json|teleograsp-demos\.json)\.tmp-(\d{1,7})$")
PID_MAX = 4_194_304  # Linux's largest pid_max


def new_demo_id() -> str:
    """A fresh id: UTC time stamp + 8 random hex digits (sortable, file-name safe)."""
    return time.strftime("%Y%m%dT%H%M%S", time.gmtime()) + "-" + uuid.uuid4().hex[:8]


def _pid_alive(pid: int) -> bool:
    """Whether a process ``pid`` may be running (unsure counts as running)."""
    if not 0 < pid <= PID_MAX:
        return True  # not a pid this library wrote: never treated as dead
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError, OSError):
        return True
    return True


class DemoLibrary:
    """A set of demonstrations, in memory (``root=None``) or persisted under ``root``.

    Args:
        root: the library folder. Created (with its marker) when missing or empty; a folder that
            holds other files but no marker is refused.
        read_only: open without writing anything (no marker, no clean-up, no index); a folder
            that is not a library is refused instead of created, and ``add``/``remove`` raise.

    Attributes:
        problems: ``(path, message)`` for every folder that failed to load (skipped).
        version: increases on every add or remove (engines cache embeddings against it).

    Raises:
        DemoFormatError: ``root`` is a foreign folder, or a marker of another version.
    """

    def __init__(self, root: str | Path | None = None, *, read_only: bool = False) -> None:
        self.root: Path | None = None if root is None else Path(root).expanduser().resolve()
        self.read_only = read_only
        self._demos: dict[str, Demonstration] = {}
        self.problems: list[tuple[str, str]] = []
        self.version = 0
        self._demos_dir_ok = True
        if self.root is not None:
            try:
                self._open()
            except OSError as e:  # no permission on the folder itself, a vanished folder
                raise DemoFormatError(f"{self.root}: cannot open the library "
                                      f"({e.strerror or e})") from None

    # --- opening ------------------------------------------------------------------------
    def _open(self) -> None:
        root = self.root
        assert root is not None
        if root.exists() and not root.is_dir():
            raise DemoFormatError(f"{root}: not a folder")
        marker = root / MARKER_NAME
        if not marker.exists():
            if self.read_only:
                raise DemoFormatError(f"{root}: not a teleograsp demonstration library (no "
                                      f"{MARKER_NAME})")
            if root.exists() and any(root.iterdir()):
                raise DemoFormatError(
                    f"{root}: not a teleograsp demonstration library (no {MARKER_NAME}); refusing "
                    "to write into a foreign folder")
            try:
                (root / DEMOS_DIR).mkdir(parents=True, exist_ok=True)
            except OSError as e:
                raise storage_error(e, root, "cannot create the library") from None
            with self._locked():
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
        if demos_dir.is_symlink() or (demos_dir.exists() and not demos_dir.is_dir()):
            self._demos_dir_ok = False
            self._problem(demos_dir, "not a folder (or a link): no demonstration can be read "
                          "or saved until it is moved away")
            return
        if not demos_dir.exists():
            if self.read_only:
                return
            with self._locked():
                demos_dir.mkdir(exist_ok=True)
        try:
            entries = sorted(demos_dir.iterdir())
        except OSError as e:
            self._demos_dir_ok = False
            self._problem(demos_dir, f"unreadable ({e.strerror})")
            return
        if not self.read_only:
            self._clean_leftovers(entries)
        for entry in entries:
            if entry.name.startswith(".") or not entry.exists():
                continue
            if entry.is_symlink():
                self._problem(entry, "a link (the library follows no links)")
                continue
            if not entry.is_dir():
                self._problem(entry, "not a demonstration folder")
                continue
            try:
                demo = read_demo_folder(entry)
            except DemoFormatError as e:
                self._problem(entry, str(e))
                continue
            except (OSError, RecursionError, MemoryError, ValueError) as e:  # last resort
                self._problem(entry, f"unreadable ({type(e).__name__}: {e})")
                continue
            self._demos[demo.demo_id or entry.name] = demo
        listed = self._read_index_ids()
        for missing in sorted(set(listed) - set(self._demos)):
            if not any(p == str(demos_dir / missing) for p, _ in self.problems):
                self._problem(demos_dir / missing, "listed in index.json but missing")

    def _read_index_ids(self) -> list[str]:
        assert self.root is not None
        path = self.root / INDEX_NAME
        if not path.exists() and not path.is_symlink():
            return []
        try:
            idx = json.loads(read_regular_file(path, 64 << 20).decode("utf-8"))
            return [str(d["demo_id"]) for d in idx["demos"]]
        except (DemoFormatError, UnicodeDecodeError, json.JSONDecodeError, KeyError, TypeError,
                RecursionError) as e:
            self._problem(path, f"unreadable index ({e}); the folders are used instead")
            return []

    def _clean_leftovers(self, entries: list[Path]) -> None:
        """Remove temporary entries of writers that died: only names this library makes,
        owned by this user, not links, whose pid no longer runs."""
        assert self.root is not None
        candidates = [(e, _LEFTOVER_RE.match(e.name)) for e in entries]
        try:
            candidates += [(e, _ROOT_LEFTOVER_RE.match(e.name)) for e in self.root.iterdir()]
        except OSError:
            pass
        for entry, m in candidates:
            if m is None:
                continue
            pid = int(m.groups()[-1])
            try:
                st = entry.lstat()
            except OSError:
                continue
            if stat.S_ISLNK(st.st_mode) or st.st_uid != os.getuid() or _pid_alive(pid):
                continue
            with self._locked():
                if stat.S_ISDIR(st.st_mode):
                    shutil.rmtree(entry, ignore_errors=True)
                else:
                    entry.unlink(missing_ok=True)
            log.info("removed %s left by an interrupted write (process %d)", entry, pid)

    @contextlib.contextmanager
    def _locked(self) -> Iterator[None]:
        """Hold the library's lock file (other processes' changes wait)."""
        if self.root is None:
            yield
            return
        import fcntl

        try:
            fd = os.open(self.root / LOCK_NAME, os.O_RDWR | os.O_CREAT | getattr(
                os, "O_NOFOLLOW", 0), 0o600)
        except OSError as e:
            raise storage_error(e, self.root, "cannot lock the library") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX)
            yield
        finally:
            os.close(fd)  # releases the lock

    def _problem(self, path: Path, message: str) -> None:
        self.problems.append((str(path), message))
        log.warning("demonstration library: skipped %s: %s", path, message)

    def _write_index(self) -> None:
        """Rebuild ``index.json`` from the folders on disk (call with the lock held)."""
        if self.root is None or self.read_only:
            return
        demos_dir = self.root / DEMOS_DIR
        entries: list[dict[str, Any]] = []
        try:
            names = sorted(p.name for p in demos_dir.iterdir() if DEMO_ID_RE.match(p.name))
        except OSError:
            names = []
        for name in names:
            d = self._demos.get(name)
            if d is not None:
                entries.append({"demo_id": name, "label": d.label, "created": d.created,
                                "operator": d.operator, "num_waypoints": d.num_waypoints})
                continue
            entry = _index_entry(demos_dir / name)
            if entry is not None:
                entries.append(entry)
        entries.sort(key=lambda e: (e["created"], e["demo_id"]))
        write_atomic(self.root / INDEX_NAME, json.dumps(
            {"format": LIBRARY_FORMAT, "version": LIBRARY_VERSION, "demos": entries},
            indent=1).encode())

    def _writable(self) -> None:
        if self.read_only:
            raise InvalidInputError(f"the library {self.root} was opened read-only")
        if not self._demos_dir_ok:
            raise DemoFormatError(f"{self.root}/{DEMOS_DIR} is not a usable folder; move it "
                                  "away to save demonstrations again")

    # --- editing ------------------------------------------------------------------------
    def add(self, demo: Demonstration, keep_id: bool = False) -> Demonstration:
        """Store ``demo`` under a new id; returns the stored copy (with ``demo_id`` set).

        Args:
            keep_id: store it under its own ``demo_id`` instead (a copy of a demonstration kept
                elsewhere, e.g. the operator's library mirrored by the grasp service).

        Raises:
            InvalidInputError: ``keep_id`` with no valid id, or one the library already holds.
        """
        if not isinstance(demo, Demonstration):
            raise InvalidInputError(f"expected a Demonstration, got {type(demo).__name__}")
        if keep_id:
            demo_id = demo.demo_id or ""
            if not DEMO_ID_RE.match(demo_id):
                raise InvalidInputError(f"demo_id {demo.demo_id!r} is not a library id")
            if demo_id in self._demos:
                raise InvalidInputError(f"the library already holds demonstration {demo_id}")
        else:
            demo_id = new_demo_id()
            while demo_id in self._demos:
                demo_id = new_demo_id()
        stored = replace(demo, demo_id=demo_id)
        if self.root is not None:
            self._writable()
            with self._locked():
                write_demo_folder(self.root / DEMOS_DIR, stored)
                self._demos[demo_id] = stored
                try:
                    self._write_index()
                except StorageError as e:  # the demonstration is saved; the listing lags
                    log.warning("index not updated: %s", e)
        else:
            self._demos[demo_id] = stored
        self.version += 1
        return stored

    def remove(self, demo_id: str) -> Demonstration:
        """Delete a demonstration by id (from disk too); returns it.

        Raises:
            InvalidInputError: no demonstration has that id.
        """
        if demo_id not in self._demos:
            raise InvalidInputError(f"no demonstration with id {demo_id!r}")
        if self.root is not None:
            self._writable()
            demos_dir = self.root / DEMOS_DIR
            trash = demos_dir / f".trash-{demo_id}-{os.getpid()}"
            with self._locked():
                try:
                    os.replace(demos_dir / demo_id, trash)
                    fsync_dir(demos_dir)
                except FileNotFoundError:
                    log.info("demonstration %s was already removed by another writer", demo_id)
                except OSError as e:
                    raise storage_error(e, demos_dir, f"demonstration {demo_id} was not "
                                        "removed") from None
                shutil.rmtree(trash, ignore_errors=True)
                demo = self._demos.pop(demo_id)
                self._write_index()
        else:
            demo = self._demos.pop(demo_id)
        self.version += 1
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
        n, k = len(self), len(self.labels())
        return (f"DemoLibrary({where}: {n} demonstration{'' if n == 1 else 's'}, "
                f"{k} label{'' if k == 1 else 's'})")


def _index_entry(folder: Path) -> dict[str, Any] | None:
    """The index line of a folder another writer added (from its ``meta.json``), or None."""
    try:
        meta = json.loads(read_regular_file(folder / META_NAME, MAX_META_BYTES).decode("utf-8"))
        entry = {"demo_id": folder.name, "label": str(meta["label"]),
                 "created": float(meta["created"]), "operator": str(meta.get("operator", "")),
                 "num_waypoints": int(meta["num_waypoints"])}
    except (DemoFormatError, UnicodeDecodeError, ValueError, KeyError, TypeError,
            RecursionError, OverflowError):
        return None
    return entry if entry["created"] == entry["created"] else None


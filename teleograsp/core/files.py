"""Files that survive crashes and hostile bytes: durable and atomic writes, bounded reads
that follow no links, ``.npz`` arrays checked before they are read, and versioned JSON headers.

Every reader raises :class:`~teleograsp.core.errors.DemoFormatError` naming the file and the
problem; every writer raises :class:`~teleograsp.core.errors.StorageError` (a full disk says how
much space is left). Users: the demonstration library (``grasping.demos.storage``) and the cell
calibration (``robots.cell_calibration``).
"""

from __future__ import annotations

import errno
import io
import json
import os
import shutil
import stat
import zipfile
from pathlib import Path

import numpy as np

from teleograsp.core.errors import DemoFormatError, StorageError

MAX_META_BYTES = 1 << 20
"""The largest ``meta.json`` read (bytes)."""
MAX_ARRAYS_EXPANDED_BYTES = 1 << 30
"""The most all arrays of one demonstration may hold once decompressed (bytes)."""


def read_regular_file(path: Path, limit: int) -> bytes:
    """The bytes of ``path``, refusing links, non-regular files and files over ``limit``
    (checked on the open descriptor, before reading).

    Raises:
        DemoFormatError: missing, a link, not a regular file, too large or unreadable.
    """
    flags = os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NONBLOCK", 0)
    try:
        fd = os.open(path, flags)
    except FileNotFoundError:
        raise DemoFormatError(f"{path}: missing") from None
    except OSError as e:
        if e.errno == errno.ELOOP:
            raise DemoFormatError(f"{path}: is a link (the library follows no links)") from None
        raise DemoFormatError(f"{path}: unreadable ({e.strerror})") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise DemoFormatError(f"{path}: not a regular file")
        if st.st_size > limit:
            raise DemoFormatError(f"{path}: {st.st_size} bytes exceeds the limit of {limit}")
        chunks, total = [], 0
        while True:
            b = os.read(fd, min(1 << 20, limit + 1 - total))
            if not b:
                break
            chunks.append(b)
            total += len(b)
            if total > limit:
                raise DemoFormatError(f"{path}: grew beyond the limit of {limit} bytes")
        return b"".join(chunks)
    except OSError as e:
        raise DemoFormatError(f"{path}: unreadable ({e.strerror})") from None
    finally:
        os.close(fd)


def load_npz_checked(data: bytes, path: Path) -> dict[str, np.ndarray]:
    """The arrays of an ``.npz`` held in ``data``, each checked before it is read: a ``.npy``
    member of a plain dtype whose declared size fits the member and the total limit.

    Raises:
        DemoFormatError: not a zip of ``.npy`` files, an object dtype, a size that does not
            add up, or more than :data:`MAX_ARRAYS_EXPANDED_BYTES` in all.
    """
    fmt = np.lib.format
    out: dict[str, np.ndarray] = {}
    total = 0
    try:
        with zipfile.ZipFile(io.BytesIO(data)) as zf:
            for info in zf.infolist():
                name = info.filename
                if not name.endswith(".npy") or "/" in name or len(name) > 80:
                    raise DemoFormatError(f"{path}: unexpected member {name!r}")
                total += info.file_size
                if total > MAX_ARRAYS_EXPANDED_BYTES:
                    raise DemoFormatError(f"{path}: the arrays expand beyond "
                                          f"{MAX_ARRAYS_EXPANDED_BYTES} bytes")
                with zf.open(info) as f:
                    version = fmt.read_magic(f)
                    if version == (1, 0):
                        shape, _, dtype = fmt.read_array_header_1_0(f)
                    elif version in ((2, 0), (3, 0)):
                        shape, _, dtype = fmt.read_array_header_2_0(f)
                    else:
                        raise DemoFormatError(f"{path}: {name}: npy version {version}")
                    if dtype.hasobject:
                        raise DemoFormatError(f"{path}: {name}: object arrays are refused")
                    need = int(np.prod(shape, dtype=object)) * dtype.itemsize
                    if need > info.file_size:
                        raise DemoFormatError(f"{path}: {name}: shape {shape} does not fit "
                                              f"its {info.file_size} bytes")
                with zf.open(info) as f:
                    out[name[:-4]] = fmt.read_array(f, allow_pickle=False)
    except DemoFormatError:
        raise
    except Exception as e:  # noqa: BLE001 - zip, zlib and the npy header parser (literal_eval:
        # SyntaxError, tokenize.TokenError, ValueError, ...) fail in many ways on hostile bytes
        raise DemoFormatError(f"{path}: not a valid .npz ({type(e).__name__}: {e})") from None
    return out


def fsync_dir(path: Path) -> None:
    """Flush a directory entry (after a rename or a new file) to disk."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def write_bytes_durable(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` (a new file) and fsync it."""
    with open(path, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())


def write_atomic(path: Path, data: bytes) -> None:
    """Replace ``path`` atomically: temp file in the same folder, fsync, ``os.replace``, fsync
    the folder. A crash leaves either the old or the new file, never a mix."""
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        write_bytes_durable(tmp, data)
        os.replace(tmp, path)
        fsync_dir(path.parent)
    except OSError as e:
        tmp.unlink(missing_ok=True)
        raise storage_error(e, path.parent, f"{path.name} was not updated") from None


def storage_error(e: OSError, folder: Path, what: str) -> StorageError:
    """A :class:`StorageError` saying why writing into ``folder`` failed (a full disk says
    how much space is left)."""
    if e.errno in (errno.ENOSPC, errno.EDQUOT):
        try:
            free = shutil.disk_usage(folder).free
            left = f" ({free / 1e6:.1f} MB free)"
        except OSError:
            left = ""
        return StorageError(f"{what}: the disk holding {folder} is full{left}; free some "
                            "space and try again (nothing partial was kept)")
    return StorageError(f"{what}: cannot write into {folder} ({e.strerror or e})")


def read_versioned_json(path: Path, fmt: str, version: int, what: str) -> dict:
    """Read a JSON header carrying ``format`` and ``version`` fields and check both.

    Raises:
        DemoFormatError: unreadable, not ``what`` (wrong format marker), or another version.
    """
    raw = read_regular_file(path, MAX_META_BYTES)
    try:
        d = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise DemoFormatError(f"{path}: unreadable ({e})") from None
    except RecursionError:
        raise DemoFormatError(f"{path}: nested too deeply") from None
    if not isinstance(d, dict) or d.get("format") != fmt:
        raise DemoFormatError(f"{path}: not {what}")
    if d.get("version") != version:
        raise DemoFormatError(f"{path}: format version {d.get('version')!r}; this build reads "
                              f"version {version}")
    return d

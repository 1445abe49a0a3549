"""A demonstration library opens whatever is in it: each bad demonstration is named and skipped,
only the library's own temporary entries are ever removed, read-only commands write nothing,
two writers keep the index true, a full disk says so, and text from files prints safely."""

from __future__ import annotations

import errno
import hashlib
import io
import json
import os
import subprocess
import sys
import textwrap
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from grasping.demos import DemoLibrary, storage
from grasping.demos.cli import main as demos_main
from teleograsp.core.errors import DemoFormatError, InvalidInputError, StorageError
from teleograsp.core.text import printable
from tests.test_demos_library import _demo

REPO = Path(__file__).resolve().parent.parent


def library_with(tmp_path: Path, n: int = 2, frame: bool = False) -> tuple[Path, list[str]]:
    root = tmp_path / "lib"
    lib = DemoLibrary(root)
    ids = [lib.add(_demo(i, frame=frame)).demo_id or "" for i in range(n)]
    return root, ids


def rewrite_arrays(folder: Path, **changes) -> None:
    """Replace arrays in a demo folder and fix its checksum (a forged but consistent file)."""
    with np.load(folder / "arrays.npz") as z:
        arr = {k: z[k] for k in z.files}
    arr.update(changes)
    buf = io.BytesIO()
    np.savez(buf, **arr)
    (folder / "arrays.npz").write_bytes(buf.getvalue())
    meta = json.loads((folder / "meta.json").read_text())
    meta["arrays_sha256"] = hashlib.sha256(buf.getvalue()).hexdigest()
    (folder / "meta.json").write_text(json.dumps(meta))


def opens_skipping(root: Path, bad: str, why: str) -> DemoLibrary:
    lib = DemoLibrary(root)
    named = [m for p, m in lib.problems if Path(p).name == bad]
    assert named and why in named[0], lib.problems
    return lib


def test_each_bad_demonstration_is_named_and_skipped(tmp_path):
    root, ids = library_with(tmp_path, 7, frame=True)
    d = root / "demos"
    (d / ids[0] / "meta.json").write_text("[" * 200_000 + "]" * 200_000)
    (d / ids[1] / "arrays.npz").unlink()
    (d / ids[1] / "arrays.npz").symlink_to("/dev/zero")
    with open(d / ids[2] / "arrays.npz", "r+b") as f:
        f.truncate(6_000_000_000)  # sparse: 6 GB on paper
    rewrite_arrays(d / ids[3], frame_size=np.array(640))
    pts = np.load(d / ids[4] / "arrays.npz")["points_camera"]
    rewrite_arrays(d / ids[4], points_camera=pts * 1e300)
    buf = io.BytesIO()
    np.save(buf, np.zeros(1))  # an npy member whose header claims 10^12 elements
    bogus = buf.getvalue().replace(b"(1,)", b"(1000000000000,)")
    import zipfile

    with zipfile.ZipFile(d / ids[5] / "arrays.npz", "a") as zf:
        zf.writestr("huge.npy", bogus)
    meta = json.loads((d / ids[5] / "meta.json").read_text())
    meta["arrays_sha256"] = hashlib.sha256((d / ids[5] / "arrays.npz").read_bytes()).hexdigest()
    (d / ids[5] / "meta.json").write_text(json.dumps(meta))
    (d / "stray-file.txt").write_text("hello")
    (d / "linked").symlink_to(d / ids[6])
    lib = DemoLibrary(root)
    problems = {Path(p).name: m for p, m in lib.problems}
    assert "nested too deeply" in problems[ids[0]]
    assert "link" in problems[ids[1]]
    assert "exceeds the limit" in problems[ids[2]]
    assert "frame_size" in problems[ids[3]]
    assert "points_camera" in problems[ids[4]] and "coordinate" in problems[ids[4]]
    assert "huge.npy" in problems[ids[5]] and "does not fit" in problems[ids[5]]
    assert "not a demonstration folder" in problems["stray-file.txt"]
    assert "link" in problems["linked"]
    assert [x.demo_id for x in lib] == [ids[6]]  # the good one loads
    assert lib.add(_demo(9)).demo_id in DemoLibrary(root)


def test_unreadable_files_are_named(tmp_path, monkeypatch):
    root, ids = library_with(tmp_path, 2)
    target = str(root / "demos" / ids[0] / "arrays.npz")
    real_open = os.open

    def deny(path, *a, **kw):
        if str(path) == target:
            raise PermissionError(errno.EACCES, "Permission denied", target)
        return real_open(path, *a, **kw)
    monkeypatch.setattr(storage.os, "open", deny)
    lib = opens_skipping(root, ids[0], "Permission denied")
    assert len(lib) == 1


@pytest.mark.skipif(os.geteuid() == 0, reason="root reads any folder")
def test_folder_without_permission_is_skipped(tmp_path):
    root, ids = library_with(tmp_path, 2)
    (root / "demos" / ids[0]).chmod(0)
    try:
        assert len(opens_skipping(root, ids[0], "unreadable")) == 1
    finally:
        (root / "demos" / ids[0]).chmod(0o755)


def test_demos_being_a_file_opens_with_a_problem(tmp_path):
    root, _ = library_with(tmp_path, 1)
    import shutil

    shutil.rmtree(root / "demos")
    (root / "demos").write_text("not a folder")
    lib = DemoLibrary(root)
    assert len(lib) == 0 and "not a folder" in lib.problems[0][1]
    with pytest.raises(DemoFormatError, match="not a usable folder"):
        lib.add(_demo(0))


def dead_pid() -> int:
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def test_only_the_librarys_own_leftovers_are_removed(tmp_path):
    root, ids = library_with(tmp_path, 1)
    d = root / "demos"
    pid = dead_pid()
    mine = d / f".tmp-20250101T000000-0123abcd-{pid}"
    mine.mkdir()
    (mine / "arrays.npz").write_bytes(b"x" * 1000)
    mine_index = root / f".index.json.tmp-{pid}"
    mine_index.write_text("{}")
    keep = [d / ".my-backup-4000000", d / ".x-99999999999999", d / f".tmp-notanid-{pid}",
            d / f".tmp-20250101T000000-0123abcd-{os.getpid()}", root / ".notes-123"]
    for k in keep:
        k.mkdir()
        (k / "precious.txt").write_text("keep me")
    link = d / f".trash-20250101T000000-0123abcd-{pid}"
    link.symlink_to(keep[0])
    lib = DemoLibrary(root)
    assert len(lib) == 1 and not mine.exists() and not mine_index.exists()
    for k in keep:
        assert (k / "precious.txt").read_text() == "keep me", k
    assert link.is_symlink() and (keep[0] / "precious.txt").exists()


def test_read_only_commands_never_write(tmp_path, capsys):
    empty = tmp_path / "empty"
    empty.mkdir()
    assert demos_main(["list", str(empty)]) == 1
    assert list(empty.iterdir()) == []
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "holiday.jpg").write_bytes(b"\xff\xd8")
    assert demos_main(["list", str(foreign)]) == 1
    assert [p.name for p in foreign.iterdir()] == ["holiday.jpg"]
    root, ids = library_with(tmp_path, 2)
    pid = dead_pid()
    leftover = root / "demos" / f".tmp-20250101T000000-0123abcd-{pid}"
    leftover.mkdir()
    (root / "index.json").unlink()
    before = sorted(str(p) for p in root.rglob("*"))
    assert demos_main(["list", str(root)]) == 0
    assert sorted(str(p) for p in root.rglob("*")) == before
    assert "2 demonstrations" in capsys.readouterr().out


def test_text_from_files_prints_safely(tmp_path, capsys):
    root = tmp_path / "lib"
    lib = DemoLibrary(root)
    demo = lib.add(replace(_demo(0), operator="\x1b[2J\x1b[31mpwned\u202e\udcff"))
    assert DemoLibrary(root).get(demo.demo_id or "").operator.startswith("\x1b")
    assert demos_main(["list", str(root)]) == 0
    out = capsys.readouterr().out
    assert "\x1b" not in out and "\u202e" not in out and "\\x1b[2J" in out
    out.encode("utf-8")  # no lone surrogate reached the terminal
    assert printable("a\nb\udcff") == "a\\x0ab\\udcff"
    assert printable("x" * 500, 10) == "x" * 10 + "..."


def test_full_disk_is_a_clear_error_and_space_is_reclaimed(tmp_path, monkeypatch):
    root, _ = library_with(tmp_path, 1)
    real = storage.write_bytes_durable

    def full(path, data):
        if path.name == "meta.json":
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(path, data)
    monkeypatch.setattr(storage, "write_bytes_durable", full)
    lib = DemoLibrary(root)
    with pytest.raises(StorageError, match="full"):
        lib.add(_demo(1))
    assert len(lib) == 1 and [p.name for p in (root / "demos").iterdir()
                              if p.name.startswith(".")] == []
    monkeypatch.setattr(storage, "write_bytes_durable", real)
    assert len(DemoLibrary(root)) == 1 and not DemoLibrary(root).problems


WRITER = textwrap.dedent("""
    import sys
    from dataclasses import replace
    sys.path.insert(0, {repo!r})
    from grasping.demos import DemoLibrary
    from tests.test_demos_library import _demo
    lib = DemoLibrary(sys.argv[1])
    for i in range(int(sys.argv[2])):
        lib.add(replace(_demo(i % 5), operator=sys.argv[3]))
""")


def test_two_writers_keep_the_index_true(tmp_path):
    root = tmp_path / "lib"
    DemoLibrary(root)
    script = WRITER.format(repo=str(REPO))
    procs = [subprocess.Popen([sys.executable, "-c", script, str(root), "12", f"w{k}"])
             for k in range(2)]
    for p in procs:
        assert p.wait(120) == 0
    index = json.loads((root / "index.json").read_text())
    on_disk = sorted(p.name for p in (root / "demos").iterdir())
    assert sorted(e["demo_id"] for e in index["demos"]) == on_disk and len(on_disk) == 24
    a, b = DemoLibrary(root), DemoLibrary(root)  # a stays open while b removes one
    gone = on_disk[0]
    b.remove(gone)
    a.add(_demo(3))  # a still holds `gone` in memory: it must not list it again
    listed = [e["demo_id"] for e in json.loads((root / "index.json").read_text())["demos"]]
    assert gone not in listed and len(listed) == 24
    with pytest.raises(InvalidInputError):
        DemoLibrary(root, read_only=True).remove(on_disk[1])


def test_demos_cli_usage_names_the_subcommand_and_counts_in_english(tmp_path, capsys) -> None:
    import pytest as _pytest

    from grasping.demos.cli import main, plural

    assert plural(1, "demonstration") == "1 demonstration"
    assert plural(2, "demonstration") == "2 demonstrations"
    with _pytest.raises(SystemExit):
        main(["--help"])
    assert "grasping demos" in capsys.readouterr().out

"""``grasping bench --objects DIR`` end to end with a folder of large real-sized meshes: a scene
that cannot hold N of them is placed with fewer (and recorded), the run never aborts."""

from __future__ import annotations

import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import pytest  # noqa: E402
import trimesh  # noqa: E402

from teleograsp.bench.cli import main  # noqa: E402
from teleograsp.bench.store import ResultsStore  # noqa: E402

pytestmark = pytest.mark.slow


def _objects(root: Path) -> Path:
    """Household-sized boxes and a long tool, like a folder of scans (metres)."""
    sizes = {"household": [(0.21, 0.16, 0.07), (0.20, 0.14, 0.12), (0.18, 0.18, 0.10)],
             "hardware": [(0.33, 0.04, 0.03), (0.24, 0.08, 0.19)],
             "food": [(0.06, 0.06, 0.12), (0.05, 0.05, 0.05)]}
    for cat, boxes in sizes.items():
        (root / cat).mkdir(parents=True)
        for i, ext in enumerate(boxes):
            trimesh.creation.box(extents=ext).apply_translation([0, 0, ext[2] / 2]).export(
                root / cat / f"item{i}.stl")
    return root


def test_bench_with_large_user_objects_never_aborts(tmp_path: Path) -> None:
    objects = _objects(tmp_path / "objects")
    out = tmp_path / "out"
    argv = ["normal", "--size", "smoke", "--trials", "2", "--objects-per-scene", "6", "--seed",
            "7", "--objects", str(objects), "--methods", "ours", "centroid", "--out", str(out),
            "--quiet"]
    assert main(argv) == 0
    recs = list(ResultsStore(out / "results.jsonl"))
    assert len(recs) == 4
    for r in recs:
        assert "error" not in r.info, r.info.get("error")
        assert 1 <= r.info["placed"] <= r.info["requested"] == 6
        assert len(r.objects) == r.info["placed"]
    assert any(r.info["placed"] < 6 for r in recs)  # seven large objects do not all fit
    assert (out / "normal.md").is_file()

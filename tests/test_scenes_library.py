"""The object library: coverage of the five categories and the hard set, sizes, geometry, user
folders and bad input."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh

from scenes.library import CATEGORIES, ObjectLibrary
from teleograsp.core.errors import InvalidInputError, MeshLoadError, UnknownObjectError


@pytest.fixture(scope="module")
def lib() -> ObjectLibrary:
    return ObjectLibrary.default()


def test_at_least_40_objects_in_five_categories(lib: ObjectLibrary) -> None:
    assert len(lib) >= 40
    assert lib.categories == CATEGORIES
    for c in CATEGORIES:
        assert len(lib.names(c)) >= 5, c
    assert sorted(lib.names()) == sorted(sum((lib.names(c) for c in CATEGORIES), []))


def test_hard_set_present(lib: ObjectLibrary) -> None:
    names = lib.names()
    assert len([n for n in names if "plate" in n]) >= 2
    assert len([n for n in names if "bowl" in n]) >= 2
    assert "mustard_bottle" in names
    screws = [n for n in names if "screw" in n and "screwdriver" not in n]
    drivers = [n for n in names if "screwdriver" in n]
    assert screws and drivers
    smallest = min(max(lib.get(n).size) for n in screws)
    assert smallest <= 0.016  # the 1.5 cm class
    assert min(lib.get(n).size[:2] for n in screws)[1] <= 0.01  # thin
    for n in [n for n in names if "plate" in n]:
        sx, sy, sz = lib.get(n).size
        assert sz < 0.03 and min(sx, sy) > 0.12  # flat, wide: does not fit the gripper
        assert not lib.get(n).fits_gripper


def test_size_range_and_fields(lib: ObjectLibrary) -> None:
    sizes = np.array([s.size for s in lib])
    assert sizes.max(axis=1).min() <= 0.0155  # 1.5 cm cubes
    big = lib.get("storage_box").size
    np.testing.assert_allclose(big, (0.195, 0.145, 0.25), atol=1e-6)
    assert sizes.max() <= 0.25 + 1e-6
    for s in lib:
        assert s.mass > 0 and s.friction[0] > 0
        assert s.category in CATEGORIES
    colours = {tuple(np.round(s.rgba, 2)) for s in lib}
    assert len(colours) >= 12
    assert lib.get("screw_m3_15mm").fits_gripper
    assert len(lib.graspable_names()) >= 25


def test_trimesh_matches_geometry(lib: ObjectLibrary) -> None:
    for name in ("mug", "rubber_duck", "bowl_small", "screwdriver_small", "teddy_bear"):
        spec = lib.get(name)
        m = spec.trimesh()
        assert isinstance(m, trimesh.Trimesh) and len(m.faces) > 0
        np.testing.assert_allclose(m.extents, spec.size)
        assert abs(m.bounds[0, 2]) < 2e-3  # base on z = 0
        pts = spec.sample_surface(500, seed=3)
        assert pts.shape == (500, 3)
        np.testing.assert_array_equal(pts, spec.sample_surface(500, seed=3))
        assert np.all(pts >= m.bounds[0] - 1e-9) and np.all(pts <= m.bounds[1] + 1e-9)
        # The copy is the caller's: editing it does not change the library.
        m.apply_translation((1, 0, 0))
        assert abs(spec.trimesh().bounds[0, 2]) < 2e-3


def test_pybullet_meshes_are_scaled_and_split(lib: ObjectLibrary) -> None:
    duck = lib.get("rubber_duck")
    assert abs(max(duck.size) - 0.085) < 1e-3  # visual mesh scaled like its vhacd pieces
    coll = [p for p in duck.parts() if p.collides]
    assert len(coll) >= 4  # duck_vhacd.obj holds several convex pieces
    assert all(trimesh.Trimesh(p.vertices, p.faces).is_convex for p in coll)
    assert "pybullet_data" in duck.source


def test_unknown_name_raises(lib: ObjectLibrary) -> None:
    with pytest.raises(UnknownObjectError, match="musterd_bottle.*mustard_bottle"):
        lib.get("musterd_bottle")
    with pytest.raises(InvalidInputError, match="category"):
        lib.names("furniture")


def _write_cube_obj(path: Path, size: float) -> None:
    h = size / 2
    v = [(x, y, z) for x in (-h, h) for y in (-h, h) for z in (-h, h)]
    faces = [(1, 3, 4), (1, 4, 2), (5, 6, 8), (5, 8, 7), (1, 2, 6), (1, 6, 5),
             (3, 7, 8), (3, 8, 4), (1, 5, 7), (1, 7, 3), (2, 4, 8), (2, 8, 6)]
    lines = [f"v {a} {b} {c}" for a, b, c in v] + [f"f {a} {b} {c}" for a, b, c in faces]
    path.write_text("\n".join(lines) + "\n")


def test_from_folder_loads_user_meshes(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("TELEOGRASP_CACHE", str(tmp_path / "cache"))
    (tmp_path / "objs" / "toy").mkdir(parents=True)
    (tmp_path / "objs" / "hardware").mkdir()
    _write_cube_obj(tmp_path / "objs" / "toy" / "Tiny Cube.obj", 0.02)
    a = trimesh.creation.box((0.06, 0.02, 0.02))
    a.apply_translation((0.02, 0, 0))
    b = trimesh.creation.box((0.02, 0.06, 0.02))
    b.apply_translation((0, 0.02, 0))
    a.union(b).export(tmp_path / "objs" / "hardware" / "bracket.stl")
    lib = ObjectLibrary.from_folder(tmp_path / "objs")
    assert lib.names() == ["bracket", "tiny_cube"]
    cube = lib.get("tiny_cube")
    assert cube.category == "toy"
    np.testing.assert_allclose(cube.size, (0.02, 0.02, 0.02), atol=1e-9)
    assert 0.005 <= cube.mass <= 2.0
    bracket = lib.get("bracket")
    coll = [p for p in bracket.parts() if p.collides]
    assert len(coll) >= 2  # concave: decomposed by CoACD ...
    assert list((tmp_path / "cache" / "coacd").glob("*.npz"))  # ... and cached on disk
    again = ObjectLibrary.from_folder(tmp_path / "objs").get("bracket")
    for p, q in zip(coll, [p for p in again.parts() if p.collides]):
        np.testing.assert_array_equal(p.vertices, q.vertices)  # deterministic


def test_from_folder_bad_input(tmp_path: Path) -> None:
    with pytest.raises(InvalidInputError, match="does not exist"):
        ObjectLibrary.from_folder(tmp_path / "missing")
    (tmp_path / "a" / "furniture").mkdir(parents=True)
    with pytest.raises(InvalidInputError, match="furniture"):
        ObjectLibrary.from_folder(tmp_path / "a")
    (tmp_path / "b" / "toy").mkdir(parents=True)
    with pytest.raises(InvalidInputError, match="no mesh files"):
        ObjectLibrary.from_folder(tmp_path / "b")
    (tmp_path / "c" / "toy").mkdir(parents=True)
    (tmp_path / "c" / "toy" / "broken.obj").write_text("this is not a mesh\nf 1 2 3\n")
    with pytest.raises(MeshLoadError, match="broken.obj"):
        ObjectLibrary.from_folder(tmp_path / "c")

"""The object library: named object types of five categories that scenes place on the table.

An :class:`~scenes.objects.spec.ObjectSpec` describes one object type. :class:`ObjectLibrary`
holds the built-in set (``ObjectLibrary.default()``, see :mod:`scenes.objects.catalog`) and user
sets loaded from a folder of meshes (``ObjectLibrary.from_folder(dir)``, subfolder name =
category).

Geometry is built lazily (a pybullet mesh is read, a CoACD decomposition computed or taken from
its cache, on first use). ``ObjectSpec.trimesh()`` returns the object's surface in its body frame;
the encoder's shape set samples it (``ObjectSpec.sample_surface``).
"""

from __future__ import annotations

import difflib
from collections.abc import Iterator, Sequence
from pathlib import Path

from scenes.objects.spec import CATEGORIES, MESH_SUFFIXES, ObjectSpec
from teleograsp.core.errors import InvalidInputError, UnknownObjectError

__all__ = ["CATEGORIES", "ObjectLibrary", "ObjectSpec"]


class ObjectLibrary:
    """A set of object types by name."""

    def __init__(self, specs: Sequence[ObjectSpec]) -> None:
        self._specs: dict[str, ObjectSpec] = {}
        for s in specs:
            if s.name in self._specs:
                raise InvalidInputError(f"duplicate object name {s.name!r} in the library")
            self._specs[s.name] = s

    @classmethod
    def default(cls) -> ObjectLibrary:
        """The built-in library (procedural shapes and pybullet_data meshes)."""
        from scenes.objects.catalog import default_specs

        return cls(default_specs())

    @classmethod
    def from_folder(cls, root: str | Path, scale: float = 1.0, density: float = 400.0,
                    decompose: str = "coacd") -> ObjectLibrary:
        """Load a user set: ``root/<category>/<name>.(obj|stl|...)``; subfolder = category.

        Args:
            root: the folder.
            scale: factor from file units to metres (e.g. 0.001 for millimetres).
            density: kg/m^3 for the mass (from the mesh's convex hull volume), clamped to
                [5 g, 2 kg].
            decompose: ``"coacd"`` (cached) for concave meshes, or ``"hull"``.

        Raises:
            InvalidInputError: the folder is missing, a subfolder is not a category, or no mesh
                was found.
            MeshLoadError: a mesh file does not load (the message names the file).
        """
        from scenes.objects.catalog import mesh_name, user_mesh_spec

        root = Path(root)
        if not root.is_dir():
            raise InvalidInputError(f"object folder {root} does not exist")
        specs = []
        files = []
        for sub in sorted(p for p in root.iterdir() if p.is_dir()):
            if sub.name not in CATEGORIES:
                raise InvalidInputError(
                    f"{sub}: subfolder name {sub.name!r} is not a category {CATEGORIES}")
            files += [f for f in sorted(sub.iterdir()) if f.suffix.lower() in MESH_SUFFIXES]
        stems = [mesh_name(f) for f in files]
        taken: set[str] = set()
        for f, stem in zip(files, stems):
            # Two files of one name (in two categories, or item.obj beside item.stl) stay
            # two objects: the category and then a counter tell them apart.
            name = stem if stems.count(stem) == 1 else f"{f.parent.name}_{stem}"
            k = 2
            while name in taken:
                name, k = f"{f.parent.name}_{stem}_{k}", k + 1
            taken.add(name)
            specs.append(user_mesh_spec(f, f.parent.name, scale, density, decompose, name))
        if not specs:
            raise InvalidInputError(f"no mesh files ({', '.join(MESH_SUFFIXES)}) under {root}")
        lib = cls(specs)
        for s in specs:
            s.parts()  # load now: a broken file raises MeshLoadError naming it
        return lib

    def merged(self, other: ObjectLibrary) -> ObjectLibrary:
        """A library with both sets (names must not clash)."""
        return ObjectLibrary(list(self) + list(other))

    def get(self, name: str) -> ObjectSpec:
        """The object type ``name``.

        Raises:
            UnknownObjectError: no such name (the message suggests close names).
        """
        try:
            return self._specs[name]
        except KeyError:
            close = difflib.get_close_matches(str(name), list(self._specs), n=3)
            hint = f"; did you mean {', '.join(close)}?" if close else ""
            raise UnknownObjectError(
                f"unknown object {name!r} (library has {len(self._specs)} objects){hint}"
            ) from None

    def names(self, category: str | None = None) -> list[str]:
        """Object names, optionally of one category, in library order."""
        if category is not None and category not in CATEGORIES:
            raise InvalidInputError(f"category {category!r} is not one of {CATEGORIES}")
        return [n for n, s in self._specs.items() if category is None or s.category == category]

    @property
    def categories(self) -> tuple[str, ...]:
        """Categories that have at least one object, in :data:`CATEGORIES` order."""
        present = {s.category for s in self._specs.values()}
        return tuple(c for c in CATEGORIES if c in present)

    def graspable_names(self) -> list[str]:
        """Names of the objects that fit the gripper (:attr:`ObjectSpec.fits_gripper`)."""
        return [n for n, s in self._specs.items() if s.fits_gripper]

    def __len__(self) -> int:
        return len(self._specs)

    def __contains__(self, name: object) -> bool:
        return name in self._specs

    def __iter__(self) -> Iterator[ObjectSpec]:
        return iter(self._specs.values())

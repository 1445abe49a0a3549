"""Mesh objects: load OBJ/STL files (pybullet_data or a user folder), scale them to a real size
and split them into convex pieces for MuJoCo's collision detection.

Nothing is copied into the repository: pybullet meshes are resolved at run time with
``pybullet_data.getDataPath()``. Convex decompositions computed with CoACD are cached on disk in
``$TELEOGRASP_CACHE`` (default ``~/.cache/teleograsp``)/``coacd``, keyed by a hash of the mesh and
the parameters; CoACD runs with a fixed seed, so the cache is deterministic.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Sequence
from functools import lru_cache
from pathlib import Path
from typing import Literal

import numpy as np
import trimesh

from scenes.objects.parts import RGBA, Part, mesh
from teleograsp.core.errors import MeshLoadError

Decompose = Literal["split", "coacd", "hull"]
_MAX_PIECES = 24


def pybullet_data_path(relative: str) -> Path:
    """Absolute path of a file inside the pybullet wheel's data folder.

    Raises:
        MeshLoadError: the file is not there (pybullet missing or a different version).
    """
    import pybullet_data

    p = Path(pybullet_data.getDataPath()) / relative
    if not p.is_file():
        raise MeshLoadError(f"pybullet_data mesh {relative!r} not found at {p}")
    return p


def cache_dir() -> Path:
    """The on-disk cache folder for convex decompositions."""
    root = os.environ.get("TELEOGRASP_CACHE")
    base = Path(root) if root else Path.home() / ".cache" / "teleograsp"
    return base / "coacd"


@lru_cache(maxsize=256)
def _load_raw(path_str: str) -> trimesh.Trimesh:
    path = Path(path_str)
    if not path.is_file():
        raise MeshLoadError(f"mesh file {path} does not exist")
    try:
        loaded = trimesh.load(path, force="mesh", process=True)
    except Exception as e:  # trimesh raises many types for broken files
        raise MeshLoadError(f"mesh file {path} could not be loaded: {e}") from e
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise MeshLoadError(f"mesh file {path} holds no triangles")
    if not np.all(np.isfinite(loaded.vertices)):
        raise MeshLoadError(f"mesh file {path} has NaN or inf vertices")
    loaded.merge_vertices()
    if float(np.max(loaded.extents)) <= 0.0:
        raise MeshLoadError(f"mesh file {path} is degenerate (zero extent)")
    return loaded


def load_mesh(path: Path, size: float | None = None, scale: float = 1.0,
              R_fix: np.ndarray | None = None, like: Path | None = None) -> trimesh.Trimesh:
    """Load a mesh, rotate it upright, scale it and put it on z = 0 centred in x, y.

    Args:
        path: OBJ/STL/... file.
        size: wanted largest extent in metres (overrides ``scale``), or None.
        scale: uniform scale when ``size`` is None.
        R_fix: (3, 3) rotation applied first (e.g. a y-up file to z-up).
        like: take the scale and centring from this file instead (so a visual mesh and its
            collision pieces stay aligned).

    Returns:
        A new mesh in the object's body frame (metres).

    Raises:
        MeshLoadError: missing, unreadable, empty or degenerate file (the message names it).
    """
    ref = _load_raw(str(Path(like if like is not None else path).resolve()))
    T = _normalising_T(ref, size, scale, R_fix)
    m = _load_raw(str(Path(path).resolve())).copy()
    m.apply_transform(T)
    return m


def _normalising_T(m: trimesh.Trimesh, size: float | None, scale: float,
                   R_fix: np.ndarray | None) -> np.ndarray:
    R = np.eye(3) if R_fix is None else np.asarray(R_fix, dtype=np.float64)
    v = np.asarray(m.vertices) @ R.T
    ext = v.max(axis=0) - v.min(axis=0)
    k = size / float(np.max(ext)) if size is not None else scale
    lo, hi = k * v.min(axis=0), k * v.max(axis=0)
    T = np.eye(4)
    T[:3, :3] = k * R
    T[:3, 3] = (-0.5 * (lo[0] + hi[0]), -0.5 * (lo[1] + hi[1]), -lo[2])
    return T


def convex_pieces(m: trimesh.Trimesh, method: Decompose = "split",
                  max_hulls: int = 16) -> list[trimesh.Trimesh]:
    """Split a mesh into convex pieces (each piece's convex hull).

    Args:
        m: the mesh in the body frame.
        method: ``"split"`` = its connected components (VHACD files already hold one convex
            piece per component); ``"coacd"`` = CoACD decomposition (cached on disk);
            ``"hull"`` = one convex hull.
        max_hulls: CoACD's limit on pieces.
    """
    if method == "hull":
        return [m.convex_hull]
    if method == "split":
        comps = [c for c in m.split(only_watertight=False) if len(c.faces) >= 4]
        hulls = []
        for c in comps:
            try:
                h = c.convex_hull
            except Exception:  # flat or degenerate component: nothing to collide with
                continue
            if h.volume > 1e-10:
                hulls.append(h)
        hulls.sort(key=lambda h: -h.volume)
        if not hulls:
            return [m.convex_hull]
        return hulls[:_MAX_PIECES]
    return _coacd_cached(m, max_hulls)


def _coacd_cached(m: trimesh.Trimesh, max_hulls: int) -> list[trimesh.Trimesh]:
    v = np.ascontiguousarray(m.vertices, dtype=np.float64)
    f = np.ascontiguousarray(m.faces, dtype=np.int32)
    params = f"coacd-v1 thr=0.08 max={max_hulls} res=1000 pre=30 seed=0"
    h = hashlib.sha256(v.tobytes() + f.tobytes() + params.encode()).hexdigest()[:32]
    path = cache_dir() / f"{h}.npz"
    if path.is_file():
        try:
            with np.load(path) as z:
                n = int(z["n"])
                return [trimesh.Trimesh(z[f"v{i}"], z[f"f{i}"], process=False) for i in range(n)]
        except (OSError, KeyError, ValueError):
            pass  # a corrupt cache entry is recomputed
    import coacd

    coacd.set_log_level("error")
    parts = coacd.run_coacd(coacd.Mesh(v, f), threshold=0.08, max_convex_hull=max_hulls,
                            preprocess_resolution=30, resolution=1000, mcts_iterations=60,
                            mcts_max_depth=2, mcts_nodes=10, seed=0)
    pieces = [trimesh.Trimesh(np.asarray(pv), np.asarray(pf), process=False).convex_hull
              for pv, pf in parts]
    path.parent.mkdir(parents=True, exist_ok=True)
    arrays: dict[str, np.ndarray] = {"n": np.array(len(pieces))}
    for i, p in enumerate(pieces):
        arrays[f"v{i}"] = np.asarray(p.vertices)
        arrays[f"f{i}"] = np.asarray(p.faces)
    tmp = path.with_suffix(f".{os.getpid()}.tmp.npz")
    np.savez(tmp, **arrays)  # type: ignore[arg-type]
    os.replace(tmp, path)
    return pieces


def mesh_parts(visual: trimesh.Trimesh | None, pieces: Sequence[trimesh.Trimesh],
               rgba: RGBA | None = None) -> list[Part]:
    """Parts of a mesh object: a visual mesh (or the pieces themselves when None) plus the
    convex collision pieces."""
    if visual is None:
        return [mesh(p, rgba, "both") for p in pieces]
    return [mesh(visual, rgba, "visual")] + [mesh(p, rgba, "collision") for p in pieces]


def is_nearly_convex(m: trimesh.Trimesh, tol: float = 0.05) -> bool:
    """True if the mesh fills its convex hull to within ``tol`` (by volume)."""
    if not m.is_watertight:
        return False
    hv = float(m.convex_hull.volume)
    return hv > 0 and abs(float(m.volume)) >= (1.0 - tol) * hv

"""How an object moved on the table between a demonstration and now: planar registration.

Seen from above, an object's cloud is a filled region; its outline carries the pose. The
registration (:func:`estimate_planar_motion`) works on the table plane:

1. Centre both clouds on their horizontal centroids and divide the new one by the size ratio
   (:class:`~grasping.demos.geometry.ObjectShape` radii).
2. Global yaw search: circular cross-correlation (FFT) of the two clouds' radius-weighted polar
   histograms gives the two best yaws (:func:`yaw_candidates`).
3. Refinement: point-to-line ICP of the new outline (:func:`outline_points`) onto the demonstrated
   one, whose tangent normals are precomputed (:class:`PlanarModel`, cached per demonstration):
   each step solves the linearised 3-parameter (yaw, x, y) least squares in closed form. Two
   iterations from each start, then the better one to convergence.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy.spatial import KDTree

from grasping.demos.geometry import (
    MIN_POINTS,
    ObjectShape,
    PlanarMotion,
    check_cloud,
    object_shape,
    subsample,
)
from teleograsp.core.errors import InvalidInputError
from teleograsp.core.reductions import row_norms

Array = NDArray[np.float64]


_KERNEL = np.ones((3, 3), np.uint8)


def _erode(occ: NDArray[np.uint8]) -> NDArray[np.uint8]:
    out = cv2.erode(occ, _KERNEL, borderType=cv2.BORDER_CONSTANT, borderValue=0)
    return np.asarray(out, dtype=np.uint8)  # (no copy: OpenCV returns uint8 for uint8)


def outline_points(xy: Array, cell: float) -> Array:
    """The points of a filled planar cloud (N, 2) that lie on its outline.

    The points are binned into a grid of ``cell`` metres, closed (holes of sparse sampling
    filled) and the occupied cells that touch an empty one form the outline; the points in those
    cells are returned (sub-cell accurate, unlike the cell centres).
    """
    # Per column: the same extremes as along axis 0 (a minimum has no rounding), faster.
    lo = np.array([xy[:, 0].min(), xy[:, 1].min()]) - 2 * cell
    ij = np.floor((xy - lo) / cell).astype(np.intp)
    shape = (int(ij[:, 0].max()) + 3, int(ij[:, 1].max()) + 3)
    if max(shape) > 4096:
        raise InvalidInputError(f"outline grid {shape} too large; cell {cell} m too fine")
    occ = np.zeros(shape, np.uint8)
    occ[ij[:, 0], ij[:, 1]] = 1
    # Binary closing then erosion by a 3 x 3 square, outside the grid empty (scipy.ndimage's
    # binary_closing / binary_erosion with border_value=0, in OpenCV: the same cells).
    occ = _erode(np.asarray(cv2.dilate(occ, _KERNEL, borderType=cv2.BORDER_CONSTANT,
                                       borderValue=0), dtype=np.uint8))
    edge = occ > _erode(occ)
    sel = edge[ij[:, 0], ij[:, 1]]
    return xy[sel] if np.count_nonzero(sel) >= MIN_POINTS else xy


def _normals(points: Array, tree: KDTree, k: int = 8) -> Array:
    """Unit normals (N, 2) of a planar curve sampled by ``points`` (local PCA of k neighbours)."""
    _, idx = tree.query(points, k=min(k, len(points)))
    nb = points[np.asarray(idx, dtype=np.intp)]  # (N, k, 2)
    d = nb - nb.mean(axis=1, keepdims=True)
    cxx, cyy = (d[..., 0] ** 2).sum(1), (d[..., 1] ** 2).sum(1)
    cxy = (d[..., 0] * d[..., 1]).sum(1)
    theta = 0.5 * np.arctan2(2 * cxy, cxx - cyy)  # tangent direction
    return np.stack([-np.sin(theta), np.cos(theta)], axis=1)


def _polar_signature(xy: Array, bins: int) -> Array:
    """Radius-weighted angular histogram of centred points (bins,), sums to one."""
    ang = np.arctan2(xy[:, 1], xy[:, 0])
    idx = ((ang + np.pi) / (2 * np.pi) * bins).astype(np.intp) % bins
    h = np.bincount(idx, weights=row_norms(xy), minlength=bins)  # np.linalg.norm(xy, axis=1)
    return h / max(h.sum(), 1e-12)


def _signature_spectrum(xy: Array, bins: int) -> NDArray[np.complex128]:
    """The conjugate spectrum (bins,) of :func:`_polar_signature`, the source side of
    :func:`yaw_candidates`' correlation."""
    return np.conj(np.fft.fft(_polar_signature(xy, bins)))


def yaw_candidates(src: Array, dst: Array, bins: int = 180, num: int = 2,
                   src_spectrum: NDArray[np.complex128] | None = None) -> list[float]:
    """The ``num`` best yaws turning centred ``src`` (N, 2) onto centred ``dst`` by circular
    cross-correlation of their polar signatures (peaks at least 20 degrees apart);
    ``src_spectrum``: ``src``'s :func:`_signature_spectrum` when already known."""
    fa = _signature_spectrum(src, bins) if src_spectrum is None else src_spectrum
    b = _polar_signature(dst, bins)
    corr = np.real(np.fft.ifft(fa * np.fft.fft(b)))  # b ~ roll(a, s)
    sep = max(int(round(bins * 20 / 360)), 1)
    out: list[int] = []
    for s in np.argsort(-corr).tolist():  # Python ints: the peak test runs per element
        if all(min(abs(s - o), bins - abs(s - o)) >= sep for o in out):
            out.append(int(s))
        if len(out) == num:
            break
    return [2 * np.pi * s / bins for s in out]


@dataclass(frozen=True)
class PlanarModel:
    """An object's cloud prepared for registration: its shape, a subsample of its horizontal
    points (``fill``) and of its outline, centred on ``shape.centre``; the outline's search tree
    and tangent normals are built on first use (only a registration target needs them)."""

    shape: ObjectShape
    fill: Array
    outline: Array

    @cached_property
    def tree(self) -> KDTree:
        return KDTree(self.outline)

    @cached_property
    def normals(self) -> Array:
        """(L, 2) unit normals of the outline."""
        return _normals(self.outline, self.tree)

    @cached_property
    def spectrum(self) -> NDArray[np.complex128]:
        """(180,) the fill's polar-signature spectrum (a registration source needs it)."""
        return _signature_spectrum(self.fill, 180)


def planar_model(points_world: NDArray, table_z: float = 0.0, max_points: int = 250,
                 shape: ObjectShape | None = None) -> PlanarModel:
    """Prepare a cloud (N, 3), world frame, for :func:`estimate_planar_motion` (``shape``: its
    :func:`object_shape`, when already known)."""
    p = check_cloud(points_world, "object cloud")
    sh = shape or object_shape(p, table_z)
    xy = subsample(p[:, :2], 8 * max_points, 1) - sh.centre[:2]
    outline = subsample(outline_points(xy, sh.radius / 30.0), max_points, 2)
    return PlanarModel(sh, subsample(xy, 4 * max_points, 3), outline)


def _icp_point_to_line(src: Array, dst: Array, normals: Array, tree: KDTree, yaw0: float,
                       t0: Array, iterations: int) -> tuple[float, Array, float]:
    """Align ``src`` (N, 2) onto the curve ``dst`` with normals: yaw, shift, rms residual.

    The residual's rms is that of the last iteration's matches (before its update), computed
    once after the loop; the convergence test runs on Python floats (the same comparisons).
    ``tests/test_demos_registration_fast.py`` holds the per-iteration form it replaces.
    """
    yaw, t = float(yaw0), np.asarray(t0, dtype=np.float64).copy()
    last: Array | None = None  # the last iteration's residuals
    k = max(int(0.9 * len(src)) - 1, 0)
    for _ in range(iterations):
        c, s = np.cos(yaw), np.sin(yaw)
        moved = src @ np.array([[c, s], [-s, c]]) + t
        dist, idx = tree.query(moved)
        dist, idx = np.asarray(dist, dtype=np.float64), np.asarray(idx, dtype=np.intp)
        keep = dist <= np.partition(dist, k)[k] + 1e-12  # trim the worst 10 % (partial views)
        near = idx[keep]
        m, q, n = moved[keep], dst[near], normals[near]
        r = last = np.einsum("ij,ij->i", n, m - q)
        # update R <- rot(d) R, t <- rot(d) t + dt; to first order moved <- moved + d J moved
        # + dt with J = rot(90 deg), so each residual is linear in (d, dt)
        A = np.empty((len(n), 3))
        np.subtract(n[:, 1] * m[:, 0], n[:, 0] * m[:, 1], out=A[:, 0])
        A[:, 1:] = n
        x = _lstsq(A, -r)
        x0, x1, x2 = x.tolist()
        yaw += x0
        c2, s2 = np.cos(x[0]), np.sin(x[0])
        t = np.array([[c2, -s2], [s2, c2]]) @ t + x[1:]
        if abs(x0) < 2e-4 and max(abs(x1), abs(x2)) < 2e-5:  # 0.01 deg, 0.02 mm
            break
    rms = np.inf if last is None else float(np.sqrt(np.mean(last**2)))
    return yaw, t, rms


_LSTSQ_RCOND: dict[int, float] = {}


try:  # numpy's private lstsq gufunc: where a numpy lacks it, its public lstsq is used
    from numpy.linalg import _umath_linalg  # type: ignore[attr-defined]

    _GELSD = _umath_linalg.lstsq
except (ImportError, AttributeError):  # pragma: no cover - depends on the numpy build
    _GELSD = None


def _lstsq(A: Array, b: Array) -> Array:
    """``np.linalg.lstsq(A, b, rcond=None)[0]`` for a float64 (M, 3) ``A`` (M >= 3) and (M,)
    ``b``: the same LAPACK solve (numpy's ``gelsd`` gufunc, the same default ``rcond``)
    without the wrapper's checks and conversions, which cost as much as the solve
    (``tests/test_demos_registration_fast.py`` holds it to numpy's bit for bit)."""
    if _GELSD is None:  # pragma: no cover
        return np.asarray(np.linalg.lstsq(A, b, rcond=None)[0], np.float64)
    m = A.shape[0]
    rcond = _LSTSQ_RCOND.get(m)
    if rcond is None:
        rcond = _LSTSQ_RCOND[m] = float(np.finfo(np.float64).eps * max(m, A.shape[1]))
    with np.errstate(call=_lstsq_failed, invalid="call", over="ignore", divide="ignore",
                     under="ignore"):
        x = _GELSD(A, b[:, None], rcond, signature="ddd->ddid")[0]
    return x[:, 0].copy()


def _lstsq_failed(err: str, flag: int) -> None:
    raise np.linalg.LinAlgError("SVD did not converge in Linear Least Squares")


def estimate_planar_motion(old: NDArray | PlanarModel, new: NDArray | PlanarModel,
                           table_z: float = 0.0, iterations: int = 6) -> PlanarMotion:
    """How an object moved on the table between two views of it (see the module docstring).

    Args:
        old: the demonstrated object's cloud (N, 3), world frame, or its :func:`planar_model`.
        new: the detected object's cloud, or its model.

    Returns:
        The motion old -> new, with ``scale`` = size ratio new/old and ``rms`` the residual (m).
    """
    ma = old if isinstance(old, PlanarModel) else planar_model(old, table_z)
    mb = new if isinstance(new, PlanarModel) else planar_model(new, table_z)
    sa, sb = ma.shape, mb.shape
    scale = sb.radius / sa.radius
    src = subsample(mb.outline, 150, 5) / scale  # new -> old: the demonstration keeps its tree
    starts = [-y for y in yaw_candidates(ma.fill, mb.fill / scale, src_spectrum=ma.spectrum)]
    coarse = [_icp_point_to_line(src, ma.outline, ma.normals, ma.tree, y0, np.zeros(2), 2)
              for y0 in starts]
    y0, t0, _ = min(coarse, key=lambda r: r[2])
    yaw_no, t_no, rms = _icp_point_to_line(src, ma.outline, ma.normals, ma.tree, y0, t0,
                                           iterations)
    # old = R_no new + t_no  =>  new = R_no^T (old - t_no)
    c, s = np.cos(yaw_no), np.sin(yaw_no)
    t = -(np.array([[c, s], [-s, c]]) @ t_no)
    centre_new = sb.centre.copy()
    centre_new[:2] += scale * t
    yaw = -yaw_no
    return PlanarMotion(centre_old=sa.centre, centre_new=centre_new,
                        yaw=float(np.arctan2(np.sin(yaw), np.cos(yaw))), scale=scale,
                        height_ratio=sb.height / sa.height, rms=rms * scale)

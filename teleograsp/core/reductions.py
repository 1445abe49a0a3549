"""Column means and row norms of point arrays, bit for bit numpy's, in fewer passes.

numpy reduces the rows of an (N, K) array one after another: ``p.mean(axis=0)`` is, per column,
the running sum ``((p[0] + p[1]) + p[2]) + ...`` divided by N, and
``np.linalg.norm(d, axis=1)`` is ``sqrt((d0 * d0 + d1 * d1) + d2 * d2)`` per row. Written per
column (a running sum by ``np.add.accumulate``, the squares added column by column) the same
additions happen in the same order, so the results are the same to the bit
(``tests/test_core_reductions.py`` checks them against numpy on clouds of many sizes and
layouts), without the strided iteration over K-element rows that makes numpy's forms slow
for the per-object clouds of the grasp engine (thousands of points, K = 2 or 3).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


def column_means(p: NDArray[np.float64]) -> Array:
    """``p.mean(axis=0)`` of a float64 (N, K) array, N >= 1 (the same values)."""
    n, k = p.shape
    out = np.empty(k)
    buf = np.empty(n)
    for j in range(k):
        np.add.accumulate(p[:, j], out=buf)
        out[j] = buf[-1]
    out /= n
    return out


def squared_row_norms(d: NDArray[np.float64]) -> Array:
    """(N,) the per-row sums of squares of a float64 (N, K) array that
    ``np.linalg.norm(d, axis=1)`` takes the square root of (the same values)."""
    s = d[:, 0] * d[:, 0]
    for j in range(1, d.shape[1]):
        c = d[:, j]
        s += c * c
    return s


def row_norms(d: NDArray[np.float64]) -> Array:
    """``np.linalg.norm(d, axis=1)`` of a float64 (N, K) array (the same values)."""
    return np.sqrt(squared_row_norms(d))


def max_distance(p: NDArray[np.float64], centre: NDArray[np.float64]) -> float:
    """``float(np.max(np.linalg.norm(p - centre, axis=1)))`` for a float64 (N, K) array and
    centre (K,), N >= 1 (the same value: the square root is monotonic and correctly rounded,
    so the root of the largest sum is the largest root)."""
    s = None
    for j in range(p.shape[1]):
        c = p[:, j] - centre[j]
        c *= c
        s = c if s is None else np.add(s, c, out=s)
    assert s is not None
    return float(np.sqrt(s.max()))


def percentile(a: NDArray[np.float64], q: float) -> float:
    """``float(np.percentile(a, q))`` (the default "linear" method) of a finite float64 (N,)
    array, N >= 1, and a percentile q in [0, 100]: the same virtual index, order statistics
    (``np.partition``) and interpolation, without ``np.percentile``'s general machinery."""
    n = a.shape[0]
    qf = float(np.true_divide(q, 100))
    vi = (n - 1) * qf  # numpy's virtual index of the linear method
    if vi >= n - 1:
        return float(a.max())  # both neighbours are the last order statistic
    if vi < 0:
        return float(a.min())
    i = math.floor(vi)
    part = np.partition(a, (i, i + 1))
    lo, hi = float(part[i]), float(part[i + 1])
    t = vi - i
    diff = hi - lo
    return hi - diff * (1.0 - t) if t >= 0.5 else lo + diff * t

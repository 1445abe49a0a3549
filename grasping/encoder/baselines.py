"""Retrieval baselines that need no learning: a global shape descriptor and Chamfer distance.

Both see the same normalised clouds (centred, unit radius) as the encoder.

- Descriptor: the cloud's principal extents (sqrt of the covariance eigenvalues, sorted, divided
  by the largest) and its D2 shape distribution (histogram of distances between random point
  pairs, Osada et al. 2002); similarity = -(L1 of histograms + L1 of extents).
- Chamfer: symmetric mean nearest-neighbour distance after centring; similarity = -Chamfer.
"""

from __future__ import annotations

import numpy as np
import torch
from numpy.typing import NDArray

from grasping.encoder.augment import prepare

D2_BINS = 32
D2_PAIRS = 4096


def prepared_batch(clouds: NDArray, points: int) -> NDArray[np.float32]:
    """(M, N, 3) raw clouds -> (M, points, 3) normalised, deterministically resampled."""
    return np.stack([prepare(c, points, seed=i)[0] for i, c in enumerate(clouds)])


def shape_descriptor(cloud: NDArray, rng: np.random.Generator) -> NDArray[np.float64]:
    """(N, 3) normalised cloud -> (3 + D2_BINS,) descriptor: extents and the D2 histogram."""
    c = cloud - cloud.mean(axis=0)
    ev = np.sqrt(np.maximum(np.linalg.eigvalsh(np.cov(c.T)), 0.0))[::-1]
    extents = ev / max(ev[0], 1e-9)
    i, j = rng.integers(0, len(c), (2, D2_PAIRS))
    d = np.linalg.norm(c[i] - c[j], axis=1)
    hist, _ = np.histogram(d, bins=D2_BINS, range=(0.0, 2.0))
    return np.concatenate([extents, hist / hist.sum()])


def descriptor_similarity(query: NDArray, library: NDArray) -> NDArray[np.float64]:
    """(Q, N, 3), (L, N, 3) normalised clouds -> (Q, L) similarity = -descriptor distance."""
    rng = np.random.default_rng(0)
    dq = np.stack([shape_descriptor(c, rng) for c in query])
    dl = np.stack([shape_descriptor(c, rng) for c in library])
    return -np.abs(dq[:, None, :] - dl[None, :, :]).sum(axis=2)


def chamfer_similarity(query: NDArray, library: NDArray, points: int = 256,
                       q_chunk: int = 8, l_chunk: int = 64) -> NDArray[np.float64]:
    """(Q, N, 3), (L, N, 3) normalised clouds -> (Q, L) similarity = -symmetric Chamfer distance.

    Clouds are subsampled to ``points`` (first points: they are already in random order).
    """
    points = min(points, query.shape[1], library.shape[1])
    q = torch.from_numpy(np.ascontiguousarray(query[:, :points], np.float32))
    lib = torch.from_numpy(np.ascontiguousarray(library[:, :points], np.float32))
    out = np.zeros((len(q), len(lib)))
    with torch.inference_mode():
        for s in range(0, len(q), q_chunk):
            qa = q[s:s + q_chunk]  # (c, P, 3)
            for t in range(0, len(lib), l_chunk):
                lb = lib[t:t + l_chunk]
                d = torch.cdist(qa.unsqueeze(1).expand(-1, len(lb), -1, -1).reshape(-1, points, 3),
                                lb.unsqueeze(0).expand(len(qa), -1, -1, -1).reshape(-1, points, 3))
                cd = d.min(dim=2).values.mean(dim=1) + d.min(dim=1).values.mean(dim=1)
                out[s:s + len(qa), t:t + len(lb)] = cd.view(len(qa), len(lb)).numpy()
    return -out

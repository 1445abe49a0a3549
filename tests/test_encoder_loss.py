"""NT-Xent against a straightforward loop over the 2N samples (with k = i masked)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from grasping.encoder.loss import nt_xent
from teleograsp.core.errors import InvalidInputError


def reference_nt_xent(z_a: np.ndarray, z_b: np.ndarray, t: float) -> float:
    z = np.concatenate([z_a, z_b]).astype(np.float64)
    n2 = len(z)
    n = n2 // 2

    def cos(u: np.ndarray, v: np.ndarray) -> float:
        return float(u @ v / (np.linalg.norm(u) * np.linalg.norm(v)))

    total = 0.0
    for i in range(n2):
        p = i + n if i < n else i - n
        num = math.exp(cos(z[i], z[p]) / t)
        den = sum(math.exp(cos(z[i], z[k]) / t) for k in range(n2) if k != i)
        total += -math.log(num / den)
    return total / n2


@pytest.mark.parametrize(("n", "p", "t"), [(2, 3, 0.1), (5, 8, 0.1), (16, 32, 0.1), (7, 4, 0.5)])
def test_matches_loop_reference(n: int, p: int, t: float) -> None:
    rng = np.random.default_rng(n * 100 + p)
    z_a, z_b = rng.normal(size=(n, p)), rng.normal(size=(n, p))
    got = float(nt_xent(torch.tensor(z_a), torch.tensor(z_b), t))
    assert got == pytest.approx(reference_nt_xent(z_a, z_b, t), rel=1e-9, abs=1e-9)


def test_masking_of_self_similarity_matters() -> None:
    """Without the k != i mask every row would carry exp(1/t); the result must differ."""
    rng = np.random.default_rng(3)
    z_a, z_b = rng.normal(size=(6, 5)), rng.normal(size=(6, 5))
    z = np.concatenate([z_a, z_b])
    zn = z / np.linalg.norm(z, axis=1, keepdims=True)
    logits = zn @ zn.T / 0.1
    target = np.r_[np.arange(6, 12), np.arange(0, 6)]
    unmasked = float(np.mean(np.log(np.exp(logits).sum(1)) - logits[np.arange(12), target]))
    got = float(nt_xent(torch.tensor(z_a), torch.tensor(z_b), 0.1))
    assert abs(got - unmasked) > 1e-3
    assert got == pytest.approx(reference_nt_xent(z_a, z_b, 0.1), rel=1e-9)


def test_scale_invariant_and_perfect_pairs_low() -> None:
    rng = np.random.default_rng(4)
    z_a, z_b = rng.normal(size=(8, 16)), rng.normal(size=(8, 16))
    base = float(nt_xent(torch.tensor(z_a), torch.tensor(z_b)))
    scaled = float(nt_xent(torch.tensor(3 * z_a), torch.tensor(0.5 * z_b)))
    assert scaled == pytest.approx(base, rel=1e-9)
    # Identical, mutually orthogonal pairs: the loss is near its minimum log(1 + (2N-2)e^{-10}).
    eye = np.eye(8, 16)
    low = float(nt_xent(torch.tensor(eye), torch.tensor(eye)))
    assert low == pytest.approx(math.log(1 + 14 * math.exp(-10)), rel=1e-6)
    assert low < base


def test_gradient_flows() -> None:
    z_a = torch.randn(4, 8, requires_grad=True)
    loss = nt_xent(z_a, torch.randn(4, 8))
    loss.backward()
    assert z_a.grad is not None and torch.isfinite(z_a.grad).all()


def test_bad_input() -> None:
    with pytest.raises(InvalidInputError, match="shape"):
        nt_xent(torch.randn(4, 8), torch.randn(5, 8))
    with pytest.raises(InvalidInputError, match="N>=2"):
        nt_xent(torch.randn(1, 8), torch.randn(1, 8))
    with pytest.raises(InvalidInputError, match="temperature"):
        nt_xent(torch.randn(4, 8), torch.randn(4, 8), temperature=0.0)

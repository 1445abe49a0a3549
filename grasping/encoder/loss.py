"""NT-Xent, the SimCLR loss: normalised temperature-scaled cross entropy over 2N samples."""

from __future__ import annotations

import torch
import torch.nn.functional as F

from teleograsp.core.errors import InvalidInputError


def nt_xent(z_a: torch.Tensor, z_b: torch.Tensor, temperature: float = 0.1) -> torch.Tensor:
    """Mean NT-Xent loss of N positive pairs (z_a[i], z_b[i]).

    With the 2N projections z = [z_a; z_b] and cosine similarity s_ij, the loss of sample i with
    positive p(i) is ``-log(exp(s_ip/t) / sum_{k != i} exp(s_ik/t))`` (k = i is masked out), and
    the result is the mean over all 2N samples.

    Args:
        z_a: (N, P) projections of the first views.
        z_b: (N, P) projections of the second views.
        temperature: t > 0 (the paper: 0.1).
    """
    if z_a.shape != z_b.shape or z_a.ndim != 2 or z_a.shape[0] < 2:
        raise InvalidInputError(f"nt_xent needs two (N>=2, P) tensors of one shape, got "
                                f"{tuple(z_a.shape)} and {tuple(z_b.shape)}")
    if temperature <= 0:
        raise InvalidInputError(f"temperature must be positive, got {temperature}")
    n = z_a.shape[0]
    z = F.normalize(torch.cat([z_a, z_b], dim=0), dim=1)
    logits = z @ z.T / temperature
    logits = logits.masked_fill(torch.eye(2 * n, dtype=torch.bool, device=z.device),
                                float("-inf"))
    target = torch.cat([torch.arange(n, 2 * n), torch.arange(0, n)]).to(z.device)
    return F.cross_entropy(logits, target)

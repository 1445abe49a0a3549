"""Encoder f and projector g: PointNet or a small DGCNN, both fast on a CPU.

``f`` maps a normalised cloud (B, N, 3) to the pooled feature h (B, 4w); ``g`` (an MLP) maps h to
z (B, P), where the NT-Xent loss lives. Per-point layers are ``nn.Linear`` on (B*N, C) rows,
about 3x faster on a CPU than the usual ``Conv1d(k=1)`` (measured: 1.7 s vs 5.3 s per training
step of 256 clouds x 512 points on 2 cores). ``scripts/bench_encoder.py`` compares the families
and widths for held-out retrieval against objects/s on one core; see ``weights/README.md``.
"""

from __future__ import annotations

import torch
from torch import nn

from grasping.encoder.config import ModelConfig  # re-exported: model.ModelConfig


class PointMLP(nn.Module):
    """Shared per-point MLP on (B, N, C) with BatchNorm over all points; the last layer has no
    ReLU (features go straight into max pooling)."""

    def __init__(self, channels: list[int]) -> None:
        super().__init__()
        pairs = list(zip(channels[:-1], channels[1:]))
        self.linears = nn.ModuleList(nn.Linear(a, b, bias=False) for a, b in pairs)
        self.norms = nn.ModuleList(nn.BatchNorm1d(b) for _, b in pairs)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        shape = x.shape[:-1]
        x = x.reshape(-1, x.shape[-1])
        last = len(self.linears) - 1
        for i, (lin, bn) in enumerate(zip(self.linears, self.norms)):
            x = bn(lin(x))
            if i < last:
                x = torch.relu(x)
        return x.view(*shape, -1)


def knn_edge_features(x: torch.Tensor, k: int) -> torch.Tensor:
    """EdgeConv input: (B, N, C) -> (B, N, k, 2C) of [x_j - x_i, x_i] over the k nearest j."""
    B, N, C = x.shape
    idx = torch.cdist(x, x).topk(k, dim=-1, largest=False).indices  # (B, N, k)
    flat = (idx + torch.arange(B, device=x.device).view(B, 1, 1) * N).reshape(-1)
    nbrs = x.reshape(B * N, C)[flat].view(B, N, k, C)
    centre = x.unsqueeze(2).expand(B, N, k, C)
    return torch.cat([nbrs - centre, centre], dim=-1)


class PointNetEncoder(nn.Module):
    """Per-point MLP 3 -> w -> 2w -> 4w, then max pooling (no T-Nets: inputs are normalised and
    rotation about the view axis is augmented)."""

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__()
        w = cfg.width
        self.mlp = PointMLP([3, w, 2 * w, 4 * w])

    def forward(self, points: torch.Tensor) -> torch.Tensor:
        """points (B, N, 3) -> h (B, 4w)."""
        return self.mlp(points).amax(dim=1)


class DGCNNEncoder(nn.Module):
    """One EdgeConv layer (k-NN in xyz, max over neighbours), then 2w -> 4w and max pooling."""

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__()
        w = cfg.width
        self.k = cfg.k
        self.edge = nn.Linear(6, w, bias=False)
        self.edge_norm = nn.BatchNorm1d(w)
        self.mlp = PointMLP([w, 2 * w, 4 * w])

    def forward(self, points: torch.Tensor) -> torch.Tensor:
        B, N, _ = points.shape
        e = self.edge(knn_edge_features(points, self.k))  # (B, N, k, w)
        e = self.edge_norm(e.reshape(-1, e.shape[-1])).view(B, N, self.k, -1)
        x = torch.nn.functional.leaky_relu(e, 0.2).amax(dim=2)  # (B, N, w)
        return self.mlp(x).amax(dim=1)


class ContrastiveModel(nn.Module):
    """f (encoder) and g (projector) of SimCLR."""

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__()
        self.cfg = cfg
        self.f: nn.Module = PointNetEncoder(cfg) if cfg.arch == "pointnet" else DGCNNEncoder(cfg)
        d, p = cfg.feature_dim, cfg.projection_dim
        self.g = nn.Sequential(nn.Linear(d, d, bias=False), nn.BatchNorm1d(d),
                               nn.ReLU(inplace=True), nn.Linear(d, p))

    def forward(self, points: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """points (B, N, 3) -> (h (B, 4w), z (B, P))."""
        h = self.f(points)
        return h, self.g(h)


def count_parameters(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())

"""NetVLAD (Arandjelović et al.): soft-assignment VLAD pooling as a layer."""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn


class NetVLAD(nn.Module):
    """Per-location L2 normalisation, soft assignment to ``clusters`` centroids by
    a 1×1 convolution with bias, residual aggregation, intra-normalisation,
    flattening and L2 normalisation: ``(B, C, H, W) → (B, clusters·C)``."""

    def __init__(self, dim: int, clusters: int, alpha: float = 30.0) -> None:
        super().__init__()
        self.dim, self.clusters, self.alpha = dim, clusters, alpha
        self.assign = nn.Conv2d(dim, clusters, kernel_size=1, bias=True)
        self.centroids = nn.Parameter(torch.rand(clusters, dim))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = F.normalize(x, dim=1)
        soft = F.softmax(self.assign(x).flatten(2), dim=1)  # (B, K, N)
        feats = x.flatten(2)  # (B, C, N)
        vlad = torch.einsum("bkn,bcn->bkc", soft, feats)
        vlad = vlad - soft.sum(dim=2).unsqueeze(2) * self.centroids.unsqueeze(0)
        vlad = F.normalize(vlad, dim=2)
        return F.normalize(vlad.flatten(1), dim=1)

    @torch.no_grad()
    def init_centroids(self, features: np.ndarray, seed: int = 0) -> None:
        """k-means on (L2-normalised) local features ``(N, C)``; the assignment
        convolution is set so that it prefers the nearest centroid."""
        from sklearn.cluster import KMeans

        feats = features / np.maximum(
            np.linalg.norm(features, axis=1, keepdims=True), 1e-12
        )
        km = KMeans(self.clusters, n_init=1, random_state=seed).fit(feats)
        c = km.cluster_centers_.astype(np.float32)
        c /= np.maximum(np.linalg.norm(c, axis=1, keepdims=True), 1e-12)
        self.centroids.copy_(torch.from_numpy(c))
        self.assign.weight.copy_(torch.from_numpy(2 * self.alpha * c)[:, :, None, None])
        self.assign.bias.copy_(torch.from_numpy(-self.alpha * (c**2).sum(1)))

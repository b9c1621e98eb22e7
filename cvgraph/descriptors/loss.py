"""The weighted soft-margin triplet loss of CVM-Net, over all in-batch negatives."""

from __future__ import annotations

import torch
import torch.nn.functional as F


def soft_margin_triplet(
    ground: torch.Tensor,
    aerial: torch.Tensor,
    alpha: float = 10.0,
    same_place: torch.Tensor | None = None,
    hard_fraction: float | None = None,
) -> torch.Tensor:
    """``mean log(1 + exp(α (d_pos − d_neg)))`` with ``d = 2 − 2 cos``, every
    other item of the batch a negative, ground→aerial and aerial→ground.

    ``same_place (B, B)`` marks pairs that are not negatives (geotags within a
    radius). ``hard_fraction`` keeps only the hardest share of the terms.
    """
    sim = ground @ aerial.T
    d = 2.0 - 2.0 * sim
    pos = d.diagonal()
    b = d.shape[0]
    valid = ~torch.eye(b, dtype=torch.bool, device=d.device)
    if same_place is not None:
        valid &= ~same_place
    g2a = F.softplus(alpha * (pos[:, None] - d))  # query ground i, negative aerial j
    a2g = F.softplus(alpha * (pos[None, :] - d))  # query aerial j, negative ground i
    terms = torch.cat([g2a[valid], a2g[valid]])
    if terms.numel() == 0:
        return d.sum() * 0.0
    if hard_fraction is not None:
        keep = max(1, int(hard_fraction * terms.numel()))
        terms = torch.topk(terms, keep).values
    return terms.mean()

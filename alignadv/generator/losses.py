"""Training losses of the forecaster: winner-takes-all pretraining (here) and DPO (dpo.py).

`wta_loss`: for each sample the mode whose mean is nearest to the logged future (ADE over its valid steps)
is the winner; the loss is its Laplace negative log-likelihood per valid coordinate plus
`classification_weight` × the cross-entropy of the mode logits against the winner. With intention points
(`model.anchors_from`) the winner is the mode whose point is nearest to the logged end point instead (a
static assignment: nearest-trajectory winners let one mode win every sample and the rest never train). Only the winner's
trajectory is pulled towards the data, so the modes spread over the futures instead of averaging them.
"""

from __future__ import annotations

import torch
from torch.nn import functional as F

from alignadv.generator.model import laplace_log_density


def winner(mu: torch.Tensor, future: torch.Tensor, valid: torch.Tensor) -> torch.Tensor:
    """int64[B]: the mode of μ [B, M, T, 2] with the smallest ADE to `future` [B, T, 2] on `valid` [B, T]."""
    d = torch.linalg.vector_norm(mu - future[:, None], dim=-1)  # [B, M, T]
    w = valid[:, None].to(d.dtype)
    ade = (d * w).sum(-1) / w.sum(-1).clamp(min=1.0)
    return ade.argmin(dim=1)


def nearest_anchor(anchors: torch.Tensor, future: torch.Tensor, valid: torch.Tensor) -> torch.Tensor:
    """int64[B]: the intention point [M, 2] nearest to each future's last valid point (MTR's assignment)."""
    last = (valid.shape[1] - 1 - torch.argmax(valid.flip(1).to(torch.int64), dim=1)).clamp(min=0)
    end = future[torch.arange(len(future), device=future.device), last]
    return torch.cdist(end, anchors).argmin(dim=1)


def wta_loss(
    mu: torch.Tensor,
    scale: torch.Tensor,
    logits: torch.Tensor,
    future: torch.Tensor,
    valid: torch.Tensor,
    classification_weight: float = 1.0,
    anchors: torch.Tensor | None = None,
) -> tuple[torch.Tensor, dict[str, float]]:
    """(loss, {"nll", "ce", "ade_winner"}) of one batch (module docstring); with `anchors` [M, 2] the winner is
    the mode of the nearest intention point, else the mode nearest to the future."""
    best = nearest_anchor(anchors, future, valid) if anchors is not None else winner(mu.detach(), future, valid)
    rows = torch.arange(len(best), device=mu.device)
    lp = laplace_log_density(future, mu[rows, best][:, None], scale[rows, best][:, None], valid)[:, 0]
    coords = (2.0 * valid.sum(-1)).clamp(min=1.0)
    nll = (-lp / coords).mean()
    ce = F.cross_entropy(logits, best)
    with torch.no_grad():
        d = torch.linalg.vector_norm(mu[rows, best] - future, dim=-1)
        ade = ((d * valid).sum(-1) / valid.sum(-1).clamp(min=1)).mean()
    stats = {"nll": float(nll.detach()), "ce": float(ce.detach()), "ade_winner": float(ade)}
    return nll + classification_weight * ce, stats

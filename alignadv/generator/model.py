"""The forecaster G_ψ(τ | φ_his): a compact VectorNet / MTR-style multimodal trajectory model (paper §4.2).

Encoders: every history (the predicted agent, its Nn neighbours) and every lane piece is one token — a
per-point MLP, max-pooled over the points (PointNet / VectorNet polyline encoding), plus a learned type
embedding; `encoder_layers` of self-attention mix the tokens (padding masked). Decoder: `raw_modes` learned
mode queries (plus the agent's token) cross-attend to the scene for `decoder_layers` layers; each query
emits a trajectory μ ∈ R^{F×2} (metres, agent frame), per-step Laplace scales b ∈ R^{F×2} and a mode logit.
Intention points (MTR): each mode m owns a fixed end point a_m (k-means of the training futures' end points,
`anchors_from`); its query carries an embedding of a_m and its trajectory is a learned residual on the ramp
t/F · a_m, so the modes cover the plausible goals from the start.

The density is a mixture of independent per-step Laplace distributions:

    p(τ | φ) = Σ_m π_m Π_t Π_d  exp(−|τ_td − μ_mtd| / b_mtd) / (2 b_mtd),   π = softmax(logits),

so `log_prob(τ | φ)` is exact and differentiable (what DPO needs). Training (`losses.wta_loss`) is winner-
takes-all: the Laplace NLL of the winning mode plus the cross-entropy that teaches π which mode wins; with
intention points the winner is the mode whose a_m is nearest to the logged end point (MTR's static
assignment; assigning by the nearest predicted trajectory collapsed onto one mode that won every sample). torch only.
"""

from __future__ import annotations

import math

import numpy as np
import torch
from numpy.typing import NDArray
from torch import nn

from alignadv.generator.config import FeatureConfig, ModelConfig
from alignadv.generator.features import Features

TARGET_TYPE = 5
"""Type embedding slot of the predicted agent itself (neighbours use 0–4, the ego 4)."""


def _mlp(i: int, d: int, o: int) -> nn.Sequential:
    return nn.Sequential(nn.Linear(i, d), nn.ReLU(), nn.Linear(d, d), nn.ReLU(), nn.Linear(d, o))


class PolylineEncoder(nn.Module):
    """[..., P, C] points -> [..., d] token: per-point MLP (with the point's index embedded), max over points."""

    def __init__(self, channels: int, points: int, d: int) -> None:
        super().__init__()
        self.point = _mlp(channels, d, d)
        self.index = nn.Parameter(torch.zeros(points, d))

    def forward(self, x: torch.Tensor, valid: torch.Tensor | None = None) -> torch.Tensor:
        h = self.point(x) + self.index
        if valid is not None:
            h = h.masked_fill(~valid[..., None], -1e4)
        return h.max(dim=-2).values


class Forecaster(nn.Module):
    """G_ψ: Features (torch tensors of `as_tensors`) -> (μ [B, M, F, 2] m, b [B, M, F, 2] m, logits [B, M])."""

    def __init__(self, features: FeatureConfig | None = None, config: ModelConfig | None = None) -> None:
        super().__init__()
        self.fcfg = features or FeatureConfig()
        self.cfg = config or ModelConfig()
        d, f = self.cfg.d_model, self.fcfg.future
        self.history = PolylineEncoder(7, self.fcfg.history, d)
        self.lane = PolylineEncoder(4, self.fcfg.chunk_points, d)
        self.types = nn.Embedding(TARGET_TYPE + 2, d)  # agent types, ego, target, lane
        layer = nn.TransformerEncoderLayer(d, self.cfg.heads, 2 * d, self.cfg.dropout, batch_first=True)
        self.encoder = nn.TransformerEncoder(layer, self.cfg.encoder_layers, enable_nested_tensor=False)
        self.queries = nn.Parameter(torch.randn(self.cfg.raw_modes, d) * 0.1)
        self.anchors: torch.Tensor
        self.register_buffer("anchors", torch.zeros(self.cfg.raw_modes, 2))  # intention points, m (set_anchors)
        self.anchor_embed = _mlp(2, d, d)
        dec = nn.TransformerDecoderLayer(d, self.cfg.heads, 2 * d, self.cfg.dropout, batch_first=True)
        self.decoder = nn.TransformerDecoder(dec, self.cfg.decoder_layers)
        self.traj = _mlp(d, 2 * d, 4 * f)
        self.logit = _mlp(d, d, 1)

    def forward(self, x: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        b = x["agent"].shape[0]
        agent_valid = x["agent"][..., -1] > 0.5
        target = self.history(x["agent"], agent_valid) + self.types.weight[TARGET_TYPE]
        nb_valid = x["neighbours"][..., -1] > 0.5
        nb = self.history(x["neighbours"], nb_valid) + self.types(x["neighbour_type"])
        lanes = self.lane(x["lanes"]) + self.types.weight[TARGET_TYPE + 1]
        tokens = torch.cat([target[:, None], nb, lanes], dim=1)
        pad = torch.cat(
            [torch.zeros(b, 1, dtype=torch.bool, device=tokens.device), ~x["neighbour_mask"], ~x["lane_mask"]], 1
        )
        scene = self.encoder(tokens, src_key_padding_mask=pad)
        anchors = self.anchors
        q = self.queries[None].expand(b, -1, -1) + self.anchor_embed(anchors / self.fcfg.scale)[None] + scene[:, :1]
        h = self.decoder(q, scene, memory_key_padding_mask=pad)
        out = self.traj(h).view(b, self.cfg.raw_modes, self.fcfg.future, 4)
        ramp = torch.arange(1, self.fcfg.future + 1, device=out.device, dtype=out.dtype) / self.fcfg.future
        mu = torch.cumsum(out[..., :2], dim=2) * (self.fcfg.scale / self.fcfg.future)  # steps -> positions, m
        mu = mu + anchors[None, :, None, :] * ramp[None, None, :, None]  # each mode heads for its intention point
        scale = self.cfg.min_scale + nn.functional.softplus(out[..., 2:]) * (1.0 + torch.arange(
            1, self.fcfg.future + 1, device=out.device, dtype=out.dtype)[None, None, :, None] / 10.0)  # fmt: skip
        return mu, scale, self.logit(h).squeeze(-1)

    def set_anchors(self, goals: torch.Tensor) -> None:
        """Fix the modes' intention points (MTR): [M, 2] end points, m, agent frame (`anchors_from`)."""
        self.anchors.copy_(torch.as_tensor(goals, dtype=self.anchors.dtype).reshape(self.cfg.raw_modes, 2))

    @property
    def anchored(self) -> bool:
        """Whether intention points are set (then training assigns each sample to its nearest one)."""
        return bool(torch.any(self.anchors != 0))


def anchors_from(ends: NDArray[np.floating], m: int, seed: int = 0) -> NDArray[np.float64]:
    """[m, 2] intention points: k-means (k-means++ seeding) of the training futures' end points [N, 2], m."""
    from scipy.cluster.vq import kmeans2

    pts = np.asarray(ends, np.float64).reshape(-1, 2)
    if len(pts) < m:
        raise ValueError(f"{len(pts)} end points cannot seed {m} intention points")
    centres, _ = kmeans2(pts, m, minit="++", seed=np.random.default_rng(seed), iter=30)
    return np.asarray(centres, np.float64)


def as_tensors(f: Features, device: str | torch.device = "cpu") -> dict[str, torch.Tensor]:
    """The network inputs of `f` as torch tensors."""
    names = ("agent", "neighbours", "neighbour_type", "neighbour_mask", "lanes", "lane_mask")
    return {k: torch.as_tensor(getattr(f, k), device=device) for k in names}


def laplace_log_density(
    tau: torch.Tensor, mu: torch.Tensor, scale: torch.Tensor, valid: torch.Tensor | None
) -> torch.Tensor:
    """Σ_t Σ_d log Laplace(τ_td; μ, b) per mode: τ [B, F, 2] or [B, M, F, 2], μ / b [B, M, F, 2] -> [B, M]."""
    if tau.dim() == 3:
        tau = tau[:, None]
    lp = -torch.log(2.0 * scale) - (tau - mu).abs() / scale
    if valid is not None:
        lp = lp * valid[:, None, :, None].to(lp.dtype)
    return lp.sum(dim=(-1, -2))


def log_prob(
    mu: torch.Tensor, scale: torch.Tensor, logits: torch.Tensor, tau: torch.Tensor, valid: torch.Tensor | None = None
) -> torch.Tensor:
    """log G(τ | φ) [B] of trajectories τ [B, F, 2] (m, agent frame) under the mixture (module docstring)."""
    return torch.logsumexp(torch.log_softmax(logits, dim=-1) + laplace_log_density(tau, mu, scale, valid), dim=-1)


def parameter_count(model: nn.Module) -> int:
    return int(sum(p.numel() for p in model.parameters()))


LOG2 = math.log(2.0)

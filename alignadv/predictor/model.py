"""The capability prediction model C_ω (paper §4.3.3) and the structural variants of Table 3.

attention (the paper's): X_seq = MLP_a(a_ctx) ⊕ MLP_q(q_ctx) ∈ R^{L×d}, each MLP linear → ReLU → dropout;
X_PE = X_seq + PE (sinusoidal); E_seq = X_PE + Dropout(MultiHeadSelfAttention(X_PE)) (masked to the real
context states); E_global = W_proj (MLP_f(f_θ) ⊕ MLP_u(u_ctx)) + b_proj; H = CrossAttention(query E_global,
keys / values E_seq); p̂ = σ(MLP(H)). Trained with BCE on logits (`loss`).

Variants (`PredictorConfig`): backbone "mlp" (mean-pooled X_seq concatenated with E_global, no attention) or
"lstm" (an LSTM over X_seq, its last state with E_global); ablations drop an input branch entirely (the
remaining branch of X_seq then takes the whole width): `actions`, `q_seq`, `fingerprint`, `q_stats`, and
`q_components` restricts q / u to the policy's own critics ("self") or the experts' ("expert").
Sizes the paper leaves open (d_model, heads, dropout) are fields, chosen on validation data.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import torch
from torch import Tensor, nn

Backbone = Literal["attention", "mlp", "lstm"]
QComponents = Literal["all", "self", "expert"]
_Q_INDEX = {"all": [0, 1, 2, 3, 4, 5], "self": [0, 1], "expert": [2, 3, 4, 5]}


@dataclass(frozen=True)
class PredictorConfig:
    """Inputs and sizes of a capability model (module docstring)."""

    fingerprint_dim: int = 298
    """2M (M = 149 probe states)."""
    context_length: int = 20
    d_model: int = 64
    heads: int = 4
    dropout: float = 0.1
    backbone: Backbone = "attention"
    actions: bool = True
    q_seq: bool = True
    fingerprint: bool = True
    q_stats: bool = True
    q_components: QComponents = "all"

    def __post_init__(self) -> None:
        if not (self.actions or self.q_seq):
            raise ValueError("a capability model needs the action or the Q sequence")
        if self.d_model % self.heads or self.d_model % 2:
            raise ValueError(f"d_model {self.d_model} must be even and divisible by heads {self.heads}")

    @property
    def q_dim(self) -> int:
        return len(_Q_INDEX[self.q_components])


def _mlp(n_in: int, n_out: int, dropout: float) -> nn.Sequential:
    return nn.Sequential(nn.Linear(n_in, n_out), nn.ReLU(), nn.Dropout(dropout))


def _positions(length: int, d: int) -> Tensor:
    pos = torch.arange(length, dtype=torch.float32)[:, None]
    div = torch.exp(torch.arange(0, d, 2, dtype=torch.float32) * (-math.log(10000.0) / d))
    pe = torch.zeros(length, d)
    pe[:, 0::2], pe[:, 1::2] = torch.sin(pos * div), torch.cos(pos * div)
    return pe


class CapabilityModel(nn.Module):
    """C_ω: (f [B, 2M], a [B, L, 2], q [B, L, 6], u [B, 24], mask [B, L]) -> logit [B] (module docstring)."""

    def __init__(self, cfg: PredictorConfig) -> None:
        super().__init__()
        self.cfg = cfg
        d, p = cfg.d_model, cfg.dropout
        seq_parts = int(cfg.actions) + int(cfg.q_seq)
        width = d // seq_parts
        self.mlp_a = _mlp(2, width, p) if cfg.actions else None
        self.mlp_q = _mlp(cfg.q_dim, d - width * int(cfg.actions), p) if cfg.q_seq else None
        self.pe: Tensor
        self.register_buffer("pe", _positions(cfg.context_length, d), persistent=False)
        glob_parts = int(cfg.fingerprint) + int(cfg.q_stats)
        self.mlp_f = _mlp(cfg.fingerprint_dim, d, p) if cfg.fingerprint else None
        self.mlp_u = _mlp(4 * cfg.q_dim, d, p) if cfg.q_stats else None
        self.proj = nn.Linear(d * glob_parts, d) if glob_parts else None
        if cfg.backbone == "attention":
            self.self_attn = nn.MultiheadAttention(d, cfg.heads, dropout=p, batch_first=True)
            self.drop = nn.Dropout(p)
            self.cross = nn.MultiheadAttention(d, cfg.heads, batch_first=True)
            head_in = d
        elif cfg.backbone == "lstm":
            self.lstm = nn.LSTM(d, d, batch_first=True)
            head_in = d * (1 + int(glob_parts > 0))
        else:
            head_in = d * (1 + int(glob_parts > 0))
        self.head = nn.Sequential(nn.Linear(head_in, d), nn.ReLU(), nn.Dropout(p), nn.Linear(d, 1))

    def forward(self, f: Tensor, a: Tensor, q: Tensor, u: Tensor, mask: Tensor | None = None) -> Tensor:
        cfg = self.cfg
        idx = _Q_INDEX[cfg.q_components]
        q = q[..., idx]
        u = u.reshape(u.shape[0], 4, 6)[..., idx].reshape(u.shape[0], -1)
        parts = []
        if self.mlp_a is not None:
            parts.append(self.mlp_a(a))
        if self.mlp_q is not None:
            parts.append(self.mlp_q(q))
        x = torch.cat(parts, dim=-1)
        pad = None if mask is None else ~mask.bool()
        glob = []
        if self.mlp_f is not None:
            glob.append(self.mlp_f(f))
        if self.mlp_u is not None:
            glob.append(self.mlp_u(u))
        g = self.proj(torch.cat(glob, dim=-1)) if self.proj is not None else None
        if cfg.backbone == "attention":
            x = x + self.pe[: x.shape[1]]
            att, _ = self.self_attn(x, x, x, key_padding_mask=pad, need_weights=False)
            e = x + self.drop(att)
            query = (g if g is not None else _masked_mean(e, mask))[:, None, :]
            h, _ = self.cross(query, e, e, key_padding_mask=pad, need_weights=False)
            z = h[:, 0]
        else:
            if cfg.backbone == "lstm":
                out, _ = self.lstm(x)
                last = (mask.long().sum(1) - 1).clamp(min=0) if mask is not None else torch.full((x.shape[0],), -1)
                seq = out[torch.arange(x.shape[0]), last]
            else:
                seq = _masked_mean(x, mask)
            z = torch.cat([seq, g], dim=-1) if g is not None else seq
        return self.head(z).squeeze(-1)

    def probability(self, f: Tensor, a: Tensor, q: Tensor, u: Tensor, mask: Tensor | None = None) -> Tensor:
        """p̂ = σ(logit) in [0, 1] [B]."""
        return torch.sigmoid(self.forward(f, a, q, u, mask))


def _masked_mean(x: Tensor, mask: Tensor | None) -> Tensor:
    """Mean over the sequence axis of the real (mask True) states."""
    w = mask.float()[..., None] if mask is not None else torch.ones_like(x[..., :1])
    return (x * w).sum(1) / w.sum(1).clamp(min=1.0)


def loss(logits: Tensor, y: Tensor) -> Tensor:
    """Binary cross-entropy of the success labels y ∈ {0, 1} (paper's L_pred), on logits for stability."""
    return nn.functional.binary_cross_entropy_with_logits(logits, y.float())

"""Constants of the adversarial generator (paper §4.2, Table 1): the forecaster, its features and its training.

The paper uses DenseTNT (pretrained on WOMD) as the reference generator G_ψref; we build a compact multimodal
forecaster that trains on CPU from our data, so its sizes are ours (chosen for speed, documented per field).
K = 32 candidates and the NMS goal radius follow CAT. This module holds data only.
"""

from __future__ import annotations

from dataclasses import dataclass

from alignadv.scenario.types import HISTORY_FRAMES


@dataclass(frozen=True)
class FeatureConfig:
    """φ_his as the forecaster sees it, in the predicted agent's frame at `current_index`."""

    history: int = HISTORY_FRAMES + 1
    """Frames of history including the current one (1 s at 10 Hz + now, as CAT's 11)."""
    future: int = 80
    """Predicted frames (8 s at 10 Hz)."""
    neighbours: int = 16
    """Nearest other agents (by distance at the current frame, within `radius`) the model sees, ego included."""
    radius: float = 60.0
    """m; agents and lane points beyond this distance of the predicted agent are left out."""
    lane_chunks: int = 48
    """Lane centre-line pieces kept (the nearest by their closest point)."""
    chunk_points: int = 10
    """Points per lane piece (resampled every `chunk_spacing`, so a piece covers 18 m)."""
    chunk_spacing: float = 2.0
    """m between a lane piece's points."""
    scale: float = 50.0
    """m; positions are divided by this before they enter the network (keeps inputs O(1))."""


@dataclass(frozen=True)
class ModelConfig:
    """Sizes of the forecaster (`model.Forecaster`)."""

    d_model: int = 64
    """Width of every token and attention layer."""
    heads: int = 4
    """Attention heads."""
    encoder_layers: int = 2
    """Self-attention layers over the scene tokens (agents, lanes)."""
    decoder_layers: int = 2
    """Cross-attention layers from the mode queries to the scene tokens."""
    raw_modes: int = 64
    """Modes the decoder proposes; NMS keeps `k` of them (CAT keeps 32 of DenseTNT's dense goals)."""
    k: int = 32
    """K, candidate trajectories per scenario (paper Table 1)."""
    min_scale: float = 0.05
    """m; floor of the Laplace scale b (a perfectly sure mode would make log_prob unbounded)."""
    dropout: float = 0.0
    """Dropout in the attention blocks (the data are plentiful and synthetic)."""


@dataclass(frozen=True)
class NMSConfig:
    """CAT's non-maximum suppression of goals: greedy by mode probability, radius scaled with speed."""

    radius: float = 7.2
    """m, goal radius at full scale."""
    low_speed: float = 1.4
    """m/s at and below which the radius is scaled by `low_scale`."""
    high_speed: float = 11.0
    """m/s at and above which the radius is scaled by 1.0 (linear in between)."""
    low_scale: float = 0.5


@dataclass(frozen=True)
class TrainConfig:
    """Pretraining (winner-takes-all + Laplace NLL + mode classification)."""

    epochs: int = 30
    batch_size: int = 128
    lr: float = 1e-3
    weight_decay: float = 1e-4
    seed: int = 0
    classification_weight: float = 1.0
    """Weight of the cross-entropy that teaches the mode probabilities which mode wins."""
    grad_clip: float = 5.0

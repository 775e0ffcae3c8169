"""Configuration of procedural synthesis (STYLE habit 4: config is data, with documented defaults).

`SynthConfig` maps one-to-one onto `alignadv data synth` flags. Defaults give the embedded default
data set: 480 scenarios (the paper's WOMD subset size, Sec. 5) of 9.1 s at 10 Hz, 1 s history.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

from alignadv.scenario.types import HISTORY_FRAMES

DEFAULT_FAMILY_WEIGHTS: Mapping[str, float] = MappingProxyType(
    {"intersection": 0.32, "t_junction": 0.23, "straight": 0.17, "curved": 0.18, "merge": 0.10}
)
"""Share of each road family; urban junctions dominate, as in WOMD (most logs are city driving)."""


@dataclass(frozen=True)
class SynthConfig:
    """n: scenarios; seed: master seed; future_frames: frames after current_index (80 = 8 s); warmup_s: seconds
    simulated before the first recorded frame (queues and gaps settle); sensor_range_m: agents are
    valid within this distance of the SDC (a WOMD-like perception range); max_attempts: draws per
    scenario before giving up (a draw is rejected if it fails a data-quality check);
    min_sdc_path_m: the SDC must drive at least this far over the log (metres); batch_size: scenarios
    simulated together in one vectorised run (`batch.py`; does not change any result)."""

    n: int = 480
    seed: int = 0
    family_weights: Mapping[str, float] = field(default_factory=lambda: dict(DEFAULT_FAMILY_WEIGHTS))
    history_frames: int = HISTORY_FRAMES
    future_frames: int = 80
    warmup_s: float = 4.0
    sensor_range_m: float = 80.0
    max_attempts: int = 12
    min_sdc_path_m: float = 15.0
    batch_size: int = 32

    @property
    def frames(self) -> int:
        """Recorded frames: history + current + future (91)."""
        return self.history_frames + 1 + self.future_frames

"""Success predictors p̂(π, φ̃) over library scenarios (paper §4.3): an interface, a registry, the baselines.

A `Predictor` maps `PredictorInputs` (plain data: the ids, per-id recent success lists, per-id static
complexity scores, optionally the policy) to p̂ in [0, 1] per id. Each declares what it `needs`, so a caller
(the predictor service) fetches only that from the library. The history and static baselines (`baselines.py`) and the
capability model (`capability.py`: probes, fingerprints, context features, C_ω, trained on the offline data set of
`dataset.py` by `train.py`, evaluated by `jobs.py`).
Nothing here imports a service library or the curriculum (same layer); no I/O.
"""

from alignadv.predictor.base import PREDICTORS, Predictor, PredictorError, PredictorInputs, make_predictor
from alignadv.predictor.baselines import HistoryPredictor, StaticPredictor
from alignadv.predictor.capability import CapabilityPredictor

__all__ = [
    "PREDICTORS",
    "CapabilityPredictor",
    "HistoryPredictor",
    "Predictor",
    "PredictorError",
    "PredictorInputs",
    "StaticPredictor",
    "make_predictor",
]

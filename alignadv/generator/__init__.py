"""The solvable adversarial generator (paper §4.2): a multimodal forecaster G_ψ, CAT-style selection against the
ego prior, expert preference pairs and DPO fine-tuning.

- `features`: φ_his, an agent's scene in its own frame (histories, neighbours, lane pieces);
- `model.Forecaster`: K-mode Laplace-mixture trajectories with mode probabilities, exact `log_prob`;
- `nms`: CAT's goal NMS; `baselines`: constant velocity and lane following; `metrics`: minADE / minFDE / MR.

torch only; no service library is imported here (an import-linter contract checks it).
"""

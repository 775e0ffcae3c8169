"""TD3 driving policies: hyperparameters, RLlib algorithm, replay buffer, Ray-free policy bundles.

Layout (integration at the edge: only the `td3*` modules and `train.py` import Ray/RLlib):
- `config.py`      TD3Hyperparams, CAT's defaults (plain data)
- `networks.py`    actor, twin critics, target/polyak math (torch only)
- `replay.py`      FlatReplayBuffer, a preallocated NumPy ring buffer (NumPy only)
- `episodes.py`    RLlib episode chunks -> flat transitions (duck-typed, NumPy only)
- `bundle.py`      export/load a policy bundle (actor + twin critics) without Ray
- `td3_module.py`, `td3_learner.py`, `td3.py`   TD3 as an RLlib algorithm (new API stack)
- `train.py`       Ray start-up, build-or-resume, train to an exact step count with checkpoints

Importing this package imports neither Ray nor torch.
"""

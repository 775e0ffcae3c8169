# Expert TD3 policy pi_E1 for the capability predictor's objective Q-values (paper 4.3.2): log-replay
# TD3 with CAT's hyperparameters, independently seeded (seed 1), trained to 100 k env steps on the raycast
# vehicle dynamics (2026-12-16; the 500 k run on the earlier kinematic model is in git history), resumable
# across sessions (results/experts/e1/resume_point). Exported as a policy bundle when finished.
#   alignadv train --config configs/td3_expert_e1.yaml [--resume]             # writes runs/rl/expert_e1 only
#   alignadv train --config configs/td3_expert_e1.yaml --resume --publish     # ... and re-records results/experts/e1
td3:                      # alignadv.rl.config.TD3Hyperparams fields (unlisted ones keep CAT's defaults)
  actor_hiddens: [256, 256]
  critic_hiddens: [256, 256]
  actor_lr: 3.0e-4
  critic_lr: 3.0e-4
  gamma: 0.99
  tau: 0.005
  target_noise: 0.2
  target_noise_clip: 0.5
  policy_delay: 2
  exploration_noise: 0.1
  batch_size: 256
  warmup_steps: 10000     # uniformly random actions before the first update
  buffer_size: 1000000
  updates_per_step: 1.0
  eval_every_steps: 25000
  total_steps: 100000     # retrained on the raycast vehicle (2026-12-16); converged in ~50 k (curve.json)
  seed: 1
env:                      # alignadv.rl.env_adapter.EnvSpec fields + num_envs, eval_split
  observation: cat        # CAT's sensors, 112 floats ("scenarioenv": 161)
  split: train
  dataset_dir: null       # null: the synthesised default set below
  synth_n: 480
  synth_seed: 0
  num_envs: 1             # sub-environments of the batched simulator (1: exact step counts, as CAT)
  eval_split: test
job:
  run_dir: runs/rl/expert_e1             # everything the run writes: checkpoints, curve, bundle, logs (gitignored)
  results_dir: results/experts/e1        # recorded results: read by --resume; written only with --publish
  checkpoint_every_steps: 25000
  policy_every_steps: 0                  # > 0: a policy bundle under run_dir/policies every N steps (the predictor's data)
  refill_steps: 10000                    # replay re-fill when resuming from the resume point
  tracking_uri: null                     # null: the sqlite store runs/mlruns/mlflow.db (make mlflow-ui); or http://host:5000
  experiment: alignadv-td3-experts
  eval_gifs: 0

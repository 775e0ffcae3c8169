# TD3 log-replay training (background agents replay their logs; no adversary) on the synthesised
# default set's training split (382 of synthesize(480, seed=0)), evaluated every 25 k env steps on
# all 98 test scenarios with the deterministic policy. Hyperparameters are CAT's (paper §5).
#   alignadv train --config configs/td3_log_replay.yaml [--steps N] [--seed S] [--run-dir DIR] [--set td3.KEY=VALUE]
#                  [--resume] [--print-config] [--json]          # writes under runs/ only
#   add --publish to re-record results/rl/log_replay (curve, latest eval, bundle, resume point)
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
  total_steps: 100000     # retrained on the raycast vehicle (2026-12-16)
  seed: 0
env:                      # alignadv.rl.env_adapter.EnvSpec fields + num_envs, eval_split
  observation: cat        # CAT's sensors, 112 floats ("scenarioenv": 161)
  split: train
  dataset_dir: null       # null: the synthesised default set below
  synth_n: 480
  synth_seed: 0
  num_envs: 1             # sub-environments of the batched simulator (1: exact step counts, as CAT)
  eval_split: test
job:
  run_dir: runs/rl/log_replay            # everything the run writes: checkpoints, curve, bundle, logs (gitignored)
  results_dir: results/rl/log_replay     # recorded results: read by --resume; written only with --publish
  checkpoint_every_steps: 25000
  policy_every_steps: 0                  # > 0: a policy bundle under run_dir/policies every N steps (the predictor's data)
  refill_steps: 10000                    # replay re-fill when resuming from the resume point
  tracking_uri: null                     # null: the sqlite store runs/mlruns/mlflow.db (make mlflow-ui); or http://host:5000
  experiment: alignadv-td3
  eval_gifs: 0

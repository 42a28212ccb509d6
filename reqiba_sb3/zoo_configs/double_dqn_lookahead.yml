# REQIBA with look-ahead, "lookahead" preset (ours, reqiba_sb3/training/presets.py; docs/lookahead.md):
# the scenario fields (env_kwargs) and hyperparameters of `reqiba train --preset lookahead`. The look-ahead
# plan values of the extractor use handover_penalty = 0.5 (Table I); if you change handover_penalty in
# env_kwargs, pass the same value in policy_kwargs: dict(features_extractor_kwargs=dict(handover_penalty=...)).
#   python -m reqiba_sb3.zoo train --algo double_dqn --env Reqiba-v0 --gym-packages reqiba_sb3 \
#       -conf zoo_configs/double_dqn_lookahead.yml --tensorboard-log runs
Reqiba-v0:
  env_kwargs:
    lookahead_steps: 8
    candidate_rule: lookahead
  n_timesteps: 50000
  policy: 'ReqibaPolicy'
  learning_rate: 0.001
  gamma: 0.8
  buffer_size: 10000
  batch_size: 256
  learning_starts: 1000
  train_freq: 4
  gradient_steps: 1
  target_update_episodes: 5
  exploration_schedule: exponential
  exploration_initial_eps: 1.0
  exploration_final_eps: 0.001
  exploration_decay: 0.98
  callback:
    - reqiba_sb3.callbacks.ReqibaMetricsCallback

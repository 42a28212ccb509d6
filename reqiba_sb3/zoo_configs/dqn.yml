# Stock rl-zoo3 and stock SB3 DQN with the REQIBA features extractor (frozen IPNN) and a plain MLP
# Q-head (no dueling head, vanilla targets, linear epsilon: those need reqiba_sb3.zoo and
# zoo_configs/double_dqn.yml):
#   python -m rl_zoo3.train --algo dqn --env Reqiba-v0 --gym-packages reqiba_sb3 -conf zoo_configs/dqn.yml
# The replay buffer stores the raw observations (~30 KB per transition), so every gradient step runs the
# frozen IPNN again on the 2 x 256 sampled observations: ~15-30 env steps/s on a 2-core machine (50 000
# steps: 30-55 min), ~30x slower than double_dqn_fast.yml, which caches the IPNN's output (docs/rl_zoo.md).
# For comparisons with stock SB3 code, not for training. Values are the fast preset's (ours) where stock DQN
# has them; the linear epsilon and the 500-step target update are ours too.
Reqiba-v0:
  n_timesteps: 50000
  policy: 'MultiInputPolicy'
  policy_kwargs: "dict(features_extractor_class=importlib.import_module('reqiba_sb3.policies').ReqibaExtractor, net_arch=[128, 64])"
  learning_rate: 0.001
  gamma: 0.1
  buffer_size: 10000
  batch_size: 256
  learning_starts: 1000
  train_freq: 4
  gradient_steps: 1
  target_update_interval: 500
  exploration_fraction: 0.5
  exploration_initial_eps: 1.0
  exploration_final_eps: 0.001
  callback:
    - reqiba_sb3.callbacks.ReqibaMetricsCallback

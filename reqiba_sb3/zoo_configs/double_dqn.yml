# REQIBA, "paper" preset (reqiba_sb3/training/presets.py, which says whose each value is): IPNN +
# dueling Double DQN. Paper (Tables I/II, Algorithm 1): gamma, buffer, batch, learning_starts (one
# batch), train_freq/gradient_steps (a step per env step), epsilon 1 -> 0.001 with factor 0.995,
# 2000 episodes. Authors' published code: epsilon decayed per episode (Algorithm 1: per step) and
# the target net updated every 5 episodes (Algorithm 1: every episode). van Hasselt et al.: the
# Double-DQN roles (online net picks, target net scores). Ours: learning_rate (Keras' Adam default;
# the paper gives none).
# Run through the thin entry point that registers the algorithm with rl-zoo3:
#   python -m reqiba_sb3.zoo train --algo double_dqn --env Reqiba-v0 --gym-packages reqiba_sb3 \
#       -conf zoo_configs/double_dqn.yml --tensorboard-log runs
# 2000 episodes of 100 steps; the frozen IPNN's output is cached in the replay buffer automatically.
Reqiba-v0:
  n_timesteps: 200000
  policy: 'ReqibaPolicy'
  learning_rate: 0.001
  gamma: 0.1
  buffer_size: 10000
  batch_size: 2048
  learning_starts: 2048
  train_freq: 1
  gradient_steps: 1
  target_update_episodes: 5
  exploration_schedule: exponential
  exploration_initial_eps: 1.0
  exploration_final_eps: 0.001
  exploration_decay: 0.995
  callback:
    - reqiba_sb3.callbacks.ReqibaMetricsCallback

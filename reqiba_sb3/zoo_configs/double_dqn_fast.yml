# REQIBA, "fast" preset (ours, reqiba_sb3/training/presets.py): the paper preset's algorithm with much
# less compute: batch 256, a gradient step every 4 env steps, epsilon x0.98 per episode, 500 episodes.
#   python -m reqiba_sb3.zoo train --algo double_dqn --env Reqiba-v0 --gym-packages reqiba_sb3 \
#       -conf zoo_configs/double_dqn_fast.yml --tensorboard-log runs
Reqiba-v0:
  n_timesteps: 50000
  policy: 'ReqibaPolicy'
  learning_rate: 0.001
  gamma: 0.1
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

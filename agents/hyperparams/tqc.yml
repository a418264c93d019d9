# rl-zoo3 format: python -m rl_zoo3.train --algo tqc --env hjenv:HJCarGoal-v0 --conf-file agents/hyperparams/tqc.yml
HJCarGoal-v0:
  n_timesteps: !!float 1e5
  policy: 'MultiInputPolicy'
  learning_starts: 1000
  batch_size: 256
  buffer_size: 100000
  gamma: 0.99
  train_freq: 8
  gradient_steps: 2
  learning_rate: !!float 1e-3
  replay_buffer_class: HerReplayBuffer
  replay_buffer_kwargs: "dict(n_sampled_goal=4, goal_selection_strategy='future', copy_info_dict=True)"
  policy_kwargs: "dict(net_arch=[64, 64], n_critics=2)"

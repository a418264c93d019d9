# rl-zoo3 format: python -m rl_zoo3.train --algo sac --env hjenv:HJCar-v0 --conf-file agents/hyperparams/sac.yml
HJCar-v0: &hjcar
  n_timesteps: !!float 1e5
  policy: 'MlpPolicy'
  learning_starts: 1000
  batch_size: 256
  buffer_size: 100000
  gamma: 0.99
  train_freq: 8
  gradient_steps: 2
  learning_rate: !!float 1e-3
  policy_kwargs: "dict(net_arch=[64, 64])"
HJCarFree-v0: *hjcar
HJCarParallelParking-v0: *hjcar
HJCarNarrowSpot-v0: *hjcar
HJCarGoal-v0:
  <<: *hjcar
  policy: 'MultiInputPolicy'
  replay_buffer_class: HerReplayBuffer
  replay_buffer_kwargs: "dict(n_sampled_goal=4, goal_selection_strategy='future', copy_info_dict=True)"

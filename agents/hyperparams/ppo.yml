# rl-zoo3 format: python -m rl_zoo3.train --algo ppo --env hjenv:HJCar-v0 --conf-file agents/hyperparams/ppo.yml
HJCar-v0: &hjcar
  n_timesteps: !!float 3e5
  policy: 'MlpPolicy'
  n_envs: 8
  n_steps: 256
  batch_size: 256
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: !!float 3e-4
  ent_coef: 0.0
  policy_kwargs: "dict(net_arch=[64, 64])"
HJCarFree-v0: *hjcar
HJCarParallelParking-v0: *hjcar
HJCarNarrowSpot-v0: *hjcar

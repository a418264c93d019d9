"""Expert policy, rollouts, imitation and RL baselines."""

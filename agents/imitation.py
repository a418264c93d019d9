"""Behaviour cloning and DAgger on torch and SB3 policy classes.

(The ``imitation`` library pins Gymnasium 0.29, so these are written here.) Both return an
SB3 ``ActorCriticPolicy``: ``policy.predict`` works with ``evaluate_policy`` and
``policy.save(path)`` / ``ActorCriticPolicy.load(path)`` round-trip it.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3.common.policies import ActorCriticPolicy
from tqdm.auto import tqdm

from .expert import HJExpert
from .rollouts import collect


def make_policy(env: gym.Env, net_arch=(64, 64), lr: float = 1e-3, seed: int = 0) -> ActorCriticPolicy:
    """A fresh SB3 Gaussian MLP policy for the env's spaces."""
    th.manual_seed(seed)
    return ActorCriticPolicy(
        env.observation_space, env.action_space, lr_schedule=lambda _: lr, net_arch=list(net_arch)
    )


def train_bc(
    policy: ActorCriticPolicy,
    observations: np.ndarray,
    actions: np.ndarray,
    epochs: int = 20,
    batch_size: int = 256,
    entropy_weight: float = 1e-3,
    seed: int = 0,
    progress: bool = False,
) -> list[float]:
    """Fit ``policy`` to the expert's ``(observation, action)`` pairs by maximum likelihood
    (with a small entropy bonus, as in behaviour cloning). Returns the loss per epoch."""
    rng = np.random.default_rng(seed)
    obs = th.as_tensor(observations, dtype=th.float32)
    act = th.as_tensor(np.clip(actions, -1, 1), dtype=th.float32)
    losses = []
    policy.set_training_mode(True)
    for _ in tqdm(range(epochs), desc="BC epochs", delay=1.0, disable=not progress, leave=False):
        order = rng.permutation(len(obs))
        total = 0.0
        for start in range(0, len(order), batch_size):
            idx = order[start : start + batch_size]
            _, log_prob, entropy = policy.evaluate_actions(obs[idx], act[idx])
            loss = -log_prob.mean() - entropy_weight * (entropy.mean() if entropy is not None else 0.0)
            policy.optimizer.zero_grad()
            loss.backward()
            policy.optimizer.step()
            total += float(loss.detach()) * len(idx)
        losses.append(total / len(obs))
    policy.set_training_mode(False)
    return losses


def behaviour_cloning(
    env_id: str = "HJCar-v0",
    n_episodes: int = 20,
    epochs: int = 20,
    seed: int = 0,
    env_kwargs: dict | None = None,
    net_arch=(64, 64),
) -> ActorCriticPolicy:
    """Collect ``n_episodes`` expert episodes and clone them."""
    episodes = collect(env_id, n_episodes, seed=seed, env_kwargs=env_kwargs, progress=False)
    env = gym.make(env_id, **(env_kwargs or {}))
    policy = make_policy(env, net_arch, seed=seed)
    train_bc(policy, episodes.step_observations(), episodes.actions, epochs=epochs, seed=seed)
    return policy


def dagger(
    env_id: str = "HJCar-v0",
    rounds: int = 4,
    episodes_per_round: int = 10,
    epochs: int = 10,
    seed: int = 0,
    env_kwargs: dict | None = None,
    net_arch=(64, 64),
    beta: float = 0.5,
) -> ActorCriticPolicy:
    """DAgger (Ross et al. 2011): round 0 clones the expert; each later round drives with the
    expert's action with probability ``beta ** round`` and the learner's otherwise, labels every
    visited state with the expert's action at the exact pose (``info["state"]``), aggregates
    and trains again."""
    env = gym.make(env_id, **(env_kwargs or {}))
    expert = HJExpert(env)
    base = expert.env
    rng = np.random.default_rng(seed)
    episodes = collect(env_id, episodes_per_round, seed=seed, env_kwargs=env_kwargs, progress=False)
    observations, actions = [episodes.step_observations()], [episodes.actions]
    policy = make_policy(env, net_arch, seed=seed)
    train_bc(policy, observations[0], actions[0], epochs=epochs, seed=seed)
    for r in range(1, rounds):
        p_expert = beta**r
        for k in range(episodes_per_round):
            obs, info = env.reset(seed=seed + 1000 * r + k)
            done = False
            while not done:
                label = expert.action(info["state"], base.goal_id).astype(np.float32)
                observations.append(obs[None])
                actions.append(label[None])
                if rng.random() < p_expert:
                    action = label
                else:
                    action, _ = policy.predict(obs, deterministic=True)
                obs, _, terminated, truncated, info = env.step(action)
                done = terminated or truncated
        train_bc(policy, np.concatenate(observations), np.concatenate(actions), epochs=epochs, seed=seed + r)
    return policy

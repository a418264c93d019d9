"""Evaluation against the optimum: success, collisions, achieved / optimal time, regret."""

from __future__ import annotations

import math
from dataclasses import dataclass

import gymnasium as gym
import numpy as np
from tqdm.auto import tqdm

from .expert import base_env


@dataclass(frozen=True)
class Episode:
    success: bool
    collision: bool
    time: float  # steps * dt
    optimal_time: float  # the solver's u at the start
    final_time_to_go: float  # the solver's u where the episode ended (0 inside the goal)
    start: np.ndarray
    states: np.ndarray  # the exact poses, start first

    @property
    def ratio(self) -> float:
        """Achieved / optimal time (nan unless successful)."""
        return self.time / self.optimal_time if self.success else math.nan

    @property
    def remaining(self) -> float:
        """The fraction of the optimal time still to go at the end (0 at the goal, 1 at the start)."""
        return self.final_time_to_go / self.optimal_time

    @property
    def regret(self) -> float:
        return self.time - self.optimal_time if self.success else math.nan


def run_episode(env: gym.Env, policy, seed: int | None = None, options: dict | None = None) -> Episode:
    """One episode driven by ``policy.predict(obs, deterministic=True)``."""
    obs, info = env.reset(seed=seed, options=options)
    optimal, states = info["optimal_time"], [info["state"]]
    terminated = truncated = False
    episode_start = np.ones(1, dtype=bool)
    state = None
    while not (terminated or truncated):
        action, state = policy.predict(obs, state=state, episode_start=episode_start, deterministic=True)
        episode_start = np.zeros(1, dtype=bool)
        obs, _, terminated, truncated, info = env.step(action)
        states.append(info["state"])
    return Episode(
        success=bool(info["is_success"]),
        collision=bool(info["collision"]),
        time=(len(states) - 1) * base_env(env).dt,
        optimal_time=float(optimal),
        final_time_to_go=float(info["time_to_go"]),
        start=states[0],
        states=np.array(states),
    )


def summarize(episodes: list[Episode]) -> dict:
    """Success and collision rates; mean, 90th percentile and max of achieved / optimal time and
    mean regret over successes; over all episodes, the median fraction of the optimal time still
    to go at the end (progress where nothing succeeds)."""
    ratios = np.array([e.ratio for e in episodes if e.success])
    regrets = np.array([e.regret for e in episodes if e.success])
    stat = (lambda f, a: float(f(a)) if len(a) else math.nan)
    return {
        "episodes": len(episodes),
        "success": float(np.mean([e.success for e in episodes])),
        "collision": float(np.mean([e.collision for e in episodes])),
        "ratio_mean": stat(np.mean, ratios),
        "ratio_p90": stat(lambda a: np.percentile(a, 90), ratios),
        "ratio_max": stat(np.max, ratios),
        "regret_mean": stat(np.mean, regrets),
        "remaining_median": float(np.median([e.remaining for e in episodes])),
    }


def evaluate(policy, env: gym.Env, n_episodes: int = 200, seed: int = 0, progress: bool = True) -> tuple[dict, list[Episode]]:
    """Run ``n_episodes`` from the seeded starts ``seed, seed + 1, ...`` (the same for every
    policy) and summarise them."""
    episodes = [
        run_episode(env, policy, seed=seed + k)
        for k in tqdm(range(n_episodes), desc="evaluate", delay=1.0, disable=not progress, leave=False)
    ]
    return summarize(episodes), episodes


class RandomPolicy:
    """Uniform random actions with SB3's ``predict`` interface (seeded)."""

    def __init__(self, action_space: gym.spaces.Box, seed: int = 0):
        self.action_space = action_space
        self.rng = np.random.default_rng(seed)

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        n = np.shape(observation)[0] if np.ndim(observation) == 2 else None
        shape = self.action_space.shape if n is None else (n, *self.action_space.shape)
        a = self.rng.uniform(self.action_space.low, self.action_space.high, size=shape).astype(np.float32)
        return a, state

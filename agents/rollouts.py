"""Expert episodes: collect them, save them as compressed npz or a Minari dataset, load them back."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import gymnasium as gym
import numpy as np
from tqdm.auto import tqdm

import hjenv  # noqa: F401  (registers the ids)

from planners.atomic import atomic_write

from .expert import HJExpert

try:
    from importlib.metadata import version as _version

    _VERSION = _version("hjcar")
except Exception:  # not installed as a distribution
    _VERSION = "dev"

FIELDS = ("observations", "actions", "rewards", "terminations", "truncations", "time_to_go", "states")


@dataclass(frozen=True)
class Episodes:
    """Episodes concatenated step by step; episode ``e`` is ``slice(starts[e], starts[e + 1])``
    of the per-step arrays. ``observations``, ``time_to_go`` and ``states`` have one more row
    per episode (the final one): see :meth:`observation_slices`."""

    observations: np.ndarray  # (steps + episodes, obs_dim)
    actions: np.ndarray  # (steps, 2)
    rewards: np.ndarray  # (steps,)
    terminations: np.ndarray  # (steps,)
    truncations: np.ndarray  # (steps,)
    time_to_go: np.ndarray  # (steps + episodes,)
    states: np.ndarray  # (steps + episodes, 3): the exact poses
    lengths: np.ndarray  # (episodes,)

    @property
    def starts(self) -> np.ndarray:
        return np.concatenate([[0], np.cumsum(self.lengths)])

    def observation_slices(self) -> list[slice]:
        ends = np.cumsum(self.lengths + 1)
        return [slice(e - n - 1, e) for e, n in zip(ends, self.lengths)]

    def step_observations(self) -> np.ndarray:
        """The observation before each action (drops each episode's final observation)."""
        return np.concatenate([self.observations[s][:-1] for s in self.observation_slices()])

    def step_states(self) -> np.ndarray:
        return np.concatenate([self.states[s][:-1] for s in self.observation_slices()])


def collect(
    env_id: str = "HJCar-v0",
    n_episodes: int = 10,
    seed: int = 0,
    policy=None,
    env_kwargs: dict | None = None,
    progress: bool = True,
    env: gym.Env | None = None,
) -> Episodes:
    """Run ``n_episodes`` (resets seeded ``seed, seed + 1, ...``) with ``policy`` (default the
    HJB expert) and return them.

    ``env`` (default ``gym.make(env_id, **env_kwargs)``) may be a wrapped env, e.g. Minari's
    ``DataCollector``. Goal-conditioned (``Dict``) observations are stored flattened, as
    ``gymnasium.spaces.flatten`` gives them (``unflatten`` with the env's observation space
    gives the dict back).
    """
    own_env = env is None
    env = gym.make(env_id, **(env_kwargs or {})) if env is None else env
    policy = HJExpert(env) if policy is None else policy
    flat = isinstance(env.observation_space, gym.spaces.Dict)

    def observed(o):
        return gym.spaces.flatten(env.observation_space, o) if flat else o

    data = {k: [] for k in FIELDS}
    lengths = []
    for k in tqdm(range(n_episodes), desc=f"expert episodes in {env_id}", delay=1.0, disable=not progress, leave=False):
        obs, info = env.reset(seed=seed + k)
        data["observations"].append(observed(obs))
        data["time_to_go"].append(info["time_to_go"])
        data["states"].append(info["state"])
        n, done = 0, False
        while not done:
            action, _ = policy.predict(obs, deterministic=True)
            obs, reward, terminated, truncated, info = env.step(action)
            for key, value in zip(
                FIELDS,
                (observed(obs), action, reward, terminated, truncated, info["time_to_go"], info["state"]),
            ):
                data[key].append(value)
            n += 1
            done = terminated or truncated
        lengths.append(n)
    if own_env:
        env.close()
    return Episodes(
        observations=np.asarray(data["observations"], dtype=np.float32),
        actions=np.asarray(data["actions"], dtype=np.float32),
        rewards=np.asarray(data["rewards"], dtype=np.float64),
        terminations=np.asarray(data["terminations"], dtype=bool),
        truncations=np.asarray(data["truncations"], dtype=bool),
        time_to_go=np.asarray(data["time_to_go"], dtype=np.float64),
        states=np.asarray(data["states"], dtype=np.float64),
        lengths=np.asarray(lengths, dtype=np.int64),
    )


def save_npz(episodes: Episodes, path) -> Path:
    """Write a compressed npz atomically."""
    path = Path(path)
    with atomic_write(path) as f:
        np.savez_compressed(f, **{k: getattr(episodes, k) for k in (*FIELDS, "lengths")})
    return path


def load_npz(path) -> Episodes:
    try:
        with np.load(path, allow_pickle=False) as data:
            return Episodes(**{k: data[k] for k in (*FIELDS, "lengths")})
    except (OSError, KeyError, ValueError) as err:
        raise ValueError(f"{path} is not an episodes file written by save_npz: {err}") from err


def to_minari(
    dataset_id: str,
    env_id: str = "HJCar-v0",
    n_episodes: int = 10,
    seed: int = 0,
    env_kwargs: dict | None = None,
    progress: bool = True,
    author: str = "HJCar developers",
    author_email: str | None = None,
    code_permalink: str = f"hjcar {_VERSION}, agents/expert.py (HJExpert)",
):
    """Collect expert episodes once, into a Minari dataset (``pip install hjcar[datasets]``)
    and as :class:`Episodes`; returns ``(episodes, dataset)``.

    The dataset records the registered env spec, the expert as ``expert_policy`` (Minari runs it
    to set ``ref_max_score``), the author fields and a code link.
    """
    import minari
    from minari import DataCollector

    env = DataCollector(gym.make(env_id, **(env_kwargs or {})), record_infos=False)
    episodes = collect(env_id, n_episodes, seed=seed, progress=progress, env=env)
    dataset = env.create_dataset(
        dataset_id=dataset_id,
        algorithm_name="HJB expert (planners.solve, semi-Lagrangian)",
        author=author,
        author_email=author_email,
        code_permalink=code_permalink,
        expert_policy=HJExpert(gym.make(env_id, **(env_kwargs or {}))),
        num_episodes_average_score=min(10, n_episodes),
        eval_env=env_id,
        description=f"{n_episodes} episodes of the time-optimal HJB expert in {env_id}",
    )
    env.close()
    return episodes, (dataset if isinstance(dataset, minari.MinariDataset) else minari.load_dataset(dataset_id))

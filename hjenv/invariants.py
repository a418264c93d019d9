"""The environment's invariants, checked step by step: for the property tests and the long fuzz
run in ``benchmarks/fuzz_env.py``."""

from __future__ import annotations

import math

import numpy as np
import shapely


def _things(env) -> shapely.Geometry:
    """Walls (as a frame around the workspace) and obstacles, grown by the margin."""
    x0, x1, y0, y1 = env.workspace.inner_bounds
    frame = shapely.Polygon([(x0 - 10, y0 - 10), (x1 + 10, y0 - 10), (x1 + 10, y1 + 10), (x0 - 10, y1 + 10)], [[(x0, y0), (x1, y0), (x1, y1), (x0, y1)]])
    return shapely.union_all([frame, env.workspace.obstacle_union])


def check_step(env, state, action, obs, reward, terminated, info, samples: int = 401) -> None:
    """Raise ``AssertionError`` unless one step from ``state`` under ``action`` kept the
    invariants: the observation in its space, a finite reward, success exactly when the end pose
    is in the goal set, and a collision exactly when the exact footprint, swept over the step,
    meets an obstacle or a wall (within a few micrometres, the collision rule's contact)."""
    base = env.unwrapped
    assert base.observation_space.contains(obs), "observation outside its space"
    assert math.isfinite(reward), f"reward {reward!r}"
    end = info["state"]
    if info["is_success"]:
        assert base.goal.contains(*map(float, end)) and not info["collision"], "success outside the goal set"
    elif not info["collision"]:
        assert not base.goal.contains(*map(float, end)), "in the goal set without success"
    assert terminated == (info["is_success"] or info["collision"])
    v, w = base.car.project_control(*np.asarray(action, dtype=float))
    sweep = base.car.flow(np.asarray(state, dtype=float), (v, w), np.linspace(0.0, base.dt, samples))
    distance = shapely.distance(base.car.polygons_at(*sweep.T), _things(base))
    if info["collision"]:
        assert distance.min() < 1e-5, f"collision reported {distance.min():.2e} from anything"
    else:
        assert distance.min() > 0.0, "the footprint met something without a collision"


def run_episode(env, seed: int, actions) -> list[tuple]:
    """Reset with ``seed``, step through ``actions`` checking every step; returns the
    ``(observation, reward)`` trajectory (for same seed, same episode)."""
    obs, info = env.reset(seed=seed)
    out = [(np.asarray(obs).copy(), 0.0)]
    for a in actions:
        state = env.unwrapped.state
        action = np.asarray(a, dtype=np.float32)  # the action space's dtype: check what the env was given
        obs, reward, terminated, truncated, info = env.step(action)
        check_step(env, state, action, obs, reward, terminated, info)
        out.append((np.asarray(obs).copy(), reward))
        if terminated or truncated:
            break
    return out

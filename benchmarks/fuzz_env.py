"""The environment's invariants over many random steps (the long part of tests/test_properties.py).

    python benchmarks/fuzz_env.py --steps 100000

Every step of random actions from random seeds in each registered id is checked by
``hjenv.invariants.check_step``; prints the machine, the steps checked, collisions and successes.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import gymnasium as gym
import numpy as np

import hjenv
from hjenv.invariants import check_step


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=100_000, help="steps in all (default 100000)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    print(f"machine: {platform.node()} {platform.machine()} {os.cpu_count()} cores, {time.strftime('%Y-%m-%d %H:%M')}")
    rng = np.random.default_rng(args.seed)
    per_env = args.steps // len(hjenv.ENV_IDS)
    start = time.perf_counter()
    for env_id in sorted(hjenv.ENV_IDS):
        env = gym.make(env_id)
        done, collisions, successes, episode = 0, 0, 0, 0
        while done < per_env:
            env.reset(seed=args.seed + episode)
            episode += 1
            while done < per_env:
                state = env.unwrapped.state
                action = rng.uniform(-1.5, 1.5, 2).astype(np.float32)
                obs, reward, terminated, truncated, info = env.step(action)
                check_step(env, state, action, obs, reward, terminated, info, samples=101)
                done += 1
                collisions += info["collision"]
                successes += info["is_success"]
                if terminated or truncated:
                    break
        print(f"{env_id}: {done} steps in {episode} episodes, {collisions} collisions, {successes} successes: all invariants held")
    print(f"total {time.perf_counter() - start:.0f} s")


if __name__ == "__main__":
    main()

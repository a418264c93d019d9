"""Environment speed: steps per second with random actions, HJCar-v0 beside Pendulum-v1 in one
run, reset time, and memory of 8 vector envs sharing one cached value function.
Run ``python benchmarks/bench_env.py``."""

from __future__ import annotations

import os
import platform
import resource
import time

import gymnasium as gym
import numpy as np

import hjenv  # noqa: F401


def steps_per_second(env_id: str, n: int = 20000, **kwargs) -> float:
    env = gym.make(env_id, **kwargs)
    env.reset(seed=0)
    env.action_space.seed(0)
    for _ in range(100):  # compile (or load) the numba kernels outside the timing
        _, _, term, trunc, _ = env.step(env.action_space.sample())
        if term or trunc:
            env.reset()
    actions = [env.action_space.sample() for _ in range(n)]
    t = time.perf_counter()
    for a in actions:
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()
    return n / (time.perf_counter() - t)


def main():
    print(f"machine: {platform.node()} {platform.machine()} cores={os.cpu_count()} python={platform.python_version()}")
    gym.make("HJCar-v0").reset(seed=0)  # solve or load the cached value functions first
    hj = steps_per_second("HJCar-v0")
    pend = steps_per_second("Pendulum-v1")
    print(f"HJCar-v0 (exact collision check): {hj:,.0f} steps/s")
    print(f"Pendulum-v1:                    {pend:,.0f} steps/s")
    print(f"ratio HJCar / Pendulum:         {hj / pend:.2f}")
    try:
        import highway_env  # noqa: F401

        print(f"highway-env parking-v0:         {steps_per_second('parking-v0', n=500):,.0f} steps/s")
    except ImportError:
        print("highway-env parking-v0: not installed")
    env = gym.make("HJCar-v0")
    t = time.perf_counter()
    for s in range(200):
        env.reset(seed=s)
    print(f"reset: {1e3 * (time.perf_counter() - t) / 200:.2f} ms")
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    vec = gym.vector.SyncVectorEnv([lambda: gym.make("HJCar-v0") for _ in range(8)])
    vec.reset(seed=0)
    for _ in range(100):
        vec.step(vec.action_space.sample())
    rss1 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    vf = vec.envs[0].unwrapped.value_function()
    print(f"8 vector envs: +{(rss1 - rss0) / 1024:.1f} MiB peak RSS; one value function is "
          f"{vf.values.nbytes / 2**20:.1f} MiB, memory-mapped and shared: {vf.memory_mapped}")


if __name__ == "__main__":
    main()

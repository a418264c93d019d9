"""Expert quality in the real environments (pymunk collision): 200 seeded random starts per
scenario; success, collisions, achieved / optimal time. In free space also achieved time /
exact Reeds-Shepp time of the rear-axle poses (to the goal pose, an upper bound on the time
to the goal set). Run ``python benchmarks/bench_expert.py [--episodes N]``."""

from __future__ import annotations

import argparse
import os
import platform
import time

import gymnasium as gym
import numpy as np

import hjenv
from agents.evaluation import evaluate
from agents.expert import HJExpert
from planners import free_space_time

SCENARIOS = ["HJCarFree-v0", "HJCar-v0", "HJCarParallelParking-v0", "HJCarNarrowSpot-v0"]


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--episodes", type=int, default=200)
    p.add_argument("--envs", nargs="*", default=SCENARIOS)
    args = p.parse_args(argv)
    print(f"machine: {platform.node()} {platform.machine()} cores={os.cpu_count()} python={platform.python_version()}")
    print(f"{'env':<26}{'success':>9}{'collisions':>11}{'mean':>8}{'p90':>8}{'max':>8}{'max>=.5s':>9}{'vs RS':>8}{'seconds':>9}")
    for env_id in args.envs:
        env = gym.make(env_id)
        expert = HJExpert(env)
        for goal_id in range(len(env.unwrapped.goals)):  # solve or load the value functions before timing
            env.unwrapped.value_function(goal_id)
        t = time.perf_counter()
        stats, episodes = evaluate(expert, env, n_episodes=args.episodes, seed=0, progress=False)
        seconds = time.perf_counter() - t
        vs_rs = ""
        if not env.unwrapped.scenario.obstacles:
            car, goal = env.unwrapped.car, env.unwrapped.goals[0].pose
            r = [e.time / free_space_time(car, e.start, goal) for e in episodes if e.success]
            vs_rs = f"{np.mean(r):.3f}"
        # an n-step episode is quantised by up to 1/n (the env starts at least 0.25 s away)
        long = [e.ratio for e in episodes if e.success and e.optimal_time >= 0.5]
        print(f"{env_id:<26}{stats['success']:>9.1%}{round(stats['collision'] * stats['episodes']):>11d}"
              f"{stats['ratio_mean']:>8.3f}{stats['ratio_p90']:>8.3f}{stats['ratio_max']:>8.3f}{max(long, default=np.nan):>9.3f}"
              f"{vs_rs:>8}{seconds:>9.1f}")
    print("ratios: achieved time (steps x dt) / the solver's time-to-go at the start; max>=.5s: over starts at least 0.5 s away")


if __name__ == "__main__":
    main()

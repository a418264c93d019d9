"""What an off-policy learner's critic believes, against the truth the solver gives.

Trains one benchmark cell (SAC or SAC+HER, the benchmark's hyperparameters, time reward) and
then, on the held-out starts, compares the critic's value of stopping (``v = omega = 0``) and of
the expert's action with their true values in the training reward (a step costs 1):

* stopping for good: ``-1 / (1 - gamma)`` (SB3 bootstraps through time limits);
* the expert's action: ``-(1 - gamma^n) / (1 - gamma)``, with ``n`` the optimal number of steps
  (the solver's time-to-go over ``dt``).

A critic that has learned the task ranks the expert's action far above stopping; one that ranks
them at chance gives the actor nothing to climb.

    python benchmarks/probe_critic.py --method sac --steps 30000
    python benchmarks/probe_critic.py --method sac_her --steps 30000
"""

from __future__ import annotations

import argparse
import os
import platform
import time
import warnings

import numpy as np
import torch

from agents.benchmark import HELD_OUT_SEED, Cell, make_env, train
from agents.expert import HJExpert

p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
p.add_argument("--method", default="sac", choices=["sac", "sac_her", "td3", "tqc_her"])
p.add_argument("--env", default="HJCarFree-v0")
p.add_argument("--level", default="reach")
p.add_argument("--steps", type=int, default=30_000)
p.add_argument("--seed", type=int, default=0)
p.add_argument("--starts", type=int, default=50)
args = p.parse_args()
warnings.filterwarnings("ignore", category=UserWarning)
print(f"machine: {platform.node()} {platform.machine()} cores={os.cpu_count()} torch threads 1, {time.strftime('%Y-%m-%d %H:%M')}")

cell = Cell(args.method, args.env, args.level, args.seed, "time", args.steps, curve_every=10**12, curve_episodes=1)
t0 = time.perf_counter()
model, *_ = train(cell)
print(f"{args.method} on {args.env} level {args.level}, {args.steps} steps, seed {args.seed}: trained in {time.perf_counter() - t0:.0f} s")

env = make_env(cell)
dt = env.unwrapped.dt
expert = HJExpert(env)
gamma = model.gamma


def q(obs, action) -> float:
    """The critic's value (the least of its Q-networks, as SAC's target uses)."""
    if isinstance(obs, dict):
        o = {k: torch.as_tensor(np.asarray(v, dtype=np.float32)[None]) for k, v in obs.items()}
    else:
        o = torch.as_tensor(np.asarray(obs, dtype=np.float32)[None])
    with torch.no_grad():
        return float(torch.min(torch.cat(model.critic(o, torch.as_tensor(np.asarray(action, np.float32)[None])), dim=1)))


rows = []
for k in range(args.starts):
    obs, info = env.reset(seed=HELD_OUT_SEED + k)
    steps = int(np.ceil(info["optimal_time"] / dt - 1e-9))
    action, _ = model.predict(obs, deterministic=True)
    rows.append((q(obs, [0.0, 0.0]), q(obs, expert.predict(obs)[0]), q(obs, action),
                 -(1 - gamma**steps) / (1 - gamma), abs(float(action[0]))))
stop, best, own, truth, speed = np.array(rows).T
print(f"gamma {gamma}, {args.starts} held-out starts, medians:")
print(f"  Q(s, stop)           {np.median(stop):8.2f}   true {-1 / (1 - gamma):8.2f}")
print(f"  Q(s, expert action)  {np.median(best):8.2f}   true {np.median(truth):8.2f}")
print(f"  Q(s, own action)     {np.median(own):8.2f}   |v| of the own action {np.median(speed):.3f}")
print(f"  starts where the critic ranks stopping above the expert's action: {np.mean(stop > best):.0%}")

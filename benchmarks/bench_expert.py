"""The expert in the real environments: quality and speed, optionally beside another checkout.

For each env, ``--episodes`` seeded random starts (the same for every version): success,
collisions, achieved / optimal time (the solver's time-to-go at the start), in free space also
achieved / exact Reeds-Shepp time to the goal pose; then the expert's speed: actions per second
for one env (``predict`` on one observation, the time inside ``predict`` only), for a
``SyncVectorEnv`` of ``--batch`` envs (``predict`` on the batch of observations), and the
kernel's own time per pose (``planners.policy.expert_control`` called from numba on every pose
of the episodes, without the hand-over's search near the goal and with it: what ``predict``'s
Python share and the machine's drift hide).

    python benchmarks/bench_expert.py                         # this checkout
    python benchmarks/bench_expert.py --against /tmp/main     # and another (git worktree add /tmp/main <commit>)

Each (checkout, env) runs in a fresh process, the checkouts alternating ``--repeat`` times; the
speed columns give the least and the median over the repeats (a shared machine's speed drifts),
quality is that of the first run (it does not change between runs). Value functions come from
the shared cache and are solved, where missing, before any timing. The garbage collector is off
while the episodes and the batches are timed, as ``timeit`` has it: one full collection lasts
longer than a hundred batches.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys

import numpy as np

ENVS = ["HJCarFree-v0", "HJCar-v0", "HJCarParallelParking-v0", "HJCarNarrowSpot-v0", "HJCarPocket-v0"]

WORKER = r"""
import gc, json, sys, time
sys.path.insert(0, sys.argv[1])
import numpy as np, gymnasium as gym
import hjenv
from agents.expert import HJExpert
from agents.evaluation import evaluate
from planners import free_space_time

env_id, episodes, batch = sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
if env_id not in gym.registry:
    print(json.dumps(None)); sys.exit(0)
env = gym.make(env_id)
for goal_id in range(len(env.unwrapped.goals)):  # solve or load before any timing
    env.unwrapped.value_function(goal_id)


class Timed:
    def __init__(self, policy):
        self.policy, self.seconds, self.calls = policy, 0.0, 0

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        t = time.perf_counter()
        out = self.policy.predict(obs, state, episode_start, deterministic)
        self.seconds += time.perf_counter() - t
        self.calls += 1
        return out


expert = Timed(HJExpert(env))
expert.policy.predict(env.reset(seed=0)[0])  # compile
expert.seconds = expert.calls = 0
# the garbage collector off while timing, as timeit has it: a full collection of this process's
# objects (the compiled kernels' among them) takes 50-70 ms, and one landing in a timed call
# outweighs the 188 batches' own time by a factor of two
gc.collect()
gc.disable()
stats, eps = evaluate(expert, env, n_episodes=episodes, seed=0, progress=False)
gc.enable()
out = {k: stats[k] for k in ("success", "collision", "ratio_mean", "ratio_p90", "ratio_max")}
out["actions_per_second"] = expert.calls / expert.seconds
layout = getattr(env.unwrapped, "map", None) or getattr(env.unwrapped, "scenario")  # earlier versions: scenario
if not layout.obstacles:
    car, goal = env.unwrapped.car, env.unwrapped.goals[0].pose
    out["vs_rs"] = float(np.mean([e.time / free_space_time(car, e.start, goal) for e in eps if e.success]))
# the kernel alone (numba calling numba, no predict around it) on the episodes' poses, with the
# hand-over's search and without it: least of 3 passes over them, microseconds per pose
if len(env.unwrapped.goals) == 1:
    from numba import njit
    from planners.policy import expert_control

    @njit
    def kernel_loop(S, recent, *policy_args):  # whatever arguments the checkout's expert_control takes after these
        total = 0.0
        for n in range(S.shape[0]):
            v, w = expert_control(S[n, 0], S[n, 1], S[n, 2], 1.0, 0.0, True, recent, 0, *policy_args)
            total += v
        return total

    poses = np.ascontiguousarray(np.concatenate([e.states[:-1] for e in eps]))
    recent = np.zeros((1, 3))
    full = expert.policy.policy_args(0)
    for key, policy_args in (("kernel_us", full), ("kernel_us_lookahead", full[:11] + (0.0,) + full[12:])):
        kernel_loop(poses[:2], recent, *policy_args)
        times = []
        for _ in range(3):
            t = time.perf_counter()
            kernel_loop(poses, recent, *policy_args)
            times.append(time.perf_counter() - t)
        out[key] = 1e6 * min(times) / len(poses)
vec = gym.vector.SyncVectorEnv([lambda: gym.make(env_id) for _ in range(batch)])
policy = HJExpert(vec)
obs, _ = vec.reset(seed=list(range(batch)))
policy.predict(obs)  # compile
seconds, steps = 0.0, 0
gc.collect()
gc.disable()
while steps < 3000:
    t = time.perf_counter()
    actions, _ = policy.predict(obs)
    seconds += time.perf_counter() - t
    obs, *_ = vec.step(actions)
    steps += batch
gc.enable()
out["batch_actions_per_second"] = steps / seconds
print(json.dumps(out))
"""


def run(root: str, env_id: str, episodes: int, batch: int) -> dict | None:
    proc = subprocess.run([sys.executable, "-c", WORKER, root, env_id, str(episodes), str(batch)],
                          cwd=os.path.dirname(root), capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"{root} {env_id} failed:\n{proc.stderr[-3000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--episodes", type=int, default=200, help="seeded random starts per env (default 200)")
    p.add_argument("--envs", nargs="*", default=ENVS, help="registered ids")
    p.add_argument("--batch", type=int, default=16, help="envs in the vector env of the batched timing (default 16)")
    p.add_argument("--repeat", type=int, default=1, help="runs per checkout and env, alternating (default 1)")
    p.add_argument("--against", default=None, help="another checkout of this project to run beside this one")
    args = p.parse_args(argv)
    here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    roots = [here] + ([os.path.abspath(args.against)] if args.against else [])
    print(f"machine: {platform.node()} {platform.machine()} {platform.processor() or ''} cores={os.cpu_count()} "
          f"python={platform.python_version()}; {args.episodes} episodes per env, batch {args.batch}, repeat {args.repeat}")
    print("| env | checkout | success | collisions | mean | p90 | max | vs RS | actions/s one env (least / median) "
          f"| actions/s, {args.batch} envs (least / median) | kernel µs / pose: lookahead only, all (least) |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for env_id in args.envs:
        results = {root: [] for root in roots}
        for _ in range(args.repeat):
            for root in roots:
                results[root].append(run(root, env_id, args.episodes, args.batch))
        for root, runs in results.items():
            name = "this" if root == here else os.path.basename(root)
            if runs[0] is None:
                print(f"| {env_id} | {name} | (not registered in that checkout) |||||||||")
                continue
            q = runs[0]
            one = [r["actions_per_second"] for r in runs]
            many = [r["batch_actions_per_second"] for r in runs]
            print(f"| {env_id} | {name} | {q['success']:.1%} | {round(q['collision'] * args.episodes)} | {q['ratio_mean']:.3f} | "
                  f"{q['ratio_p90']:.3f} | {q['ratio_max']:.3f} | {q.get('vs_rs', float('nan')):.3f} | "
                  f"{min(one):,.0f} / {np.median(one):,.0f} | {min(many):,.0f} / {np.median(many):,.0f} | "
                  f"{_least(runs, 'kernel_us_lookahead')} / {_least(runs, 'kernel_us')} |", flush=True)
    print("ratios: achieved time (steps x dt) / the solver's time-to-go at the start (successes); vs RS: / the exact "
          "Reeds-Shepp time to the goal pose (free space); kernel: planners.policy.expert_control called from numba on every "
          "pose of the episodes (previous action (1, 0), no recent poses), without the hand-over's search and with it "
          "(-: an env with several goals, whose episodes do not record theirs)")


def _least(runs: list[dict], key: str) -> str:
    values = [r[key] for r in runs if key in r]
    return f"{min(values):.1f}" if values else "-"


if __name__ == "__main__":
    main()

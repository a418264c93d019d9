"""First use of the built-in maps and of a few parking lots: the seconds an env takes to solve
its first goal's value function (a fresh cache), of which the exact seeding, the passes and a
checksum of the values; optionally beside another checkout, on the same problems.

    python benchmarks/bench_maps.py                         # this checkout
    python benchmarks/bench_maps.py --against /tmp/main     # and another (git worktree add /tmp/main <commit>)

Each (checkout, problem) runs in a fresh process with an empty cache, the checkouts alternating
``--repeat`` times; seconds are least / median over the repeats (a shared machine's speed
drifts). Numba's kernels are compiled on a small grid of the same problem before the timing.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile

import numpy as np

PROBLEMS = ["HJCar-v0", "HJCarParallelParking-v0", "HJCarNarrowSpot-v0", "HJCarPocket-v0", "HJCarParkingLot-v0:0",
            "HJCarParkingLot-v0:1"]

WORKER = r"""
import json, sys, time
sys.path.insert(0, sys.argv[1])
import numpy as np, gymnasium as gym
import hjenv
from planners import solve

env_id, _, lot = sys.argv[2].partition(":")
env = gym.make(env_id, **({"map_seed": int(lot)} if lot else {})).unwrapped
problem = env.problems[0]
solve(problem.car, env.map.grid((21, 21, 12)), goal=problem.goal, workspace=problem.workspace, quiet=True)  # compile
t = time.perf_counter()
vf = env.value_function(0)
seconds = time.perf_counter() - t
u = np.asarray(vf.theta_major)
finite = np.isfinite(u)
info = vf.info
print(json.dumps({"seconds": seconds, "seed_seconds": info.seed_seconds, "passes": info.iterations,
                  "grid": "x".join(map(str, vf.grid.shape)), "finite": int(finite.sum()), "sum": float(u[finite].sum())}))
"""


def run(root: str, problem: str) -> dict:
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, HJCAR_CACHE_DIR=cache)
        proc = subprocess.run([sys.executable, "-c", WORKER, root, problem], cwd=os.path.dirname(root), env=env,
                              capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"{root} {problem} failed:\n{proc.stderr[-3000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--problems", nargs="*", default=PROBLEMS, help="env ids, a parking lot as HJCarParkingLot-v0:SEED")
    p.add_argument("--repeat", type=int, default=1, help="runs per checkout and problem, alternating (default 1)")
    p.add_argument("--against", default=None, help="another checkout of this project to run beside this one")
    args = p.parse_args(argv)
    here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    roots = [here] + ([os.path.abspath(args.against)] if args.against else [])
    print(f"machine: {platform.node()} {platform.machine()} {platform.processor() or ''} cores={os.cpu_count()} "
          f"python={platform.python_version()}; repeat {args.repeat}")
    print("| problem | grid | checkout | seconds (least / median) | of which seeding | passes | values (finite nodes, sum) |")
    print("|---|---|---|---:|---:|---:|---|")
    for problem in args.problems:
        results = {root: [] for root in roots}
        for _ in range(args.repeat):
            for root in roots:
                results[root].append(run(root, problem))
        for root, runs in results.items():
            name = "this" if root == here else os.path.basename(root)
            seconds = [r["seconds"] for r in runs]
            q = runs[0]
            print(f"| {problem} | {q['grid']} | {name} | {min(seconds):.2f} / {np.median(seconds):.2f} | "
                  f"{min(r['seed_seconds'] for r in runs):.2f} | {q['passes']} | {q['finite']:,}, {q['sum']:.6f} |", flush=True)


if __name__ == "__main__":
    main()

"""A goal set in free space: the solver's error and cost with and without factoring.

The truth is the free-space time to the nearest of a dense sample of the set (its edge every
5.6 degrees, five radii, 21 headings: within a hair of the exact minimum over the set). For each
``--factor`` horizon (0: off, the default for goal sets) the solve's seconds, of which the
factoring (the free-space times at the nodes and feet, the corrections), its passes, a checksum
of its values and its error on ``--starts`` random starts at least 0.25 s from the set.

    python benchmarks/bench_goal_set.py                          # 101 x 101 x 72, horizons 0, 0.3, 0.6
    python benchmarks/bench_goal_set.py --against /tmp/main      # and another checkout, alternating
    python benchmarks/bench_goal_set.py --goal 0.5 0.5 0 --factor 0.6    # a point goal (factored by default)

Each (checkout, horizon) solve runs in a fresh process, the checkouts alternating ``--repeat``
times; seconds are least / median.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile

import numba
import numpy as np

from bench_truth import dense_goal_samples
from planners import Car, Goal, free_space_time

GOAL = (0.5, 0.5, 0.0, 0.02, 0.1)  # the maps' tolerances

WORKER = r"""
import json, sys, time
sys.path.insert(0, sys.argv[1])
import numpy as np
from planners import Car, Grid, solve
goal, shape, horizon = tuple(json.loads(sys.argv[2])), tuple(json.loads(sys.argv[3])), float(sys.argv[4])
solve(Car(), Grid((21, 21, 12)), goal=goal, factor_horizon=horizon, quiet=True)  # compile
t = time.perf_counter()
vf = solve(Car(), Grid(shape), goal=goal, factor_horizon=horizon, quiet=True)
seconds = time.perf_counter() - t
finite = np.isfinite(vf.values)
starts = np.load(sys.argv[5])
print(json.dumps({"seconds": seconds, "factor_seconds": vf.info.factor_seconds, "passes": vf.info.iterations,
                  "checksum": f"{int(finite.sum())}, {vf.values[finite].sum():.6f}", "u": vf.time_to_go(*starts.T).tolist()}))
"""


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--grid", default="101x101x72", help="NXxNYxNT (default 101x101x72)")
    p.add_argument("--goal", type=float, nargs="+", default=list(GOAL), help="x y theta [position_tol heading_tol] (default the maps' set)")
    p.add_argument("--factor", type=float, nargs="+", default=[0.0, 0.3, 0.6], help="factor horizons (default 0 0.3 0.6)")
    p.add_argument("--starts", type=int, default=1000, help="random starts (default 1000)")
    p.add_argument("--repeat", type=int, default=1, help="solves per checkout and horizon, alternating (default 1)")
    p.add_argument("--against", default=None, help="another checkout of this project to run beside this one")
    args = p.parse_args(argv)
    shape = [int(v) for v in args.grid.split("x")]
    here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    roots = [here] + ([os.path.abspath(args.against)] if args.against else [])
    car, goal = Car(), Goal.coerce(args.goal)
    rng = np.random.default_rng(3)
    samples = dense_goal_samples(goal)
    starts, truth = [], []
    while len(starts) < args.starts:
        s = rng.uniform([-0.8, -0.8, -np.pi], [0.8, 0.8, np.pi])
        t = free_space_time(car, s[None], samples).min()
        if t > 0.25:
            starts.append(s)
            truth.append(t)
    starts, truth = np.array(starts), np.array(truth)
    print(f"machine: {platform.node()} {platform.machine()} {os.cpu_count()} cores, numba {numba.__version__}; goal {tuple(args.goal)}, "
          f"grid {args.grid}, {args.starts} starts; error: u / free-space time to the set - 1")
    print("| factor horizon | checkout | seconds (least / median) | factoring s | passes | mean | p95 | max | min | values (finite, sum) |")
    print("|---:|---|---:|---:|---:|---:|---:|---:|---:|---|")
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "starts.npy")
        np.save(path, starts)
        for horizon in args.factor:
            runs = {root: [] for root in roots}
            for _ in range(args.repeat):
                for root in roots:
                    out = subprocess.run([sys.executable, "-c", WORKER, root, json.dumps(args.goal), json.dumps(shape), str(horizon), path],
                                         cwd=os.path.dirname(root), capture_output=True, text=True)
                    if out.returncode:
                        raise RuntimeError(f"{root} failed:\n{out.stderr[-2000:]}")
                    runs[root].append(json.loads(out.stdout.strip().splitlines()[-1]))
            for root, results in runs.items():
                seconds = [r["seconds"] for r in results]
                factor = [r["factor_seconds"] for r in results]
                e = 100 * (np.array(results[0]["u"]) / truth - 1)
                name = "this" if root == here else os.path.basename(root)
                print(f"| {horizon:g} | {name} | {min(seconds):.2f} / {np.median(seconds):.2f} | {min(factor):.2f} | {results[0]['passes']} | "
                      f"{e.mean():+.2f}% | {np.percentile(e, 95):+.2f}% | {e.max():+.2f}% | {e.min():+.2f}% | {results[0]['checksum']} |",
                      flush=True)


if __name__ == "__main__":
    main()

"""The exact kernels every part uses, one call at a time: the Reeds-Shepp search, a motion's
first contact (random motions on the maps, and motions from a hair beside an obstacle), and a
free-space path's collision check; optionally beside another checkout, on the same inputs.

    python benchmarks/bench_kernels.py                         # this checkout
    python benchmarks/bench_kernels.py --against /tmp/main     # and another (git worktree add /tmp/main <commit>)

Each checkout runs in a fresh process, alternating ``--repeat`` times; nanoseconds per call on
one thread are least / median over the repeats, after a compiling call. The last column checks
that the checkouts agree: the sum of the search lengths, the number of contacts, the number of
clear paths.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys

import numpy as np

WORKER = r"""
import json, sys, time
sys.path.insert(0, sys.argv[1])
import numba, numpy as np
from numba import njit
numba.set_num_threads(1)
from hjenv.maps import load_map
from planners import Car, Goal, Problem
from planners.geometry import clearances, first_contacts
from planners.reeds_shepp import reeds_shepp_search
from planners.seeding import free_path_time

@njit
def searches(p):
    total = 0.0
    for i in range(p.shape[0]):
        total += reeds_shepp_search(p[i, 0], p[i, 1], p[i, 2])[0]
    return total

@njit
def path_checks(p, goal, bounds, edges, footprint, radius, W, d, reach):
    clear = 0
    for i in range(p.shape[0]):
        clear += free_path_time(p[i, 0], p[i, 1], p[i, 2], goal[0], goal[1], goal[2], False, 0.6, bounds, edges, footprint,
                                radius, W, d, reach)[1]
    return clear

def timed(f, *args):
    f(*(a[:2] if isinstance(a, np.ndarray) and a.ndim >= 1 and a.shape[0] > 100 else a for a in args))
    t = time.perf_counter()
    out = f(*args)
    return time.perf_counter() - t, out

rng = np.random.default_rng(0)
out = {}
poses = np.column_stack([rng.uniform(-4, 4, 200_000), rng.uniform(-4, 4, 200_000), rng.uniform(-np.pi, np.pi, 200_000)])
seconds, total = timed(searches, poses)
out["Reeds-Shepp search"] = (1e9 * seconds / len(poses), round(total, 6))
car = Car()
sc = load_map("parallel_parking")
problem = Problem(car, sc.workspace(), Goal(*sc.goals[0]))
args = problem.geometry.motion_args
x0, x1, y0, y1 = sc.bounds
n = 100_000
x, y, th = rng.uniform(x0, x1, n), rng.uniform(y0, y1, n), rng.uniform(-np.pi, np.pi, n)
v, w = rng.choice([-1.0, 0.0, 1.0], n), rng.choice([-1.0, 0.0, 1.0], n)
dur = np.full(n, 0.02)
seconds, hit = timed(first_contacts, x, y, th, v, w, dur, *args)
out["first contact, random steps (parking slot)"] = (1e9 * seconds / n, int(np.isfinite(hit).sum()))
clear = clearances(x, y, th, *args[:4])
near = (clear > 1e-6) & (clear < 1e-3)
seconds, hit = timed(first_contacts, x[near], y[near], th[near], v[near], w[near], dur[near], *args)
out["first contact, steps from within 1 mm"] = (1e9 * seconds / near.sum(), int(np.isfinite(hit).sum()))
# along a wall a hair away: stepping by the clearance would creep
box = ((-0.6, 0.2), (0.6, 0.2), (0.6, 0.4), (-0.6, 0.4))
from planners import Workspace
wall = Problem(car, Workspace(obstacles=(box,)), Goal(-0.5, -0.5, 0.0)).geometry.motion_args
m = 20_000
gth = rng.uniform(-0.02, 0.02, m) + np.where(rng.uniform(size=m) < 0.5, np.pi, 0.0)
top = np.max(car.footprint_at(np.zeros(m), np.zeros(m), gth)[..., 1], axis=-1)
gy = 0.2 - 10 ** rng.uniform(-5, -3, m) - top
gv, gw = rng.choice([-1.0, 1.0], m), rng.choice([-1.0, 0.0, 1.0], m)
seconds, hit = timed(first_contacts, rng.uniform(-0.2, 0.2, m), gy, gth, gv, gw, np.full(m, 0.02), *wall)
out["first contact, steps along a wall 10 um to 1 mm away"] = (1e9 * seconds / m, int(np.isfinite(hit).sum()))
start = np.column_stack([x, y, th])[(clear > 1e-6)][:20_000]
seconds, ok = timed(path_checks, start, np.array(sc.goals[0]), *args)
out["free-space path check, 0.6 s horizon (parking slot)"] = (1e9 * seconds / len(start), int(ok))
print(json.dumps(out))
"""


def run(root: str) -> dict:
    proc = subprocess.run([sys.executable, "-c", WORKER, root], cwd=os.path.dirname(root), capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"{root} failed:\n{proc.stderr[-3000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--repeat", type=int, default=3, help="runs per checkout, alternating (default 3)")
    p.add_argument("--against", default=None, help="another checkout of this project to run beside this one")
    args = p.parse_args(argv)
    here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    roots = [here] + ([os.path.abspath(args.against)] if args.against else [])
    print(f"machine: {platform.node()} {platform.machine()} {platform.processor() or ''} cores={os.cpu_count()} "
          f"python={platform.python_version()}; one numba thread, repeat {args.repeat}")
    results = {root: [] for root in roots}
    for _ in range(args.repeat):
        for root in roots:
            results[root].append(run(root))
    print("| kernel | checkout | ns per call (least / median) | check |")
    print("|---|---|---:|---:|")
    for kernel in results[here][0]:
        for root, runs in results.items():
            name = "this" if root == here else os.path.basename(root)
            ns = [r[kernel][0] for r in runs]
            print(f"| {kernel} | {name} | {min(ns):,.0f} / {np.median(ns):,.0f} | {runs[0][kernel][1]} |")


if __name__ == "__main__":
    main()

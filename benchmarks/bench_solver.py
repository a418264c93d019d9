"""The paper's free-space problem: speed and accuracy of both schemes against the exact
Reeds-Shepp time. Prints the machine and one table; run ``python benchmarks/bench_solver.py``.

Options: ``--quick`` (small grids), ``--paper-size N`` (the paper scheme on N^3, default 200),
``--repeat R`` (solve each grid R times, default 3: the seconds column gives the least and the
median, since a shared machine's speed varies from run to run), ``--against DIR`` (also time
the semi-Lagrangian scheme on 101 x 101 x 72 and 161 x 161 x 96 and the paper scheme on N^3 with
the checkout in DIR, e.g. ``git worktree add DIR <commit>``, alternating with this one in fresh
processes, and print the ratios).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time

import numba
import numpy as np

from planners import Car, Grid, free_space_states, free_space_time, solve

GOAL = (0.5, 0.5, 0.0)


def interior_starts(car, n, seed=0, clearance=0.08):
    """Random starts whose exact free-space path stays clear of the walls (so RS is the truth)."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        s = np.array([rng.uniform(-0.8, 0.9), rng.uniform(-0.8, 0.9), rng.uniform(0, 2 * np.pi)])
        if free_space_time(car, s, np.array(GOAL)) < 0.3:
            continue
        states = free_space_states(car, s, np.array(GOAL))
        if np.abs(car.footprint_at(*states.T)).max() < 1 - clearance:
            out.append(s)
    return np.array(out)


def errors(vf, car, starts):
    exact = free_space_time(car, starts, np.array(GOAL))
    rel = (vf.time_to_go(*starts.T) - exact) / exact
    return rel.mean(), np.percentile(rel, 95)


def timed_solve(repeat, *args, **kwargs):
    """The value function of the last of ``repeat`` solves, and the seconds of each."""
    seconds = []
    for _ in range(repeat):
        vf = solve(*args, quiet=True, **kwargs)
        seconds.append(vf.info.seconds)
    return vf, seconds


def row(name, shape, vf, seconds, rel):
    i = vf.info
    ns = 1e9 * (min(seconds) - i.mask_seconds - i.seed_seconds) / max(i.node_updates, 1)
    timing = f"{min(seconds):.2f} / {np.median(seconds):.2f}"
    print(f"{name:<16} {'x'.join(map(str, shape)):>12} {i.iterations:>6} {timing:>13} "
          f"{ns:>9.1f} {100 * rel[0]:>+9.2f}% {100 * rel[1]:>+9.2f}%")


SIDE_BY_SIDE = """
import json, sys
sys.path.insert(0, sys.argv[1])
from planners import Car, Grid, solve
scheme, shape = sys.argv[2], tuple(int(v) for v in sys.argv[3].split("x"))
solve(Car(), Grid((21, 21, 8)), scheme=scheme, quiet=True)  # compile outside the timing
info = solve(Car(), Grid(shape), goal=(0.5, 0.5, 0.0), scheme=scheme, quiet=True).info
print(json.dumps([info.iterations, info.seconds]))
"""


def side_by_side(other, scheme, shape, repeat):
    """``scheme`` on the free-space problem on ``shape`` with the checkouts ``other`` and this
    one, alternately, each solve in a fresh process."""
    here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    seconds = {other: [], here: []}
    grid = "x".join(map(str, shape))
    for _ in range(repeat):
        for root in seconds:
            out = subprocess.run([sys.executable, "-c", SIDE_BY_SIDE, root, scheme, grid], cwd=os.path.dirname(root),
                                 capture_output=True, text=True, check=True)
            passes, s = json.loads(out.stdout.strip().splitlines()[-1])
            seconds[root].append(s)
            print(f"  {root}: {scheme} {grid}: {passes} passes, {s:.2f} s", flush=True)
    (a, ta), (b, tb) = seconds.items()
    print(f"{scheme} {grid}: {a} least {min(ta):.2f} s, median {np.median(ta):.2f} s; {b} least {min(tb):.2f} s, "
          f"median {np.median(tb):.2f} s; ratio of the least {min(ta) / min(tb):.2f}, of the medians "
          f"{np.median(ta) / np.median(tb):.2f}")


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--quick", action="store_true")
    p.add_argument("--paper-size", type=int, default=200)
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--against", help="another checkout of this project to time the paper scheme against")
    args = p.parse_args(argv)
    print(f"machine: {platform.node()} {platform.machine()} {platform.processor() or ''} "
          f"cores={os.cpu_count()} numba_threads={numba.get_num_threads()} python={platform.python_version()}")
    car = Car()
    starts = interior_starts(car, 300 if args.quick else 2000)
    solve(car, Grid((21, 21, 8)), quiet=True)  # compile the kernels outside the timings
    solve(car, Grid((21, 21, 8)), scheme="paper", quiet=True)
    # ns/node: per node and pass (a paper pass visits each node at least once, and sweeps its
    # line both ways and its column until it settles)
    print(f"{'scheme':<16} {'grid':>12} {'passes':>6} {'s least/median':>13} {'ns/node':>9} {'mean err':>10} {'p95 err':>10}")
    sl = [(61, 61, 48)] if args.quick else [(101, 101, 72), (161, 161, 96)]
    for shape in sl:
        vf, seconds = timed_solve(args.repeat, car, Grid(shape), goal=GOAL)
        row("semi_lagrangian", shape, vf, seconds, errors(vf, car, starts))
        # the scheme's own error: exact values only within 0.1 s of the goal
        vf, seconds = timed_solve(1, car, Grid(shape), goal=GOAL, seed_horizon=0.1)
        row("  scheme alone", shape, vf, seconds, errors(vf, car, starts))
    paper = [(61, 61, 48)] if args.quick else [(121, 121, 72), (args.paper_size,) * 3]
    for shape in paper:
        vf, seconds = timed_solve(args.repeat, car, Grid(shape), goal=GOAL, scheme="paper")
        row("paper", shape, vf, seconds, errors(vf, car, starts))
    if args.against:
        for scheme, shape in (("semi_lagrangian", (101, 101, 72)), ("semi_lagrangian", (161, 161, 96)), ("paper", (args.paper_size,) * 3)):
            side_by_side(os.path.abspath(args.against), scheme, shape, args.repeat)
    try:
        import hj_reachability  # noqa: F401

        print("hj_reachability is installed: compare with benchmarks/bench_hj_reachability.py")
    except ImportError:
        print("hj_reachability: not installed (pip install hj-reachability to compare)")


if __name__ == "__main__":
    t = time.perf_counter()
    main()
    print(f"total {time.perf_counter() - t:.1f} s")

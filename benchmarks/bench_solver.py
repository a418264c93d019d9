"""The paper's free-space problem: speed and accuracy of both schemes against the exact
Reeds-Shepp time. Prints the machine and one table; run ``python benchmarks/bench_solver.py``.

Options: ``--quick`` (small grids), ``--paper-size N`` (the paper scheme on N^3, default 200).
"""

from __future__ import annotations

import argparse
import os
import platform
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


def row(name, shape, vf, rel):
    i = vf.info
    print(f"{name:<16} {'x'.join(map(str, shape)):>12} {i.iterations:>6} {i.seconds:>8.2f} "
          f"{i.ns_per_node_update:>9.1f} {100 * rel[0]:>+9.2f}% {100 * rel[1]:>+9.2f}%")


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--quick", action="store_true")
    p.add_argument("--paper-size", type=int, default=200)
    args = p.parse_args(argv)
    print(f"machine: {platform.node()} {platform.machine()} {platform.processor() or ''} "
          f"cores={os.cpu_count()} numba_threads={numba.get_num_threads()} python={platform.python_version()}")
    car = Car()
    starts = interior_starts(car, 300 if args.quick else 2000)
    solve(car, Grid((21, 21, 8)), quiet=True)  # compile the kernels outside the timings
    solve(car, Grid((21, 21, 8)), scheme="paper", quiet=True)
    print(f"{'scheme':<16} {'grid':>12} {'iters':>6} {'seconds':>8} {'ns/node':>9} {'mean err':>10} {'p95 err':>10}")
    sl = [(61, 61, 48)] if args.quick else [(101, 101, 72), (149, 149, 108)]
    for shape in sl:
        vf = solve(car, Grid(shape), goal=GOAL, quiet=True)
        row("semi_lagrangian", shape, vf, errors(vf, car, starts))
    for shape in [(61, 61, 48)] if args.quick else [(121, 121, 72)]:
        vf = solve(car, Grid(shape), goal=GOAL, scheme="paper", quiet=True)
        row("paper", shape, vf, errors(vf, car, starts))
    if not args.quick:
        n = args.paper_size
        vf = solve(car, Grid((n, n, n)), goal=GOAL, scheme="paper", quiet=True)
        row("paper", (n, n, n), vf, errors(vf, car, starts))
    try:
        import hj_reachability  # noqa: F401

        print("hj_reachability is installed: compare with benchmarks/bench_hj_reachability.py")
    except ImportError:
        print("hj_reachability: not installed (pip install hj-reachability to compare)")


if __name__ == "__main__":
    t = time.perf_counter()
    main()
    print(f"total {time.perf_counter() - t:.1f} s")

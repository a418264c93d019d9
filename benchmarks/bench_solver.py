"""The paper's free-space problem: speed and accuracy of both schemes against the exact
Reeds-Shepp time. Prints the machine and one table; run ``python benchmarks/bench_solver.py``.

Options: ``--quick`` (small grids), ``--paper-size N`` (the paper scheme on N^3, default 200),
``--repeat R`` (solve each grid R times, default 3: the seconds column gives the least and the
median, since a shared machine's speed varies from run to run), ``--against DIR`` (also time
the semi-Lagrangian scheme on 101 x 101 x 72 and 161 x 161 x 96 and the paper scheme on N^3 with
the checkout in DIR, e.g. ``git worktree add DIR <commit>``, alternating with this one in fresh
processes, and print each one's least and median seconds and its errors on the same starts, the
semi-Lagrangian grids also with exact values only within 0.1 s of the goal: the scheme alone).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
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
    ns = 1e9 * (min(seconds) - i.mask_seconds - i.seed_seconds - getattr(i, "factor_seconds", 0.0)) / max(i.node_updates, 1)
    timing = f"{min(seconds):.2f} / {np.median(seconds):.2f}"
    print(f"{name:<16} {'x'.join(map(str, shape)):>12} {i.iterations:>6} {timing:>13} "
          f"{ns:>9.1f} {100 * rel[0]:>+9.2f}% {100 * rel[1]:>+9.2f}%")


SIDE_BY_SIDE = """
import json, sys
import numpy as np
sys.path.insert(0, sys.argv[1])
from planners import Car, Grid, solve
scheme, shape, seed_horizon = sys.argv[2], tuple(int(v) for v in sys.argv[3].split("x")), float(sys.argv[4])
solve(Car(), Grid((21, 21, 8)), scheme=scheme, quiet=True)  # compile outside the timing
kwargs = {} if seed_horizon < 0 else {"seed_horizon": seed_horizon}
vf = solve(Car(), Grid(shape), goal=(0.5, 0.5, 0.0), scheme=scheme, quiet=True, **kwargs)
starts = np.load(sys.argv[5])
print(json.dumps([vf.info.iterations, vf.info.seconds, vf.time_to_go(*starts.T).tolist()]))
"""


def side_by_side(other, scheme, shape, repeat, starts, seed_horizon=-1.0):
    """``scheme`` on the free-space problem on ``shape`` with the checkouts ``other`` and this
    one, alternately, each solve in a fresh process: seconds, and errors at ``starts``.
    ``seed_horizon`` < 0: each checkout's default."""
    here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    seconds = {other: [], here: []}
    rel = {}
    grid = "x".join(map(str, shape))
    exact = free_space_time(Car(), starts, np.array(GOAL))
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "starts.npy")
        np.save(path, starts)
        for _ in range(repeat):
            for root in seconds:
                out = subprocess.run([sys.executable, "-c", SIDE_BY_SIDE, root, scheme, grid, str(seed_horizon), path],
                                     cwd=os.path.dirname(root), capture_output=True, text=True, check=True)
                passes, s, u = json.loads(out.stdout.strip().splitlines()[-1])
                seconds[root].append(s)
                rel[root] = (np.array(u) - exact) / exact
                print(f"  {root}: {scheme} {grid}: {passes} passes, {s:.2f} s", flush=True)
    what = scheme if seed_horizon < 0 else f"{scheme} (seed_horizon {seed_horizon:g})"
    for root, t in seconds.items():
        r = rel[root]
        print(f"{what} {grid}: {root} least {min(t):.2f} s, median {np.median(t):.2f} s; error mean {100 * r.mean():+.2f}%, "
              f"p95 {100 * np.percentile(r, 95):+.2f}%, min {100 * r.min():+.2f}%")
    (a, ta), (b, tb) = seconds.items()
    print(f"  ratio of the least {min(ta) / min(tb):.2f}, of the medians {np.median(ta) / np.median(tb):.2f}")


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
        for scheme, shape, horizon in (("semi_lagrangian", (101, 101, 72), -1.0), ("semi_lagrangian", (101, 101, 72), 0.1),
                                       ("semi_lagrangian", (161, 161, 96), -1.0), ("semi_lagrangian", (161, 161, 96), 0.1),
                                       ("paper", (args.paper_size,) * 3, -1.0)):
            side_by_side(os.path.abspath(args.against), scheme, shape, args.repeat if horizon < 0 else 1, starts, horizon)
    try:
        import hj_reachability  # noqa: F401

        print("hj_reachability is installed: python benchmarks/bench_hj_reachability.py compares the two")
    except ImportError:
        print("hj_reachability: not installed (pip install -e \".[compare]\" to compare)")


if __name__ == "__main__":
    t = time.perf_counter()
    main()
    print(f"total {time.perf_counter() - t:.1f} s")

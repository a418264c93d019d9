"""The solver's time-to-go against independent truth, per scenario.

For each scenario: its named starts and ``--starts`` random admissible ones, and for each of
them the free-space optimal time to the goal set (a lower bound, over a dense sample of the
set) and the shortest collision-free Reeds-Shepp path of the rear axle that OMPL's AORRTC finds
(an upper bound, each query in a process of its own, the path checked every millimetre after
simplifying). Starts whose free-space path to the set is collision-free have an exact value: the
lower bound; the others are where the scheme alone decides. Prints the machine and a table of
``u / upper`` and ``u / lower`` (median, p90, max) for both kinds of start.

    python benchmarks/bench_truth.py                      # the four scenarios, 50 random starts
    python benchmarks/bench_truth.py --quick              # small grids, few starts, short queries
    python benchmarks/bench_truth.py --scenarios parallel_parking --time-limit 5
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numba
import numpy as np

from hjenv.maps import builtin_maps
from planners import Car, Goal, Problem, free_space_path, solve
from planners.truth import best_path


def dense_goal_samples(goal: Goal, n_angle: int = 64, n_radius: int = 5, n_heading: int = 21) -> np.ndarray:
    """Poses filling the goal set (its edge densely): for the free-space lower bound."""
    if goal.is_point:
        return goal.pose[None, :]
    a = np.linspace(0, 2 * np.pi, n_angle, endpoint=False)
    r = goal.position_tol * np.linspace(0, 1, n_radius)
    h = goal.theta + goal.heading_tol * np.linspace(-1, 1, n_heading)
    A, R, H = np.meshgrid(a, r, h, indexing="ij")
    return np.stack([goal.x + R * np.cos(A), goal.y + R * np.sin(A), H], -1).reshape(-1, 3)


def free_space_bound(problem: Problem, start, samples: np.ndarray) -> tuple[float, bool]:
    """The free-space time from ``start`` to the nearest sample (``~`` the set's lower bound),
    and whether that path is collision-free (then it is the exact value, up to the sampling)."""
    from planners import free_space_time

    times = free_space_time(problem.car, np.asarray(start)[None, :], samples)
    n = int(np.argmin(times))
    clear = problem.rows_clear(start, free_space_path(problem.car, np.asarray(start), samples[n]))
    return float(times[n]), clear


def random_starts(problem: Problem, vf, n: int, seed: int, min_time: float = 0.25) -> np.ndarray:
    rng = np.random.default_rng(seed)
    x0, x1, y0, y1 = problem.workspace.bounds
    out = []
    while len(out) < n:
        s = np.array([rng.uniform(x0, x1), rng.uniform(y0, y1), rng.uniform(-np.pi, np.pi)])
        if problem.admissible(*s) and not problem.reached(*s) and min_time <= vf.time_to_go(*s) < np.inf:
            out.append(s)
    return np.array(out).reshape(-1, 3)


def summary(ratios: list[float]) -> str:
    if not ratios:
        return "-"
    r = np.asarray(ratios)
    return f"{np.median(r):.3f} / {np.percentile(r, 90):.3f} / {r.max():.3f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenarios", nargs="+", default=sorted(builtin_maps()), choices=sorted(builtin_maps()))
    parser.add_argument("--starts", type=int, default=50, help="random starts per scenario (default 50)")
    parser.add_argument("--time-limit", type=float, default=3.0, help="seconds per OMPL query (default 3)")
    parser.add_argument("--grid", default=None, help="NXxNYxNT for every scenario (default: each scenario's own)")
    parser.add_argument("--quick", action="store_true", help="81x81x48 grids, 5 starts, 1 s queries")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    if args.quick:
        args.starts, args.time_limit, args.grid = 5, 1.0, "81x81x48"
    shape = tuple(int(v) for v in args.grid.split("x")) if args.grid else None
    print(f"machine: {platform.node()} {platform.machine()} {os.cpu_count()} cores, numba {numba.__version__} "
          f"threads {numba.get_num_threads()}, {time.strftime('%Y-%m-%d %H:%M')}")
    print("u / upper: the solver against OMPL AORRTC's best path; u / lower: against the free-space time")
    print("(median / p90 / max; starts with a clear free path have an exact value, the lower bound)\n")
    print("| scenario | grid | starts clear / blocked | clear: u / exact | blocked: u / upper | blocked: u / lower | no path found |")
    print("|---|---|---|---|---|---|---|")
    car = Car()
    for name in args.scenarios:
        sc = builtin_maps()[name]
        goal = Goal(*sc.goals[0], position_tol=0.02, heading_tol=0.1)
        problem = Problem(car, sc.workspace(), goal)
        grid = sc.grid(shape)
        vf = solve(car, grid, goal=goal, workspace=problem.workspace, quiet=True)
        starts = np.concatenate([np.array(list(sc.starts.values())).reshape(-1, 3), random_starts(problem, vf, args.starts, args.seed)])
        samples = dense_goal_samples(goal)
        exact, upper, lower, missing = [], [], [], 0
        for s in starts:
            u = float(vf.time_to_go(*s))
            low, clear = free_space_bound(problem, s, samples)
            if clear:
                exact.append(u / low)
                continue
            lower.append(u / low)
            found = best_path(problem, s, time_limit=args.time_limit, seed=args.seed)
            if np.isfinite(found.length):
                upper.append(u / found.length)
            else:
                missing += 1
        print(f"| {name} | {'x'.join(map(str, grid.shape))} | {len(exact)} / {len(lower)} | {summary(exact)} | "
              f"{summary(upper)} | {summary(lower)} | {missing} |", flush=True)


if __name__ == "__main__":
    main()

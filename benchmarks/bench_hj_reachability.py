"""This solver beside hj_reachability on the same minimum-time problem: speed and accuracy.

The car of the paper in free space, driving to the goal set of the maps (within 0.02 of (0.5,
0.5) and 0.1 of heading 0) on a grid of 101 x 101 x 72 nodes over [-1, 1]^2 x [0, 2 pi).
hj_reachability (JAX, level sets: WENO5 in space and TVD-RK3 in time at ``very_high`` accuracy)
computes the backward reachable tube of the set, ``V(s, -t) <= 0`` where the car can reach it
within ``t``; a pose's minimum time is the first output time at which its interpolated value is
at most zero (linear between the output times, every ``--dt`` seconds out to ``--horizon``).
The truth is the free-space time to the nearest of a dense sample of the set (an upper bound
within a hair of the exact time, see ``bench_truth.dense_goal_samples``), on random starts whose
optimal path keeps clear of the walls (hj_reachability has none; this solver's domain has walls
at its edge). Prints the machine, each solver's seconds (after a warm-up) and its errors, then
this solver on the coarser grids of ``--coarser``, and the time ratio at equal accuracy: against
the coarsest of them whose mean, p95 and max errors are no larger than hj_reachability's on its
grid.

    pip install -e ".[compare]"            # hj-reachability, with JAX (not in "all")
    python benchmarks/bench_hj_reachability.py
    python benchmarks/bench_hj_reachability.py --grid 61x61x48 --starts 200   # a quick look
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from bench_truth import dense_goal_samples  # noqa: E402  (the same sample of the set)

from planners import Car, Goal, Grid, Problem, Workspace, free_space_path, free_space_time, solve  # noqa: E402

GOAL = Goal(0.5, 0.5, 0.0, 0.02, 0.1)


def clear_starts(problem: Problem, samples: np.ndarray, n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """``n`` random admissible starts outside the set whose free path to its nearest sample is
    clear of the walls, and that path's time (the truth)."""
    rng = np.random.default_rng(seed)
    starts, times = [], []
    while len(starts) < n:
        s = np.array([rng.uniform(-0.9, 0.9), rng.uniform(-0.9, 0.9), rng.uniform(0, 2 * np.pi)])
        if not problem.admissible(*s) or problem.reached(*s):
            continue
        t = free_space_time(problem.car, s[None], samples)
        q = int(np.argmin(t))
        if t[q] >= 0.25 and problem.rows_clear(s, free_space_path(problem.car, s, samples[q])):
            starts.append(s)
            times.append(float(t[q]))
    return np.array(starts), np.array(times)


def hj_minimum_time(car: Car, shape, starts: np.ndarray, horizon: float, dt: float) -> tuple[np.ndarray, float]:
    """hj_reachability's minimum time to ``GOAL`` at ``starts`` and the seconds its solve took
    (a solve on a small grid first, so that JAX's compilation is left out)."""
    import jax
    import jax.numpy as jnp
    import hj_reachability as hj

    W, d = car.W, car.d

    class BoxCar(hj.ControlAndDisturbanceAffineDynamics):
        """The car's centre: x' = v cos - d W w sin, y' = v sin + d W w cos, theta' = W w."""

        def __init__(self):
            box = hj.sets.Box(jnp.array([-1.0, -1.0]), jnp.array([1.0, 1.0]))
            none = hj.sets.Box(jnp.array([0.0]), jnp.array([0.0]))
            super().__init__("min", "max", box, none)

        def open_loop_dynamics(self, state, time):
            return jnp.zeros(3)

        def control_jacobian(self, state, time):
            c, s = jnp.cos(state[2]), jnp.sin(state[2])
            return jnp.array([[c, -d * W * s], [s, d * W * c], [0.0, W]])

        def disturbance_jacobian(self, state, time):
            return jnp.zeros((3, 1))

    def run(grid_shape):
        grid = hj.Grid.from_lattice_parameters_and_boundary_conditions(
            hj.sets.Box(jnp.array([-1.0, -1.0, 0.0]), jnp.array([1.0, 1.0, 2 * np.pi])), grid_shape, periodic_dims=2)
        x = grid.states
        heading = (x[..., 2] - GOAL.theta + np.pi) % (2 * np.pi) - np.pi
        target = jnp.maximum(jnp.hypot(x[..., 0] - GOAL.x, x[..., 1] - GOAL.y) / GOAL.position_tol,
                             jnp.abs(heading) / GOAL.heading_tol) - 1.0
        settings = hj.SolverSettings.with_accuracy("very_high", hamiltonian_postprocessor=hj.solver.backwards_reachable_tube)
        times = np.linspace(0.0, -horizon, int(round(horizon / dt)) + 1)
        t0 = time.perf_counter()
        values = hj.solve(settings, BoxCar(), grid, times, target, progress_bar=False)
        values.block_until_ready()
        return grid, -times, values, time.perf_counter() - t0

    run((21, 21, 16))  # compile
    grid, times, values, seconds = run(tuple(shape))
    at = jax.vmap(jax.vmap(grid.interpolate, (None, 0)), (0, None))(values, jnp.asarray(starts))  # (times, starts)
    at = np.asarray(at)
    out = np.full(len(starts), np.inf)
    for n in range(len(starts)):
        hit = np.nonzero(at[:, n] <= 0.0)[0]
        if len(hit):
            m = hit[0]
            if m == 0:
                out[n] = 0.0
            else:
                v0, v1 = at[m - 1, n], at[m, n]
                out[n] = times[m - 1] + (times[m] - times[m - 1]) * v0 / (v0 - v1)
    return out, seconds


def report(name: str, seconds: float, u: np.ndarray, truth: np.ndarray) -> tuple[float, float, float]:
    """Prints one solver's line; returns its mean, p95 and max error (``inf`` where a start is
    not reached: no error can be claimed then)."""
    e = u / truth - 1
    finite = np.isfinite(e)
    print(f"{name:24s} {seconds:8.2f} s   mean {100 * e[finite].mean():+.2f}%  p95 {100 * np.percentile(e[finite], 95):+.2f}%  "
          f"max {100 * e[finite].max():+.2f}%  min {100 * e[finite].min():+.2f}%  not reached {int((~finite).sum())}")
    if not finite.all():
        return np.inf, np.inf, np.inf
    return float(e.mean()), float(np.percentile(e, 95)), float(e.max())


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--grid", default="101x101x72", help="NXxNYxNT for both solvers (default 101x101x72)")
    parser.add_argument("--starts", type=int, default=1000)
    parser.add_argument("--horizon", type=float, default=3.0, help="hj_reachability's time horizon, s (default 3)")
    parser.add_argument("--dt", type=float, default=0.02, help="hj_reachability's output times, s apart (default 0.02)")
    parser.add_argument("--coarser", nargs="*", default=["21x21x16", "31x31x24", "41x41x32", "51x51x36", "61x61x48", "81x81x60"],
                        help="this solver's grids for the ratio at equal accuracy, coarsest first (default 21x21x16 ... 81x81x60)")
    args = parser.parse_args(argv)
    shape = tuple(int(v) for v in args.grid.split("x"))
    import jax

    print(f"machine: {platform.node()} {platform.machine()} {os.cpu_count()} cores, jax {jax.__version__} on "
          f"{jax.devices()[0].platform}, {time.strftime('%Y-%m-%d %H:%M')}; grid {args.grid}, {args.starts} starts")
    car = Car()
    grid = Grid(shape)
    problem = Problem(car, Workspace.free(grid), GOAL)
    samples = dense_goal_samples(GOAL)
    starts, truth = clear_starts(problem, samples, args.starts)
    starts = starts[truth <= args.horizon]
    truth = truth[truth <= args.horizon]
    solve(car, Grid((21, 21, 8)), goal=GOAL, quiet=True)  # compile
    vf = solve(car, grid, goal=GOAL, quiet=True)
    ours = vf.time_to_go(*starts.T)
    theirs, seconds = hj_minimum_time(car, shape, starts, args.horizon, args.dt)
    report(f"this solver {args.grid}", vf.info.seconds, ours, truth)
    target = report(f"hj_reachability {args.grid}", seconds, theirs, truth)
    print(f"hj_reachability / this solver on the same grid: {seconds / vf.info.seconds:.0f} times the time")
    equal = None  # the coarsest grid at least as accurate as hj_reachability (mean, p95 and max)
    for text in args.coarser:
        coarse = solve(car, Grid(tuple(int(v) for v in text.split("x"))), goal=GOAL, quiet=True)
        errors = report(f"this solver {text}", coarse.info.seconds, coarse.time_to_go(*starts.T), truth)
        if equal is None and all(e <= t for e, t in zip(errors, target)):
            equal = (text, coarse.info.seconds)
    if equal is None:
        print("none of the coarser grids is as accurate as hj_reachability's")
    else:
        print(f"at equal or better accuracy (mean, p95 and max): this solver on {equal[0]} in {equal[1]:.3f} s, "
              f"hj_reachability on {args.grid} in {seconds:.1f} s: {seconds / equal[1]:.0f} times the time")


if __name__ == "__main__":
    main()

"""Solving the HJB equation ``1 = |u_x cos + u_y sin| + W |-d u_x sin + d u_y cos + u_theta|``.

:func:`solve` sets up the problem and the grid, seeds the exact values it can prove
(:mod:`planners.seeding`), and runs one of two schemes, both monotone Gauss-Seidel sweeps,
periodic in theta, never updating inadmissible nodes, min with the previous value, stopping
when a pass changes no value by more than ``tol``:

``"semi_lagrangian"`` (default, :mod:`planners.semi_lagrangian`)
    ``u(s) = min_c [tau + I[u](Phi_c(s, tau))]`` with the exact flow of each control and
    trilinear interpolation.
``"paper"`` (:mod:`planners.paper_scheme`)
    The paper's first-order upwind update, as written.
"""

from __future__ import annotations

import time
import warnings

import numba
import numpy as np
from tqdm.auto import tqdm

from .car import Car, running_cost
from .goal import Goal
from .grid import Grid
from .hops import hop_values
from .paper_scheme import PaperScheme
from .problem import Problem
from .seeding import initial_values
from .semi_lagrangian import BACKUP_STEPS, SETTLED_GROWTH, SemiLagrangian
from .solve_info import SolveInfo
from .value_function import ValueFunction
from .workspace import Workspace

SCHEMES = ("semi_lagrangian", "paper")
# Raised whenever a solve with the same arguments gives different numbers (cached files are keyed by it).
SOLVER_VERSION = 16
# The "large number" admissible nodes start from, and the value above which a node counts as
# unreachable: stencils that mix in the large number stay far above any true time.
LARGE = 1e6
UNREACHABLE = 1e3
# Free-space times up to this are checked for a clear path and seeded where they are exact (for
# a goal set, every one of its sampled poses is tried: the cost grows with the horizon fast).
SEED_HORIZON = 0.5
# The semi-Lagrangian scheme factors out the free-space time to a point goal where it is at most
# this, and seeds out to it: within, a node is exact where its free path is clear and factored
# where it is blocked. Against 0.5 / 0.6 (seeded / factored) the post and bar's blocked starts
# went from p90 1.017 / max 1.033 of the best path known to 1.010 / 1.026 and free space from
# +0.09% / +0.26% (mean / p95) to +0.06% / +0.16% at 101 x 101 x 72 in 1.3 s instead of 1.8 (the
# nodes with a clear path are seeded, not factored); the post and bar's solve about 3.7 -> 5.0 s.
FACTOR_HORIZON = 0.7
# The horizon of the bounds through gateways that measured best (hop_horizon, see planners.hops):
# the pocket's blocked starts went from p90 1.027 / max 1.173 of the best path known to 1.008 /
# 1.033, the parking slot's from 1.010 / 1.056 to 1.006 / 1.031, at 0.1-1.9 s more seeding;
# 0.12 left the pocket's max at 1.028, 0.1 at 1.062 (docs/bench/truth.md). Off by default: the
# values the hops lower near a passage's mouth are not consistent with the interpolated values
# around them, and a greedy policy stalls there (the value function's own rollout from 2 of the
# pocket's 50 blocked starts; the expert's achieved / optimal in the pocket, mean 1.081 and max
# 2.30 over 30 episodes against 1.007 and 1.028).
HOP_HORIZON = 0.15


class UnconvergedWarning(RuntimeWarning):
    """A solve stopped at ``max_iterations`` before its residual fell below ``tol``."""


def solve(
    car: Car | None = None,
    grid: Grid | None = None,
    goal=(0.5, 0.5, 0.0),
    workspace: Workspace | None = None,
    scheme: str = "semi_lagrangian",
    tol: float = 1e-6,
    max_iterations: int = 2000,
    seed_horizon: float | None = None,
    tau_cells: float = 2.0,
    backup_steps: int | None = None,
    factor_horizon: float | None = None,
    hop_horizon: float = 0.0,
    energy_weight: float = 0.0,
    threads: int | None = None,
    aligned_sweeps: bool = True,
    quiet: bool = False,
    label: str | None = None,
) -> ValueFunction:
    """Solve for the time-to-go ``u`` of ``car`` on ``grid`` to ``goal``.

    Parameters
    ----------
    car, grid : Car, Grid
        Defaults: the paper's car and a 101 x 101 x 72 grid on ``[-1, 1]^2``.
    goal : Goal or (x, y, theta) or (x, y, theta, position_tol, heading_tol)
        The target pose or set. Must be admissible and inside the grid.
    workspace : Workspace, optional
        Walls and obstacles; default walls on the grid's extent and no obstacles.
    scheme : {"semi_lagrangian", "paper"}
    tol : float
        Stop when a pass changes no value by more than this (sup norm).
    max_iterations : int
        At most this many passes; a solve that stops there warns (:class:`UnconvergedWarning`).
    seed_horizon : float, optional
        Nodes whose free-space optimal time is at most this and whose free-space optimal path
        is collision-free (checked exactly) take that time: it is their true value (for a goal
        set, the quickest clear path to its sampled poses, an upper bound the scheme improves
        on). Default for ``"semi_lagrangian"``: ``FACTOR_HORIZON`` (0.7) for a point goal,
        ``SEED_HORIZON`` (0.5) for a goal set; ``inf`` for every such node; 0 for ``"paper"``
        (zero at the goal's nearest node, as written). Not used with ``energy_weight``.
    tau_cells : float
        Semi-Lagrangian step: the fastest control moves this many cells in one step.
    backup_steps : int, optional
        Semi-Lagrangian: each update takes the least over each control's step and its multiples
        up to this many (the expert's lookahead takes 1 to 3): a longer step follows the exact
        flow past an obstacle where a chain of short ones interpolates at every cell, mixing
        corners the car cannot reach alike. Default ``BACKUP_STEPS`` (4): against 1, the blocked
        starts of the maps and the post and bar went from p90 1.016-1.047 to 1.005-1.010 of the
        best path known (``benchmarks/bench_truth.py``, 50 random starts each) at about twice
        the time per pass, free space at 101 x 101 x 72 and the parking slot at 161 x 161 x 96.
        Only 1 with ``"paper"``.
    factor_horizon : float, optional
        Semi-Lagrangian: at the nodes not seeded whose free-space time ``u0`` to the goal is at
        most this, interpolate ``u - u0`` instead of ``u`` (``u0`` exact at each foot) and try
        steps of a half and a quarter as well: the goal's singularity and the free-space cut
        loci then cost nothing, and manoeuvres that reverse within a step are followed. For a
        goal set ``u0`` is the time to the nearest of the poses that seed it. Default
        ``FACTOR_HORIZON`` (0.7) for a point goal and 0 (off) for a goal set, where the
        free-space times to its 27 poses make it costly (at 101 x 101 x 72 in free space, 0.6
        takes the mean error from +1.3% to +0.2% and the solve from 2.3 s to 8 s:
        ``benchmarks/bench_goal_set.py``); ``inf``
        factors every node. Not used with ``energy_weight`` or the Dubins car (whose free-space
        time jumps).
    hop_horizon : float
        Semi-Lagrangian: before the passes, each node not seeded takes the least time of a
        clear free-space path of at most this to a seeded node next to an obstacle plus that
        node's value, where that is less (:mod:`planners.hops`): an upper bound carried through
        passages too narrow for the scheme's interpolation. Default 0 (off); ``HOP_HORIZON``
        (0.15) measured best, but a greedy policy on such values can stall at a passage's mouth
        (see ``HOP_HORIZON``). Not used with ``energy_weight`` or the Dubins car, or where
        nothing is seeded.
    energy_weight : float
        ``1 - lambda`` of the running cost ``lambda + (1 - lambda) E(v, omega)`` (semi-Lagrangian
        only); 0 is the time-optimal problem.
    threads : int, optional
        Numba threads (default: all).
    aligned_sweeps : bool
        Semi-Lagrangian: sweep each heading slice along its heading (default) rather than in
        the 8 classic orders; the same fixed point in fewer passes.
    label : str, optional
        What the progress bar says is being solved (default: the grid's shape).
    quiet : bool
        No progress bar (one is shown for solves longer than a second otherwise).
    """
    t_start = time.perf_counter()
    car = Car() if car is None else car
    grid = Grid() if grid is None else grid
    goal = Goal.coerce(goal)
    workspace = Workspace.free(grid) if workspace is None else workspace
    if scheme not in SCHEMES:
        raise ValueError(f"scheme must be one of {SCHEMES}, got {scheme!r}")
    _check_number("tol", tol, low=0.0)
    _check_number("tau_cells", tau_cells, low=0.0)
    if backup_steps is None:
        backup_steps = BACKUP_STEPS if scheme == "semi_lagrangian" else 1
    if isinstance(backup_steps, bool) or not isinstance(backup_steps, (int, np.integer)) or backup_steps < 1:
        raise ValueError(f"backup_steps must be an integer >= 1, got {backup_steps!r}")
    if backup_steps != 1 and scheme != "semi_lagrangian":
        raise ValueError(f"backup_steps={backup_steps!r} needs scheme='semi_lagrangian' (the paper's scheme takes one step)")
    if factor_horizon is None:
        factor_horizon = FACTOR_HORIZON if goal.is_point else 0.0
    if not (isinstance(factor_horizon, (int, float, np.floating)) and not isinstance(factor_horizon, bool) and factor_horizon >= 0):
        raise ValueError(f"factor_horizon must be a number >= 0 (0: off, inf: everywhere), got {factor_horizon!r}")
    if isinstance(max_iterations, bool) or not isinstance(max_iterations, (int, np.integer)) or max_iterations < 1:
        raise ValueError(f"max_iterations must be a positive integer, got {max_iterations!r}")
    if not (isinstance(energy_weight, (int, float, np.floating)) and 0.0 <= energy_weight < 1.0):
        raise ValueError(f"energy_weight must be in [0, 1), got {energy_weight!r}")
    if energy_weight and scheme != "semi_lagrangian":
        raise ValueError("energy_weight needs scheme='semi_lagrangian'")
    if seed_horizon is None:
        seed_horizon = 0.0 if scheme != "semi_lagrangian" else FACTOR_HORIZON if goal.is_point else SEED_HORIZON
    if isinstance(hop_horizon, bool) or not (isinstance(hop_horizon, (int, float, np.integer, np.floating)) and 0 <= hop_horizon < np.inf):
        raise ValueError(f"hop_horizon must be a finite number >= 0 (0: off), got {hop_horizon!r}")
    if not (isinstance(seed_horizon, (int, float, np.floating)) and seed_horizon >= 0):
        raise ValueError(f"seed_horizon must be a number >= 0 (inf: everywhere), got {seed_horizon!r}")
    if energy_weight:
        seed_horizon = 0.0  # the free-space time is not the energy-weighted value
    if scheme == "semi_lagrangian" and goal.is_point and seed_horizon == 0:
        raise ValueError(
            "the semi-Lagrangian scheme cannot start from a point goal alone (no foot of a "
            "characteristic lands on it): give seed_horizon > 0, or a goal set with position_tol "
            "and heading_tol > 0"
        )
    if not (grid.xlim[0] <= goal.x <= grid.xlim[1] and grid.ylim[0] <= goal.y <= grid.ylim[1]):
        raise ValueError(
            f"goal position ({goal.x}, {goal.y}) lies outside the grid's extent x in {grid.xlim}, y in {grid.ylim}"
        )
    grid.check_memory()
    problem = Problem(car, workspace, goal)

    threads = numba.get_num_threads() if threads is None else int(threads)
    previous_threads = numba.get_num_threads()
    numba.set_num_threads(threads)
    try:
        mask = problem.admissible_mask(grid)
        mask_seconds = time.perf_counter() - t_start
        # Admissible nodes start at a large number, inadmissible ones at +inf, as the paper
        # says: an update needs its whole stencil, so from +inf a front thinner than the stencil,
        # as in a tight parking slot, would never advance; from a large number the values fall
        # until the front has passed.
        if scheme == "paper":
            state = PaperScheme(car, grid, mask, threads, float(tol), LARGE, UNREACHABLE)
        else:
            state = SemiLagrangian(problem, grid, mask, running_cost(car.control_set, energy_weight), float(tau_cells),
                                   bool(aligned_sweeps), threads, float(tol), LARGE, UNREACHABLE, int(backup_steps))
        seed_start = time.perf_counter()
        seeded = initial_values(problem, grid, mask, *state.node_views(), seed_horizon)
        if scheme != "semi_lagrangian" or energy_weight or car.controls == "dubins" or not seed_horizon:
            hop_horizon = 0.0  # nothing seeded to pass on, or the free-space time is not the value
        hopped = hop_values(problem, grid, mask, state.node_views()[0], float(hop_horizon)) if hop_horizon else 0
        seed_seconds = time.perf_counter() - seed_start
        if scheme != "semi_lagrangian" or energy_weight or car.controls == "dubins":
            # The paper's scheme is kept as written; u0 is the time-optimal value; the Dubins time
            # jumps (forward only), so u - u0 would be interpolated across its jumps.
            factor_horizon = 0.0
        factored = state.factor(problem, float(factor_horizon)) if factor_horizon else 0
        factor_seconds = time.perf_counter() - seed_start - seed_seconds
        state.start()
        what = label or "x".join(map(str, grid.shape))
        residuals, converged = _sweep(state, f"solving {what} ({scheme})", float(tol), int(max_iterations), quiet)
    finally:
        numba.set_num_threads(previous_threads)
    info = SolveInfo(
        scheme=scheme,
        tol=float(tol),
        iterations=len(residuals),
        converged=converged,
        residuals=tuple(residuals),
        seconds=time.perf_counter() - t_start,
        mask_seconds=mask_seconds,
        threads=threads,
        seed_horizon=float(seed_horizon),
        tau=float(state.tau),
        node_updates=state.node_updates,
        seeded=seeded,
        seed_seconds=seed_seconds,
        strict_from=getattr(state, "strict_from", 0),
        factor_horizon=float(factor_horizon),
        factored=factored,
        factor_seconds=factor_seconds,
        hop_horizon=float(hop_horizon),
        hopped=hopped,
        extra={"tau_cells": float(tau_cells), "backup_steps": int(backup_steps), "energy_weight": float(energy_weight), "settled_growth": SETTLED_GROWTH},
    )
    if not converged:
        warnings.warn(
            f"the {scheme} solve stopped after max_iterations={max_iterations} passes with residual "
            f"{residuals[-1]:.3g} > tol={tol}: its values are not converged",
            UnconvergedWarning,
            stacklevel=2,
        )
    return ValueFunction(problem=problem, grid=grid, theta_major=state.theta_major(), info=info)


def _sweep(state, desc: str, tol: float, max_iterations: int, quiet: bool) -> tuple[list[float], bool]:
    residuals: list[float] = []
    # off with quiet, and where the output is not a terminal (logs, CI)
    with tqdm(total=None, desc=desc, unit="pass", delay=1.0, disable=True if quiet else None, leave=False) as bar:
        for n in range(max_iterations):
            r, may_stop = state.sweep(n)
            residuals.append(float(r))
            bar.update(1)
            bar.set_postfix(residual=f"{r:.2e}")
            if may_stop and r < tol:
                return residuals, True
    return residuals, False


def _check_number(name: str, value, low: float) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) or not (
        np.isfinite(value) and value > low
    ):
        raise ValueError(f"{name} must be a finite number > {low:g}, got {value!r}")

"""Solving the HJB equation ``1 = |u_x cos + u_y sin| + W |-d u_x sin + d u_y cos + u_theta|``.

Two schemes, both monotone Gauss-Seidel sweeps in alternating orders, periodic in theta,
never updating inadmissible nodes, taking the min with the previous value, stopping when a pass
changes no value by more than ``tol``:

``"semi_lagrangian"`` (default)
    ``u(s) = min_c [tau + I[u](Phi_c(s, tau))]`` with the exact flow ``Phi_c`` of each control,
    trilinear ``I`` and ``tau`` of ``tau_cells`` cells, started from the exact local value near the
    goal. About +0.4% mean error against the exact Reeds-Shepp time on 101 x 101 x 72. Next to
    walls, a node none of whose stencils is wholly admissible interpolates over the admissible
    corners alone.
``"paper"``
    The first-order upwind update of the paper, with the absolute values ``|A|/dx, |B|/dy`` that its
    printed formula drops, started from zero at the goal's nearest node and run as written:
    admissible nodes start at a large number, and those that never get a stencil free of
    inadmissible nodes keep it, as the paper's outermost nodes do. Every sweep order converges to
    the same values. It overestimates the time (about +15% mean on 121 x 121 x 72) and converges
    slowly under refinement.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numba
import numpy as np
from tqdm.auto import tqdm

from . import kernels
from .car import Car
from .exact import free_space_states, free_space_time
from .goal import Goal
from .grid import Grid
from .workspace import Workspace

SCHEMES = ("semi_lagrangian", "paper")
# Raised whenever a solve with the same arguments gives different numbers (cached files are keyed by it).
SOLVER_VERSION = 5
# The "large number" admissible nodes start from, and the value above which a node counts as
# unreachable: stencils that mix in the large number stay far above any true time.
LARGE = 1e6
# Free-space paths up to this long are collision-checked one by one to seed the solve.
PATH_CHECKED_RADIUS = 0.2
UNREACHABLE = 1e3
# At most this many re-sweeps of the thin-stencil nodes after each semi-Lagrangian pass.
THIN_REPEATS = 20
ORDERS = [(si, sj, sk) for si in (1, -1) for sj in (1, -1) for sk in (1, -1)]


def sweep_orders(grid: Grid, n: int, aligned: bool = True) -> tuple[np.ndarray, np.ndarray, int]:
    """The i- and j-directions for each heading slice and the k-direction of pass ``n``.

    ``aligned``: each slice is swept from where a car with that heading drives towards to where
    it comes from, forwards on even passes and in reverse on odd ones, so that every node's
    upwind neighbours come first in every other pass instead of one pass in eight (the fixed
    point is the same: any order is a Gauss-Seidel pass of the same monotone scheme). Otherwise
    the 8 classic orders, the same for all slices.
    """
    nt = grid.shape[2]
    if not aligned:
        si, sj, sk = ORDERS[n % 8]
        return np.full(nt, si, np.int64), np.full(nt, sj, np.int64), sk
    sv = 1.0 if n % 2 == 0 else -1.0
    th = grid.theta
    si = np.where(sv * np.cos(th) > 0, -1, 1).astype(np.int64)
    sj = np.where(sv * np.sin(th) > 0, -1, 1).astype(np.int64)
    sk = 1 if (n // 2) % 2 == 0 else -1
    return si, sj, sk


def paper_pass(grid: Grid, n: int, threads: int) -> tuple[int, list[np.ndarray]]:
    """The heading direction of pass ``n`` of the paper scheme and its two phases: arrays of
    chunks ``(k0, k1, axis, outer, inner, chunk)`` (see :func:`kernels.paper_sweep`), run one
    after the other. The chunks, numbered ``chunk``, are the same in every pass; only the
    directions change.

    The headings within 45 degrees of the x axis (0 and pi) are swept in lines along y taken
    along x, those within 45 degrees of the y axis in lines along x taken along y: a car with
    such a heading moves along that axis, one way forwards and the other in reverse. Even
    passes take the lines in the order that serves motion towards +x and +y, odd passes the
    other; the line and heading directions turn every second pass. Each quarter is cut into
    ``ceil(threads / 2)`` chunks, and the chunks take turns around the circle of headings
    between the two phases: no two chunks of a phase are heading neighbours, so the threads never
    touch each other's nodes, and 1 and 2 threads give the same numbers. Any order is a
    Gauss-Seidel pass of the same monotone scheme, and every order converges to the same values:
    the greatest solution below the start.
    """
    nt = grid.shape[2]
    outer = -1 if n % 2 == 0 else 1
    sk = 1 if (n // 2) % 2 == 0 else -1
    per = max(1, min(-(-threads // 2), nt // 4))
    chunks = []  # in order around the circle of headings
    for centre in (0, 2, 4, 6):  # eighths of a turn: the x, y, -x and -y axes
        a = int(np.floor((centre - 1) * nt / 8 + 0.5))
        b = int(np.floor((centre + 1) * nt / 8 + 0.5))
        for p in range(per):
            chunks.append([a + p * (b - a) // per, a + (p + 1) * (b - a) // per, (centre // 2) % 2, outer, sk, len(chunks)])
    return sk, [np.array(chunks[0::2], dtype=np.int64), np.array(chunks[1::2], dtype=np.int64)]


@dataclass(frozen=True)
class SolveInfo:
    """What a solve did: scheme and its parameters, passes, residuals and timings."""

    scheme: str
    tol: float
    iterations: int
    converged: bool
    residuals: tuple[float, ...]
    seconds: float
    mask_seconds: float
    threads: int
    init_radius: float
    tau: float
    node_updates: int = 0
    extra: dict = field(default_factory=dict)

    @property
    def ns_per_node_update(self) -> float:
        return 1e9 * (self.seconds - self.mask_seconds) / max(self.node_updates, 1)

    def to_dict(self) -> dict:
        return {
            "scheme": self.scheme,
            "tol": self.tol,
            "iterations": self.iterations,
            "converged": self.converged,
            "residuals": list(self.residuals),
            "seconds": self.seconds,
            "mask_seconds": self.mask_seconds,
            "threads": self.threads,
            "init_radius": self.init_radius,
            "tau": self.tau,
            "node_updates": self.node_updates,
            "extra": dict(self.extra),
        }


def running_cost(controls: np.ndarray, energy_weight: float = 0.0, mass: float = 1.0, inertia: float = 1.0) -> np.ndarray:
    """Cost rate ``lambda + (1 - lambda) E(v, omega)`` with ``E = m v^2 / 2 + I omega^2 / 2``.

    ``energy_weight`` is ``1 - lambda``: 0 gives the time-optimal cost 1.
    """
    v, w = controls[:, 0], controls[:, 1]
    energy = 0.5 * mass * v**2 + 0.5 * inertia * w**2
    return (1.0 - energy_weight) + energy_weight * energy


def _validate_goal(car: Car, grid: Grid, workspace: Workspace, goal: Goal) -> None:
    if not grid.contains(goal.x, goal.y):
        raise ValueError(
            f"goal position ({goal.x}, {goal.y}) lies outside the grid's extent "
            f"x in {grid.xlim}, y in {grid.ylim}"
        )
    if workspace.collides(car, goal.x, goal.y, goal.theta):
        raise ValueError(
            f"goal pose ({goal.x}, {goal.y}, {goal.theta}) is inadmissible: the car there meets an "
            "obstacle or a wall (or comes within the workspace margin of one)"
        )


def _clearance(car: Car, workspace: Workspace, goal: Goal) -> float:
    """Radius of the largest disk around the goal's rear axle free of obstacles and walls."""
    import shapely

    gx, gy = car.rear_axle(goal.x, goal.y, goal.theta)
    x0, x1, y0, y1 = workspace._inner_bounds()
    wall = min(gx - x0, x1 - gx, gy - y0, y1 - gy)
    union = workspace.obstacle_union
    obstacle = np.inf if union.is_empty else shapely.distance(shapely.Point(gx, gy), union)
    return float(max(min(wall, obstacle), 0.0)) - goal.position_tol


def _initialise(car, grid, workspace, goal, mask, u, fixed, init_radius):
    """Zero on the target set; the exact free-space value where it is provably the true value.

    ``u`` and ``fixed`` are indexed ``[i, j, k]`` like ``mask`` (views of either layout). The
    free-space optimal path from a node keeps the rear axle within ``(L + |r - g|) / 2`` of the
    goal's (``L`` its length) and the footprint within that plus ``car.reach``; where this is at
    most ``init_radius`` and the disk of that radius plus reach is free, the free-space optimum
    is admissible, hence optimal in the workspace too.
    """
    x, y, theta = grid.x[:, None, None], grid.y[None, :, None], grid.theta[None, None, :]
    distance = np.hypot(x - goal.x, y - goal.y)  # (nx, ny, 1): no full grid of coordinates

    def nodes_within(r):
        idx = np.nonzero((distance <= r) & mask)
        return idx, np.stack([grid.x[idx[0]], grid.y[idx[1]], grid.theta[idx[2]]], axis=-1)

    radius = max(0.0, min(init_radius, _clearance(car, workspace, goal) - car.reach))
    if radius > 0:
        idx, starts = nodes_within(2 * radius + 2 * car.d + goal.position_tol)
        samples = goal.samples()
        local = np.min(free_space_time(car, starts[:, None, :], samples[None, :, :]), axis=1)
        rx, ry = car.rear_axle(starts[:, 0], starts[:, 1], starts[:, 2])
        gx, gy = car.rear_axle(goal.x, goal.y, goal.theta)
        # Every point p of a path of length L from r to g has |p - r| + |p - g| <= L, so
        # |p - g| <= (L + |r - g|) / 2: the path stays within the proven-free disk.
        keep = 0.5 * (local + np.hypot(rx - gx, ry - gy)) <= radius
        sel = tuple(a[keep] for a in idx)
        u[sel] = local[keep]
        fixed[sel] = True
    if init_radius > 0:
        # Beyond the proven disk: the free-space optimum is still the true value wherever its
        # path is collision-free (obstacles only remove paths). Checked every 5 mm of travel.
        # For a target set the time to its centre is an upper bound: a start, not fixed.
        idx, starts = nodes_within(init_radius + 2 * car.d)
        local = free_space_time(car, starts, goal.pose)
        for n in np.nonzero(local <= min(init_radius, PATH_CHECKED_RADIUS))[0]:
            node = idx[0][n], idx[1][n], idx[2][n]
            if fixed[node]:
                continue
            path = free_space_states(car, starts[n], goal.pose, dt=0.005)
            if not workspace.collides(car, path[:, 0], path[:, 1], path[:, 2]).any():
                u[node] = min(u[node], local[n])
                fixed[node] = goal.is_point
    target = np.nonzero(goal.contains(x, y, theta) & mask)
    u[target] = 0.0
    fixed[target] = True
    if not (u < UNREACHABLE).any():
        # A point goal between nodes with no exact start: seed its nearest node, as the paper does.
        node = grid.nearest(goal.x, goal.y, goal.theta)
        if not mask[node]:
            raise ValueError(
                f"the grid node nearest the goal ({goal.x}, {goal.y}, {goal.theta}) is inadmissible; "
                "refine the grid or move the goal"
            )
        u[node] = 0.0
        fixed[node] = True
    return radius


def _paper_tables(car: Car, grid: Grid):
    """``h[k, c]``, ``planar[k, q, c]``: control ``c``'s weight in slice ``k`` on the neighbours
    ``q = x-, x+, y-, y+`` (zero but on the upwind one of each axis), and ``wt[k, c]`` on its
    heading neighbour, the ``+`` one where ``turn[c]``, the sign of omega, is 1. The weights
    are ``|A|/dx, |B|/dy, |omega| W/dtheta`` over their sum, ``h`` 1 over that sum."""
    dx, dy, dt = grid.spacing
    th = grid.theta[:, None]
    v, w = car.control_set.T
    A = v * np.cos(th) - w * car.W * car.d * np.sin(th)
    B = v * np.sin(th) + w * car.W * car.d * np.cos(th)
    C = w * car.W + 0 * th
    cx, cy, ct = np.abs(A) / dx, np.abs(B) / dy, np.abs(C) / dt
    h = 1.0 / (cx + cy + ct)
    planar = np.stack([np.where(A < 0, cx * h, 0.0), np.where(A > 0, cx * h, 0.0),
                       np.where(B < 0, cy * h, 0.0), np.where(B > 0, cy * h, 0.0)], axis=1)
    return h, planar, ct * h, np.sign(w).astype(np.int64)


def _semi_lagrangian_tables(car: Car, grid: Grid, tau: float):
    dx, dy, dt = grid.spacing
    nt = grid.shape[2]
    controls = car.control_set
    states = np.stack([np.zeros(nt), np.zeros(nt), grid.theta], axis=-1)
    feet = car.flow(states[:, None, :], controls[None, :, :], tau)  # (nt, nc, 3)
    fi = feet[..., 0] / dx
    fj = feet[..., 1] / dy
    fk = (feet[..., 2] - grid.theta[:, None]) / dt
    oi, oj, ok = (np.floor(f).astype(np.int64) for f in (fi, fj, fk))
    wx, wy, wt = fi - oi, fj - oj, fk - ok
    # Round off fractions within 1e-9 of a node so exact hits read one node, not two.
    for w, o in ((wx, oi), (wy, oj), (wt, ok)):
        hi = w > 1 - 1e-9
        o[hi] += 1
        w[hi] = 0.0
        w[w < 1e-9] = 0.0
    return oi, oj, ok, wx, wy, wt


def solve(
    car: Car | None = None,
    grid: Grid | None = None,
    goal=(0.5, 0.5, 0.0),
    workspace: Workspace | None = None,
    scheme: str = "semi_lagrangian",
    tol: float = 1e-6,
    max_iterations: int = 2000,
    init_radius: float | None = None,
    tau_cells: float = 2.0,
    energy_weight: float = 0.0,
    threads: int | None = None,
    aligned_sweeps: bool = True,
    quiet: bool = False,
):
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
    init_radius : float, optional
        Nodes whose exact free-space time is at most this start at that value (it is the true
        value there; the radius shrinks to what the goal's clearance proves). Default 0.4 for
        ``"semi_lagrangian"`` and 0 for ``"paper"`` (zero at the goal's nearest node, as written).
    tau_cells : float
        Semi-Lagrangian step: the fastest control moves this many cells in one step.
    energy_weight : float
        ``1 - lambda`` of the running cost ``lambda + (1 - lambda) E(v, omega)`` (semi-Lagrangian
        only); 0 is the time-optimal problem.
    threads : int, optional
        Numba threads (default: all).
    aligned_sweeps : bool
        Semi-Lagrangian: sweep each heading slice along its heading (default) rather than in
        the 8 classic orders; the same fixed point, reached in fewer passes (see
        :func:`sweep_orders`). The paper's scheme has its own order (see :func:`paper_pass`).
    quiet : bool
        No progress bar (one is shown for solves longer than a second otherwise).

    Returns
    -------
    ValueFunction
    """
    from .value_function import ValueFunction

    t_start = time.perf_counter()
    car = Car() if car is None else car
    grid = Grid() if grid is None else grid
    goal = Goal.coerce(goal)
    workspace = Workspace.free(grid) if workspace is None else workspace
    if scheme not in SCHEMES:
        raise ValueError(f"scheme must be one of {SCHEMES}, got {scheme!r}")
    if not (np.isfinite(tol) and tol > 0):
        raise ValueError(f"tol must be a positive number, got {tol!r}")
    if not (np.isfinite(tau_cells) and tau_cells > 0):
        raise ValueError(f"tau_cells must be a positive number, got {tau_cells!r}")
    if not 0.0 <= energy_weight < 1.0:
        raise ValueError(f"energy_weight must be in [0, 1), got {energy_weight!r}")
    if energy_weight and scheme != "semi_lagrangian":
        raise ValueError("energy_weight needs scheme='semi_lagrangian'")
    if init_radius is None:
        init_radius = 0.4 if scheme == "semi_lagrangian" else 0.0
    if energy_weight:
        init_radius = 0.0  # the free-space time is not the energy-weighted value
    grid.check_memory()
    _validate_goal(car, grid, workspace, goal)

    mask = workspace.admissible_mask(car, grid)
    mask_seconds = time.perf_counter() - t_start
    paper = scheme == "paper"
    # Admissible nodes start at a large number, inadmissible ones at +inf, as the paper says.
    # An update needs its whole stencil (3 upwind neighbours, or 8 interpolation corners), so
    # from +inf a front thinner than the stencil, as in a tight parking slot, would never
    # advance; from a large number the values fall until the front has passed. Semi-Lagrangian
    # nodes left with no whole stencil of reached nodes then interpolate over their admissible
    # corners (see kernels._interpolate_admissible), so no mixture with the large number stays.
    # The paper's kernel sweeps the heading innermost: it works on (x, y, theta) arrays, the
    # semi-Lagrangian one on (theta, x, y); ``u`` and ``fixed`` are indexed [i, j, k] either way.
    if paper:
        fixed_array = ~mask
        u_array = np.where(fixed_array, kernels.BIG, LARGE)
        u, fixed = u_array, fixed_array
        # The outermost nodes are never updated: they hold the car inside the domain.
        fixed[0, :, :] = fixed[-1, :, :] = fixed[:, 0, :] = fixed[:, -1, :] = True
    else:
        fixed_array = np.ascontiguousarray(~mask.transpose(2, 0, 1))
        u_array = np.where(fixed_array, kernels.BIG, LARGE)
        u, fixed = u_array.transpose(1, 2, 0), fixed_array.transpose(1, 2, 0)
    radius = _initialise(car, grid, workspace, goal, mask, u, fixed, init_radius)

    free_nodes = int((~fixed_array).sum())
    updates = [0]
    threads = numba.get_num_threads() if threads is None else int(threads)
    previous_threads = numba.get_num_threads()
    numba.set_num_threads(threads)
    dx, dy, dt = grid.spacing
    if paper:
        tables = _paper_tables(car, grid)
        tau = 0.0
        active = ~fixed_array  # fixed nodes are never updated: asleep until a neighbour wakes them
        wake = 0.1 * tol
        nx, ny, nt = grid.shape
        chunks_of_pass = np.concatenate(paper_pass(grid, 0, threads)[1])
        chunk_of = np.empty(nt, dtype=np.int64)
        for k0, k1, *_, chunk in chunks_of_pass:
            chunk_of[np.arange(k0, k1) % nt] = chunk
        awake = np.ones((len(chunks_of_pass), nx, ny), dtype=np.bool_)  # columns of a chunk with a node awake

        def sweep(n):
            sk, phases = paper_pass(grid, n, threads)
            state = (u_array, fixed_array, active, awake, chunk_of, *tables, sk)
            r = max(kernels.paper_sweep(*state, chunks, wake) for chunks in phases)
            updates[0] += free_nodes
            if r < tol:
                # Confirm on every node: a node left asleep (below ``wake``) must not end the
                # solve early.
                np.logical_not(fixed_array, out=active)
                awake[:] = True
                r = max(kernels.paper_sweep(*state, chunks, wake) for chunks in phases)
                updates[0] += free_nodes
            return r

    else:
        controls = car.control_set
        speed_cells = max(1.0 / min(dx, dy), car.W / dt)
        tau = tau_cells / speed_cells
        cost = tau * running_cost(controls, energy_weight)
        tables = _semi_lagrangian_tables(car, grid, tau)

        # Nodes next to walls with no whole admissible stencil depend on each other in loops that
        # a pass moves one step: after every strict pass they are re-swept among themselves.
        # (Before the switch it would hasten mixtures of the large number below UNREACHABLE,
        # which then fall slowly as "times": 106 passes instead of 58 on the obstacle course.)
        thin = np.argwhere(kernels.thin_stencil_nodes(~mask.transpose(2, 0, 1), *tables) & ~fixed_array)

        def sweep(n):
            order = sweep_orders(grid, n, aligned_sweeps)
            updates[0] += free_nodes
            r = kernels.semi_lagrangian_sweep(u_array, fixed_array, cost, *tables, *order, threads)
            if strict:
                r = max(r, kernels.semi_lagrangian_nodes(u_array, fixed_array, cost, *tables, thin, THIN_REPEATS, tol))
            return r

    residuals = []
    converged = False
    # Semi-Lagrangian: once the reached set has stopped growing for a cycle of passes, what is
    # still above UNREACHABLE becomes +inf, so that slowly falling mixtures of the large number
    # neither hold up the solve nor end up looking like times; the remaining passes are strict.
    # Times are untouched: a node's value only falls, and a stencil with +inf in it never wins.
    # The paper's scheme runs as written: its nodes that rest on the large number alone keep
    # it, as the paper's outermost nodes do, and every sweep order reaches the same values.
    strict = paper
    reached: list[int] = []
    try:
        with tqdm(total=None, desc=f"HJB sweep ({scheme})", unit="pass", delay=1.0, disable=quiet, leave=False) as bar:
            for n in range(max_iterations):
                r = float(sweep(n))
                residuals.append(r)
                bar.update(1)
                bar.set_postfix(residual=f"{r:.2e}")
                if not strict:
                    reached.append(int(np.count_nonzero(u_array < UNREACHABLE)))
                    if (len(reached) > 8 and reached[-1] == reached[-9]) or n >= 4 * 8:
                        u_array[u_array >= UNREACHABLE] = kernels.BIG
                        strict = True
                    continue  # no convergence test before the switch
                if r < tol:
                    converged = True
                    break
    finally:
        numba.set_num_threads(previous_threads)
    if paper:
        u = kernels.theta_major(u_array, UNREACHABLE)
    else:
        u = u_array
        u[u >= UNREACHABLE] = np.inf
    info = SolveInfo(
        scheme=scheme,
        tol=float(tol),
        iterations=len(residuals),
        converged=converged,
        residuals=tuple(residuals),
        seconds=time.perf_counter() - t_start,
        mask_seconds=mask_seconds,
        threads=threads,
        init_radius=float(radius),
        tau=float(tau),
        node_updates=updates[0],
        extra={"tau_cells": tau_cells, "energy_weight": energy_weight},
    )
    return ValueFunction(car=car, grid=grid, goal=goal, workspace=workspace, theta_major=u, info=info)

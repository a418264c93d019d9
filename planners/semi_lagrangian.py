"""The semi-Lagrangian scheme: ``u(s) = min_c [tau L_c + I[u](Phi_c(s, tau))]``.

``Phi_c`` is the exact flow of control ``c`` (arcs, lines, turning in place), ``I`` trilinear
interpolation, ``tau`` the time in which control ``c`` moves the rear axle or the heading
``tau_cells`` cells (see :func:`step_times`) and ``L_c`` the running cost. Monotone
Gauss-Seidel passes, periodic in theta, in parallel over contiguous heading chunks (each reading
its neighbour's edge slice as the neighbour writes it), min with the previous value: from a
start above the solution every order and interleaving converges to the same values.

Near the goal (free-space time ``u0`` at most ``factor_horizon``) the scheme is factored: it
interpolates ``u - u0`` rather than ``u``, with ``u0`` exact at each foot, and tries steps of a
half and a quarter of ``tau`` as well as the full one. ``u0`` carries the goal's singularity and
the kinks of the free-space cut loci, which trilinear interpolation of ``u`` smears into errors
of several per cent; ``u - u0`` is zero wherever the free path is optimal and smooth elsewhere.
Where a manoeuvre reverses within a step, no single control follows it for a whole ``tau``: the
short steps do, and factored they lose nothing to interpolation.

Next to walls and obstacles a step is taken only if its motion is clear, checked exactly
(:func:`wall_steps`) wherever a cell it passes has an inadmissible corner, and the inadmissible
nodes that share a cell with an admissible one are *ghosts*: they carry values too, updated
like any node but only by steps along which the footprint, shrunk just enough to clear the
obstacle at the ghost, stays clear. A path that grazes an obstacle passes within a cell of it, where
every foot's cell has an inadmissible corner; without ghosts only steps whose cells are wholly
admissible count, which keeps paths a cell away from every obstacle, and for a car a cell
sideways costs far more than a cell (at the post beside the goal in ``benchmarks/bench_truth.py``,
5% on the median start). Ghost values also give time-to-go at poses within a cell of a wall.
Nodes none of whose stencils is wholly reached interpolate over their admissible corners alone
(where they carry at least half the weight), and such nodes are re-swept among themselves after
every pass: they depend on each other in loops that a pass moves one step.

A pass goes row by row (``(k, i, :)``, contiguous in memory): each control's values at every node
of the row in one vectorised loop, then node by node in the sweep's order for what reads the row
itself or needs more than the plain update; each node's update is the node-by-node one, to the
bit (see :func:`semi_lagrangian_sweep`).
"""

from __future__ import annotations

import math

import numpy as np
import shapely
from numba import njit, prange

from .geometry import CONTACT, contact_from, flow_pose, inward_offsets, obstacle_clearance, penetration, wall_clearance
from .grid import Grid
from .interpolation import BIG, REACHABLE
from .reeds_shepp import (N_CANDIDATES, TRIANGLE_SLACK, free_time_bound, least_open, length_limit, rear_axle_spread,
                          reeds_shepp_least, reeds_shepp_ties, relative_pose, target_distances, tighten)
from .seeding import SET_RING, SET_SHRINK

MIN_ADMISSIBLE_WEIGHT = 0.5  # feet next to walls, see _interpolate_admissible
# A ghost's footprint, shrunk to clear the obstacle it overlaps, keeps this much clearance (see
# wall_steps): more than CONTACT, so that it can drive along the edge.
GHOST_MARGIN = 1e-5
# A ghost whose footprint must shrink by more than this many cell diagonals to clear the
# obstacle stays an obstacle node: so small a car is another car. Shrunk by up to a whole
# diagonal (the most a ghost overlaps, but for the turn) it enters the pocket's 0.1 slot at
# headings the car cannot, its values there lure the expert, which then backs out again
# (achieved / optimal on 50 pocket starts: mean 1.238 at one diagonal; 1.008 at half a
# diagonal, as before ghosts shrank; docs/bench/truth.md).
GHOST_SHRINK = 0.5
# Steps (fractions of tau) tried at factored nodes: an optimal path that reverses or switches
# within tau of a node follows no single control for a whole step, and a full step alone then
# overestimates by up to tau; with u0 factored out the short steps lose nothing to interpolation.
STEPS = (1.0, 0.5, 0.25)
# Each update backs up every control's step and its multiples up to this many (solve's default):
# a longer step follows the exact flow past an obstacle where a chain of short ones interpolates.
# Four, not three, take the narrow spot's blocked starts to p90 1.008 of the best path known
# (three: 1.024), at a quarter more time per solve (docs/bench/truth.md).
BACKUP_STEPS = 4
# At most this many re-sweeps of the slow nodes (see SemiLagrangian) after each pass.
THIN_REPEATS = 50
# The nodes a pass moved are re-swept among themselves once they are at most this share.
SLOW_FRACTION = 0.02
# Strict once the reached set grows by at most this share of the free nodes over CYCLE passes
# (the aligned orders repeat every 4 passes).
SETTLED_GROWTH = 1e-4
CYCLE = 4
ORDERS = [(si, sj, sk) for si in (1, -1) for sj in (1, -1) for sk in (1, -1)]


@njit(parallel=True, cache=True, fastmath=False)
def semi_lagrangian_sweep(u, fixed, cost, n_base, rows, corr, u0, walls, blocked, limit, oi, oj, ok, wx, wy, wt, in_row, n_in_row,
                          bits, si, sj, sk, nchunks, moved, tol):
    """``u(s) = min_c [cost_c + I[u](Phi_c(s, tau))]`` with trilinear ``I``, one pass.

    The foot of the characteristic from node ``(k, i, j)`` under control ``c`` is the node offset
    ``(ok, oi, oj)[k, c]`` plus the fractions ``(wt, wx, wy)[k, c]`` of a cell: the exact flow is
    translation invariant, so these depend on the heading slice and the control only, and each
    control's values along a row ``(k, i, :)`` are one stencil over the rows its feet read
    (:func:`_row_least`, which the compiler turns into vector instructions), leaving out each
    node's blocked steps (``bits``, see :func:`step_bits`). Read before the row is swept, those
    rows hold what the node-by-node update reads, except the row itself: the controls whose feet
    read it (``in_row[k, :n_in_row[k]]``, see :func:`in_row_controls`) are taken again node by
    node in the sweep's order. Factored nodes and ghosts (``SCALAR`` set in ``bits``) and nodes
    with no whole stencil reached take the node-by-node update (:func:`_semi_lagrangian_node`)
    whole. Every node's update is thus the one a node-by-node pass in the same order gives.

    ``moved`` is set where a node falls by more than ``tol`` (left as it is elsewhere): the
    caller re-sweeps those nodes once they are few (see :class:`SemiLagrangian`) without copying
    and comparing the whole grid each pass.
    """
    nt, nx, ny = u.shape
    res = np.zeros(nchunks)
    for ch in prange(nchunks):
        k0 = ch * nt // nchunks
        k1 = (ch + 1) * nt // nchunks
        least = np.empty(ny)
        r = 0.0
        for kk in range(k1 - k0):
            k = k0 + kk if sk > 0 else k1 - 1 - kk
            for ii in range(nx):
                i = ii if si[k] > 0 else nx - 1 - ii
                _row_least(u, cost, n_base, oi, oj, ok, wx, wy, wt, bits, k, i, least)
                for jj in range(ny):
                    j = jj if sj[k] > 0 else ny - 1 - jj
                    if fixed[k, i, j]:
                        continue
                    old = u[k, i, j]
                    if bits[k, i, j] & SCALAR or not least[j] < REACHABLE:
                        best = _semi_lagrangian_node(u, fixed, cost, n_base, rows, corr, u0, walls, blocked, limit, oi, oj, ok, wx, wy, wt, k, i, j)
                    else:
                        best = least[j]
                        for q in range(n_in_row[k]):
                            c = in_row[k, q]
                            if bits[k, i, j] & _step_bit(c):
                                continue
                            inside, a0, a1, b0, b1, t0, t1, fx, fy, ft = _foot_cell(i, j, k, c, oi, oj, ok, wx, wy, wt, nx, ny, nt)
                            if inside:
                                best = min(best, _stencil_value(u, cost[c], a0, a1, b0, b1, t0, t1, fx, fy, ft))
                        best = min(old, best)
                    if best < old:
                        u[k, i, j] = best
                        diff = old - best if old < REACHABLE else np.inf
                        if diff > r:
                            r = diff
                        if diff > tol:
                            moved[k, i, j] = True
        res[ch] = r
    return res.max()


@njit(cache=True, fastmath=False, inline="always")
def _stencil_value(u, cost, a0, a1, b0, b1, t0, t1, fx, fy, ft):
    """``cost`` plus the trilinear interpolation of ``u`` at a foot (as :func:`_foot_cell` gives it)."""
    g0 = (1.0 - fx) * ((1.0 - fy) * u[t0, a0, b0] + fy * u[t0, a0, b1]) + fx * ((1.0 - fy) * u[t0, a1, b0] + fy * u[t0, a1, b1])
    g1 = (1.0 - fx) * ((1.0 - fy) * u[t1, a0, b0] + fy * u[t1, a0, b1]) + fx * ((1.0 - fy) * u[t1, a1, b0] + fy * u[t1, a1, b1])
    return cost + (1.0 - ft) * g0 + ft * g1


@njit(cache=True, fastmath=False)
def _row_least(u, cost, n_base, oi, oj, ok, wx, wy, wt, bits, k, i, least):
    """``least[j]``: the least over the first ``n_base`` controls not blocked at node ``(k, i,
    j)`` (bit ``c`` of ``bits``) of :func:`_stencil_value` from it, for every ``j`` (``BIG``
    where no foot lies inside the grid): for each control one loop along the row over four rows
    of each of two heading slices, the same arithmetic as the node's."""
    nt, nx, ny = u.shape
    least[:] = BIG
    for c in range(n_base):
        a0 = i + oi[k, c]
        fx = wx[k, c]
        a1 = a0 + 1 if fx > 0.0 else a0
        if a0 < 0 or a1 >= nx:
            continue
        b = oj[k, c]
        fy = wy[k, c]
        b1 = b + 1 if fy > 0.0 else b
        t0 = (k + ok[k, c]) % nt
        t1 = t0 + 1
        if t1 == nt:
            t1 = 0
        ft = wt[k, c]
        j0 = max(0, -b)
        j1 = min(ny, ny - b1)
        if j1 <= j0:
            continue
        # the rows read, offset so that index j reads the foot of node j
        r00 = u[t0, a0, j0 + b: j1 + b]
        r01 = u[t0, a0, j0 + b1: j1 + b1]
        r10 = u[t0, a1, j0 + b: j1 + b]
        r11 = u[t0, a1, j0 + b1: j1 + b1]
        s00 = u[t1, a0, j0 + b: j1 + b]
        s01 = u[t1, a0, j0 + b1: j1 + b1]
        s10 = u[t1, a1, j0 + b: j1 + b]
        s11 = u[t1, a1, j0 + b1: j1 + b1]
        out = least[j0:j1]
        blocked = bits[k, i, j0:j1]
        bit = _step_bit(c)
        cc = cost[c]
        for q in range(j1 - j0):
            g0 = (1.0 - fx) * ((1.0 - fy) * r00[q] + fy * r01[q]) + fx * ((1.0 - fy) * r10[q] + fy * r11[q])
            g1 = (1.0 - fx) * ((1.0 - fy) * s00[q] + fy * s01[q]) + fx * ((1.0 - fy) * s10[q] + fy * s11[q])
            val = cc + (1.0 - ft) * g0 + ft * g1
            # np.minimum, not min: the compiler vectorizes it (the same value, as no NaN occurs)
            out[q] = np.minimum(out[q], BIG if blocked[q] & bit else val)


# The bit of step_bits that sends a node to the node-by-node update.
SCALAR = np.uint64(1) << np.uint64(63)


def step_bits(walls, blocked, rows, n_base) -> np.ndarray:
    """Per node, bit ``c`` set where its step ``c < n_base`` is blocked (see :func:`wall_steps`),
    and ``SCALAR`` at the factored nodes and the ghosts: what :func:`semi_lagrangian_sweep`
    reads along a row. Where more than 63 steps do not fit the bits (a finer control set), every
    node with checked steps is ``SCALAR`` instead."""
    return _pack_steps(walls, blocked, rows, n_base, n_base <= STEP_BITS)


# Steps per update whose blocked flags fit a node's bits (the top bit is SCALAR).
STEP_BITS = 63


@njit(cache=True, inline="always")
def _step_bit(c):
    """Bit ``c`` of the step bits (none for ``c >= STEP_BITS``: those nodes are SCALAR)."""
    return np.uint64(1) << np.uint64(c) if c < STEP_BITS else np.uint64(0)


@njit(cache=True)
def _pack_steps(walls, blocked, rows, n_base, fits):
    bits = np.zeros(walls.shape, np.uint64)
    last = blocked.shape[1] - 1
    for k in range(walls.shape[0]):
        for i in range(walls.shape[1]):
            for j in range(walls.shape[2]):
                b = SCALAR if rows[k, i, j] >= 0 else np.uint64(0)
                w = walls[k, i, j]
                if w >= 0:
                    if not fits or blocked[w, last]:
                        b |= SCALAR
                    else:
                        for c in range(n_base):
                            if blocked[w, c]:
                                b |= _step_bit(c)
                bits[k, i, j] = b
    return bits


def in_row_controls(oi, ok, wx, wt, n_base):
    """For each heading slice ``k``, the first ``n_base`` controls whose feet from a node of row
    ``(k, i)`` read a node of that row (a corner of positive weight in slice ``k`` and row ``i``),
    padded with -1, and how many: :func:`semi_lagrangian_sweep` takes them node by node."""
    nt = oi.shape[0]
    k = np.arange(nt)[:, None]
    oi, ok, wx, wt = oi[:, :n_base], ok[:, :n_base], wx[:, :n_base], wt[:, :n_base]
    reads_slice = ((k + ok) % nt == k) | ((wt > 0) & ((k + ok + 1) % nt == k))
    reads_row = (oi == 0) | ((wx > 0) & (oi == -1))
    chosen = reads_slice & reads_row
    count = chosen.sum(axis=1).astype(np.int64)
    out = np.full((nt, max(int(count.max()), 1)), -1, np.int64)
    for k in range(nt):
        c = np.flatnonzero(chosen[k])
        out[k, : len(c)] = c
    return out, count


@njit(cache=True, fastmath=False)
def semi_lagrangian_nodes(u, fixed, cost, n_base, rows, corr, u0, walls, blocked, limit, oi, oj, ok, wx, wy, wt, nodes, repeats, tol):
    """The update of :func:`semi_lagrangian_sweep` on the nodes ``(k, i, j)`` of ``nodes`` only,
    in turn, up to ``repeats`` times or until no value changes by more than ``tol``. Returns the
    largest total change of a node. For nodes coupled tightly to each other, such as those next
    to walls that interpolate over their admissible corners: a pass over all nodes moves such a
    loop only one step."""
    n = nodes.shape[0]
    start = np.empty(n)
    for q in range(n):
        start[q] = u[nodes[q, 0], nodes[q, 1], nodes[q, 2]]
    for rep in range(repeats):
        r = 0.0
        for qq in range(n):
            q = qq if rep % 2 == 0 else n - 1 - qq  # there and back: loops settle both ways
            k, i, j = nodes[q, 0], nodes[q, 1], nodes[q, 2]
            old = u[k, i, j]
            best = _semi_lagrangian_node(u, fixed, cost, n_base, rows, corr, u0, walls, blocked, limit, oi, oj, ok, wx, wy, wt, k, i, j)
            if best < old:
                u[k, i, j] = best
                r = max(r, old - best if old < REACHABLE else np.inf)
        if r <= tol:
            break
    total = 0.0
    for q in range(n):
        new = u[nodes[q, 0], nodes[q, 1], nodes[q, 2]]
        if new < start[q]:
            total = max(total, start[q] - new if start[q] < REACHABLE else np.inf)
    return total


@njit(cache=True, fastmath=False, inline="always")
def _foot_cell(i, j, k, c, oi, oj, ok, wx, wy, wt, nx, ny, nt):
    """The cell of control ``c``'s foot from node ``(k, i, j)``: whether it lies inside the grid,
    its corners' indices ``a0, a1, b0, b1, t0, t1`` (periodic in theta; ``a1 = a0`` where the
    x-fraction is 0, likewise ``b1``) and the fractions ``fx, fy, ft``."""
    a0 = i + oi[k, c]
    b0 = j + oj[k, c]
    fx = wx[k, c]
    fy = wy[k, c]
    a1 = a0 + 1 if fx > 0.0 else a0
    b1 = b0 + 1 if fy > 0.0 else b0
    t0 = (k + ok[k, c]) % nt
    t1 = t0 + 1
    if t1 == nt:
        t1 = 0
    return not (a0 < 0 or a1 >= nx or b0 < 0 or b1 >= ny), a0, a1, b0, b1, t0, t1, fx, fy, wt[k, c]


@njit(cache=True, fastmath=False, inline="always")
def _self_weight(i, j, k, a0, a1, b0, b1, t0, t1, fx, fy, ft):
    """The trilinear weight of node ``(k, i, j)`` itself in the stencil of a foot (0 where it is
    not a corner)."""
    wx = (1.0 - fx if a0 == i else 0.0) + (fx if a1 == i and a1 != a0 else 0.0)
    wy = (1.0 - fy if b0 == j else 0.0) + (fy if b1 == j and b1 != b0 else 0.0)
    wt = (1.0 - ft if t0 == k else 0.0) + (ft if t1 == k else 0.0)
    return wx * wy * wt


@njit(cache=True, fastmath=False, inline="always")  # inlined: a call per node costs 20% of a pass
def _semi_lagrangian_node(u, fixed, cost, n_base, rows, corr, u0, walls, blocked, limit, oi, oj, ok, wx, wy, wt, k, i, j):
    """The least of ``u[k, i, j]`` and its semi-Lagrangian update."""
    nt, nx, ny = u.shape
    old = u[k, i, j]
    r = rows[k, i, j]
    w = walls[k, i, j]
    ghost = w >= 0 and blocked[w, blocked.shape[1] - 1]
    # factored nodes try every step, the others the full step only
    nc = oi.shape[1] if r >= 0 else n_base
    full = BIG  # over the controls whose stencil is all reached
    fallback = BIG
    for c in range(nc):
        if w >= 0 and blocked[w, c]:
            continue  # its motion collides (see wall_steps)
        inside, a0, a1, b0, b1, t0, t1, fx, fy, ft = _foot_cell(i, j, k, c, oi, oj, ok, wx, wy, wt, nx, ny, nt)
        if not inside:
            continue
        val = _stencil_value(u, cost[c], a0, a1, b0, b1, t0, t1, fx, fy, ft)
        if r >= 0:
            val += corr[r, c]
        if c >= n_base and val < REACHABLE and old < REACHABLE:
            # A short step's foot lies within a cell of the node, which is then a corner of its
            # own stencil: val = rest + w old. Its fixed point (rest / (1 - w)) is what the
            # passes would converge to at a rate of w per pass, next to the goal where the free
            # path is blocked and the nodes lean on themselves (the post and bar: 67 passes).
            # The base steps move tau_cells (2) cells or more, so their feet never read the node
            # (were they shorter, the row pass would still converge to the same values, slower).
            w_self = _self_weight(i, j, k, a0, a1, b0, b1, t0, t1, fx, fy, ft)
            if w_self > 0.0:
                val = (val - w_self * old) / (1.0 - w_self)
        if val < REACHABLE:
            full = min(full, val)
        elif full >= REACHABLE and not ghost:
            # a corner with positive weight is unreached or inadmissible
            foot = _interpolate_admissible(u, u0, r >= 0, fixed, walls, blocked, t0, t1, a0, a1, b0, b1, fx, fy, ft)
            fallback = min(fallback, cost[c] + (corr[r, c] if r >= 0 else 0.0) + foot)
    # Where no control has a whole stencil of reached nodes (a front thinner than the stencil,
    # next to walls), the admissible corners alone.
    best = full if full < REACHABLE else fallback
    if ghost and not best < limit:
        # a ghost takes only a time from a whole stencil, never a mixture with the large
        # starting value: beside a wall it would pass that on to admissible nodes that lean on
        # it and on each other, where no front ever replaces it
        return old
    if r >= 0:
        # never below the node's proven lower bound (the free-space time to a point goal):
        # interpolating u - u0 across a concave kink of it would undershoot by a little
        best = max(best, corr[r, corr.shape[1] - 1])
    return min(old, best)


@njit(cache=True, fastmath=False)
def thin_stencil_nodes(inadmissible, oi, oj, ok, wx, wy, wt):
    """Admissible nodes no control of which has a whole stencil of admissible corners inside
    the grid: those that update from their admissible corners alone."""
    nt, nx, ny = inadmissible.shape
    nc = oi.shape[1]
    out = np.zeros(inadmissible.shape, dtype=np.bool_)
    for k in range(nt):
        for i in range(nx):
            for j in range(ny):
                if inadmissible[k, i, j]:
                    continue
                thin = True
                for c in range(nc):
                    a0 = i + oi[k, c]
                    b0 = j + oj[k, c]
                    a1 = a0 + 1 if wx[k, c] > 0.0 else a0
                    b1 = b0 + 1 if wy[k, c] > 0.0 else b0
                    if a0 < 0 or a1 >= nx or b0 < 0 or b1 >= ny:
                        continue
                    t0 = (k + ok[k, c]) % nt
                    t1 = t0 + 1 if wt[k, c] > 0.0 else t0
                    t1 = 0 if t1 == nt else t1
                    if not (inadmissible[t0, a0, b0] or inadmissible[t0, a0, b1] or inadmissible[t0, a1, b0]
                            or inadmissible[t0, a1, b1] or inadmissible[t1, a0, b0] or inadmissible[t1, a0, b1]
                            or inadmissible[t1, a1, b0] or inadmissible[t1, a1, b1]):
                        thin = False
                        break
                out[k, i, j] = thin
    return out


@njit(cache=True)
def _first_touch(boxes, i, j, k, b, po, pj, pk, pwx, pwy, pwt):
    """Along control ``b``'s longest step from node ``(k, i, j)``, the first of its poses after
    each of ``po.shape[0]`` equal parts (tables as :func:`feet`'s, one per part) whose cell lies
    inside the grid with an inadmissible corner of positive weight (``boxes``:
    :func:`corner_boxes`), counted from 1; ``po.shape[0] + 1`` if none."""
    nt, nx, ny = boxes.shape[1:]
    for q in range(po.shape[0]):
        ex = 1 if pwx[q, k, b] > 0.0 else 0
        ey = 1 if pwy[q, k, b] > 0.0 else 0
        a0 = i + po[q, k, b]
        b0 = j + pj[q, k, b]
        if a0 < 0 or a0 + ex >= nx or b0 < 0 or b0 + ey >= ny:
            continue
        et = 1 if pwt[q, k, b] > 0.0 else 0
        if boxes[4 * et + 2 * ex + ey, (k + pk[q, k, b]) % nt, a0, b0]:
            return q + 1
    return po.shape[0] + 1


def touch_cells(po, pj, pk, pwx, pwy, pwt) -> tuple[np.ndarray, np.ndarray]:
    """The cells that the steps from a node of each heading slice pass (tables as
    :func:`_first_touch`'s), as node offsets and extents: ``cells[k, :n_cells[k]]`` rows of
    ``(dt, dx, dy, et, ex, ey)``, the cell spanning ``dt .. dt + et`` (likewise x, y; an extent
    is 1 where the fraction is positive, so that it holds the corners of positive weight)."""
    n_parts, nt, nc = po.shape
    rows = np.stack([pk, po, pj, pwt > 0, pwx > 0, pwy > 0], axis=-1).astype(np.int64)  # (parts, nt, nc, 6)
    unique = [np.unique(rows[:, k].reshape(-1, 6), axis=0) for k in range(nt)]
    n_cells = np.array([len(c) for c in unique], np.int64)
    cells = np.zeros((nt, n_cells.max(), 6), np.int64)
    for k, c in enumerate(unique):
        cells[k, : len(c)] = c
    return cells, n_cells


def corner_boxes(inadmissible: np.ndarray) -> np.ndarray:
    """``boxes[4 et + 2 ex + ey, t, a, b]``: whether a node of the cell spanning ``t .. t + et``
    (periodic), ``a .. a + ex`` and ``b .. b + ey`` is inadmissible (false where it leaves the grid)."""
    boxes = np.zeros((8,) + inadmissible.shape, np.bool_)
    for e in range(8):
        et, ex, ey = e >> 2, (e >> 1) & 1, e & 1
        box = inadmissible.copy()
        if et:
            box |= np.roll(box, -1, axis=0)
        if ex:
            box[:, :-1] |= box[:, 1:].copy()
        if ey:
            box[:, :, :-1] |= box[:, :, 1:].copy()
        boxes[e] = box
    return boxes


@njit(parallel=True, cache=True)
def wall_nodes(inadmissible, ghost, boxes, cells, n_cells):
    """The nodes whose steps :func:`wall_steps` checks: the ghosts, and the admissible nodes with
    a step that passes a cell inside the grid with an inadmissible corner (of positive weight;
    ``cells``: :func:`touch_cells`, ``boxes``: :func:`corner_boxes`). One loop along each row per
    cell, which the compiler vectorizes."""
    nt, nx, ny = inadmissible.shape
    out = np.zeros(inadmissible.shape, np.bool_)
    for k in prange(nt):
        for q in range(n_cells[k]):
            dt, dx, dy, et, ex, ey = cells[k, q, 0], cells[k, q, 1], cells[k, q, 2], cells[k, q, 3], cells[k, q, 4], cells[k, q, 5]
            t = (k + dt) % nt
            box = boxes[4 * et + 2 * ex + ey, t]
            # the nodes from which the whole cell lies inside the grid
            for i in range(max(0, -dx), min(nx, nx - dx - ex)):
                row = box[i + dx]
                hit = out[k, i]
                for j in range(max(0, -dy), min(ny, ny - dy - ey)):
                    hit[j] |= row[j + dy]
        for i in range(nx):
            for j in range(ny):
                out[k, i, j] = ghost[k, i, j] or (out[k, i, j] and not inadmissible[k, i, j])
    return out


@njit(parallel=True, cache=True)
def wall_steps(nodes, inadmissible, boxes, xg, yg, theta, controls, durations, parts, po, pj, pk, pwx, pwy, pwt, shrink_limit,
               offsets, bounds, edges, footprint, radius, W, d, reach):
    """``blocked[q, c]``: the scheme may not take step ``c`` (``controls[c]`` for
    ``durations[c]``) from node ``nodes[q]``; the last column: the node is a ghost.

    From an admissible node, a step that passes a cell with an inadmissible corner (at a pose
    after each ``1 / parts[c]`` of it, see :func:`_first_touch`: a long step can jump an
    obstacle whose far side is admissible) is blocked if its motion collides (checked exactly, as the
    environment does, :func:`planners.geometry.first_contact`); steps whose cells are wholly
    admissible are not checked. From a ghost (inadmissible), a step is blocked unless the
    footprint shrunk by the least amount that clears it at the ghost (at most ``shrink_limit``,
    along ``offsets``: :func:`planners.geometry.inward_offsets`) stays clear all along it.

    Column ``c`` drives control ``c % n`` of the ``n = po.shape[2]`` controls, whose longest
    step ``po, ...`` divides into equal parts: each step of a control from a node is the start
    of its longest, ``parts[c]`` of those parts, so one walk along the longest and one exact
    check give every step's answer (the short steps, which only factored nodes take, with the
    others)."""
    n = nodes.shape[0]
    nc = controls.shape[0]
    n_controls = po.shape[2]
    blocked = np.zeros((n, nc + 1), np.bool_)
    for q in prange(n):
        k, i, j = nodes[q, 0], nodes[q, 1], nodes[q, 2]
        x, y, th = xg[i], yg[j], theta[k]
        ghost = inadmissible[k, i, j]
        blocked[q, nc] = ghost
        if not ghost:
            # the node's clearances once for all its motions
            cs, sn = math.cos(th), math.sin(th)
            wall_clear = wall_clearance(x, y, cs, sn, bounds, footprint)
            clear = -1.0  # not worked out yet
            for b in range(n_controls):
                touch = _first_touch(boxes, i, j, k, b, po, pj, pk, pwx, pwy, pwt)
                longest = 0.0  # the longest step checked: one that passes a touching cell
                for c in range(b, nc, n_controls):
                    if touch <= parts[c]:
                        longest = max(longest, durations[c])
                contact = np.inf
                if longest > 0.0:
                    if clear < 0.0:
                        clear = obstacle_clearance(x, y, cs, sn, edges, footprint, radius)
                    contact = contact_from(x, y, th, controls[b, 0], controls[b, 1], longest, wall_clear, clear, bounds, edges,
                                           footprint, radius, W, d, reach)
                for c in range(b, nc, n_controls):
                    blocked[q, c] = touch <= parts[c] and contact <= durations[c]
            continue
        # A ghost's step counts where the footprint, shrunk by just enough to clear the
        # obstacle at the ghost, stays clear all along it: the ghost's value is that of a car a
        # little smaller, which can drive along the edge it overlaps (a ghost beside an edge
        # parallel to its heading would otherwise have to turn away first, and its too high
        # value would lift the feet between it and the admissible nodes beside it).
        shrink = penetration(x, y, th, bounds, edges, footprint, offsets, radius, shrink_limit, GHOST_MARGIN)
        if shrink < 0.0:
            blocked[q, :nc] = True
            continue
        small = footprint + (shrink + GHOST_MARGIN) * offsets  # (radius: the whole footprint's, a bound for it)
        cs, sn = math.cos(th), math.sin(th)
        wall_clear = wall_clearance(x, y, cs, sn, bounds, small)
        clear = obstacle_clearance(x, y, cs, sn, edges, small, radius)
        for b in range(n_controls):
            longest = 0.0
            for c in range(b, nc, n_controls):
                longest = max(longest, durations[c])
            contact = contact_from(x, y, th, controls[b, 0], controls[b, 1], longest, wall_clear, clear, bounds, edges, small,
                                   radius, W, d, reach)
            for c in range(b, nc, n_controls):
                blocked[q, c] = contact <= durations[c]
    return blocked


def ghost_shrink_limit(grid: Grid, car) -> float:
    """How far a ghost's footprint may shrink to clear the obstacle it overlaps (see
    :func:`wall_steps`): ``GHOST_SHRINK`` cell diagonals, and at most half the centre's distance
    to the footprint's edges, so that it keeps its shape."""
    dx, dy, _ = grid.spacing
    return min(GHOST_SHRINK * math.hypot(dx, dy), 0.5 * car.polygon.exterior.distance(shapely.Point(0.0, 0.0)))


def dilate(mask: np.ndarray, reach) -> np.ndarray:
    """The nodes (laid out ``(theta, x, y)``) within ``reach = (in theta, in x, in y)`` nodes of
    one in ``mask``, periodic in theta."""
    out = mask.copy()
    for axis, r in enumerate(reach):
        for _ in range(int(r)):
            grown = out.copy()
            if axis == 0:
                grown |= np.roll(out, 1, 0) | np.roll(out, -1, 0)
            else:
                lo = [slice(None)] * 3
                hi = [slice(None)] * 3
                lo[axis], hi[axis] = slice(1, None), slice(None, -1)
                grown[tuple(lo)] |= out[tuple(hi)]
                grown[tuple(hi)] |= out[tuple(lo)]
            out = grown
    return out


def ghost_nodes(inadmissible: np.ndarray) -> np.ndarray:
    """The inadmissible nodes (laid out ``(theta, x, y)``) that share a cell with an admissible
    one: within a node of it in each direction."""
    return dilate(~inadmissible, (1, 1, 1)) & inadmissible


def _ties(m: int) -> int:
    """Bits of the candidates that can tie with candidate ``m`` on symmetric problems: the four
    symmetries of its formula (time-flip, reflection, both), and of the formula's reversed form
    (formulas 2, 5, 6 and 8, 9, 10)."""
    dual = {2: 8, 5: 9, 6: 10, 8: 2, 9: 5, 10: 6}.get(m // 4, m // 4)
    return sum(1 << (4 * f + sym) for f in {m // 4, dual} for sym in range(4))


TIES = np.array([_ties(m) for m in range(N_CANDIDATES)], dtype=np.int64)


@njit(cache=True)
def _time_to_targets(x, y, theta, targets, between, W, d, cutoff):
    """The least free-space (Reeds-Shepp) time from ``(x, y, theta)`` to the poses of
    ``targets``, which one gives it, and with which candidate: exact, as the scheme needs it at
    the nodes (see :func:`factor_corrections`); ``(inf, -1, -1)`` where it exceeds ``cutoff``.

    Best first: each target starts at a lower bound on its time (:func:`free_time_bound`), and
    every exact time ``t_q`` bounds the others by the triangle inequality, ``t_k >= t_q -
    between[q, k]``. The full search runs only for a target whose bound is the least left, below
    the best time found and within ``cutoff``, so the result is the same as searching every
    target (the maps' goal sets' poses lie close together, so an exact time bounds the others
    closely; from afar, not closely enough to skip most of them)."""
    m = targets.shape[0]
    low = np.empty(m)
    done = np.zeros(m, np.bool_)
    c, s = math.cos(theta), math.sin(theta)
    for q in range(m):
        low[q] = free_time_bound(x, y, c, s, theta, targets[q, 0], targets[q, 1], targets[q, 2], W, d) - TRIANGLE_SLACK
    best = np.inf
    target = -1
    which = -1
    while True:
        q, least = least_open(low, done)
        # every target left is bounded below by the best: done (with the slack, one that ties
        # the best exactly is still searched, and ties go to the lower index, as in order)
        if q < 0 or least >= best or least > cutoff:
            break
        done[q] = True
        px, py, phi = relative_pose(x, y, theta, targets[q, 0], targets[q, 1], targets[q, 2], W, d)
        # nothing longer than the cutoff is needed (the search then spares most formulas), and
        # where the time is longer the cutoff bounds it
        L, index, _, _, _, _, _, _, _ = reeds_shepp_ties(px, py, phi, length_limit(cutoff, W))
        t = L / W
        if t < best or (t == best and q < target):
            best, target, which = t, q, index
        tighten(low, done, between, q, t if t < np.inf else cutoff)
    if best > cutoff:
        return np.inf, -1, -1
    return best, target, which


@njit(parallel=True, cache=True)
def free_times(fixed, xg, yg, theta, targets, between, W, d, horizon):
    """The free-space time to the nearest pose of ``targets`` at every node not ``fixed`` (laid
    out ``(theta, x, y)``) where it is at most ``horizon`` (``inf`` elsewhere), which target gives
    it and with which Reeds-Shepp candidate (-1 where not computed); see
    :func:`_time_to_targets` (``between``: :func:`target_distances`). The fixed nodes (the goal
    set's, the seeded ones) are never factored: :func:`free_times_at_feet` completes them where a
    factored node's foot reads them."""
    shape = fixed.shape
    nt, nx, ny = shape
    out = np.full(shape, np.inf)
    target = np.full(shape, -1, np.int16)  # up to 32767 targets
    which = np.full(shape, -1, np.int8)
    rx0, ry0, spread = rear_axle_spread(targets, d)
    for kk in prange(nt * nx):
        k = kk // nx
        i = kk % nx
        c, s = math.cos(theta[k]), math.sin(theta[k])
        for j in range(ny):
            if fixed[k, i, j] or math.hypot(xg[i] - d * c - rx0, yg[j] - d * s - ry0) - spread > horizon + TRIANGLE_SLACK:
                continue
            out[k, i, j], target[k, i, j], which[k, i, j] = _time_to_targets(xg[i], yg[j], theta[k], targets, between, W, d, horizon)
    return out, target, which


@njit(parallel=True, cache=True)
def free_times_at_feet(u0, target, which, rows, walls, blocked, xg, yg, theta, targets, between, W, d, oi, oj, ok, wx, wy, wt):
    """Complete :func:`free_times` (in place) at every corner of the feet of the nodes with a row
    (``rows >= 0``), whatever its time: the corrections and the factored interpolation read
    ``u0``, the target and the candidate there (not for the steps ``blocked``, which the node
    never takes, see :func:`wall_steps`)."""
    nt, nx, ny = u0.shape
    nc = oi.shape[1]
    needed = np.zeros(u0.shape, np.bool_)
    for k in range(nt):
        for i in range(nx):
            for j in range(ny):
                if rows[k, i, j] < 0:
                    continue
                w = walls[k, i, j]
                for c in range(nc):
                    if w >= 0 and blocked[w, c]:
                        continue
                    inside, a0, a1, b0, b1, t0, t1, _, _, _ = _foot_cell(i, j, k, c, oi, oj, ok, wx, wy, wt, nx, ny, nt)
                    if inside:
                        for t in (t0, t1):
                            needed[t, a0, b0] = needed[t, a0, b1] = needed[t, a1, b0] = needed[t, a1, b1] = True
    nodes = np.argwhere(needed & (target < 0))
    for n in prange(nodes.shape[0]):
        k, i, j = nodes[n, 0], nodes[n, 1], nodes[n, 2]
        u0[k, i, j], target[k, i, j], which[k, i, j] = _time_to_targets(xg[i], yg[j], theta[k], targets, between, W, d, np.inf)
    return nodes.shape[0]


@njit(parallel=True, cache=True)
def factor_corrections(u0, target, which, rows, walls, blocked, cost, xg, yg, theta, targets, W, d, oi, oj, ok, wx, wy, wt):
    """``u0(foot) - I[u0](foot)`` for each node with a row (``rows[k, i, j] >= 0``) and control
    not ``blocked`` there (a blocked step is never taken: zero):
    what trilinear interpolation of the free-space time ``u0`` misses at the foot. Added to the
    update, it makes the scheme interpolate ``u - u0`` instead of ``u``: smooth where ``u`` is
    not, near the goal and along the free-space cut loci, whose kinks otherwise dominate the
    scheme's error. Zero where a corner's ``u0`` was not computed.

    ``u0`` at a foot is the least over the targets and Reeds-Shepp candidates that win at its
    cell's corners (a foot lies within a cell of them), with those that tie with them on
    symmetric problems (see ``TIES``): every candidate is a path, so this is never below the
    free-space time to the targets, and it is that time unless another candidate wins inside
    the cell. ``cost``: each control's step, for the triangle inequality.
    """
    nt, nx, ny = u0.shape
    nc = oi.shape[1]
    out = np.zeros((rows.max() + 1, nc))
    dx = xg[1] - xg[0]
    dy = yg[1] - yg[0]
    dt = theta[1] - theta[0]
    for kk in prange(nt * nx):
        k = kk // nx
        i = kk % nx
        chosen = np.zeros(targets.shape[0], np.bool_)
        for j in range(ny):
            r = rows[k, i, j]
            if r < 0:
                continue
            w_row = walls[k, i, j]
            for c in range(nc):
                if w_row >= 0 and blocked[w_row, c]:
                    continue
                inside, a0, a1, b0, b1, t0, t1, fx, fy, ft = _foot_cell(i, j, k, c, oi, oj, ok, wx, wy, wt, nx, ny, nt)
                if not inside:
                    continue
                g = 0.0
                candidates = 0  # a bit per candidate
                chosen[:] = False
                for q in range(8):
                    w = (fx if q & 1 else 1.0 - fx) * (fy if q & 2 else 1.0 - fy) * (ft if q & 4 else 1.0 - ft)
                    t = t1 if q & 4 else t0
                    a = a1 if q & 1 else a0
                    b = b1 if q & 2 else b0
                    if w != 0.0:
                        g += w * u0[t, a, b]
                    if target[t, a, b] >= 0:
                        chosen[target[t, a, b]] = True
                        if which[t, a, b] >= 0:
                            candidates |= TIES[which[t, a, b]]
                if not g < np.inf:
                    continue
                px, py, pt = xg[a0] + fx * dx, yg[b0] + fy * dy, theta[k] + (ok[k, c] + ft) * dt
                foot = np.inf
                for q in range(targets.shape[0]):
                    if not chosen[q]:
                        continue
                    sx, sy, sphi = relative_pose(px, py, pt, targets[q, 0], targets[q, 1], targets[q, 2], W, d)
                    foot = min(foot, reeds_shepp_least(sx, sy, sphi, candidates))
                # never closer than the triangle inequality allows (u0(s) <= cost + u0(foot)): where
                # the node's own u0 came from fewer candidates than the foot's, a short step
                # would otherwise be a loop of negative cost
                out[r, c] = max(foot / W, u0[k, i, j] - cost[c]) - g
    return out


def goal_targets(goal) -> np.ndarray:
    """The poses whose nearest free-space time is factored out: a point goal's pose; for a goal
    set the poses that seed it (its centre and ring, at three headings, see :mod:`planners.seeding`)."""
    if goal.is_point:
        return goal.pose[None, :]
    return np.ascontiguousarray(goal.samples(n_ring=SET_RING, shrink=SET_SHRINK))


@njit(cache=True)
def _interpolate_admissible(u, u0, factored, fixed, walls, blocked, t0, t1, a0, a1, b0, b1, fx, fy, ft):
    """Trilinear interpolation over the admissible corners only, renormalised, where they carry
    at least ``MIN_ADMISSIBLE_WEIGHT`` (the foot is nearer free space than the obstacle); ``BIG``
    otherwise, and wherever an admissible corner is still unreached. Next to a wall the foot of a
    characteristic lies in free space while a corner lies inside the configuration-space
    obstacle; without this a front thinner than a cell could not advance and values next to
    walls would be pessimistic.

    ``factored``: of ``u - u0`` instead, plus the trilinear ``I[u0]`` over all corners, so that
    with the foot's correction added it is ``u0(foot) + I_admissible[u - u0](foot)``; of ``u``
    alone where a corner's ``u0`` was not computed (its correction is zero)."""
    for q in range(8):
        if factored and not u0[t1 if q & 4 else t0, a1 if q & 1 else a0, b1 if q & 2 else b0] < np.inf:
            factored = False
    total = 0.0
    weight = 0.0
    full = 0.0
    for q in range(8):
        w = (fx if q & 1 else 1.0 - fx) * (fy if q & 2 else 1.0 - fy) * (ft if q & 4 else 1.0 - ft)
        if w == 0.0:
            continue
        t = t1 if q & 4 else t0
        a = a1 if q & 1 else a0
        b = b1 if q & 2 else b0
        base = u0[t, a, b] if factored else 0.0
        full += w * base
        v = u[t, a, b]
        if v >= REACHABLE:
            row = walls[t, a, b]
            if not (fixed[t, a, b] or (row >= 0 and blocked[row, blocked.shape[1] - 1])):
                return BIG  # admissible but unreached
            continue  # inadmissible (unreached ghosts among them: they only add stencils)
        total += w * (v - base)
        weight += w
    if weight < MIN_ADMISSIBLE_WEIGHT:
        return BIG
    return full + total / weight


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


def step_times(car, grid: Grid, tau_cells: float) -> np.ndarray:
    """Each control's step: the time in which it moves the rear axle or the heading
    ``tau_cells`` cells, whichever it moves more of. Driving, that is the rear axle's cells;
    turning in place, the heading's, which at a fine spacing in x and y is several times as long:
    with the driving step a turn in place would cover a fraction of a heading cell per step and
    pile up the interpolation's error in theta wherever the car turns on the spot (in tight
    spaces, most of a manoeuvre)."""
    dx, dy, dt = grid.spacing
    v, w = np.abs(car.control_set[:, 0]), np.abs(car.control_set[:, 1])
    return tau_cells / np.maximum(v / min(dx, dy), w * car.W / dt)


def feet(car, grid: Grid, times):
    """Where each control's characteristic from a node of each heading slice ends after its step
    ``times`` (per control, or one for all): node offsets ``oi, oj, ok`` and cell fractions
    ``wx, wy, wt``, each ``(nt, n_controls)``. The exact flow is translation invariant, so these
    depend on the slice and the control only."""
    dx, dy, dt = grid.spacing
    nt = grid.shape[2]
    states = np.stack([np.zeros(nt), np.zeros(nt), grid.theta], axis=-1)
    ends = car.flow(states[:, None, :], car.control_set[None, :, :], np.broadcast_to(times, len(car.control_set))[None, :])  # (nt, nc, 3)
    fi = ends[..., 0] / dx
    fj = ends[..., 1] / dy
    fk = (ends[..., 2] - grid.theta[:, None]) / dt
    oi, oj, ok = (np.floor(f).astype(np.int64) for f in (fi, fj, fk))
    wx, wy, wt = fi - oi, fj - oj, fk - ok
    # Round off fractions within 1e-9 of a node so exact hits read one node, not two.
    for w, o in ((wx, oi), (wy, oj), (wt, ok)):
        hi = w > 1 - 1e-9
        o[hi] += 1
        w[hi] = 0.0
        w[w < 1e-9] = 0.0
    return oi, oj, ok, wx, wy, wt


class SemiLagrangian:
    """The scheme's state for one solve: values and fixed nodes laid out ``(theta, x, y)``.

    Admissible nodes start at ``large`` (see :mod:`planners.solver`). A stencil that reaches a
    node still at the large number gives a mixture of it, which falls towards a time only as
    fast as loops of such nodes (next to walls and in passages a few cells wide, where stencils
    lean on each other) pass it round. So the solve has two phases. Until the set of nodes below
    ``unreachable`` grows by less than ``SETTLED_GROWTH`` of the free nodes over a cycle of
    ``CYCLE`` passes, a pass is only a pass. From then on (strict) what is still above becomes
    ``BIG``, so that slowly falling mixtures neither hold up the solve nor end up looking like
    times, and the residual decides the stop; after each strict pass the nodes with no whole
    admissible stencil and, once they are few (``SLOW_FRACTION``), those the pass still moved are
    re-swept among themselves up to ``THIN_REPEATS`` times. The switch depends on how the front
    grows, never on a pass limit.
    """

    name = "semi_lagrangian"

    def __init__(self, problem, grid: Grid, mask: np.ndarray, cost_rate: np.ndarray, tau_cells: float,
                 aligned: bool, threads: int, tol: float, large: float, unreachable: float, backup_steps: int = BACKUP_STEPS):
        car = problem.car
        self.grid = grid
        steps = step_times(car, grid, tau_cells)
        self.tau = float(steps.min())  # the driving controls' step
        # Each control's step and its multiples up to backup_steps for every node (the first
        # n_base columns: a longer step follows the exact flow where the short ones interpolate
        # at every cell), then the shorter steps of STEPS, which factored nodes also try.
        factors = tuple(float(m) for m in range(1, backup_steps + 1)) + STEPS[1:]
        self.cost = np.concatenate([f * steps * cost_rate for f in factors])
        parts = [feet(car, grid, f * steps) for f in factors]
        self.tables = tuple(np.ascontiguousarray(np.concatenate([p[q] for p in parts], axis=1)) for q in range(6))
        # where each control's longest step passes: its poses after each half cell of travel
        # (of the heading, turning in place); each step is the first parts[c] of them
        n = math.ceil(2 * tau_cells * max(factors))
        path = [feet(car, grid, max(factors) * steps * m / n) for m in range(1, n + 1)]
        self.path = tuple(np.ascontiguousarray(np.stack([p[q] for p in path])) for q in range(6))
        self.parts = np.repeat(np.array(factors) * n / max(factors), len(car.control_set)) + 1e-9
        self.n_base = backup_steps * len(car.control_set)
        self.in_row = in_row_controls(self.tables[0], self.tables[2], self.tables[3], self.tables[5], self.n_base)
        self.aligned = aligned
        self.threads = threads
        self.tol = tol
        self.unreachable = unreachable
        inadmissible = np.ascontiguousarray(~mask.transpose(2, 0, 1))
        self.ghost = ghost_nodes(inadmissible)
        self.thin_mask = thin_stencil_nodes(inadmissible, *parts[0])
        # the steps next to walls, checked exactly (see wall_steps)
        boxes = corner_boxes(inadmissible)
        checked = wall_nodes(inadmissible, self.ghost, boxes, *touch_cells(*self.path))
        self.walls = np.where(checked, np.cumsum(checked).reshape(checked.shape) - 1, -1).astype(np.int32)
        self.inadmissible = inadmissible
        self.durations = np.concatenate([f * steps for f in factors])  # column c drives control c % n for this long
        # every step, the short ones too (the factored nodes', see factor): one exact check per
        # control gives them all
        self.blocked = wall_steps(np.argwhere(checked).astype(np.int64), inadmissible, boxes, grid.x, grid.y, grid.theta,
                                  np.tile(car.control_set, (len(factors), 1)), self.durations, self.parts, *self.path,
                                  ghost_shrink_limit(grid, car), inward_offsets(car.vertices),
                                  *problem.geometry.motion_args)
        # a ghost none of whose steps counts stays an obstacle node; the others start unreached
        # and take only times (see the kernel)
        live = np.zeros(self.ghost.shape, bool)
        live[checked] = ~self.blocked[:, :-1].all(axis=1)
        self.ghost &= live
        self.fixed = inadmissible & ~self.ghost
        self.u = np.where(inadmissible, BIG, large)
        self.strict_from: int | None = None
        self._reached: list[int] = []
        self.rows = np.full(self.u.shape, -1, np.int32)
        self.corr = np.zeros((0, self.tables[0].shape[1] + 1))  # see factor
        self.u0 = np.zeros((1, 1, 1))  # the factored free-space times, where factoring

    def factor(self, problem, horizon: float) -> int:
        """Factor out the free-space time ``u0`` to the goal at the nodes not fixed where it is at
        most ``horizon``: they interpolate ``u - u0`` rather than ``u`` (see
        :func:`factor_corrections`) and try every step of ``STEPS``. For a goal set ``u0`` is the
        time to the nearest of its sampled poses (:func:`goal_targets`), singular where the
        set's time is, along its edge. Call once the initial values are in. Returns the number
        of such nodes."""
        if horizon <= 0:
            return 0
        car, grid = problem.car, self.grid
        if car.controls == "dubins":
            raise ValueError("the Dubins car's free-space time jumps (forward only): it cannot be factored out")
        targets = goal_targets(problem.goal)
        between = target_distances(targets, car.W, car.d)
        u0, target, which = free_times(self.fixed, grid.x, grid.y, grid.theta, targets, between, car.W, car.d, horizon)
        chosen = (u0 <= horizon) & ~self.fixed
        self.rows = np.where(chosen, np.cumsum(chosen).reshape(chosen.shape) - 1, -1).astype(np.int32)
        free_times_at_feet(u0, target, which, self.rows, self.walls, self.blocked, grid.x, grid.y, grid.theta, targets, between, car.W,
                           car.d, *self.tables)
        if not problem.goal.is_point:
            # Next to a goal set the seeded nodes hold less than the time to its sampled poses
            # (a denser sample, the controls held into it): there u0 is their value, so that u -
            # u0 vanishes at them as where a sampled pose's path seeds a node (else the factored
            # nodes beside them interpolate a jump: on a wide set, (0.05, 0.25) at 61 x 61 x 48,
            # a mean error of 4.3% against 0.41%).
            seeded = self.fixed & (self.u < u0)
            u0[seeded] = self.u[seeded]
        corr = factor_corrections(u0, target, which, self.rows, self.walls, self.blocked, self.cost, grid.x, grid.y, grid.theta, targets,
                                  car.W, car.d, *self.tables)
        # a last column: each node's lower bound, the free-space time to a point goal (to a goal
        # set's sampled poses it is not one: the set is larger)
        floor = u0[chosen] if problem.goal.is_point else np.zeros(int(chosen.sum()))
        self.corr = np.ascontiguousarray(np.concatenate([corr, floor[:, None]], axis=1))
        self.u0 = u0
        return int(chosen.sum())

    def node_views(self) -> tuple[np.ndarray, np.ndarray]:
        """``u`` and ``fixed`` laid out ``(theta, x, y)`` (the layout seeding writes in)."""
        return self.u, self.fixed

    def start(self) -> None:
        """Call once the initial values are in."""
        self.thin_mask &= ~self.fixed
        self.bits = step_bits(self.walls, self.blocked, self.rows, self.n_base)
        self.moving = np.zeros(self.u.shape, np.bool_)  # the nodes a strict pass moved by more than tol
        self.free_nodes = int((~self.fixed).sum())
        self.node_updates = 0

    def sweep(self, n: int) -> tuple[float, bool]:
        """Pass ``n``: its sup-norm change, and whether it may end the solve."""
        order = sweep_orders(self.grid, n, self.aligned)
        self.node_updates += self.free_nodes
        args = (self.u, self.fixed, self.cost, self.n_base, self.rows, self.corr, self.u0, self.walls, self.blocked, self.unreachable,
                *self.tables, *self.in_row, self.bits, *order, self.threads, self.moving)
        if self.strict_from is None:
            r = semi_lagrangian_sweep(*args, np.inf)
            self._reached.append(int(np.count_nonzero(self.u < self.unreachable)))
            if len(self._reached) > CYCLE and self._reached[-1] - self._reached[-1 - CYCLE] <= SETTLED_GROWTH * self.free_nodes:
                self.u[self.u >= self.unreachable] = BIG
                self.strict_from = n + 1
            return r, False
        # the nodes still moving, once they are few: loops of nodes leaning on each other
        self.moving.fill(False)
        r = semi_lagrangian_sweep(*args, self.tol)
        few = np.count_nonzero(self.moving) <= SLOW_FRACTION * self.free_nodes
        slow = np.argwhere(self.thin_mask | self.moving if few else self.thin_mask)
        if len(slow):
            self.node_updates += THIN_REPEATS * len(slow)
            r = max(r, semi_lagrangian_nodes(self.u, self.fixed, self.cost, self.n_base, self.rows, self.corr, self.u0, self.walls, self.blocked, self.unreachable, *self.tables, slow, THIN_REPEATS, self.tol))
        return r, True

    def theta_major(self) -> np.ndarray:
        """The values laid out ``(theta, x, y)``, ``inf`` where unreachable; finite at the ghosts
        the front reached (inadmissible nodes within a cell of admissible ones), so that poses
        next to walls interpolate."""
        u = self.u
        u[u >= self.unreachable] = np.inf
        return u

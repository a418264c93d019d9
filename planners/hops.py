"""Upper bounds carried through narrow passages: a clear free-space path to a seeded node.

Seeding (:mod:`planners.seeding`) gives a node its free-space time where the free path to the
goal is clear. Where the goal lies in a passage little wider than the car, such as a pocket
0.1 wide for a car 0.08 wide, the nodes outside find their free paths blocked, and the scheme
must carry the values in the passage out through its mouth, where the admissible poses form a
tube a few nodes wide in ``(y, theta)`` and every foot interpolates over corners the car cannot
reach: the values outside came out up to 17% above paths known (``benchmarks/bench_truth.py``),
and refining the grid twice over left 10%.

So before the passes, every admissible node not seeded takes ``t(s, g) + u(g)`` where that is
less, over the seeded nodes ``g`` next to an obstacle (the *gateways*) whose free-space time
``t(s, g)`` is at most ``horizon`` along a path checked clear: two collision-free paths one after
the other, so an upper bound on the node's value, which the passes improve on. The gateways are
the seeded nodes with an inadmissible neighbour that the walls alone would admit: they line the
passages, and through them the bound crosses the mouth without interpolating.

Each node searches the gateways best first: lower bounds (:func:`planners.reeds_shepp.free_time_bound`
plus ``u(g)``), then exact Reeds-Shepp times, then the check of the paths in the order of their
times; the first clear one is the least, unless a search or check budget (``HOP_SEARCHES``,
``HOP_CHECKS``) runs out first, which leaves a looser bound, never a wrong one.

:func:`planners.solve` runs this with ``hop_horizon > 0`` only (off by default): the values it
lowers near a passage's mouth are not consistent with the interpolated values around them, and
a greedy policy on them can stall there (``planners.solver.HOP_HORIZON``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .geometry import wall_clearance
from .reeds_shepp import free_time_bound, length_limit, reeds_shepp_ties, relative_pose
from .seeding import SEED_BLOCKS, SEED_CHUNK, free_path_time

# Per node at most this many paths checked and Reeds-Shepp times worked out: in the pocket, with
# no limit, the first clear path was the 4th checked at the median of the nodes lowered, the
# 35th at the 90th percentile, the 84th at most; with 16 checks the blocked starts read what no
# limit gives (1.000 / 1.008 / 1.020 of the kept paths), with 8 or 4 they do not (max 1.033,
# 1.085). Most checks go to nodes that find no clear path at all, behind an obstacle from every
# gateway.
HOP_CHECKS = 16
HOP_SEARCHES = 4 * HOP_CHECKS


@njit(cache=True)
def gateway_nodes(seeded, admissible, xg, yg, theta, bounds, footprint):
    """The seeded nodes (``(theta, x, y)`` layout, as ``admissible``) with an inadmissible
    neighbour along x, y or theta that the walls alone would admit: next to an obstacle."""
    nt, nx, ny = seeded.shape
    out = np.zeros(seeded.shape, np.bool_)
    for k in range(nt):
        for i in range(nx):
            for j in range(ny):
                if not (seeded[k, i, j] and admissible[k, i, j]):
                    continue
                for n in range(6):
                    kk, ii, jj = k, i, j
                    if n == 0:
                        ii -= 1
                    elif n == 1:
                        ii += 1
                    elif n == 2:
                        jj -= 1
                    elif n == 3:
                        jj += 1
                    elif n == 4:
                        kk = (k + nt - 1) % nt
                    else:
                        kk = (k + 1) % nt
                    if ii < 0 or ii >= nx or jj < 0 or jj >= ny or admissible[kk, ii, jj]:
                        continue
                    if wall_clearance(xg[ii], yg[jj], math.cos(theta[kk]), math.sin(theta[kk]), bounds, footprint) > 0.0:
                        out[k, i, j] = True
                        break
    return out


@njit(cache=True, inline="always")
def _swap(keys, ids, kinds, a, b):
    keys[a], keys[b] = keys[b], keys[a]
    ids[a], ids[b] = ids[b], ids[a]
    kinds[a], kinds[b] = kinds[b], kinds[a]


@njit(cache=True, inline="always")
def _sift_down(keys, ids, kinds, n, i):
    while True:
        left = 2 * i + 1
        if left >= n:
            return
        c = left + 1 if left + 1 < n and keys[left + 1] < keys[left] else left
        if keys[i] <= keys[c]:
            return
        _swap(keys, ids, kinds, i, c)
        i = c


@njit(cache=True, inline="always")
def _push(keys, ids, kinds, n, key, q, kind):
    """Add ``(key, q, kind)`` to the binary min-heap of the first ``n`` entries; its new size."""
    i = n
    keys[i], ids[i], kinds[i] = key, q, kind
    while i > 0:
        parent = (i - 1) >> 1
        if keys[parent] <= keys[i]:
            break
        _swap(keys, ids, kinds, parent, i)
        i = parent
    return n + 1


@njit(cache=True, inline="always")
def _pop(keys, ids, kinds, n):
    """The least entry of the heap and the heap's new size."""
    key, q, kind = keys[0], ids[0], kinds[0]
    n -= 1
    keys[0], ids[0], kinds[0] = keys[n], ids[n], kinds[n]
    _sift_down(keys, ids, kinds, n, 0)
    return key, q, kind, n


@njit(parallel=True, cache=True)
def seed_hops(u, admissible, xg, yg, theta, gk, gi, gj, gval, horizon, max_checks, max_searches, via, bounds, edges, footprint,
              radius, W, d, reach):
    """At every ``admissible`` node of ``u`` (both ``(theta, x, y)``) not seeded (``u`` at least
    1e3): the least of it and ``t(s, g) + gval[g]`` over the gateways ``g`` (nodes
    ``(gk, gi, gj)``) whose free-space time ``t`` from the node is at most ``horizon`` and whose
    free-space path is clear (see the module). ``via`` of ``u``'s shape (else of any other)
    receives the gateway each lowered node took. Returns the number of nodes lowered.

    The gateways are binned by their rear axle's cell (``horizon`` wide) and heading, so that a
    node looks only at the bins its rear axle and heading can reach within ``horizon``."""
    nt, nx, ny = u.shape
    m = gk.shape[0]
    record = via.shape == u.shape
    if m == 0:
        return 0
    rear_x = np.empty(m)
    rear_y = np.empty(m)
    for q in range(m):
        rear_x[q] = xg[gi[q]] - d * math.cos(theta[gk[q]])
        rear_y[q] = yg[gj[q]] - d * math.sin(theta[gk[q]])
    x0, y0 = xg[0] - d, yg[0] - d
    nbx = int((xg[-1] - xg[0] + 2 * d) / horizon) + 1
    nby = int((yg[-1] - yg[0] + 2 * d) / horizon) + 1
    bins = nt * nbx * nby
    bin_of = np.empty(m, np.int64)
    for q in range(m):
        bx = min(max(int((rear_x[q] - x0) / horizon), 0), nbx - 1)
        by = min(max(int((rear_y[q] - y0) / horizon), 0), nby - 1)
        bin_of[q] = (gk[q] * nbx + bx) * nby + by
    order = np.argsort(bin_of, kind="mergesort")
    first = np.zeros(bins + 1, np.int64)
    for q in range(m):
        first[bin_of[q] + 1] += 1
    for b in range(bins):
        first[b + 1] += first[b]
    # the heading bins a node can reach within the horizon (the heading turns at W at most)
    turn = min(int(math.ceil(W * horizon / (theta[1] - theta[0]))), nt // 2)
    # the gateways around each bin: a node with none passes at once
    around = np.zeros((nt, nbx, nby), np.int64)
    for k in range(nt):
        for bx in range(nbx):
            for by in range(nby):
                b = (k * nbx + bx) * nby + by
                count = first[b + 1] - first[b]
                if count == 0:
                    continue
                for dk in range(-turn, turn + 1):
                    for ex in range(max(bx - 1, 0), min(bx + 2, nbx)):
                        for ey in range(max(by - 1, 0), min(by + 2, nby)):
                            around[(k + dk) % nt, ex, ey] += count
    rows = nt * nx
    lowered = np.zeros(rows, np.int64)
    chunks = (rows + SEED_CHUNK - 1) // SEED_CHUNK
    for block in prange(SEED_BLOCKS):
        # a heap of lower bounds (kind 0) and exact times (kind 1), the least first
        keys = np.empty(m + 1)
        ids = np.empty(m + 1, np.int64)
        kinds = np.empty(m + 1, np.int8)
        for chunk in range(block, chunks, SEED_BLOCKS):
            for kk in range(chunk * SEED_CHUNK, min(rows, (chunk + 1) * SEED_CHUNK)):
                k = kk // nx
                i = kk % nx
                c, s = math.cos(theta[k]), math.sin(theta[k])
                for j in range(ny):
                    old = u[k, i, j]
                    if not admissible[k, i, j] or old < 1e3:
                        continue
                    ax, ay = xg[i] - d * c, yg[j] - d * s
                    bx = min(max(int((ax - x0) / horizon), 0), nbx - 1)
                    by = min(max(int((ay - y0) / horizon), 0), nby - 1)
                    if around[k, bx, by] == 0:
                        continue
                    n = 0
                    for dk in range(-turn, turn + 1):
                        kb = (k + dk) % nt
                        for ex in range(max(bx - 1, 0), min(bx + 2, nbx)):
                            for ey in range(max(by - 1, 0), min(by + 2, nby)):
                                b = (kb * nbx + ex) * nby + ey
                                for p in range(first[b], first[b + 1]):
                                    q = order[p]
                                    if math.hypot(rear_x[q] - ax, rear_y[q] - ay) > horizon:
                                        continue
                                    low = free_time_bound(xg[i], yg[j], c, s, theta[k], xg[gi[q]], yg[gj[q]], theta[gk[q]], W, d)
                                    if low <= horizon:
                                        keys[n], ids[n], kinds[n] = low + gval[q], q, 0
                                        n += 1
                    for h in range(n // 2 - 1, -1, -1):
                        _sift_down(keys, ids, kinds, n, h)
                    best = old
                    checks = 0
                    searches = 0
                    while n > 0 and checks < max_checks:
                        key, q, kind, n = _pop(keys, ids, kinds, n)
                        if key >= best:
                            break
                        gx, gy, gt = xg[gi[q]], yg[gj[q]], theta[gk[q]]
                        if kind == 0:
                            if searches == max_searches:
                                break
                            searches += 1
                            px, py, phi = relative_pose(xg[i], yg[j], theta[k], gx, gy, gt, W, d)
                            limit = min(horizon, best - gval[q])
                            t = reeds_shepp_ties(px, py, phi, length_limit(limit, W))[0] / W
                            if t <= limit:
                                n = _push(keys, ids, kinds, n, t + gval[q], q, 1)
                        else:
                            # every entry left is at least this one: the first clear path is the least
                            checks += 1
                            if free_path_time(xg[i], yg[j], theta[k], gx, gy, gt, False, horizon, bounds, edges, footprint, radius, W,
                                              d, reach)[1]:
                                best = key
                                if record:
                                    via[k, i, j] = q
                                break
                    if best < old:
                        u[k, i, j] = best
                        lowered[kk] += 1
    return lowered.sum()


def hop_values(problem, grid, mask: np.ndarray, u: np.ndarray, horizon: float, via: np.ndarray | None = None) -> int:
    """Lower the admissible nodes not seeded of ``u`` (``(theta, x, y)``, after seeding) to the
    clear paths through the gateways (see the module); ``mask`` is laid out ``(x, y, theta)``.
    ``via``, an int array of ``u``'s shape, receives the index into :func:`gateways` each lowered
    node took. Returns the number of nodes lowered."""
    if not horizon > 0:
        return 0
    gk, gi, gj = gateways(problem, grid, mask, u)
    admissible = np.ascontiguousarray(mask.transpose(2, 0, 1))
    motion = problem.geometry.motion_args
    out = np.zeros((1, 1, 1), np.int64) if via is None else via
    return int(seed_hops(u, admissible, grid.x, grid.y, grid.theta, gk, gi, gj, np.ascontiguousarray(u[gk, gi, gj]), float(horizon),
                         HOP_CHECKS, HOP_SEARCHES, out, *motion))


def gateways(problem, grid, mask: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The gateway nodes ``(k, i, j)`` of ``u`` (``(theta, x, y)``) after seeding: seeded, next to
    an obstacle (:func:`gateway_nodes`); ``mask`` is laid out ``(x, y, theta)``."""
    geometry = problem.geometry
    admissible = np.ascontiguousarray(mask.transpose(2, 0, 1))
    # seeded: below the scheme's UNREACHABLE (1e3), which the nodes not seeded start above
    return np.nonzero(gateway_nodes(u < 1e3, admissible, grid.x, grid.y, grid.theta, geometry.bounds, geometry.footprint))

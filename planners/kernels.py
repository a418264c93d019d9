"""Numba kernels: the sweeps, interpolation, and exact Reeds-Shepp / Dubins lengths.

Plain array code only. Value arrays here are laid out ``(theta, x, y)`` so that a sweep over one
heading slice reads memory in order. Unreachable and inadmissible nodes hold ``BIG``, a finite
sentinel: ``0 * BIG = 0`` where ``0 * inf`` would be ``nan``, and any positive interpolation weight
on it gives a value far above ``REACHABLE``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

BIG = 1e30
REACHABLE = 1e9  # values at or above this are unreachable
MIN_ADMISSIBLE_WEIGHT = 0.5  # semi-Lagrangian feet next to walls, see _interpolate_admissible
COLUMN_SWEEPS = 6  # at most, per visit of an (x, y) column in the paper's scheme
PI = math.pi
TWO_PI = 2.0 * math.pi

# ---------------------------------------------------------------------------------------------
# Sweeps. Each call is one Gauss-Seidel pass. Both updates are monotone (min with the previous
# value), so from a start above the solution every value read is an iterate at least the greatest
# solution below the start, and every order and interleaving converges to that same solution.
# The semi-Lagrangian pass runs in parallel over contiguous heading chunks, each reading its
# neighbour's edge slice as the neighbour writes it; the paper's pass over chunks of which no two
# are heading neighbours, so its result does not depend on the thread count at all.
# ---------------------------------------------------------------------------------------------


@njit(parallel=True, cache=True, fastmath=True)  # every value is finite (BIG, not inf)
def paper_sweep(u, fixed, active, awake, chunk_of, h, planar, wt, turn, sk, chunks, wake):
    """The paper's upwind update (with |A|/dx, |B|/dy), one pass over ``chunks``: rows
    ``(k0, k1, axis, outer, inner, chunk)``, each the heading slices ``k0 <= k < k1`` (modulo the
    number of headings), its sweep order (see :func:`_paper_chunk`) and its number, one thread
    each; no two may be heading neighbours. The outermost ``(x, y)`` nodes must be fixed: they are
    never visited. Returns the sup-norm change.

    Laid out ``(x, y, theta)``. The update of control ``c`` in slice ``k`` is
    ``h + sum_q planar[k, q, c] u[q] + wt[k, c] u[theta neighbour]`` over ``q = x-, x+, y-, y+``:
    the weights ``|A|/dx, |B|/dy, |C|/dtheta`` on the upwind neighbours divided by their sum
    (``h`` is 1 over that sum). Values are finite (``BIG`` marks inadmissible nodes), so
    ``0 * BIG = 0``; an update with ``BIG`` in its stencil is above ``REACHABLE`` and is not taken.

    ``active`` marks nodes a neighbour of which changed by more than ``wake`` since their last
    update (locking, after Bak, McLaughlin & Renzi 2010). The update is a weighted mean of the
    six axis neighbours plus a constant, so a node left asleep is off by at most ``wake`` per
    skipped change; with ``wake = 0`` no value changes at all. ``awake[chunk, i, j]`` says
    whether column ``(i, j)`` of a chunk may have a node active; ``chunk_of[k]`` is the chunk of
    heading ``k``.
    """
    n = chunks.shape[0]
    res = np.zeros(n)
    for r in prange(n):
        k0, k1, axis, outer, inner, chunk = chunks[r, 0], chunks[r, 1], chunks[r, 2], chunks[r, 3], chunks[r, 4], chunks[r, 5]
        res[r] = _paper_chunk(u, fixed, active, awake, chunk_of, h, planar, wt, turn, sk, k0, k1, axis, outer, inner,
                              chunk, wake)
    return res.max()


@njit(cache=True, fastmath=True)
def _paper_chunk(u, fixed, active, awake, chunk_of, h, planar, wt, turn, sk, k0, k1, axis, outer, inner, chunk, wake):
    """:func:`paper_sweep` on the heading slices ``k0 <= k < k1`` (one thread).

    Lines of ``(x, y)`` columns along axis ``1 - axis`` are taken in the ``outer`` direction
    (+-1) along ``axis``; each line is swept in the ``inner`` direction and then back. The
    headings of a chunk lie within 45 degrees of ``axis``, where the car's centre moves along
    ``axis`` one way, but to both sides of it: turning left and right in turn (as the scheme
    does to drive straight between grid headings) it moves across, back and forth, since the
    centre lies ahead of the rear axle. Sweeping each line both ways takes in both sides.

    Each column is swept in alternating heading directions until it settles (at most
    ``COLUMN_SWEEPS`` times), for the same reason along the heading. The x and y part of each
    control's update is computed once per column: no re-sweep of a column changes it.
    """
    nx, ny, nt = u.shape
    nc = h.shape[1]
    m = k1 - k0
    kidx = np.empty(m, np.int64)
    for kk in range(m):
        kidx[kk] = (k0 + kk) % nt
    below = kidx[0] - 1 if kidx[0] > 0 else nt - 1  # the heading neighbours of the chunk's ends
    above = kidx[m - 1] + 1 if kidx[m - 1] < nt - 1 else 0
    # the controls that do not turn, turn left (read theta+) and turn right (read theta-)
    straight_c = np.nonzero(turn == 0)[0]
    left_c = np.nonzero(turn > 0)[0]
    right_c = np.nonzero(turn < 0)[0]
    # this chunk's tables, control-major and contiguous along the heading
    hl = np.empty((nc, m))
    pl = np.empty((nc, 4, m))
    wl = np.empty((nc, m))
    for c in range(nc):
        for kk in range(m):
            hl[c, kk] = h[kidx[kk], c]
            wl[c, kk] = wt[kidx[kk], c]
            for q in range(4):
                pl[c, q, kk] = planar[kidx[kk], q, c]
    base = np.empty((nc, m))
    straight = np.empty(m)
    away = np.empty(m)
    col = np.empty(m + 2)  # the column, between the heading neighbours of its ends
    start = np.empty(m)
    fix = np.empty(m, np.bool_)
    act = np.empty(m, np.bool_)
    woke = np.empty(m, np.bool_)
    xm = np.empty(m)
    xp = np.empty(m)
    ym = np.empty(m)
    yp = np.empty(m)
    n_outer = nx if axis == 0 else ny
    n_inner = ny if axis == 0 else nx
    r = 0.0
    # the outermost nodes are never updated (the caller fixes them): interior lines and columns only
    lo, hi = 1, n_inner - 2
    for oo in range(n_outer - 2):
        o = 1 + oo if outer > 0 else n_outer - 2 - oo
        for qq in range(2 * (n_inner - 2)):
            forward = (qq < n_inner - 2) == (inner > 0)
            step = qq if qq < n_inner - 2 else qq - (n_inner - 2)
            q = lo + step if forward else hi - step
            i = o if axis == 0 else q
            j = q if axis == 0 else o
            if not awake[chunk, i, j]:
                continue
            for kk in range(m):
                k = kidx[kk]
                col[kk + 1] = u[i, j, k]
                start[kk] = col[kk + 1]
                fix[kk] = fixed[i, j, k]
                act[kk] = active[i, j, k]
                woke[kk] = False
                xm[kk] = u[i - 1, j, k]
                xp[kk] = u[i + 1, j, k]
                ym[kk] = u[i, j - 1, k]
                yp[kk] = u[i, j + 1, k]
            col[0] = u[i, j, below]
            col[m + 1] = u[i, j, above]
            for c in range(nc):
                for kk in range(m):
                    base[c, kk] = (hl[c, kk] + pl[c, 0, kk] * xm[kk] + pl[c, 1, kk] * xp[kk]
                                   + pl[c, 2, kk] * ym[kk] + pl[c, 3, kk] * yp[kk])
            straight[:] = BIG
            for c in straight_c:
                for kk in range(m):
                    straight[kk] = min(straight[kk], base[c, kk])
            direction = sk
            changed = True
            for _ in range(COLUMN_SWEEPS):
                if not changed:
                    break
                changed = False
                # Each update is the least of the controls turning away from the sweep (their
                # heading neighbour comes later, so is as it was: worked out for the whole
                # column at once) and of those turning towards it (read from the update just
                # made: the one link that is done node by node).
                ahead, behind = (left_c, right_c) if direction > 0 else (right_c, left_c)
                later = 2 if direction > 0 else 0  # where the heading neighbour turned to lies
                for kk in range(m):
                    away[kk] = min(col[kk + 1], straight[kk])
                for c in ahead:
                    for kk in range(m):
                        away[kk] = min(away[kk], base[c, kk] + wl[c, kk] * col[kk + later])
                previous = col[0] if direction > 0 else col[m + 1]
                for n in range(m):
                    kk = n if direction > 0 else m - 1 - n
                    old = col[kk + 1]
                    if fix[kk] or not act[kk]:
                        previous = old
                        continue
                    act[kk] = False
                    best = away[kk]
                    for c in behind:
                        best = min(best, base[c, kk] + wl[c, kk] * previous)
                    previous = old
                    if best < old:  # then below the large number, so a time or a mixture with it
                        col[kk + 1] = best
                        previous = best
                        diff = old - best
                        if diff > wake:
                            woke[kk] = True
                            if not ((kk == 0 or act[kk - 1]) and (kk == m - 1 or act[kk + 1])):
                                if kk > 0:
                                    act[kk - 1] = True
                                if kk < m - 1:
                                    act[kk + 1] = True
                                changed = True
                direction = -direction
            still = False
            any_woke = False
            for kk in range(m):
                k = kidx[kk]
                new = col[kk + 1]
                u[i, j, k] = new
                left_awake = act[kk] and not fix[kk]
                active[i, j, k] = left_awake
                still |= left_awake
                r = max(r, start[kk] - new)
                if woke[kk]:
                    any_woke = True
                    active[i - 1, j, k] = True
                    active[i + 1, j, k] = True
                    active[i, j - 1, k] = True
                    active[i, j + 1, k] = True
            awake[chunk, i, j] = still
            if any_woke:
                awake[chunk, i - 1, j] = True
                awake[chunk, i + 1, j] = True
                awake[chunk, i, j - 1] = True
                awake[chunk, i, j + 1] = True
            if woke[0]:
                active[i, j, below] = True
                awake[chunk_of[below], i, j] = True
            if woke[m - 1]:
                active[i, j, above] = True
                awake[chunk_of[above], i, j] = True
    return r


@njit(parallel=True, cache=True)
def theta_major(u, unreachable):
    """``u[i, j, k]`` laid out ``(theta, x, y)``, ``inf`` where it is ``unreachable`` or above."""
    nx, ny, nt = u.shape
    out = np.empty((nt, nx, ny))
    block = 16  # rows of u read together: each write is a run along y
    for i in prange(nx):
        for j0 in range(0, ny, block):
            j1 = min(j0 + block, ny)
            for k in range(nt):
                for j in range(j0, j1):
                    v = u[i, j, k]
                    out[k, i, j] = v if v < unreachable else np.inf
    return out


@njit(parallel=True, cache=True, fastmath=False)
def semi_lagrangian_sweep(u, fixed, cost, oi, oj, ok, wx, wy, wt, si, sj, sk, nchunks):
    """``u(s) = min_c [cost_c + I[u](Phi_c(s, tau))]`` with trilinear ``I``, one pass.

    The foot of the characteristic from node ``(k, i, j)`` under control ``c`` is the node offset
    ``(ok, oi, oj)[k, c]`` plus the fractions ``(wt, wx, wy)[k, c]`` of a cell: the exact flow is
    translation invariant, so these depend on the heading slice and the control only.
    """
    nt, nx, ny = u.shape
    res = np.zeros(nchunks)
    for ch in prange(nchunks):
        k0 = ch * nt // nchunks
        k1 = (ch + 1) * nt // nchunks
        r = 0.0
        for kk in range(k1 - k0):
            k = k0 + kk if sk > 0 else k1 - 1 - kk
            for ii in range(nx):
                i = ii if si[k] > 0 else nx - 1 - ii
                for jj in range(ny):
                    j = jj if sj[k] > 0 else ny - 1 - jj
                    if fixed[k, i, j]:
                        continue
                    old = u[k, i, j]
                    best = _semi_lagrangian_node(u, fixed, cost, oi, oj, ok, wx, wy, wt, k, i, j)
                    if best < old:
                        u[k, i, j] = best
                        diff = old - best if old < REACHABLE else np.inf
                        if diff > r:
                            r = diff
        res[ch] = r
    return res.max()


@njit(cache=True, fastmath=False)
def semi_lagrangian_nodes(u, fixed, cost, oi, oj, ok, wx, wy, wt, nodes, repeats, tol):
    """The update of :func:`semi_lagrangian_sweep` on the nodes ``(k, i, j)`` of ``nodes`` only,
    in turn, up to ``repeats`` times or until no value changes by more than ``tol``. Returns the
    largest total change of a node. For nodes coupled tightly to each other, such as those next
    to walls that interpolate over their admissible corners: a pass over all nodes moves such a
    loop only one step."""
    n = nodes.shape[0]
    start = np.empty(n)
    for q in range(n):
        start[q] = u[nodes[q, 0], nodes[q, 1], nodes[q, 2]]
    for _ in range(repeats):
        r = 0.0
        for q in range(n):
            k, i, j = nodes[q, 0], nodes[q, 1], nodes[q, 2]
            old = u[k, i, j]
            best = _semi_lagrangian_node(u, fixed, cost, oi, oj, ok, wx, wy, wt, k, i, j)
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


@njit(cache=True, fastmath=False, inline="always")  # inlined: a call per node costs 20% of a pass
def _semi_lagrangian_node(u, fixed, cost, oi, oj, ok, wx, wy, wt, k, i, j):
    """The least of ``u[k, i, j]`` and its semi-Lagrangian update."""
    nt, nx, ny = u.shape
    nc = oi.shape[1]
    old = u[k, i, j]
    full = BIG  # over the controls whose stencil is all reached
    fallback = BIG
    for c in range(nc):
        a0 = i + oi[k, c]
        b0 = j + oj[k, c]
        fx = wx[k, c]
        fy = wy[k, c]
        a1 = a0 + 1 if fx > 0.0 else a0
        b1 = b0 + 1 if fy > 0.0 else b0
        if a0 < 0 or a1 >= nx or b0 < 0 or b1 >= ny:
            continue
        t0 = k + ok[k, c]
        t0 = t0 % nt
        t1 = t0 + 1
        if t1 == nt:
            t1 = 0
        ft = wt[k, c]
        g0 = (1.0 - fx) * ((1.0 - fy) * u[t0, a0, b0] + fy * u[t0, a0, b1]) + fx * (
            (1.0 - fy) * u[t0, a1, b0] + fy * u[t0, a1, b1]
        )
        g1 = (1.0 - fx) * ((1.0 - fy) * u[t1, a0, b0] + fy * u[t1, a0, b1]) + fx * (
            (1.0 - fy) * u[t1, a1, b0] + fy * u[t1, a1, b1]
        )
        val = cost[c] + (1.0 - ft) * g0 + ft * g1
        if val < REACHABLE:
            full = min(full, val)
        elif full >= REACHABLE:
            # a corner with positive weight is unreached or inadmissible
            fallback = min(fallback, cost[c] + _interpolate_admissible(u, fixed, t0, t1, a0, a1, b0, b1, fx, fy, ft))
    # Where no control has a whole stencil of reached nodes (a front thinner than the stencil,
    # next to walls), the admissible corners alone.
    return min(old, full if full < REACHABLE else fallback)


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
def _interpolate_admissible(u, fixed, t0, t1, a0, a1, b0, b1, fx, fy, ft):
    """Trilinear interpolation over the admissible corners only, renormalised, where they carry
    at least ``MIN_ADMISSIBLE_WEIGHT`` (the foot is nearer free space than the obstacle); ``BIG``
    otherwise, and wherever an admissible corner is still unreached. Next to a wall the foot of a
    characteristic lies in free space while a corner lies inside the configuration-space
    obstacle; without this a front thinner than a cell could not advance and values next to
    walls would be pessimistic."""
    total = 0.0
    weight = 0.0
    for q in range(8):
        w = (fx if q & 1 else 1.0 - fx) * (fy if q & 2 else 1.0 - fy) * (ft if q & 4 else 1.0 - ft)
        if w == 0.0:
            continue
        t = t1 if q & 4 else t0
        a = a1 if q & 1 else a0
        b = b1 if q & 2 else b0
        v = u[t, a, b]
        if v >= REACHABLE:
            if not fixed[t, a, b]:
                return BIG  # admissible but unreached
            continue  # inadmissible
        total += w * v
        weight += w
    if weight < MIN_ADMISSIBLE_WEIGHT:
        return BIG
    return total / weight


@njit(cache=True)
def interpolate_point(u, x0, y0, dx, dy, dt, px, py, pt):
    """Trilinear interpolation of ``u[(theta, x, y)]`` at one point, periodic in theta.

    ``BIG`` outside the grid or where a corner with positive weight is unreachable.
    """
    nt, nx, ny = u.shape
    fx = (px - x0) / dx
    fy = (py - y0) / dy
    if not (fx >= 0.0 and fx <= nx - 1 and fy >= 0.0 and fy <= ny - 1 and np.isfinite(pt)):
        return BIG
    a0 = min(int(math.floor(fx)), nx - 2)
    b0 = min(int(math.floor(fy)), ny - 2)
    ax = fx - a0
    ay = fy - b0
    ft = (pt % TWO_PI) / dt
    t0 = int(math.floor(ft))
    at = ft - t0
    t0 = t0 % nt
    t1 = (t0 + 1) % nt
    v = 0.0
    for e in range(2):
        te = t0 if e == 0 else t1
        we = (1.0 - at) if e == 0 else at
        if we <= 0.0:
            continue
        for a in range(2):
            wa = (1.0 - ax) if a == 0 else ax
            if wa <= 0.0:
                continue
            for b in range(2):
                wb = (1.0 - ay) if b == 0 else ay
                if wb <= 0.0:
                    continue
                val = u[te, a0 + a, b0 + b]
                if val >= REACHABLE:
                    return BIG
                v += we * wa * wb * val
    return v


@njit(parallel=True, cache=True)
def interpolate(u, x0, y0, dx, dy, dt, px, py, pt):
    """:func:`interpolate_point` at many points."""
    n = px.shape[0]
    out = np.empty(n)
    for m in prange(n):
        out[m] = interpolate_point(u, x0, y0, dx, dy, dt, px[m], py[m], pt[m])
    return out


@njit(cache=True)
def flow_pose(x, y, theta, v, w, t, W, d):
    """Exact flow of one pose under a constant control (the scalar form of ``Car.flow``)."""
    rx = x - d * math.cos(theta)
    ry = y - d * math.sin(theta)
    rate = w * W
    theta1 = theta + rate * t
    if abs(rate) > 1e-12:
        rx += v / rate * (math.sin(theta1) - math.sin(theta))
        ry += v / rate * (math.cos(theta) - math.cos(theta1))
    else:
        rx += v * t * math.cos(theta)
        ry += v * t * math.sin(theta)
    return rx + d * math.cos(theta1), ry + d * math.sin(theta1), theta1


# ---------------------------------------------------------------------------------------------
# Reeds-Shepp paths of unit turning radius (after Reeds & Shepp 1990, in the form of OMPL's
# ReedsSheppStateSpace). A path is a word type (row of RS_WORDS) and up to five signed segment
# lengths: positive forward, negative backward. Segment letters: 0 none, 1 left, 2 straight, 3 right.
# ---------------------------------------------------------------------------------------------

RS_WORDS = np.array(
    [
        [1, 3, 1, 0, 0],
        [3, 1, 3, 0, 0],
        [1, 3, 1, 3, 0],
        [3, 1, 3, 1, 0],
        [1, 3, 2, 1, 0],
        [3, 1, 2, 3, 0],
        [1, 2, 3, 1, 0],
        [3, 2, 1, 3, 0],
        [1, 3, 2, 3, 0],
        [3, 1, 2, 1, 0],
        [3, 2, 3, 1, 0],
        [1, 2, 1, 3, 0],
        [1, 2, 3, 0, 0],
        [3, 2, 1, 0, 0],
        [1, 2, 1, 0, 0],
        [3, 2, 3, 0, 0],
        [1, 3, 2, 1, 3],
        [3, 1, 2, 3, 1],
    ],
    dtype=np.int64,
)
_ZERO = 10 * np.finfo(np.float64).eps
HALF_PI = 0.5 * math.pi


@njit(cache=True)
def _mod2pi(x):
    v = np.fmod(x, TWO_PI)
    if v < -PI:
        v += TWO_PI
    elif v > PI:
        v -= TWO_PI
    return v


@njit(cache=True)
def _tau_omega(u, v, xi, eta, phi):
    delta = _mod2pi(u - v)
    A = math.sin(u) - math.sin(delta)
    B = math.cos(u) - math.cos(delta) - 1.0
    t1 = math.atan2(eta * A - xi * B, xi * A + eta * B)
    t2 = 2.0 * (math.cos(delta) - math.cos(v) - math.cos(u)) + 3.0
    tau = _mod2pi(t1 + PI) if t2 < 0 else _mod2pi(t1)
    omega = _mod2pi(tau - u + v - phi)
    return tau, omega


@njit(cache=True)
def _LpSpLp(x, y, phi):
    xi = x - math.sin(phi)
    eta = y - 1.0 + math.cos(phi)
    u = math.hypot(xi, eta)
    t = math.atan2(eta, xi)
    if t >= -_ZERO:
        v = _mod2pi(phi - t)
        if v >= -_ZERO:
            return True, t, u, v
    return False, 0.0, 0.0, 0.0


@njit(cache=True)
def _LpSpRp(x, y, phi):
    xi = x + math.sin(phi)
    eta = y - 1.0 - math.cos(phi)
    u1 = xi * xi + eta * eta
    t1 = math.atan2(eta, xi)
    if u1 >= 4.0:
        u = math.sqrt(u1 - 4.0)
        theta = math.atan2(2.0, u)
        t = _mod2pi(t1 + theta)
        v = _mod2pi(t - phi)
        return t >= -_ZERO and v >= -_ZERO, t, u, v
    return False, 0.0, 0.0, 0.0


@njit(cache=True)
def _LpRmL(x, y, phi):
    xi = x - math.sin(phi)
    eta = y - 1.0 + math.cos(phi)
    u1 = math.hypot(xi, eta)
    theta = math.atan2(eta, xi)
    if u1 <= 4.0:
        u = -2.0 * math.asin(0.25 * u1)
        t = _mod2pi(theta + 0.5 * u + PI)
        v = _mod2pi(phi - t + u)
        return t >= -_ZERO and u <= _ZERO, t, u, v
    return False, 0.0, 0.0, 0.0


@njit(cache=True)
def _LpRupLumRm(x, y, phi):
    xi = x + math.sin(phi)
    eta = y - 1.0 - math.cos(phi)
    rho = 0.25 * (2.0 + math.sqrt(xi * xi + eta * eta))
    if rho <= 1.0:
        u = math.acos(rho)
        t, v = _tau_omega(u, -u, xi, eta, phi)
        return t >= -_ZERO and v <= _ZERO, t, u, v
    return False, 0.0, 0.0, 0.0


@njit(cache=True)
def _LpRumLumRp(x, y, phi):
    xi = x + math.sin(phi)
    eta = y - 1.0 - math.cos(phi)
    rho = (20.0 - xi * xi - eta * eta) / 16.0
    if rho >= 0.0 and rho <= 1.0:
        u = -math.acos(rho)
        if u >= -HALF_PI:
            t, v = _tau_omega(u, u, xi, eta, phi)
            return t >= -_ZERO and v >= -_ZERO, t, u, v
    return False, 0.0, 0.0, 0.0


@njit(cache=True)
def _LpRmSmLm(x, y, phi):
    xi = x - math.sin(phi)
    eta = y - 1.0 + math.cos(phi)
    rho = math.hypot(xi, eta)
    theta = math.atan2(eta, xi)
    if rho >= 2.0:
        r = math.sqrt(rho * rho - 4.0)
        u = 2.0 - r
        t = _mod2pi(theta + math.atan2(r, -2.0))
        v = _mod2pi(phi - HALF_PI - t)
        return t >= -_ZERO and u <= _ZERO and v <= _ZERO, t, u, v
    return False, 0.0, 0.0, 0.0


@njit(cache=True)
def _LpRmSmRm(x, y, phi):
    xi = x + math.sin(phi)
    eta = y - 1.0 - math.cos(phi)
    rho = math.hypot(-eta, xi)
    theta = math.atan2(xi, -eta)
    if rho >= 2.0:
        t = theta
        u = 2.0 - rho
        v = _mod2pi(t + HALF_PI - phi)
        return t >= -_ZERO and u <= _ZERO and v <= _ZERO, t, u, v
    return False, 0.0, 0.0, 0.0


@njit(cache=True)
def _LpRmSLmRp(x, y, phi):
    xi = x + math.sin(phi)
    eta = y - 1.0 - math.cos(phi)
    rho = math.hypot(xi, eta)
    if rho >= 2.0:
        u = 4.0 - math.sqrt(rho * rho - 4.0)
        if u <= _ZERO:
            t = _mod2pi(math.atan2((4.0 - u) * xi - 2.0 * eta, -2.0 * xi + (u - 4.0) * eta))
            v = _mod2pi(t - phi)
            return t >= -_ZERO and v >= -_ZERO, t, u, v
    return False, 0.0, 0.0, 0.0


@njit(cache=True)
def _rs_family(fam, x, y, phi, out):
    """Formula ``fam`` at ``(x, y, phi)``; writes the segment lengths, returns (ok, word)."""
    out[3] = 0.0
    out[4] = 0.0
    if fam == 0:
        ok, t, u, v = _LpSpLp(x, y, phi)
        out[0], out[1], out[2] = t, u, v
        return ok, 14
    if fam == 1:
        ok, t, u, v = _LpSpRp(x, y, phi)
        out[0], out[1], out[2] = t, u, v
        return ok, 12
    if fam == 2:
        ok, t, u, v = _LpRmL(x, y, phi)
        out[0], out[1], out[2] = t, u, v
        return ok, 0
    if fam == 3:
        ok, t, u, v = _LpRupLumRm(x, y, phi)
        out[0], out[1], out[2], out[3] = t, u, -u, v
        return ok, 2
    if fam == 4:
        ok, t, u, v = _LpRumLumRp(x, y, phi)
        out[0], out[1], out[2], out[3] = t, u, u, v
        return ok, 2
    if fam == 5:
        ok, t, u, v = _LpRmSmLm(x, y, phi)
        out[0], out[1], out[2], out[3] = t, -HALF_PI, u, v
        return ok, 4
    if fam == 6:
        ok, t, u, v = _LpRmSmRm(x, y, phi)
        out[0], out[1], out[2], out[3] = t, -HALF_PI, u, v
        return ok, 8
    if fam == 7:
        ok, t, u, v = _LpRmSLmRp(x, y, phi)
        out[0], out[1], out[2], out[3], out[4] = t, -HALF_PI, u, -HALF_PI, v
        return ok, 16
    # Families 8-10 are the "backwards" forms of 2, 5 and 6, read in reverse order.
    if fam == 8:
        ok, t, u, v = _LpRmL(x, y, phi)
        out[0], out[1], out[2] = v, u, t
        return ok, 0
    if fam == 9:
        ok, t, u, v = _LpRmSmLm(x, y, phi)
        out[0], out[1], out[2], out[3] = v, u, -HALF_PI, t
        return ok, 6
    ok, t, u, v = _LpRmSmRm(x, y, phi)
    out[0], out[1], out[2], out[3] = v, u, -HALF_PI, t
    return ok, 10


@njit(cache=True)
def reeds_shepp_path(x, y, phi):
    """Shortest unit-radius Reeds-Shepp path from the origin heading 0 to ``(x, y, phi)``.

    Returns ``(length, word, segments)`` with ``segments`` the five signed lengths.
    """
    best = np.inf
    word = -1
    seg = np.zeros(5)
    out = np.zeros(5)
    xb = x * math.cos(phi) + y * math.sin(phi)
    yb = x * math.sin(phi) - y * math.cos(phi)
    for fam in range(11):
        bx = xb if fam >= 8 else x
        by = yb if fam >= 8 else y
        # The pose, its time-flip (-x, y, -phi), its reflection (x, -y, -phi) and both:
        # a flip negates the lengths, a reflection swaps left and right (the next word).
        for sym in range(4):
            sx = -1.0 if sym == 1 or sym == 3 else 1.0
            sy = -1.0 if sym >= 2 else 1.0
            ok, w = _rs_family(fam, sx * bx, sy * by, sx * sy * phi, out)
            if not ok:
                continue
            L = abs(out[0]) + abs(out[1]) + abs(out[2]) + abs(out[3]) + abs(out[4])
            if L < best:
                best = L
                word = w + (1 if sy < 0 else 0)
                for q in range(5):
                    seg[q] = sx * out[q]
    return best, word, seg


@njit(parallel=True, cache=True)
def reeds_shepp_lengths(x, y, phi):
    """Vectorised unit-radius Reeds-Shepp lengths from the origin to relative poses."""
    n = x.shape[0]
    out = np.empty(n)
    for m in prange(n):
        L, _, _ = reeds_shepp_path(x[m], y[m], phi[m])
        out[m] = L
    return out


# ---------------------------------------------------------------------------------------------
# Dubins paths of unit turning radius (forward only). Words LSL, RSR, LSR, RSL, RLR, LRL.
# ---------------------------------------------------------------------------------------------

DUBINS_WORDS = np.array(
    [[1, 2, 1], [3, 2, 3], [1, 2, 3], [3, 2, 1], [3, 1, 3], [1, 3, 1]], dtype=np.int64
)


@njit(cache=True)
def _m2p(x):
    v = np.fmod(x, TWO_PI)
    return v + TWO_PI if v < 0 else v


@njit(cache=True)
def dubins_path(x, y, phi):
    """Shortest unit-radius Dubins path from the origin heading 0 to ``(x, y, phi)``.

    Returns ``(length, word, segments)`` with three non-negative segment lengths.
    """
    D = math.hypot(x, y)
    th = _m2p(math.atan2(y, x)) if D > 0 else 0.0
    a = _m2p(-th)
    b = _m2p(phi - th)
    d = D
    sa, sb, ca, cb = math.sin(a), math.sin(b), math.cos(a), math.cos(b)
    cab = math.cos(a - b)
    best = np.inf
    word = -1
    seg = np.zeros(3)
    for w in range(6):
        ok = True
        if w == 0:  # LSL
            tmp = 2.0 + d * d - 2.0 * cab + 2.0 * d * (sa - sb)
            if tmp < 0:
                ok = False
            else:
                q0 = math.atan2(cb - ca, d + sa - sb)
                t, p, q = _m2p(-a + q0), math.sqrt(tmp), _m2p(b - q0)
        elif w == 1:  # RSR
            tmp = 2.0 + d * d - 2.0 * cab + 2.0 * d * (sb - sa)
            if tmp < 0:
                ok = False
            else:
                q0 = math.atan2(ca - cb, d - sa + sb)
                t, p, q = _m2p(a - q0), math.sqrt(tmp), _m2p(-b + q0)
        elif w == 2:  # LSR
            tmp = -2.0 + d * d + 2.0 * cab + 2.0 * d * (sa + sb)
            if tmp < 0:
                ok = False
            else:
                p = math.sqrt(tmp)
                q0 = math.atan2(-ca - cb, d + sa + sb) - math.atan2(-2.0, p)
                t, q = _m2p(-a + q0), _m2p(-b + q0)
        elif w == 3:  # RSL
            tmp = d * d - 2.0 + 2.0 * cab - 2.0 * d * (sa + sb)
            if tmp < 0:
                ok = False
            else:
                p = math.sqrt(tmp)
                q0 = math.atan2(ca + cb, d - sa - sb) - math.atan2(2.0, p)
                t, q = _m2p(a - q0), _m2p(b - q0)
        elif w == 4:  # RLR
            tmp = (6.0 - d * d + 2.0 * cab + 2.0 * d * (sa - sb)) / 8.0
            if abs(tmp) > 1.0:
                ok = False
            else:
                p = _m2p(TWO_PI - math.acos(tmp))
                t = _m2p(a - math.atan2(ca - cb, d - sa + sb) + 0.5 * p)
                q = _m2p(a - b - t + p)
        else:  # LRL
            tmp = (6.0 - d * d + 2.0 * cab + 2.0 * d * (sb - sa)) / 8.0
            if abs(tmp) > 1.0:
                ok = False
            else:
                p = _m2p(TWO_PI - math.acos(tmp))
                t = _m2p(-a - math.atan2(ca - cb, d + sa - sb) + 0.5 * p)
                q = _m2p(b - a - t + p)
        if ok:
            L = t + p + q
            if L < best:
                best = L
                word = w
                seg[0], seg[1], seg[2] = t, p, q
    return best, word, seg


@njit(parallel=True, cache=True)
def dubins_lengths(x, y, phi):
    """Vectorised unit-radius Dubins lengths from the origin to relative poses."""
    n = x.shape[0]
    out = np.empty(n)
    for m in prange(n):
        L, _, _ = dubins_path(x[m], y[m], phi[m])
        out[m] = L
    return out

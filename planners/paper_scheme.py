"""The paper's scheme: its first-order upwind update, with the absolute values ``|A|/dx, |B|/dy``
that its printed formula drops, started from zero at the goal's nearest node and run as
written.

Admissible nodes start at a large number, and those that never get a stencil free of
inadmissible nodes keep it, as the paper's outermost nodes do. Laid out ``(x, y, theta)`` with
the heading innermost; a pass takes the headings in four quarters (see :func:`paper_pass`), in
parallel over chunks of which no two are heading neighbours, so the result does not depend on
the thread count at all, and every sweep order converges to the same values. It overestimates
the time (about +15% mean on 121 x 121 x 72) and converges slowly under refinement.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from .grid import Grid
from .interpolation import BIG, REACHABLE

COLUMN_SWEEPS = 6  # at most, per visit of an (x, y) column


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



def paper_pass(grid: Grid, n: int, threads: int) -> tuple[int, list[np.ndarray]]:
    """The heading direction of pass ``n`` and its two phases: arrays of chunks
    ``(k0, k1, axis, outer, inner, chunk)`` (see :func:`paper_sweep`), run one after the other.
    The chunks, numbered ``chunk``, are the same in every pass; only the directions change.

    The headings within 45 degrees of the x axis (0 and pi) are swept in lines along y taken
    along x, those within 45 degrees of the y axis in lines along x taken along y: a car with
    such a heading moves along that axis, one way forwards and the other in reverse. Even
    passes take the lines in the order that serves motion towards +x and +y, odd passes the
    other; the line and heading directions turn every second pass. Each quarter is cut into
    ``ceil(threads / 2)`` chunks, and the chunks take turns around the circle of headings
    between the two phases: no two chunks of a phase are heading neighbours, so the threads never
    touch each other's nodes, and 1 and 2 threads give the same numbers.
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


def upwind_tables(car, grid: Grid):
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


class PaperScheme:
    """The scheme's state for one solve: values and fixed nodes laid out ``(x, y, theta)``.

    Fixed nodes are never updated; nodes none of whose neighbours changed by more than
    ``wake = tol / 10`` since their last update sleep (locking, after Bak, McLaughlin & Renzi
    2010), and a pass that would end the solve is confirmed by one over every node.
    """

    name = "paper"
    tau = 0.0

    def __init__(self, car, grid: Grid, mask: np.ndarray, threads: int, tol: float, large: float, unreachable: float):
        self.grid = grid
        self.threads = threads
        self.tol = tol
        self.unreachable = unreachable
        self.tables = upwind_tables(car, grid)
        self.fixed = ~mask
        self.u = np.where(self.fixed, BIG, large)
        # The outermost nodes are never updated: they hold the car inside the domain.
        self.fixed[0, :, :] = self.fixed[-1, :, :] = self.fixed[:, 0, :] = self.fixed[:, -1, :] = True

    def node_views(self) -> tuple[np.ndarray, np.ndarray]:
        """``u`` and ``fixed`` laid out ``(theta, x, y)`` (views of the ``(x, y, theta)`` arrays)."""
        return self.u.transpose(2, 0, 1), self.fixed.transpose(2, 0, 1)

    def start(self) -> None:
        """Call once the initial values are in."""
        nx, ny, nt = self.grid.shape
        self.active = ~self.fixed  # fixed nodes are never updated: asleep until a neighbour wakes them
        chunks = np.concatenate(paper_pass(self.grid, 0, self.threads)[1])
        self.chunk_of = np.empty(nt, dtype=np.int64)
        for k0, k1, *_, chunk in chunks:
            self.chunk_of[np.arange(k0, k1) % nt] = chunk
        self.awake = np.ones((len(chunks), nx, ny), dtype=np.bool_)  # columns of a chunk with a node awake
        self.free_nodes = int((~self.fixed).sum())
        self.node_updates = 0

    def _pass(self, n: int) -> float:
        self.node_updates += self.free_nodes
        sk, phases = paper_pass(self.grid, n, self.threads)
        state = (self.u, self.fixed, self.active, self.awake, self.chunk_of, *self.tables, sk)
        return max(paper_sweep(*state, chunks, 0.1 * self.tol) for chunks in phases)

    def sweep(self, n: int) -> tuple[float, bool]:
        r = self._pass(n)
        if r < self.tol:
            # Confirm on every node: a node left asleep (below ``wake``) must not end the solve early.
            np.logical_not(self.fixed, out=self.active)
            self.awake[:] = True
            r = self._pass(n)
        return r, True

    def theta_major(self) -> np.ndarray:
        return theta_major(self.u, self.unreachable)

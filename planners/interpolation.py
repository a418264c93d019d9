"""Trilinear interpolation of values on the grid, periodic in the heading.

Value arrays are laid out ``(theta, x, y)`` so that a heading slice is contiguous. Unreachable
and inadmissible nodes hold ``BIG``, a finite sentinel: ``0 * BIG = 0`` where ``0 * inf`` would be
``nan``, and any positive interpolation weight on it gives a value far above ``REACHABLE``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

BIG = 1e30
REACHABLE = 1e9  # values at or above this are unreachable
TWO_PI = 2.0 * math.pi


@njit(cache=True, inline="always")
def _cell(shape, x0, y0, dx, dy, dt, px, py, pt):
    """The cell of the point: whether it lies inside the grid, its lower corner's indices ``a0,
    b0, t0`` and the point's fractions ``ax, ay, at`` of a cell (periodic in theta)."""
    nt, nx, ny = shape
    fx = (px - x0) / dx
    fy = (py - y0) / dy
    if not (fx >= 0.0 and fx <= nx - 1 and fy >= 0.0 and fy <= ny - 1 and np.isfinite(pt)):
        return False, 0, 0, 0, 0.0, 0.0, 0.0
    a0 = min(int(math.floor(fx)), nx - 2)
    b0 = min(int(math.floor(fy)), ny - 2)
    ft = (pt % TWO_PI) / dt
    t0 = int(math.floor(ft))
    return True, a0, b0, t0 % nt, fx - a0, fy - b0, ft - t0


@njit(cache=True)
def interpolate_point(u, x0, y0, dx, dy, dt, px, py, pt):
    """Trilinear interpolation of ``u[(theta, x, y)]`` at one point, periodic in theta.

    ``BIG`` outside the grid or where a corner with positive weight is unreachable.
    """
    nt = u.shape[0]
    inside, a0, b0, t0, ax, ay, at = _cell(u.shape, x0, y0, dx, dy, dt, px, py, pt)
    if not inside:
        return BIG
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


@njit(cache=True)
def least_corner(u, x0, y0, dx, dy, dt, px, py, pt):
    """The least reached value among the eight corners of the cell of ``(px, py, pt)`` (``BIG``
    where none is reached or the point lies outside the grid)."""
    nt = u.shape[0]
    inside, a0, b0, t0, _, _, _ = _cell(u.shape, x0, y0, dx, dy, dt, px, py, pt)
    if not inside:
        return BIG
    least = BIG
    for q in range(8):
        val = u[(t0 + 1) % nt if q & 4 else t0, a0 + (q & 1), b0 + ((q >> 1) & 1)]
        if val < least:
            least = val
    return least if least < REACHABLE else BIG


@njit(parallel=True, cache=True)
def interpolate(u, x0, y0, dx, dy, dt, px, py, pt):
    """:func:`interpolate_point` at many points."""
    n = px.shape[0]
    out = np.empty(n)
    for m in prange(n):
        out[m] = interpolate_point(u, x0, y0, dx, dy, dt, px[m], py[m], pt[m])
    return out


@njit(cache=True)
def interpolate_reached_point(u, x0, y0, dx, dy, dt, px, py, pt):
    """Trilinear interpolation over the reached corners alone, renormalised (``BIG`` where none
    is reached or outside the grid): for admissible poses within a cell of a wall, whose cell
    has corners the front never reached."""
    nt = u.shape[0]
    inside, a0, b0, t0, ax, ay, at = _cell(u.shape, x0, y0, dx, dy, dt, px, py, pt)
    if not inside:
        return BIG
    total = 0.0
    weight = 0.0
    for q in range(8):
        w = (ax if q & 1 else 1.0 - ax) * (ay if q & 2 else 1.0 - ay) * (at if q & 4 else 1.0 - at)
        val = u[(t0 + 1) % nt if q & 4 else t0, a0 + (q & 1), b0 + ((q >> 1) & 1)]
        if w > 0.0 and val < REACHABLE:
            total += w * val
            weight += w
    return total / weight if weight > 0.0 else BIG

"""The solver's time-to-go at a pose: the one rule by which the value function and the
environment read the values.

Trilinear interpolation of the nodes; within the lookahead step of a goal set the least of that
and the cost of holding one control into the set, collision-free (:func:`seeding.least_entry`:
the interpolation there mixes the set's zeros with the values beside it); ``inf`` where the
footprint collides; at an admissible pose whose cell has a corner the front never reached
(within a cell of a wall), the interpolation over the reached corners alone; ``inf`` where
nothing is reached.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from .geometry import collides
from .interpolation import REACHABLE, interpolate_point, interpolate_reached_point
from .seeding import least_entry, may_enter


@njit(cache=True, inline="always")  # inlined, the entry's test in place: a call with these arrays costs more than both tests
def value_at(x, y, theta, u, x0, y0, dx, dy, dt, goal, controls, cost, horizon, speed, turn, bounds, edges, footprint, radius, W, d,
             reach):
    """The interpolation of ``u`` (laid out ``(theta, x, y)`` on the grid ``x0, y0, dx, dy,
    dt``), or within ``horizon`` of the goal set (``goal``: its row) the cost of holding one
    control into it where that is less (:func:`seeding.least_entry`, which reads ``controls``,
    ``cost``, ``speed``, ``turn`` and the collision rule's arrays, ``Geometry.motion_args``);
    ``>= REACHABLE`` where neither reaches. No collision test: what the expert's lookahead reads
    at feet it has checked."""
    q = interpolate_point(u, x0, y0, dx, dy, dt, x, y, theta)
    if not may_enter(x, y, theta, goal, horizon, speed, turn):
        return q  # (least_entry's own first test: most feet lie beyond the set's reach)
    return min(q, least_entry(x, y, theta, goal, controls, cost, horizon, speed, turn, bounds, edges, footprint, radius, W, d, reach))


@njit(cache=True)
def time_to_go_clear(x, y, theta, u, x0, y0, dx, dy, dt, goal, controls, cost, horizon, speed, turn, bounds, edges, footprint, radius, W,
                     d, reach):
    """:func:`time_to_go_at` at a pose known to be clear (the end of a step checked exactly):
    :func:`value_at`, and where a corner is unreached the interpolation over the reached ones."""
    q = value_at(x, y, theta, u, x0, y0, dx, dy, dt, goal, controls, cost, horizon, speed, turn, bounds, edges, footprint, radius, W, d,
                 reach)
    if not q < REACHABLE:
        q = interpolate_reached_point(u, x0, y0, dx, dy, dt, x, y, theta)
    return q if q < REACHABLE else np.inf


@njit(cache=True)
def time_to_go_at(x, y, theta, u, x0, y0, dx, dy, dt, goal, controls, cost, horizon, speed, turn, bounds, edges, footprint, radius, W,
                  d, reach):
    """The time-to-go at one pose (see the module's docstring; the arguments as
    :func:`value_at`'s)."""
    if collides(x, y, theta, bounds, edges, footprint, radius):
        return np.inf
    return time_to_go_clear(x, y, theta, u, x0, y0, dx, dy, dt, goal, controls, cost, horizon, speed, turn, bounds, edges, footprint,
                            radius, W, d, reach)


@njit(parallel=True, cache=True)
def times_to_go(px, py, pt, check_collision, u, x0, y0, dx, dy, dt, goal, controls, cost, horizon, speed, turn, bounds, edges, footprint,
                radius, W, d, reach):
    """:func:`time_to_go_at` at each pose of the flat arrays ``px, py, pt``; without
    ``check_collision``, :func:`value_at` (``inf`` where it is ``>= REACHABLE``)."""
    out = np.empty(px.shape[0])
    for n in prange(px.shape[0]):
        if check_collision:
            out[n] = time_to_go_at(px[n], py[n], pt[n], u, x0, y0, dx, dy, dt, goal, controls, cost, horizon, speed, turn, bounds, edges,
                                   footprint, radius, W, d, reach)
        else:
            q = value_at(px[n], py[n], pt[n], u, x0, y0, dx, dy, dt, goal, controls, cost, horizon, speed, turn, bounds, edges, footprint,
                         radius, W, d, reach)
            out[n] = q if q < REACHABLE else np.inf
    return out

"""Exact values wherever they are proven: the free-space optimal path, when it is collision-free.

With no obstacles the optimal time is the Reeds-Shepp (or Dubins) length of the rear-axle poses;
obstacles only remove paths, so where the free-space optimal path from a node is collision-free
(checked exactly, by conservative advancement, see :mod:`planners.geometry`) its length is the
node's true time-to-go. Elsewhere it is a lower bound.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .geometry import collides, first_contact, flow_pose, paths_clear
from .goal import in_goal_set
from .reeds_shepp import (DUBINS_WORDS, N_CANDIDATES, RS_WORDS, TIE, TRIANGLE_SLACK, dubins_path, free_time_bound, least_open,
                          rear_axle_spread, reeds_shepp_candidate, reeds_shepp_ties, relative_pose, segment_control,
                          target_distances, tighten)

# A goal set is seeded from the quickest clear path to any of these poses (an upper bound within
# the sampling), kept fixed within SET_HORIZON of them.
SET_HORIZON = 0.2
SET_RING = 8  # sampled positions on the edge of the set, each at the least, middle and greatest heading
SET_SHRINK = 0.999  # the samples lie just inside the set
# Within SET_HORIZON, where the values stay fixed, the set's edge sampled densely (positions on
# the ring, headings from the least to the greatest), and every control's own way into the set:
# the 27 poses alone left nodes next to the pocket's goal up to 0.04 s (twice their time) above
# the time to a dense sample of the set.
SET_NEAR_RING = 24
SET_NEAR_HEADINGS = 9
# ... at the nodes whose time to the 27 poses is at most SET_HORIZON and this (the denser sample
# lowered none by more than 0.04 s next to the pocket's goal).
SET_NEAR_SLACK = 0.1
# The search along a control's motion for where it enters the set (see entry_time) advances at
# least this far per step: a graze of the set shorter than that may be missed, which leaves a
# looser bound, never a wrong one.
ENTRY_STEP = 1e-4
ENTRY_BISECTIONS = 40
# Poses sampled on a path before its exact check: one that collides proves the path blocked, at
# the cost of a clearance each, where the exact check of a blocked path near obstacles advances
# in many short steps before it meets the obstacle (most paths seeding tries in a parking slot).
PROBES = 7
# seed_clear_paths takes its rows in chunks of SEED_CHUNK consecutive rows, dealt out in turn to
# SEED_BLOCKS blocks: the rows within the horizon, which cost the most, lie together, and split
# into one contiguous range per thread (a parallel loop's default) one thread got most of them
# (the narrow spot's seeding ran 1.5 times as fast on two threads as on one, 1.9 times dealt out
# so). Consecutive rows keep the memory they read together; each row is worked out alone, so the
# values are the same to the bit on any number of threads.
SEED_CHUNK = 8
SEED_BLOCKS = 64

@njit(cache=True)
def _segment_clear(x, y, theta, letter, length, bounds, edges, footprint, radius, W, d, reach):
    """Whether one segment (a letter and a signed unit-radius length) from the pose is
    collision-free, and the pose where it ends."""
    if letter == 0 or abs(length) < 1e-12:
        return True, x, y, theta
    v, w, duration = segment_control(letter, length, W)
    if first_contact(x, y, theta, v, w, duration, bounds, edges, footprint, radius, W, d, reach) < np.inf:
        return False, x, y, theta
    x, y, theta = flow_pose(x, y, theta, v, w, duration, W, d)
    return True, x, y, theta


@njit(cache=True)
def _word_probe(x, y, theta, word, s0, s1, s2, s3, s4, bounds, edges, footprint, radius, W, d):
    """``False`` where a pose sampled on the Reeds-Shepp path collides (the path is blocked);
    ``True`` says nothing. The samples halve the path, then its halves, and so on (at 1/2, 1/4,
    3/4, 1/8, ...), so that an obstacle across it is met early."""
    segs = (s0, s1, s2, s3, s4)
    total = (abs(s0) + abs(s1) + abs(s2) + abs(s3) + abs(s4)) / W
    for p in range(1, PROBES + 1):
        # p-th fraction of the van der Corput sequence in base 2
        f, scale, q = 0.0, 0.5, p
        while q > 0:
            if q & 1:
                f += scale
            scale *= 0.5
            q >>= 1
        left = f * total
        px, py, pt = x, y, theta
        for n in range(5):
            letter, length = RS_WORDS[word, n], segs[n]
            if letter == 0 or abs(length) < 1e-12:
                continue
            v, w, duration = segment_control(letter, length, W)
            h = min(left, duration)
            px, py, pt = flow_pose(px, py, pt, v, w, h, W, d)
            left -= h
            if left <= 0.0:
                break
        if collides(px, py, pt, bounds, edges, footprint, radius):
            return False
    return True


@njit(cache=True)
def _word_clear(x, y, theta, word, s0, s1, s2, s3, s4, bounds, edges, footprint, radius, W, d, reach):
    """Whether the Reeds-Shepp path ``word`` with segment lengths ``s0..s4`` from the pose is
    collision-free (sampled first, see :func:`_word_probe`, then checked exactly)."""
    if edges.shape[0] > 0 and not _word_probe(x, y, theta, word, s0, s1, s2, s3, s4, bounds, edges, footprint, radius, W, d):
        return False
    ok, x, y, theta = _segment_clear(x, y, theta, RS_WORDS[word, 0], s0, bounds, edges, footprint, radius, W, d, reach)
    if ok:
        ok, x, y, theta = _segment_clear(x, y, theta, RS_WORDS[word, 1], s1, bounds, edges, footprint, radius, W, d, reach)
    if ok:
        ok, x, y, theta = _segment_clear(x, y, theta, RS_WORDS[word, 2], s2, bounds, edges, footprint, radius, W, d, reach)
    if ok:
        ok, x, y, theta = _segment_clear(x, y, theta, RS_WORDS[word, 3], s3, bounds, edges, footprint, radius, W, d, reach)
    if ok:
        ok, x, y, theta = _segment_clear(x, y, theta, RS_WORDS[word, 4], s4, bounds, edges, footprint, radius, W, d, reach)
    return ok


@njit(cache=True, inline="always")
def _proven_clear(x, y, theta, px, py, L, bounds, edges, W, d, reach):
    """Whether every path from the pose to the relative rear-axle pose ``(px, py)`` (as
    :func:`planners.reeds_shepp.relative_pose` gives it) of unit-radius length ``L`` is clear
    by :func:`planners.geometry.paths_clear`: far from walls and obstacles most paths are, and
    need no exact check."""
    c, s = math.cos(theta), math.sin(theta)
    ax, ay = x - d * c, y - d * s
    return paths_clear(ax, ay, ax + (c * px - s * py) / W, ay + (s * px + c * py) / W, (L + 1e-9) / W, bounds, edges, reach)


@njit(cache=True)
def shortest_clear(x, y, theta, px, py, phi, L, winner, word, s0, s1, s2, s3, s4, ties, bounds, edges, footprint, radius, W, d,
                   reach):
    """Which shortest Reeds-Shepp path from the pose is collision-free, given the search's
    answer for the relative pose ``(px, py, phi)`` (:func:`planners.reeds_shepp.reeds_shepp_ties`:
    length ``L``, winning candidate, its word and segments, the tie bits): the winner's path
    (``winner`` returned), else each other candidate as short (a mirror image, say, may be clear
    where it is not; the first clear one's index returned); -1 where none is."""
    if _proven_clear(x, y, theta, px, py, L, bounds, edges, W, d, reach):
        return winner  # the winner's exact check would find it clear
    if _word_clear(x, y, theta, word, s0, s1, s2, s3, s4, bounds, edges, footprint, radius, W, d, reach):
        return winner
    for index in range(N_CANDIDATES):
        if index == winner or not (ties >> index) & 1:
            continue
        ok, Lc, wc, c0, c1, c2, c3, c4 = reeds_shepp_candidate(px, py, phi, index, L + 2 * TIE)
        if ok and Lc <= L + TIE and not (wc == word and c0 == s0 and c1 == s1 and c2 == s2 and c3 == s3):
            if _word_clear(x, y, theta, wc, c0, c1, c2, c3, c4, bounds, edges, footprint, radius, W, d, reach):
                return index
    return -1


@njit(cache=True)
def free_path_time(x, y, theta, gx, gy, gtheta, dubins, horizon, bounds, edges, footprint, radius, W, d, reach):
    """The free-space optimal time from ``(x, y, theta)`` to the goal pose, and whether its path
    is collision-free: checked exactly where the time is at most ``horizon``, else ``False``;
    where the Reeds-Shepp time is longer than ``horizon`` it is not worked out (``inf``)."""
    px, py, phi = relative_pose(x, y, theta, gx, gy, gtheta, W, d)
    if math.hypot(px, py) > horizon * W:
        return np.inf, False  # the rear axle alone needs longer than that (a bound, not the time)
    if dubins:
        L, word, seg = dubins_path(px, py, phi)
        s0, s1, s2, s3, s4 = seg[0], seg[1], seg[2], 0.0, 0.0
        letters = DUBINS_WORDS[word]
        l0, l1, l2, l3, l4 = letters[0], letters[1], letters[2], 0, 0
    else:
        L, winner, word, s0, s1, s2, s3, s4, ties = reeds_shepp_ties(px, py, phi, horizon * W)
        time = L / W
        if not time <= horizon:
            return time, False
        return time, shortest_clear(x, y, theta, px, py, phi, L, winner, word, s0, s1, s2, s3, s4, ties, bounds, edges, footprint,
                                    radius, W, d, reach) >= 0
    time = L / W
    if not time <= horizon:
        return time, False
    if _proven_clear(x, y, theta, px, py, L, bounds, edges, W, d, reach):
        return time, True
    ok, x, y, theta = _segment_clear(x, y, theta, l0, s0, bounds, edges, footprint, radius, W, d, reach)
    if ok:
        ok, x, y, theta = _segment_clear(x, y, theta, l1, s1, bounds, edges, footprint, radius, W, d, reach)
    if ok:
        ok, x, y, theta = _segment_clear(x, y, theta, l2, s2, bounds, edges, footprint, radius, W, d, reach)
    if ok:
        ok, x, y, theta = _segment_clear(x, y, theta, l3, s3, bounds, edges, footprint, radius, W, d, reach)
    if ok:
        ok, x, y, theta = _segment_clear(x, y, theta, l4, s4, bounds, edges, footprint, radius, W, d, reach)
    return time, ok


@njit(parallel=True, cache=True)
def seed_clear_paths(u, fixed, xg, yg, theta, targets, between, horizon, fixed_within, dubins, bounds, edges, footprint,
                     radius, W, d, reach):
    """At every node not ``fixed`` (laid out ``(theta, x, y)``): the least free-space optimal
    time to a pose of ``targets`` (``(n, 3)``) that is at most ``horizon`` and whose path is
    collision-free. ``u`` becomes the least of itself and that time, and the node is ``fixed``
    where the time is at most ``fixed_within`` (``inf`` for a point goal, whose time it is; a
    target set's is an upper bound). Returns the number of such nodes.

    Targets best first, as :func:`planners.semi_lagrangian.free_times` does: each starts at a
    lower bound on its time (:func:`planners.reeds_shepp.free_time_bound`), and each time worked
    out bounds the others by the triangle inequality (``between``: the times between the
    targets, :func:`planners.reeds_shepp.target_distances`; ``inf`` for none); a target is
    searched, and its path checked, only while its bound is within the horizon and below the
    least clear time found, so the result is that of trying every target. A node is tried only
    where the rear axles' distance to the first target, less the farthest target's from it, is
    within the horizon: most nodes of a map lie far beyond it, and this costs them a few
    operations."""
    nt, nx, ny = u.shape
    m = targets.shape[0]
    rx0, ry0, spread = rear_axle_spread(targets, d)
    rows = nt * nx
    counts = np.zeros(rows, np.int64)
    chunks = (rows + SEED_CHUNK - 1) // SEED_CHUNK
    for block in prange(SEED_BLOCKS):
        for chunk in range(block, chunks, SEED_BLOCKS):
            for kk in range(chunk * SEED_CHUNK, min(rows, (chunk + 1) * SEED_CHUNK)):
                k = kk // nx
                i = kk % nx
                c, s = math.cos(theta[k]), math.sin(theta[k])
                low = np.empty(m)
                done = np.zeros(m, np.bool_)
                for j in range(ny):
                    if fixed[k, i, j]:
                        continue
                    if math.hypot(xg[i] - d * c - rx0, yg[j] - d * s - ry0) - spread > horizon + TRIANGLE_SLACK:
                        continue
                    for q in range(m):
                        low[q] = (free_time_bound(xg[i], yg[j], c, s, theta[k], targets[q, 0], targets[q, 1], targets[q, 2], W, d)
                                  - TRIANGLE_SLACK)
                        done[q] = False
                    best = np.inf
                    while True:
                        q, least = least_open(low, done)
                        limit = min(horizon, best)
                        if q < 0 or least > limit:
                            break
                        done[q] = True
                        t, clear = free_path_time(xg[i], yg[j], theta[k], targets[q, 0], targets[q, 1], targets[q, 2], dubins,
                                                  limit, bounds, edges, footprint, radius, W, d, reach)
                        if clear and t < best:
                            best = t
                        # where the search found no path within the limit, the limit bounds the time
                        tighten(low, done, between, q, t if t < np.inf else limit)
                    if best < np.inf:
                        if best < u[k, i, j]:
                            u[k, i, j] = best
                        fixed[k, i, j] = best <= fixed_within
                        counts[kk] += 1
    return counts.sum()


@njit(cache=True)
def entry_time(x, y, theta, v, w, goal, horizon, W, d):
    """The first time within ``horizon`` at which the constant control ``(v, w)`` takes the pose
    into the goal set ``goal`` (:attr:`Goal.row`), ``inf`` if it does not.

    Conservative advancement: the centre moves at ``hypot(v, d W w)`` and the heading at ``W |w|``,
    so the motion cannot enter the set before it has covered the centre's distance to the disc
    or the heading's to its interval, whichever is longer (and no step is shorter than
    ``ENTRY_STEP`` nor ends beyond ``horizon``, whose pose is tried last); once a pose is in,
    bisection between it and the pose before brings the time down to where the motion enters.
    Every time returned is one at which the pose is in the set."""
    rate = W * w
    speed = math.hypot(v, d * rate)
    t = 0.0
    before = 0.0
    while True:
        px, py, pt = flow_pose(x, y, theta, v, w, t, W, d)
        if in_goal_set(px, py, pt, goal):
            lo, hi = before, t
            for _ in range(ENTRY_BISECTIONS if t > 0.0 else 0):
                mid = 0.5 * (lo + hi)
                qx, qy, qt = flow_pose(x, y, theta, v, w, mid, W, d)
                if in_goal_set(qx, qy, qt, goal):
                    hi = mid
                else:
                    lo = mid
            return hi
        gap = math.hypot(px - goal[0], py - goal[1]) - goal[3]
        turn = abs((pt - goal[2] + math.pi) % (2.0 * math.pi) - math.pi) - goal[4]
        wait = 0.0
        if gap > 0.0:
            wait = gap / speed if speed > 0.0 else np.inf
        if turn > 0.0:
            wait = max(wait, turn / abs(rate) if rate != 0.0 else np.inf)
        if t >= horizon:
            return np.inf
        before = t
        t = min(t + max(wait, ENTRY_STEP), horizon)  # the horizon's own pose is tried last


@njit(cache=True)
def reach_limits(controls, W, d):
    """The fastest the centre moves and the heading turns under ``controls`` (for
    :func:`least_entry`)."""
    speed = 0.0
    turn = 0.0
    for c in range(controls.shape[0]):
        speed = max(speed, math.hypot(controls[c, 0], d * W * controls[c, 1]))
        turn = max(turn, W * abs(controls[c, 1]))
    return speed, turn


@njit(cache=True, inline="always")
def may_enter(x, y, theta, goal, horizon, speed, turn):
    """Whether a motion whose centre moves at most ``speed`` and whose heading turns at most
    ``turn`` can enter the goal set within ``horizon`` (never, for a set without volume)."""
    return (goal[3] > 0.0 and goal[4] > 0.0 and math.hypot(x - goal[0], y - goal[1]) - goal[3] <= speed * horizon
            and abs((theta - goal[2] + math.pi) % (2.0 * math.pi) - math.pi) - goal[4] <= turn * horizon)


@njit(cache=True)
def least_entry(x, y, theta, goal, controls, cost, horizon, speed, turn, bounds, edges, footprint, radius, W, d, reach):
    """The least cost (``cost``: each control's per unit time, 1 for time) of holding one control
    of ``controls`` until it takes the pose into the goal set, within ``horizon`` and with a
    collision-free motion (:func:`entry_time`), ``inf`` if none does or the goal is a single
    pose or heading (no motion enters a set without volume). An upper bound on the pose's value,
    and next to the set the value itself. ``speed, turn``: :func:`reach_limits` of the controls
    (poses farther from the set than they reach within ``horizon`` cost two tests)."""
    if not may_enter(x, y, theta, goal, horizon, speed, turn):
        return np.inf
    best = np.inf
    for c in range(controls.shape[0]):
        v, w = controls[c, 0], controls[c, 1]
        t = entry_time(x, y, theta, v, w, goal, min(horizon, best / cost[c]), W, d)
        if cost[c] * t < best and first_contact(x, y, theta, v, w, t, bounds, edges, footprint, radius, W, d, reach) == np.inf:
            best = cost[c] * t
    return best


@njit(parallel=True, cache=True)
def seed_entries(u, fixed, xg, yg, theta, goal, controls, horizon, bounds, edges, footprint, radius, W, d, reach):
    """At every node not ``fixed`` (laid out ``(theta, x, y)``): ``u`` becomes the least of
    itself and :func:`least_entry`. Next to the set that is its time-to-go, where the sampled
    poses of :func:`seed_clear_paths` ask for a turn to one of their headings. Returns the
    number of nodes whose value it lowered."""
    nt, nx, ny = u.shape
    speed, turn = reach_limits(controls, W, d)
    time = np.ones(controls.shape[0])  # the time-optimal problem's (seeding is not used with energy)
    counts = np.zeros(nt * nx, np.int64)
    for kk in prange(nt * nx):
        k = kk // nx
        i = kk % nx
        if abs((theta[k] - goal[2] + math.pi) % (2.0 * math.pi) - math.pi) - goal[4] > turn * horizon:
            continue
        for j in range(ny):
            if fixed[k, i, j]:
                continue
            best = least_entry(xg[i], yg[j], theta[k], goal, controls, time, horizon, speed, turn, bounds, edges, footprint, radius, W, d,
                               reach)
            if best < u[k, i, j]:
                u[k, i, j] = best
                counts[kk] += 1
    return counts.sum()


def initial_values(problem, grid, mask: np.ndarray, u: np.ndarray, fixed: np.ndarray, horizon: float) -> int:
    """Zero on the target set, and the exact free-space time wherever it is proven (a
    collision-free free-space path, of at most ``horizon``); for a target set the least such
    time to its sampled poses (centre and ring, at three headings), and within ``SET_HORIZON``
    to a denser sample of its edge and along each control into it (:func:`seed_entries`), kept
    fixed within ``SET_HORIZON`` and an upper bound for the scheme to improve on beyond.

    ``u`` and ``fixed`` are laid out ``(theta, x, y)`` (views of either scheme's arrays),
    ``mask`` ``(x, y, theta)``. Returns the number of nodes seeded from a free-space path.
    """
    goal, car = problem.goal, problem.car
    x, y, theta = grid.x[:, None, None], grid.y[None, :, None], grid.theta[None, None, :]
    target = np.nonzero((goal.contains(x, y, theta) & mask).transpose(2, 0, 1))
    u[target] = 0.0
    fixed[target] = True
    unseeded = u >= 1e3
    seeded = 0
    if horizon > 0:
        dubins = car.controls == "dubins"
        args = (dubins, *problem.geometry.motion_args)
        if goal.is_point:
            seeded = int(seed_clear_paths(u, fixed, grid.x, grid.y, grid.theta, goal.pose[None, :], np.zeros((1, 1)), float(horizon),
                                          np.inf, *args))
        else:
            # A set: the quickest clear path to any of its sampled poses, an upper bound (0.3% on
            # the maps' (0.02, 0.1) sets; looser for wide ones, whose headings the samples do
            # not cover), kept fixed within SET_HORIZON: the feet between the set's nodes (zero)
            # and those outside would interpolate across its edge. Beyond, a start the scheme
            # may improve on: the time to the centre alone left the parking slot's start 4.5%
            # high, the sampled poses 0.3%.
            near = min(float(horizon), SET_HORIZON)
            for dense in (False, True):
                targets = np.ascontiguousarray(goal.samples(n_ring=SET_NEAR_RING, shrink=SET_SHRINK, n_heading=SET_NEAR_HEADINGS) if dense
                                               else goal.samples(n_ring=SET_RING, shrink=SET_SHRINK))
                # (Dubins times are not symmetric: no bounds between its targets)
                between = np.full((len(targets), len(targets)), np.inf) if dubins else target_distances(targets, car.W, car.d)
                # none fixed yet (-1): the denser sample and the entries may lower them still; the
                # denser sample only where the sparse one is within SET_NEAR_SLACK of the horizon
                skip = fixed | (u > near + SET_NEAR_SLACK) if dense else fixed.copy()
                seed_clear_paths(u, skip, grid.x, grid.y, grid.theta, targets, between, near if dense else float(horizon), -1.0, *args)
            seed_entries(u, fixed, grid.x, grid.y, grid.theta, goal.row, np.ascontiguousarray(car.control_set, dtype=float), near,
                         *problem.geometry.motion_args)
            fixed |= u <= SET_HORIZON
            seeded = int(np.count_nonzero(unseeded & (u < 1e3)))
    if not (u < 1e3).any():
        # A point goal between nodes and nothing seeded: zero at its nearest node, as the paper does.
        i, j, k = grid.nearest(goal.x, goal.y, goal.theta)
        if not mask[i, j, k]:
            raise ValueError(
                f"the grid node nearest the goal ({goal.x}, {goal.y}, {goal.theta}) is inadmissible; "
                "refine the grid or move the goal"
            )
        u[k, i, j] = 0.0
        fixed[k, i, j] = True
    return seeded

"""The optimal policy on a solved value function, in numba: one pose or a batch at once.

Two regimes, as :class:`agents.expert.HJExpert` documents them:

* **Near the goal** (free-space time within ``handover``): if the exact free-space manoeuvre to
  one of the goal set's sampled poses is collision-free, it is optimal, and the control is the
  candidate whose step ends in the goal set, or else leaves the least exact time to that pose
  with a collision-free manoeuvre after it. The candidates are what an optimal control can be:
  the corners and edges of the control set (bang-bang), the manoeuvre's first segment scaled to
  end with the step, its average control over the step (where a switch falls inside it), and
  within two steps of the goal set also intermediate turning rates and the bang-bang controls at
  reduced speed (to end inside it). The search for that manoeuvre runs only where the value
  function allows a clear one within the hand-over, and checks none much quicker than the value
  (:func:`handover_floor`): a clear manoeuvre bounds the value by its time.
* **Elsewhere**: the lookahead minimiser on the value function, ``min_h [h c + u(flow(s, c,
  h))]`` over ``h = tau, 2 tau, 3 tau`` while each foot is clear, for each control ``c`` whose
  step is collision-free (the control set; beside obstacles, where a step may come within
  ``CONTACT``, also full speed at the turning rates between,
  :attr:`~planners.car.Car.step_controls`: the slot's mouth is entered aligned at rates the
  corners of the box miss), with hysteresis against reversing on near-ties, and never a step
  that ends where the car has been in its last few steps (within a quarter cell) while another is
  available: the exact reverse of the last step would undo it and, the policy being
  deterministic, repeat forever; on an interpolated value function the greedy choice can also
  dither in longer loops (in the narrow spot, left and right turns in turn for 90 steps).
  The lookahead holds a control for up to three scheme steps, the env for ``dt``: the step about
  to be chosen is valued again by ``dt`` plus the best lookahead among the clear steps of ``dt``
  from its end (:func:`onward_value`) where that exceeds its lookahead by more than
  ``TRAP_MARGIN`` steps, and the choice made again. Without it the car drove into a slot's mouth
  a few degrees off its axis, where only reversing is clear, and rocked there.

Every step considered is checked by the problem's collision rule (:mod:`planners.geometry`).
"""

from __future__ import annotations

import math
import platform

import numpy as np
from llvmlite import ir
from numba import njit, prange, types
from numba.core import cgutils
from numba.extending import intrinsic

from .geometry import CONTACT, collides, contact_from, flow_pose, obstacle_clearance, wall_clearance
from .goal import in_goal_set
from .interpolation import REACHABLE, least_corner
from .reeds_shepp import (DUBINS_WORDS, RS_WORDS, dubins_path, free_time, free_time_bound, length_limit, reeds_shepp_best,
                          reeds_shepp_ties, relative_pose, segment_control)
from .seeding import free_path_time, reach_limits, shortest_clear
from .time_to_go import value_at
from .value_function import LOOKAHEAD_STEPS, TRAP_MARGIN  # the same horizons and rule as ValueFunction's

# The hand-over's search runs where the value is at most this times the hand-over time: a value
# above it says no manoeuvre within the hand-over is clear, unless the value is that much too high.
HANDOVER_SLACK = 1.2
# ... and checks only the manoeuvres at least this times the value (one quicker than the value,
# unless it is that much too high, is blocked).
HANDOVER_FLOOR = 0.8
N_CHECKED = 5  # near the goal: the best candidates whose onward manoeuvre is checked
SPEEDS = (1.0, 0.75, 0.5, 0.25)  # reduced speeds of the bang-bang candidates near the goal


def exact_candidates(car) -> np.ndarray:
    """The fixed candidates near the goal: the car's :attr:`~planners.car.Car.step_controls` (the
    control set's corners and edges first, then full speed with the turning rates between), then
    for the box car, which may drive slower, the corners and edges at reduced speeds (for the last
    two steps into the goal set)."""
    parts = [car.step_controls]
    if car.controls == "box":
        base = car.control_set
        moving = base[np.any(base != 0, axis=1)]
        parts += [s * moving for s in SPEEDS[1:]]
    return np.concatenate(parts)


@njit(cache=True)
def _path_controls(x, y, theta, gx, gy, gtheta, dubins, W, d, dt):
    """The free-space manoeuvre's average control over its first ``dt``, its first segment's
    control scaled to end with the step (or the full control where the segment is longer), and
    that segment's duration."""
    px, py, phi = relative_pose(x, y, theta, gx, gy, gtheta, W, d)
    letters = np.zeros(5, dtype=np.int64)
    lengths = np.zeros(5)
    if dubins:
        _, word, seg = dubins_path(px, py, phi)
        for i in range(3):
            letters[i] = DUBINS_WORDS[word, i]
            lengths[i] = seg[i]
    else:
        _, word, s0, s1, s2, s3, s4 = reeds_shepp_best(px, py, phi)
        lengths[0], lengths[1], lengths[2], lengths[3], lengths[4] = s0, s1, s2, s3, s4
        for i in range(5):
            letters[i] = RS_WORDS[word, i]
    left = dt
    av, aw = 0.0, 0.0
    fv, fw, first = 0.0, 0.0, True
    first_duration = 0.0
    for i in range(5):
        if letters[i] == 0 or abs(lengths[i]) < 1e-12:
            continue
        v, w, duration = segment_control(letters[i], lengths[i], W)
        if first:
            scale = min(1.0, duration / dt)
            fv, fw, first = v * scale, w * scale, False
            first_duration = duration
        h = min(left, duration)
        av += v * h / dt
        aw += w * h / dt
        left -= h
        if left <= 0.0:
            break
    return av, aw, fv, fw, first_duration


@njit(cache=True)
def _lookahead(x, y, theta, v, w, rate, u, grid, tau, clear0, speed, goal, controls, cost, limits, bounds, edges, footprint, radius, W, d,
               reach):
    """``min_h [h rate + u(flow(s, c, h))]`` for control ``c = (v, w)`` of running cost ``rate``
    over the lookahead horizons while each foot is clear (``>= REACHABLE`` where no foot is reachable): a foot inside
    an obstacle would read the ghosts' values (see :mod:`planners.semi_lagrangian`); ``u`` at a
    foot as :func:`planners.time_to_go.value_at` gives it. ``clear0``: the pose's clearance;
    ``speed``: the body's under the control (see :func:`_body_speed`): a foot is clear without a
    check while they prove it."""
    best = np.inf
    for n in range(1, LOOKAHEAD_STEPS + 1):
        fx, fy, ft = flow_pose(x, y, theta, v, w, n * tau, W, d)
        if clear0 - speed * n * tau <= CONTACT and collides(fx, fy, ft, bounds, edges, footprint, radius):
            break
        q = value_at(fx, fy, ft, u, grid[0], grid[1], grid[2], grid[3], grid[4], goal, controls, cost, tau, limits[0], limits[1], bounds,
                     edges, footprint, radius, W, d, reach)
        if q < REACHABLE:
            best = min(best, n * tau * rate + q)
    return best if best < np.inf else 2.0 * REACHABLE


@njit(cache=True, inline="always")
def _rear_reach(footprint, d):
    """The farthest a point of the footprint lies from the rear axle (its farthest vertex)."""
    far = 0.0
    for q in range(footprint.shape[0]):
        far = max(far, math.hypot(footprint[q, 0] + d, footprint[q, 1]))
    return far


@njit(cache=True, inline="always")
def _body_speed(v, w, rear_reach, W):
    """The greatest speed of a point of the footprint under ``(v, w)``: the rear axle moves at
    ``|v|`` and the body turns about it at ``W |w|``, no point farther from it than
    ``rear_reach``. A pose of clearance ``c`` stays clear for ``(c - CONTACT) / speed``."""
    return abs(v) + W * abs(w) * rear_reach


@njit(cache=True, inline="always")
def _step_clear(x, y, theta, v, w, dt, wall_clear, obstacle_clear, rear_reach, bounds, edges, footprint, radius, W, d, reach):
    """Whether the step of ``dt`` under ``(v, w)`` is collision-free: proven by the pose's
    clearance (from the walls and from the obstacles, worked out once per pose) where the body
    cannot cover it in ``dt``, else checked exactly."""
    if min(wall_clear, obstacle_clear) - _body_speed(v, w, rear_reach, W) * dt > CONTACT:
        return True
    return contact_from(x, y, theta, v, w, dt, wall_clear, obstacle_clear, bounds, edges, footprint, radius, W, d, reach) == np.inf


@njit(cache=True)
def handover_target(x, y, theta, goal, targets, offsets, between, handover, floor, dubins, bounds, edges, footprint, radius, W, d,
                    reach):
    """The index of the quickest target within ``handover`` whose free-space manoeuvre is
    collision-free, its time, and whether the manoeuvre found clear is the search's winner (the
    one :func:`_path_controls` follows; else one that ties with it), or ``(-1, inf, False)``.
    Targets quicker than ``floor`` (see :func:`handover_floor`; 0 for none) are not checked.

    Best first, lazily: each target starts at a lower bound on its time, the larger of
    :func:`free_time_bound` and ``t(s, centre) - offsets[k]`` (the triangle inequality,
    ``offsets[k]`` being the time between the goal pose and target ``k``); its exact time is computed
    only when its bound is the least left, and it is checked for collisions only when its exact
    time is. Each exact time ``t_q`` bounds the others likewise, ``t_k >= t_q - between[q, k]``
    (``between[q, k]``: the time from target ``k`` to target ``q``). So the first target checked
    clear is the quickest clear one. Far from the goal a bound on the time to the centre rules
    every target out before any exact time.
    """
    m = targets.shape[0]
    c, s = math.cos(theta), math.sin(theta)
    if free_time_bound(x, y, c, s, theta, goal[0], goal[1], goal[2], W, d) - offsets.max() > handover:
        return -1, np.inf, False
    if dubins:
        t_centre = free_time(x, y, theta, goal[0], goal[1], goal[2], dubins, W, d)
    else:  # (a time beyond the limit is not worked out: inf)
        px, py, phi = relative_pose(x, y, theta, goal[0], goal[1], goal[2], W, d)
        t_centre = reeds_shepp_ties(px, py, phi, length_limit(handover + offsets.max(), W))[0] / W
    if t_centre - offsets.max() > handover:
        return -1, np.inf, False
    key = np.empty(m)
    exact = np.zeros(m, dtype=np.bool_)
    alive = np.ones(m, dtype=np.bool_)
    # each exact search's answer, for the collision check of its path (Reeds-Shepp only)
    found = np.empty((m, 10))
    winners = np.empty(m, np.int64)
    ties = np.empty(m, np.int64)
    for k in range(m):
        key[k] = max(free_time_bound(x, y, c, s, theta, targets[k, 0], targets[k, 1], targets[k, 2], W, d), t_centre - offsets[k])
        if key[k] > handover:
            alive[k] = False
    while True:
        best, low = -1, np.inf
        for k in range(m):
            if alive[k] and key[k] < low:
                best, low = k, key[k]
        if best < 0:
            return -1, np.inf, False
        if not exact[best]:
            if dubins:
                t = free_time(x, y, theta, targets[best, 0], targets[best, 1], targets[best, 2], dubins, W, d)
            else:
                px, py, phi = relative_pose(x, y, theta, targets[best, 0], targets[best, 1], targets[best, 2], W, d)
                # nothing beyond the hand-over is wanted (the search then spares most formulas)
                L, winners[best], word, s0, s1, s2, s3, s4, ties[best] = reeds_shepp_ties(px, py, phi, length_limit(handover, W))
                found[best, 0], found[best, 1], found[best, 2], found[best, 3] = px, py, phi, L
                found[best, 4], found[best, 5], found[best, 6], found[best, 7], found[best, 8], found[best, 9] = word, s0, s1, s2, s3, s4
                t = L / W
            key[best] = t
            exact[best] = True
            alive[best] = floor <= t <= handover  # below the floor: blocked, as the value says
            bound = t if t < np.inf else handover  # beyond the hand-over, it bounds the time
            for k in range(m):
                if alive[k] and not exact[k]:
                    key[k] = max(key[k], bound - between[best, k] - 1e-9)  # the slack: the formulas' rounding
                    alive[k] = key[k] <= handover
            continue
        if dubins:
            _, ok = free_path_time(x, y, theta, targets[best, 0], targets[best, 1], targets[best, 2], dubins, handover + 1e-9,
                                   bounds, edges, footprint, radius, W, d, reach)
            if ok:
                return best, key[best], True  # (a Dubins path has no ties)
        else:
            f = found[best]
            clear = shortest_clear(x, y, theta, f[0], f[1], f[2], f[3], winners[best], int(f[4]), f[5], f[6], f[7], f[8], f[9], ties[best],
                                   bounds, edges, footprint, radius, W, d, reach)
            if clear >= 0:
                return best, key[best], clear == winners[best]
        alive[best] = False


@njit(cache=True)
def handover_floor(u, grid, x, y, theta, handover):
    """Where the value function says the hand-over's search may find a clear manoeuvre, the least
    time one must take to be checked; -1 where the search need not run.

    A clear manoeuvre bounds the value by its time, so the search runs only where the least
    reached corner of the pose's cell (next to walls a corner may be unreached; none reached says
    nothing) is at most ``HANDOVER_SLACK`` times ``handover``, and checks only manoeuvres of at
    least ``HANDOVER_FLOOR`` times that value: in a parking slot most poses near the goal have
    every manoeuvre blocked, and the search would check them all in vain. Unless the value is
    that much too high the search finds what it finds without these bounds (a test checks that
    on the maps' expert episodes)."""
    least = least_corner(u, grid[0], grid[1], grid[2], grid[3], grid[4], x, y, theta)
    if not least < REACHABLE:
        return 0.0
    return HANDOVER_FLOOR * least if least <= HANDOVER_SLACK * handover else -1.0


@njit(cache=True, inline="always")
def _may_end_in_goal(x, y, theta, goal, dt, speed, turn):
    """Whether a step of ``dt`` can end in the goal set: the centre moves at most ``speed``,
    the heading at most ``turn``."""
    dtheta = (theta - goal[2] + math.pi) % (2.0 * math.pi) - math.pi
    return math.hypot(x - goal[0], y - goal[1]) <= goal[3] + speed * dt + 1e-9 and abs(dtheta) <= goal[4] + turn * dt + 1e-9


@njit(cache=True, inline="always")
def _visited(x, y, theta, recent, n_recent, grid):
    """Whether the pose lies within a quarter cell (``grid``: ``(x0, y0, dx, dy, dtheta)``) of
    one of the first ``n_recent`` rows of ``recent``."""
    for r in range(n_recent):
        dtheta = (theta - recent[r, 2] + math.pi) % (2.0 * math.pi) - math.pi
        if abs(x - recent[r, 0]) <= 0.25 * grid[2] and abs(y - recent[r, 1]) <= 0.25 * grid[3] and abs(dtheta) <= 0.25 * grid[4]:
            return True
    return False


@njit(cache=True)
def expert_control(x, y, theta, previous_v, previous_w, has_previous, recent, n_recent, u, grid, controls, cost, tau, hysteresis, dt,
                   goal, targets, offsets, between, handover, candidates, steps, step_cost, dubins, bounds, edges, footprint, radius, W, d,
                   reach):
    """The expert's control ``(v, omega)`` at one pose (see the module's docstring).

    ``previous_v, previous_w, has_previous``: the last action, if any; ``recent``: the poses
    the car was at in its last steps (the first ``n_recent`` rows of ``(k, 3)``).

    ``u``: the value function ``(theta, x, y)``; ``grid``: ``(x0, y0, dx, dy, dtheta)``;
    ``controls``, ``cost``: the control set and each control's running cost per unit time;
    ``tau``: the lookahead step; ``goal``: ``(x, y, theta, position_tol, heading_tol)``;
    ``targets``: the goal set's sampled poses, ``offsets`` the free-space time from the goal
    pose to each and ``between[q, k]`` from target ``k`` to target ``q``; ``handover``: 0 turns
    the exact regime off;
    ``candidates``: the fixed candidates near the goal; ``steps``, ``step_cost``: the car's
    :attr:`~planners.car.Car.step_controls` (the control set first) and their running costs, of
    which the lookahead weighs the control set's where the pose's clearance proves every step
    clear and all beside obstacles; the rest is the collision rule's.
    """
    cs, sn = math.cos(theta), math.sin(theta)
    wall_clear = wall_clearance(x, y, cs, sn, bounds, footprint)
    obstacle_clear = obstacle_clearance(x, y, cs, sn, edges, footprint, radius)
    clear0 = min(wall_clear, obstacle_clear)  # the pose's clearance (its sign and value where positive)
    rear_reach = _rear_reach(footprint, d)
    floor = handover_floor(u, grid, x, y, theta, handover) if handover > 0.0 else -1.0
    if floor >= 0.0:
        k, t_k, followed = handover_target(x, y, theta, goal, targets, offsets, between, handover, floor, dubins, bounds, edges, footprint,
                                           radius, W, d, reach)
        if k >= 0:
            gx, gy, gt = targets[k, 0], targets[k, 1], targets[k, 2]
            av, aw, fv, fw, first_duration = _path_controls(x, y, theta, gx, gy, gt, dubins, W, d, dt)
            vmax, wmax = np.abs(candidates[:, 0]).max(), np.abs(candidates[:, 1]).max()
            if first_duration >= dt and not _may_end_in_goal(x, y, theta, goal, dt, math.hypot(vmax, d * W * wmax), W * wmax):
                # The manoeuvre's first segment lasts the whole step and no step ends in the goal
                # set: no step leaves less than t_k - dt (each is a path of duration dt), and
                # this one does; it is taken where it and the manoeuvre after it are clear. Where
                # the manoeuvre checked clear is the one followed, both are parts of it.
                if followed:
                    return fv, fw
                if _step_clear(x, y, theta, fv, fw, dt, wall_clear, obstacle_clear, rear_reach, bounds, edges, footprint, radius,
                               W, d, reach):
                    ex1, ey1, et1 = flow_pose(x, y, theta, fv, fw, dt, W, d)
                    _, ok = free_path_time(ex1, ey1, et1, gx, gy, gt, dubins, np.inf, bounds, edges, footprint, radius, W, d, reach)
                    if ok:
                        return fv, fw
            # the finer candidates serve to end inside the goal set: only within two steps of it
            n = candidates.shape[0] if t_k <= 2.0 * dt else controls.shape[0]
            cv = np.empty(n + 2)
            cw = np.empty(n + 2)
            cv[:n], cw[:n] = candidates[:n, 0], candidates[:n, 1]
            cv[n], cw[n], cv[n + 1], cw[n + 1] = av, aw, fv, fw
            # The first clear step (in the candidates' order) that ends in the goal set; else the
            # N_CHECKED clear steps that leave the least exact time to the target (ties in the
            # candidates' order), the first with a clear manoeuvre after it. Best first: each
            # starts at a lower bound on its time, worked out exactly, and its step checked, only
            # when that is the least left (most candidates never are).
            left = np.full(n + 2, np.inf)
            exact = np.zeros(n + 2, np.bool_)
            ex = np.empty(n + 2)
            ey = np.empty(n + 2)
            et = np.empty(n + 2)
            for q in range(n + 2):
                ex[q], ey[q], et[q] = flow_pose(x, y, theta, cv[q], cw[q], dt, W, d)
                if in_goal_set(ex[q], ey[q], et[q], goal):
                    if _step_clear(x, y, theta, cv[q], cw[q], dt, wall_clear, obstacle_clear, rear_reach, bounds, edges, footprint, radius,
                                   W, d, reach):
                        return cv[q], cw[q]
                    continue
                left[q] = free_time_bound(ex[q], ey[q], math.cos(et[q]), math.sin(et[q]), et[q], gx, gy, gt, W, d) - 1e-9
            checked = 0
            while checked < N_CHECKED:
                q, least = -1, np.inf
                for p in range(n + 2):
                    if left[p] < least:
                        q, least = p, left[p]
                if q < 0:
                    break
                if not exact[q]:
                    left[q] = free_time(ex[q], ey[q], et[q], gx, gy, gt, dubins, W, d)
                    exact[q] = True
                    continue
                if not _step_clear(x, y, theta, cv[q], cw[q], dt, wall_clear, obstacle_clear, rear_reach, bounds, edges, footprint,
                                   radius, W, d, reach):
                    left[q] = np.inf
                    continue
                checked += 1
                _, ok = free_path_time(ex[q], ey[q], et[q], gx, gy, gt, dubins, np.inf, bounds, edges, footprint, radius, W, d, reach)
                if ok:
                    return cv[q], cw[q]
                left[q] = np.inf
    # The lookahead minimiser among the controls whose step is collision-free. The exact step
    # checks cost most (nearly every pose in a tight spot is within a step of an obstacle), so
    # the controls go best first and a step is checked only when its control could be chosen.
    # Beside obstacles a step's switching time decides whether the car fits (the narrow spot's
    # mouth leaves 8 degrees): there the turning rates between the control set's are weighed too.
    m = controls.shape[0] if clear0 - _fastest(steps, rear_reach, W) * dt > CONTACT else steps.shape[0]
    limits = reach_limits(controls, W, d)
    q = _lookaheads(x, y, theta, u, grid, tau, clear0, rear_reach, limits, goal, controls, cost, steps, step_cost, m, bounds, edges,
                    footprint, radius, W, d, reach)
    state = np.zeros(m, np.int8)  # 0: not checked, 1: clear, 2: collides
    weighed = np.zeros(m, np.bool_)  # whose step's end has been weighed (see onward_value)
    while True:
        order = np.argsort(q, kind="mergesort")  # stable: ties go to the lower index, as argmin's
        # the best clear step that does not go back to where the car has just been; the best
        # clear one if every clear step does (a loop is left out while another remains)
        best, first_back = -1, -1
        for n in range(m):
            c = order[n]
            if not q[c] < REACHABLE:
                break
            if not _checked_clear(state, c, x, y, theta, dt, wall_clear, obstacle_clear, rear_reach, steps, bounds, edges, footprint,
                                  radius, W, d, reach):
                continue
            ex1, ey1, et1 = flow_pose(x, y, theta, steps[c, 0], steps[c, 1], dt, W, d)
            if n_recent > 0 and _visited(ex1, ey1, et1, recent, n_recent, grid):
                if first_back < 0:
                    first_back = c
                continue
            best = c
            break
        # the step about to be chosen, unless its end leaves well above what its lookahead
        # promised: then it is valued by what its end leaves, and the choice made again
        pick = best if best >= 0 else first_back
        if pick < 0 or weighed[pick]:
            break
        weighed[pick] = True
        ex1, ey1, et1 = flow_pose(x, y, theta, steps[pick, 0], steps[pick, 1], dt, W, d)
        lead, bound = dt * step_cost[pick], q[pick] + TRAP_MARGIN * dt
        onward = lead + onward_value(ex1, ey1, et1, u, grid, controls, cost, steps, step_cost, tau, dt, goal, rear_reach, limits, bounds,
                                     edges, footprint, radius, W, d, reach, lead, bound, pick)
        if not onward > bound:
            break
        q[pick] = onward
    order = np.argsort(q, kind="mergesort")
    other = best >= 0
    if not other:
        best = first_back
    if best >= 0:
        direction = 0.0 if not has_previous else math.copysign(1.0, previous_v) if previous_v != 0.0 else 0.0
        if direction != 0.0 and np.sign(steps[best, 0]) != direction:
            # reversing costs no time here: keep the direction on a near-tie, so as not to dither
            for n in range(m):
                c = order[n]
                if not q[c] <= q[best] + hysteresis * tau:
                    break
                if np.sign(steps[c, 0]) != direction:
                    continue
                if not _checked_clear(state, c, x, y, theta, dt, wall_clear, obstacle_clear, rear_reach, steps, bounds, edges, footprint,
                                      radius, W, d, reach):
                    continue
                if other:
                    ex1, ey1, et1 = flow_pose(x, y, theta, steps[c, 0], steps[c, 1], dt, W, d)
                    if n_recent > 0 and _visited(ex1, ey1, et1, recent, n_recent, grid):
                        continue
                best = c
                break
        return steps[best, 0], steps[best, 1]
    # no foot reachable: the step that ends at the least time-to-go, else any clear one
    best, q_end, any_clear = -1, np.inf, -1
    for c in range(m):
        if _checked_clear(state, c, x, y, theta, dt, wall_clear, obstacle_clear, rear_reach, steps, bounds, edges, footprint, radius, W, d,
                          reach):
            if any_clear < 0:
                any_clear = c
            ex1, ey1, et1 = flow_pose(x, y, theta, steps[c, 0], steps[c, 1], dt, W, d)
            val = value_at(ex1, ey1, et1, u, grid[0], grid[1], grid[2], grid[3], grid[4], goal, controls, cost, tau, limits[0], limits[1],
                           bounds, edges, footprint, radius, W, d, reach)
            if val < q_end:
                best, q_end = c, val
    if any_clear < 0:
        return 0.0, 0.0  # every step collides: stand still
    if best < 0 or not q_end < REACHABLE:
        best = any_clear
    return steps[best, 0], steps[best, 1]


@njit(cache=True, inline="always")
def _fastest(steps, rear_reach, W):
    """The greatest speed of a point of the footprint under any of ``steps``."""
    fastest = 0.0
    for c in range(steps.shape[0]):
        fastest = max(fastest, _body_speed(steps[c, 0], steps[c, 1], rear_reach, W))
    return fastest


@njit(cache=True, inline="always")
def _lookaheads(x, y, theta, u, grid, tau, clear0, rear_reach, limits, goal, controls, cost, steps, step_cost, m, bounds, edges, footprint,
                radius, W, d, reach):
    """The :func:`_lookahead` of each of the first ``m`` of ``steps`` at a pose of clearance
    ``clear0`` (``controls``, ``cost``: the control set's, for the time-to-go near the goal)."""
    q = np.empty(m)
    for c in range(m):
        v, w = steps[c, 0], steps[c, 1]
        q[c] = _lookahead(x, y, theta, v, w, step_cost[c], u, grid, tau, clear0, _body_speed(v, w, rear_reach, W), goal, controls, cost,
                          limits, bounds, edges, footprint, radius, W, d, reach)
    return q


@njit(cache=True)
def onward_value(x, y, theta, u, grid, controls, cost, steps, step_cost, tau, dt, goal, rear_reach, limits, bounds, edges, footprint, radius,
                 W, d, reach, lead, bound, first):
    """The least lookahead value at a pose among the ``steps`` whose step of ``dt`` is clear
    (``inf`` if none is); ``-inf`` where the pose's clearance proves every such step clear, as
    then the lookahead's choice is one. The lookahead holds a control for a few scheme steps,
    the env for ``dt``: a control can look best at a pose from which the env's step leads only
    to a pose where every step but reversing collides. ``rear_reach``, ``limits``: the
    footprint's and the controls' constants, as :func:`expert_control` works them out.

    The caller asks only whether ``lead`` plus the value exceeds ``bound``: the steps are tried
    ``steps[first]`` first (the control that brought the car here, which mostly carries on),
    and the first clear one whose ``lead`` plus value does not is returned as it is, with no
    other lookahead worked out. Where every clear step's does, the value is the least."""
    cs, sn = math.cos(theta), math.sin(theta)
    wall_clear = wall_clearance(x, y, cs, sn, bounds, footprint)
    obstacle_clear = obstacle_clearance(x, y, cs, sn, edges, footprint, radius)
    clear0 = min(wall_clear, obstacle_clear)
    if clear0 - _fastest(steps, rear_reach, W) * dt > CONTACT:
        return -np.inf
    m = steps.shape[0]  # beside obstacles: every step, as expert_control weighs them there
    q = np.empty(m)
    state = np.zeros(m, np.int8)
    for n in range(m):
        c = first if n == 0 else n - 1 if n <= first else n  # first, then the rest in order
        v, w = steps[c, 0], steps[c, 1]
        q[c] = _lookahead(x, y, theta, v, w, step_cost[c], u, grid, tau, clear0, _body_speed(v, w, rear_reach, W), goal, controls, cost,
                          limits, bounds, edges, footprint, radius, W, d, reach)
        if q[c] < REACHABLE and not lead + q[c] > bound and _checked_clear(state, c, x, y, theta, dt, wall_clear, obstacle_clear,
                                                                          rear_reach, steps, bounds, edges, footprint, radius, W, d, reach):
            return q[c]
    ranked = np.argsort(q, kind="mergesort")
    for n in range(m):
        c = ranked[n]
        if not q[c] < REACHABLE:
            break
        if _checked_clear(state, c, x, y, theta, dt, wall_clear, obstacle_clear, rear_reach, steps, bounds, edges, footprint, radius, W, d,
                          reach):
            return q[c]
    return np.inf


@njit(cache=True, inline="always")
def _checked_clear(state, c, x, y, theta, dt, wall_clear, obstacle_clear, rear_reach, steps, bounds, edges, footprint, radius, W, d,
                   reach):
    """:func:`_step_clear` for ``steps[c]``, worked out once per pose (``state[c]``: 0 not yet,
    1 clear, 2 collides)."""
    if state[c] == 0:
        state[c] = 1 if _step_clear(x, y, theta, steps[c, 0], steps[c, 1], dt, wall_clear, obstacle_clear, rear_reach, bounds, edges,
                                    footprint, radius, W, d, reach) else 2
    return state[c] == 1


# x86's time-stamp counter is readable by any program; elsewhere LLVM's cycle counter may read a
# register the kernel keeps from user code (AArch64's PMCCNTR_EL0), so there rows count 0.
HAS_CYCLE_COUNTER = platform.machine().lower() in ("x86_64", "amd64", "i386", "i686", "x86")


@intrinsic
def _cycles(typingctx):
    """The processor's cycle counter (0 where :data:`HAS_CYCLE_COUNTER` is false): what a batch's
    rows cost, to order the next batch's rows by."""

    def codegen(context, builder, signature, args):
        if not HAS_CYCLE_COUNTER:
            return context.get_constant(types.int64, 0)
        counter = cgutils.get_or_insert_function(builder.module, ir.FunctionType(ir.IntType(64), []), "llvm.readcyclecounter")
        return builder.call(counter, [])

    return types.int64(), codegen


@intrinsic
def _take(typingctx, counter):
    """``counter[0]``, raised by one at once for every thread (an atomic fetch-and-add)."""

    def codegen(context, builder, signature, args):
        array = context.make_array(signature.args[0])(context, builder, args[0])
        first = cgutils.get_item_pointer(context, builder, signature.args[0], array, [context.get_constant(types.intp, 0)])
        return builder.atomic_rmw("add", first, context.get_constant(types.int64, 1), "seq_cst")

    return types.int64(counter), codegen


@njit(parallel=True, cache=True)
def expert_controls(states, goal_ids, previous_v, previous_w, has_previous, recent, n_recent, work, lanes, us, grid, controls, cost, tau,
                    hysteresis, dt, goals, targets, offsets, between, handovers, candidates, steps, step_cost, dubins, bounds, edges,
                    footprint, radius, W, d, reach):
    """:func:`expert_control` for each row of ``states`` ``(n, 3)``, in parallel, in one call for
    every goal: row ``i`` drives to goal ``g = goal_ids[i]``, whose value function is ``us[g]``
    (a typed list) and whose ``goal``, ``targets``, ``offsets``, ``between`` and ``handover``
    are ``goals[g]``, ``targets[g]``, ..., ``handovers[g]``; row ``i``'s recent poses are
    ``recent[i, :n_recent[i]]``; the rest the goals share. ``(n, 2)``.

    The ``lanes`` threads take the rows costliest first by ``work`` (processor cycles), each
    the next row not yet taken as soon as it is free, and each row's cost in this call then
    replaces its ``work``: a row costs from a few to hundreds of microseconds and a pose costs
    much what it did a step before, so the costly rows start first and the cheap ones fill in
    at the end, where an even split by count leaves one thread waiting on the other (in the
    parking slot's batches of 16, two threads ran 1.5 times as fast as one instead of twice).
    Each row is worked out alone, so the controls do not depend on which thread takes it."""
    n = states.shape[0]
    out = np.empty((n, 2))
    order = np.argsort(-work, kind="mergesort")
    taken = np.zeros(1, np.int64)
    for _ in prange(lanes):
        while True:
            q = _take(taken)
            if q >= n:
                break
            i = order[q]
            start = _cycles()
            g = goal_ids[i]
            v, w = expert_control(states[i, 0], states[i, 1], states[i, 2], previous_v[i], previous_w[i], has_previous[i], recent[i],
                                  n_recent[i], us[g], grid, controls, cost, tau, hysteresis, dt, goals[g], targets[g], offsets[g],
                                  between[g], handovers[g], candidates, steps, step_cost, dubins, bounds, edges, footprint, radius, W,
                                  d, reach)
            out[i, 0], out[i, 1] = v, w
            work[i] = _cycles() - start
    return out

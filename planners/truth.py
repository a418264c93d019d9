"""Independent upper bounds on the time-to-go: OMPL's asymptotically optimal planners over
rear-axle Reeds-Shepp states.

Any collision-free Reeds-Shepp path of the rear axle (turning radius ``1 / W``) is a feasible
motion of the box car at unit speed, so its length bounds the optimal time from above; the
free-space time bounds it from below. Each query runs in a process of its own that is killed
past its time (OMPL's AORRTC can overrun its limit), the found path is simplified, and then
checked again every ``check_step`` (1 mm) of OMPL's own interpolation with the footprint.
Needs the ``ompl`` package (``pip install hjcar[test]``). :func:`verified_time` checks any
other trajectory (the solver's own rollouts, say) the same way with shapely alone, so that a
path the planners miss still bounds the time-to-go. A path kept for later is the car's controls
as rows ``(v, omega, duration)`` (:func:`control_rows`; OMPL's paths come as such rows too), which
:func:`verified_rows_time` integrates from the start alone and checks again.
"""

from __future__ import annotations

import math
import multiprocessing as mp
from dataclasses import dataclass

import numpy as np
import shapely

from .exact import flow_rows, free_space_path
from .geometry import CONTACT, clearance
from .goal import Goal
from .problem import Problem

PLANNERS = ("AORRTC", "BITstar", "RRTstar")


@dataclass(frozen=True)
class PlannedPath:
    """A collision-free path found by OMPL: its length (time at unit speed), centre poses every
    ``check_step`` of it (``(n, 3)``), and the path as the car's controls, rows ``(v, omega,
    duration)`` from the start: the shortest Reeds-Shepp path between each two of the simplified
    path's states (where two such paths tie, not always the one OMPL followed, so check them with
    :func:`verified_rows_time` before use). ``length = inf`` and no states or rows where none
    was found."""

    length: float
    states: np.ndarray
    planner: str
    rows: np.ndarray


def goal_states(goal: Goal, n_ring: int = 32) -> np.ndarray:
    """Poses of the goal set for OMPL to aim at (the pose itself for a point goal): its centre
    and a ring just inside its radius, at the extreme and middle headings."""
    return goal.samples(n_ring=n_ring, shrink=0.95)


def _plan(problem: Problem, start, time_limit: float, planner: str, check_step: float, seed: int | None) -> tuple[float, np.ndarray, np.ndarray]:
    import ompl.base as ob
    import ompl.geometric as og
    import ompl.util as ou

    ou.setLogLevel(ou.LOG_NONE)
    if seed is not None:
        ou.RNG.setSeed(int(seed))
    car = problem.car
    space = ob.ReedsSheppStateSpace(1.0 / car.W)
    x0, x1, y0, y1 = problem.workspace.bounds
    bounds = ob.RealVectorBounds(2)
    bounds.setLow(0, x0 - car.d)
    bounds.setHigh(0, x1 + car.d)
    bounds.setLow(1, y0 - car.d)
    bounds.setHigh(1, y1 + car.d)
    space.setBounds(bounds)
    ss = og.SimpleSetup(space)

    def centre(state):
        th = state.getYaw()
        return state.getX() + car.d * math.cos(th), state.getY() + car.d * math.sin(th), th

    args = problem.geometry.args

    def valid(state):
        return clearance(*centre(state), *args) > CONTACT

    ss.setStateValidityChecker(valid)
    si = ss.getSpaceInformation()
    # OMPL checks motions at this fraction of the space's extent: about 2 mm here
    si.setStateValidityCheckingResolution(0.002 / space.getMaximumExtent())

    def rear(pose):
        s = space.allocState()
        rx, ry = car.rear_axle(pose[0], pose[1], pose[2])
        s.setX(float(rx))
        s.setY(float(ry))
        s.setYaw(float(pose[2]))
        return s

    ss.setStartState(rear(start))
    goals = ob.GoalStates(si)
    for pose in goal_states(problem.goal):
        if problem.admissible(*pose):
            goals.addState(rear(pose))
    ss.setGoal(goals)
    ss.setOptimizationObjective(ob.PathLengthOptimizationObjective(si))
    ss.setPlanner(getattr(og, planner)(si))
    solved = ss.solve(float(time_limit))
    if not solved or not ss.haveExactSolutionPath():
        return math.inf, np.zeros((0, 3)), np.zeros((0, 3))
    ss.simplifySolution(1.0)
    path = ss.getSolutionPath()
    length = float(path.length())
    waypoints = np.array([centre(path.getState(n)) for n in range(path.getStateCount())])
    path.interpolate(max(2, int(math.ceil(length / check_step)) + 1))
    states = np.array([centre(path.getState(n)) for n in range(path.getStateCount())])
    return length, states, waypoints


def _worker(conn, problem, start, time_limit, planner, check_step, seed):
    try:
        conn.send(_plan(problem, start, time_limit, planner, check_step, seed))
    except Exception as err:  # reported to the parent, which raises it
        conn.send(err)
    finally:
        conn.close()


def best_path(problem: Problem, start, time_limit: float = 2.0, planner: str = "AORRTC",
              check_step: float = 0.001, seed: int | None = 0, kill_after: float | None = None) -> PlannedPath:
    """The shortest collision-free path OMPL's ``planner`` finds from ``start`` (a centre pose)
    to the goal set within ``time_limit`` seconds, checked every ``check_step`` of its length.

    The query runs in a fresh process, killed after ``kill_after`` (default twice the limit
    plus 10 s); a killed query, or a path that fails the dense check, counts as none found.
    """
    if planner not in PLANNERS:
        raise ValueError(f"planner must be one of {PLANNERS}, got {planner!r}")
    ctx = mp.get_context("forkserver")  # a fresh, single-threaded process to fork from
    ctx.set_forkserver_preload(["planners", "ompl.geometric"])
    # a pipe, not a queue: a queue's named semaphores, left behind by a killed query, end each
    # run in resource-tracker warnings
    receive, send = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_worker, args=(send, problem, np.asarray(start, float), time_limit, planner, check_step, seed))
    proc.start()
    send.close()  # the query holds its own copy
    result = (math.inf, np.zeros((0, 3)), np.zeros((0, 3)))
    try:
        if receive.poll(2 * time_limit + 10 if kill_after is None else kill_after):
            result = receive.recv()
    except EOFError:  # the query died without an answer
        pass
    finally:
        receive.close()
        if proc.is_alive():
            proc.kill()
        proc.join()
    if isinstance(result, Exception):
        raise result
    length, states, waypoints = result
    if np.isfinite(length) and (problem.collides(states[:, 0], states[:, 1], states[:, 2]).any()):
        length, states, waypoints = math.inf, np.zeros((0, 3)), np.zeros((0, 3))
    waypoints = np.concatenate([np.asarray(start, float)[None], waypoints[1:]]) if len(waypoints) else waypoints
    rows = [free_space_path(problem.car, a, b) for a, b in zip(waypoints[:-1], waypoints[1:])]
    return PlannedPath(length=length, states=states, planner=planner, rows=merged_rows(np.concatenate(rows) if rows else np.zeros((0, 3))))


def verified_time(problem: Problem, states, controls, times, step: float = 0.001) -> float:
    """The duration of a trajectory (``states[n]`` at ``times[n]``, ``controls[n]`` from then on,
    as in a :class:`~planners.value_function.Rollout`) if it is a collision-free motion into the
    goal set, ``inf`` otherwise: an upper bound on the time-to-go from ``states[0]`` checked
    independently of the solver's collision rule. Each piece is re-integrated from its state so
    that no point of the footprint moves more than ``step`` between checks, must end on the next
    state, and every footprint is tested against the walls and obstacles with shapely."""
    car = problem.car
    states, controls, times = (np.asarray(a, dtype=float) for a in (states, controls, times))
    x0, x1, y0, y1 = problem.workspace.inner_bounds  # the walls and obstacles with the margin
    outside = shapely.Polygon([(x0 - 1, y0 - 1), (x1 + 1, y0 - 1), (x1 + 1, y1 + 1), (x0 - 1, y1 + 1)],
                              [[(x0, y0), (x1, y0), (x1, y1), (x0, y1)]])
    things = shapely.union_all([outside, problem.workspace.obstacle_union])
    if shapely.intersects(car.polygons_at(*states[0]), things):
        return math.inf
    for n in range(len(controls)):
        duration = times[n + 1] - times[n]
        v, w = controls[n]
        m = max(1, int(np.ceil((abs(v) + abs(w) * car.W * car.reach) * duration / step)))
        fine = car.flow(states[n], controls[n], duration * np.arange(1, m + 1) / m)
        gap = fine[-1] - states[n + 1]
        gap[2] = (gap[2] + np.pi) % (2 * np.pi) - np.pi
        if np.abs(gap).max() > 1e-9 or shapely.intersects(car.polygons_at(*fine.T), things).any():
            return math.inf
    goal, end = problem.goal, states[-1]
    if goal.is_point:  # the exact free-space path ends on the pose, up to rounding
        miss = end - goal.pose
        inside = np.hypot(*miss[:2]) < 1e-9 and abs((miss[2] + np.pi) % (2 * np.pi) - np.pi) < 1e-9
    else:
        inside = bool(goal.contains(float(end[0]), float(end[1]), float(end[2])))
    return float(times[-1]) if inside else math.inf


def merged_rows(rows) -> np.ndarray:
    """Control rows ``(v, omega, duration)`` with each run of one control merged into a row."""
    out: list[list[float]] = []
    for v, w, h in np.asarray(rows, float).reshape(-1, 3) + 0.0:  # + 0.0: no -0.0 controls
        if out and out[-1][0] == v and out[-1][1] == w:
            out[-1][2] += h
        else:
            out.append([float(v), float(w), float(h)])
    return np.array(out, dtype=float).reshape(-1, 3)


def control_rows(controls, times) -> np.ndarray:
    """A trajectory's controls (``controls[n]`` from ``times[n]`` to ``times[n + 1]``) as merged
    rows ``(v, omega, duration)``."""
    controls, steps = np.asarray(controls, float).reshape(-1, 2), np.diff(np.asarray(times, float))
    if len(steps) != len(controls):
        raise ValueError(f"times must have one entry more than controls, got {len(steps) + 1} and {len(controls)}")
    return merged_rows(np.column_stack([controls, steps]))


def verified_rows_time(problem: Problem, start, rows, step: float = 0.001) -> float:
    """:func:`verified_time` of the motion from ``start`` under control rows ``(v, omega,
    duration)``, each integrated exactly: its duration if it is collision-free into the goal
    set, ``inf`` otherwise."""
    start = np.asarray(start, dtype=float).reshape(3)
    states, controls, steps = flow_rows(problem.car, start, np.asarray(rows, float).reshape(-1, 3), np.inf)
    return verified_time(problem, np.concatenate([start[None], states]), controls, np.concatenate([[0.0], np.cumsum(steps)]), step)

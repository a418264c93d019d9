"""The solver against independent truth next to obstacles: OMPL's collision-free Reeds-Shepp
paths (upper bounds) and the free-space time (a lower bound, exact where its path is clear)."""

import numpy as np
import pytest
import shapely

from planners import Car, Goal, Grid, Problem, Workspace, free_space_path, free_space_time, solve
from planners.semi_lagrangian import BACKUP_STEPS
from planners.truth import best_path, control_rows, verified_rows_time, verified_time

pytest.importorskip("ompl")


@pytest.fixture(scope="module")
def parking():
    from hjenv.maps import load_map

    sc = load_map("parallel_parking")
    goal = Goal(*sc.goals[0], position_tol=0.02, heading_tol=0.1)
    problem = Problem(Car(), sc.workspace(), goal)
    vf = solve(problem.car, sc.grid((101, 101, 72)), goal=goal, workspace=problem.workspace, quiet=True)
    return problem, vf


def test_ompl_paths_are_collision_free_and_no_shorter_than_free_space(parking):
    problem, vf = parking
    start = np.array([0.64, 0.62, 0.0])  # the paper's start, beside the slot: it must reverse in
    found = best_path(problem, start, time_limit=2.0)
    assert np.isfinite(found.length)
    # independent of the collision rule that planned it: shapely on every millimetre
    polygons = problem.car.polygons_at(*found.states.T)
    assert not shapely.intersects(polygons, problem.workspace.obstacle_union).any()
    corners = problem.car.footprint_at(*found.states.T)
    assert (np.abs(corners) < 1.0).all()
    steps = np.hypot(*np.diff(found.states[:, :2], axis=0).T)
    assert steps.max() <= 1.1e-3
    lower = free_space_time(problem.car, start[None], problem.goal.samples(n_ring=64)).min()
    assert found.length >= lower - 1e-6
    # the same path as the car's controls: integrated exactly, shapely finds it clear into the
    # goal set at OMPL's length, and it reverses (forward alone cannot enter the slot)
    assert verified_rows_time(problem, start, found.rows) == pytest.approx(found.length, abs=1e-9)
    assert (found.rows[:, 0] < 0).any() and (found.rows[:, 0] > 0).any()
    assert (found.rows[1:, :2] != found.rows[:-1, :2]).any(axis=1).all()  # one row per run of a control
    # the solver's value lies between the two bounds (within its documented error)
    u = vf.time_to_go(*start)
    assert lower <= u <= 1.15 * found.length, (lower, u, found.length)


@pytest.fixture(scope="module")
def post_and_bar():
    """A post 0.05 behind the parked car's rear bumper and a bar above it."""
    car = Car()
    post = ((0.36, 0.49), (0.38, 0.49), (0.38, 0.51), (0.36, 0.51))
    bar = ((0.3, 0.59), (0.7, 0.59), (0.7, 0.61), (0.3, 0.61))
    workspace = Workspace(obstacles=(post, bar))
    problem = Problem(car, workspace, Goal(0.5, 0.5, 0.0))
    return problem, solve(car, Grid((101, 101, 72)), goal=(0.5, 0.5, 0.0), workspace=workspace, quiet=True)


def test_a_clear_free_path_is_the_exact_value_next_to_obstacles(post_and_bar):
    """Starts whose free-space path keeps clear of the post and the bar get exactly the
    Reeds-Shepp time, however near the obstacles are."""
    problem, vf = post_and_bar
    car, goal = problem.car, tuple(problem.goal.pose)
    rng = np.random.default_rng(0)
    clear, blocked = [], []
    while len(clear) < 40 or len(blocked) < 10:
        s = np.array([rng.uniform(0.0, 0.9), rng.uniform(0.1, 0.9), rng.uniform(-np.pi, np.pi)])
        if problem.collides(*s):
            continue
        t = float(free_space_time(car, s, np.array(goal)))
        if t > 0.5:
            continue
        (clear if problem.rows_clear(s, free_space_path(car, s, np.array(goal))) else blocked).append((s, t))
    rel = np.array([vf.time_to_go(*s) / t - 1 for s, t in clear[:40]])
    # between nodes the value is interpolated, some corners of a start's cell being blocked
    assert rel.mean() <= 0.005 and np.percentile(rel, 95) <= 0.015, (rel.mean(), np.percentile(rel, 95))
    assert rel.min() >= -0.005
    # blocked: never below the free-space time (it only loses paths)
    for s, t in blocked[:10]:
        assert vf.time_to_go(*s) >= t * (1 - 1e-3)


def test_verified_time_accepts_a_clear_path_into_the_goal_and_nothing_else(post_and_bar):
    """The independent check of a trajectory: the solver's rollout beside the post is accepted
    at its duration; the same trajectory is rejected once an obstacle lies on it, when a state
    does not follow from the one before, or when it stops short of the goal."""
    problem, vf = post_and_bar
    start = np.array([0.1581, 0.7905, 0.2605])
    ro = vf.rollout(start)
    assert ro.reached and not ro.collided
    assert verified_time(problem, ro.states, ro.controls, ro.times) == pytest.approx(ro.time, abs=1e-12)
    # a small block on the path at its middle state, missing the walls' edge
    x, y, _ = ro.states[len(ro.states) // 2]
    block = ((x - 0.005, y - 0.005), (x + 0.005, y - 0.005), (x + 0.005, y + 0.005), (x - 0.005, y + 0.005))
    blocked = Problem(problem.car, Workspace(obstacles=problem.workspace.obstacles + (block,)), problem.goal)
    assert verified_time(blocked, ro.states, ro.controls, ro.times) == np.inf
    moved = ro.states.copy()
    moved[len(moved) // 2, 0] += 1e-6
    assert verified_time(problem, moved, ro.controls, ro.times) == np.inf
    assert verified_time(problem, ro.states[:-1], ro.controls[:-1], ro.times[:-1]) == np.inf
    # as control rows from the start alone, re-integrated: the same duration, and the same
    # rejections when the block lies on it or a row stops short
    rows = control_rows(ro.controls, ro.times)
    assert len(rows) < len(ro.controls) and rows[:, 2].sum() == pytest.approx(ro.time, abs=1e-12)
    assert verified_rows_time(problem, start, rows) == pytest.approx(ro.time, abs=1e-9)
    assert verified_rows_time(blocked, start, rows) == np.inf
    short = rows.copy()
    short[-1, 2] *= 0.5
    assert verified_rows_time(problem, start, short) == np.inf


@pytest.mark.parametrize("start", [(0.1581, 0.7905, 0.2605), (0.0756, 0.7661, 1.8039)])
def test_starts_whose_free_path_the_post_or_bar_blocks_are_near_ompls_best_path(post_and_bar, start):
    """Where the free path is blocked the scheme alone decides, and the optimal path grazes the
    post or the bar: within 1.5% of the shortest collision-free path OMPL finds (an upper bound on
    the optimum; steps that graze an obstacle count, checked exactly), and never below the
    free-space time."""
    problem, vf = post_and_bar
    start = np.array(start)
    assert not problem.rows_clear(start, free_space_path(problem.car, start, problem.goal.pose))
    found = best_path(problem, start, time_limit=2.0, seed=0)
    u = vf.time_to_go(*start)
    lower = float(free_space_time(problem.car, start, problem.goal.pose))
    assert lower <= u <= 1.015 * found.length, (lower, u, found.length)


def test_no_path_through_a_thin_wall():
    """A wall 1 mm thick between the start and the goal: the rear axle (on the footprint's edge)
    must go round one of its ends, so the time is at least the shortest way round for a point;
    the values of the nodes inside the wall's shadow (ghosts included) must not leak through it."""
    car = Car()
    wall = ((-0.5, -0.0005), (0.5, -0.0005), (0.5, 0.0005), (-0.5, 0.0005))
    workspace = Workspace(obstacles=(wall,))
    goal = (0.0, 0.3, np.pi / 2)
    vf = solve(car, Grid((81, 81, 48)), goal=goal, workspace=workspace, quiet=True)
    rng = np.random.default_rng(1)
    starts = np.stack([rng.uniform(-0.3, 0.3, 200), rng.uniform(-0.6, -0.1, 200), rng.uniform(-np.pi, np.pi, 200)], -1)
    starts = starts[Problem(car, workspace, Goal(*goal)).admissible(*starts.T)]
    rx, ry = car.rear_axle(*starts[:, :2].T, starts[:, 2])
    gx, gy = car.rear_axle(goal[0], goal[1], goal[2])
    # each end of the wall, as a point the rear axle passes
    around = np.minimum(np.hypot(rx + 0.5, ry) + np.hypot(gx + 0.5, gy), np.hypot(rx - 0.5, ry) + np.hypot(gx - 0.5, gy))
    u = vf.time_to_go(*starts.T)
    assert np.isfinite(u).all() and len(u) > 150
    assert (u >= around).all(), (u / around).min()


@pytest.mark.slow  # a second solve of the scene
def test_one_step_backups_reach_the_same_nodes_from_above_and_stay_within_3_percent_of_ompl(post_and_bar):
    """``backup_steps=1`` (each control's step alone, without its multiples) takes
    candidates away from every update: it reaches the nodes the default reaches, its values lie
    above the default's (a few nodes in a corner of the box, where stencils lean on the walls,
    by milliseconds below: 4 of 637,000 on this grid), above the free-space time, within 3% of
    the shortest path OMPL finds where the post or the bar blocks the free path (the default's
    within 1.5%), and keep the exact time where the free path is clear."""
    problem, vf = post_and_bar
    car, goal = problem.car, tuple(problem.goal.pose)
    assert vf.info.extra["backup_steps"] == BACKUP_STEPS > 1
    single = solve(car, vf.grid, goal=goal, workspace=problem.workspace, quiet=True, backup_steps=1)
    assert single.info.extra["backup_steps"] == 1
    finite = np.isfinite(single.values)
    assert np.all(np.isfinite(vf.values[finite]))
    rise = vf.values[finite] - single.values[finite]
    assert np.count_nonzero(rise > 1e-9) <= 10 and rise.max() < 0.02, (np.count_nonzero(rise > 1e-9), rise.max())
    assert np.mean(rise < -1e-6) > 0.1  # and they do differ: not the same values
    for start in [(0.1581, 0.7905, 0.2605), (0.0756, 0.7661, 1.8039)]:
        start = np.array(start)
        found = best_path(problem, start, time_limit=2.0, seed=0)
        u = single.time_to_go(*start)
        lower = float(free_space_time(car, start, problem.goal.pose))
        assert lower <= u <= 1.03 * found.length, (lower, u, found.length)
    rng = np.random.default_rng(0)
    rel = []
    while len(rel) < 40:
        s = np.array([rng.uniform(-0.9, 0.9), rng.uniform(-0.9, 0.9), rng.uniform(-np.pi, np.pi)])
        if problem.admissible(*s) and problem.rows_clear(s, free_space_path(car, s, np.array(goal))):
            t = float(free_space_time(car, s, np.array(goal)))
            if t > 0.2:
                rel.append(single.time_to_go(*s) / t - 1)
    rel = np.array(rel)
    assert rel.mean() <= 0.005 and np.percentile(rel, 95) <= 0.015 and rel.min() >= -0.005, (rel.mean(), rel.min())

"""The solver against independent truth next to obstacles: OMPL's collision-free Reeds-Shepp
paths (upper bounds) and the free-space time (a lower bound, exact where its path is clear)."""

import numpy as np
import pytest
import shapely

from planners import Car, Goal, Grid, Problem, Workspace, free_space_path, free_space_time, solve
from planners.truth import best_path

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
    # the solver's value lies between the two bounds (within its documented error)
    u = vf.time_to_go(*start)
    assert lower <= u <= 1.15 * found.length, (lower, u, found.length)


def test_a_clear_free_path_is_the_exact_value_next_to_obstacles():
    """A post 0.05 behind the parked car's rear bumper and a bar above: starts whose free-space
    path keeps clear get exactly the Reeds-Shepp time, however near the obstacles are."""
    car = Car()
    goal = (0.5, 0.5, 0.0)
    post = ((0.36, 0.49), (0.38, 0.49), (0.38, 0.51), (0.36, 0.51))
    bar = ((0.3, 0.59), (0.7, 0.59), (0.7, 0.61), (0.3, 0.61))
    workspace = Workspace(obstacles=(post, bar))
    problem = Problem(car, workspace, Goal(*goal))
    vf = solve(car, Grid((101, 101, 72)), goal=goal, workspace=workspace, quiet=True)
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

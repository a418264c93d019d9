"""The paper's claims, checked on our solver, and the figures drawn from it."""

import numpy as np
import pytest

from agents import figures
from conftest import GOAL
from agents.figures import PAPER_STARTS
from planners import Car, Goal, Grid, solve


def test_free_space_paths_have_at_most_two_kinks(free_vf):
    for start in PAPER_STARTS.values():
        r = free_vf.rollout(start)
        assert r.reached and r.kinks <= 2


def test_parallel_parking_has_two_kinks(free_vf, car):
    r = free_vf.rollout((GOAL[0] + 2 * car.d, GOAL[1] + 3 * car.R, GOAL[2]))
    assert r.reached and not r.collided and r.kinks == 2


def _narrow_spot_rollouts(shape):
    import gymnasium as gym

    import hjenv  # noqa: F401

    env = gym.make("HJCarNarrowSpot-v0", grid_shape=shape)
    vf = env.unwrapped.value_function(0)
    assert vf.workspace.margin == 0.0  # no buffering: the real footprint in a spot 0.1 wide
    start = env.unwrapped.map.starts["aisle"]
    return vf, [vf.rollout(start, dt=dt) for dt in (0.01, 0.005)]


@pytest.mark.parametrize("shape", [(81, 76, 72), pytest.param((121, 114, 192), marks=pytest.mark.slow)])
def test_narrow_spot_is_entered_no_slower_than_ompls_best_path(shape):
    """The paper's narrow spot (0.1 wide for a car 0.08 wide, the real footprint): from the aisle
    start the rollouts at either step end in the spot without touching anything, re-integrated
    200 poses a step, and take at most 2% longer than the shortest collision-free path OMPL
    finds. (The paper's path has three kinks; into the goal set (0.02, 0.1) one kink can be
    faster: ``docs/bench/truth.md``.)"""
    pytest.importorskip("ompl")
    from planners.truth import best_path

    vf, rollouts = _narrow_spot_rollouts(shape)
    start = np.array(rollouts[0].states[0])
    found = best_path(vf.problem, start, time_limit=2.0, seed=0)
    for r in rollouts:
        assert r.reached and not r.collided
        for s, c, h in zip(r.states[:-1], r.controls, np.diff(r.times)):
            poses = vf.car.flow(np.broadcast_to(s, (200, 3)), np.broadcast_to(c, (200, 2)), np.linspace(0, h, 200))
            assert not vf.problem.collides(*poses.T).any()
        ends = vf.car.footprint_at(*r.states[-1])
        assert -0.05 < ends[:, 0].min() and ends[:, 0].max() < 0.05 and ends[:, 1].min() > 0.25  # in the spot
        assert r.times[-1] <= 1.02 * found.length, (r.times[-1], found.length, r.kinks)


@pytest.mark.slow
def test_pocket_is_entered_straight_with_the_real_footprint():
    """The pocket (0.1 wide, open towards the car) is entered with no kink."""
    import gymnasium as gym

    import hjenv  # noqa: F401

    env = gym.make("HJCarPocket-v0")
    env.reset(seed=0)
    vf = env.unwrapped.value_function(0)
    assert vf.workspace.margin == 0.0  # no buffering
    r = vf.rollout(env.unwrapped.map.starts["paper"])
    assert r.reached and not r.collided and r.kinks == 0
    ends = vf.car.footprint_at(*r.states[-1])
    assert 0.45 < ends[:, 1].min() and ends[:, 1].max() < 0.55  # inside the 0.1 slot


@pytest.mark.slow
def test_lambda_one_through_the_energy_code_is_the_time_optimal_value():
    """lambda -> 1 through the energy machinery (the finer controls, no exact seeding, the
    energy running cost) gives the time-optimal value of the same scheme."""
    goal = Goal(*GOAL, position_tol=0.1, heading_tol=0.5)  # enough target nodes for the scheme alone
    grid = Grid((81, 81, 48))
    energy = solve(Car(controls="box_fine"), grid, goal=goal, energy_weight=1e-9, quiet=True)
    assert energy.info.seed_horizon == 0.0 and energy.energy_weight == 1e-9  # the energy path was taken
    same_controls = solve(Car(controls="box_fine"), grid, goal=goal, seed_horizon=0.0, quiet=True)
    np.testing.assert_array_equal(np.isfinite(energy.values), np.isfinite(same_controls.values))
    finite = np.isfinite(energy.values)
    assert finite.mean() > 0.8
    assert np.abs(energy.values[finite] - same_controls.values[finite]).max() < 1e-6  # the cost is 1 + 1e-9 E
    # and the bang-bang controls alone give nearly the same time: the finer ones barely help
    bang_bang = solve(Car(), grid, goal=goal, seed_horizon=0.0, quiet=True)
    both = finite & np.isfinite(bang_bang.values)
    assert both.mean() > 0.8
    rel = (bang_bang.values[both] - energy.values[both]) / np.maximum(energy.values[both], 0.1)
    assert np.abs(rel).mean() < 0.01


@pytest.mark.slow
def test_energy_trade_off_drives_slower_and_cheaper():
    goal = Goal(*GOAL, position_tol=0.02, heading_tol=0.1)
    grid = Grid((81, 81, 48))
    start = PAPER_STARTS["blue"]
    runs = {}
    for lam in (1.0, 0.1):
        vf = solve(Car(controls="box_fine"), grid, goal=goal, energy_weight=1 - lam, quiet=True)
        r = vf.rollout(start)
        assert r.reached
        runs[lam] = (r.time, figures.running_cost_of(r, 1 - lam), figures.running_cost_of(r, 0.9))
    assert runs[0.1][0] > runs[1.0][0]  # slower
    assert runs[0.1][2] < runs[1.0][2]  # cheaper under the lambda = 0.1 cost


def test_figures_are_drawn(tmp_path, free_vf):
    pytest.importorskip("skimage")
    iso = figures.isosurface(free_vf, tmp_path)
    assert iso["faces"] > 1000
    assert figures.contour(free_vf, tmp_path)["goal_line_max_error"] < 1e-9
    paths = figures.three_paths(free_vf, tmp_path, "three")
    assert all(p["reached"] for p in paths.values())
    for name in ("isosurface", "contour", "three"):
        assert (tmp_path / f"{name}.png").stat().st_size > 5000

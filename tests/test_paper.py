"""The paper's claims, checked on our solver, and the figures drawn from it."""

import numpy as np
import pytest

from agents import figures
from conftest import GOAL
from hjenv.scenarios import PAPER_STARTS
from planners import Car, Goal, Grid, solve


def test_free_space_paths_have_at_most_two_kinks(free_vf):
    for start in PAPER_STARTS.values():
        r = free_vf.rollout(start)
        assert r.reached and r.kinks <= 2


def test_parallel_parking_has_two_kinks(free_vf, car):
    r = free_vf.rollout((GOAL[0] + 2 * car.d, GOAL[1] + 3 * car.R, GOAL[2]))
    assert r.reached and not r.collided and r.kinks == 2


def test_narrow_spot_is_solved_with_the_real_footprint():
    """Our pocket (0.1 wide, open to the left) is entered straight: no kink. The paper's three
    kinks belong to its own layout, which it does not give."""
    import gymnasium as gym

    import hjenv  # noqa: F401

    env = gym.make("HJCarNarrowSpot-v0")
    env.reset(seed=0)
    vf = env.unwrapped.value_function(0)
    assert vf.workspace.margin == 0.0  # no buffering
    r = vf.rollout(env.unwrapped.scenario.starts["paper"])
    assert r.reached and not r.collided and r.kinks == 0
    car = vf.car
    ends = car.footprint_at(*r.states[-1])
    assert 0.45 < ends[:, 1].min() and ends[:, 1].max() < 0.55  # inside the 0.1 slot


@pytest.mark.slow
def test_energy_weight_zero_with_the_finer_controls_is_the_time_optimal_value(free_vf):
    fine = solve(Car(controls="box_fine"), free_vf.grid, goal=GOAL, quiet=True)
    both = np.isfinite(fine.values) & np.isfinite(free_vf.values)
    assert both.mean() > 0.8
    assert np.abs(fine.values[both] - free_vf.values[both]).mean() < 2e-3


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

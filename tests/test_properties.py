"""Property tests of the environment over random maps, cars, goals, actions and seeds
(the long run of the same checks: ``python benchmarks/fuzz_env.py``)."""

import gymnasium as gym
import numpy as np
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from hjenv.invariants import run_episode
from hjenv.maps import Map, box


@st.composite
def worlds(draw):
    """A map of up to three boxes, a goal clear of them, a car and a seed."""
    boxes = []
    for _ in range(draw(st.integers(0, 3))):
        x0, y0 = draw(st.floats(-0.9, 0.6)), draw(st.floats(-0.9, 0.6))
        boxes.append(box(x0, x0 + draw(st.floats(0.01, 0.3)), y0, y0 + draw(st.floats(0.01, 0.3))))
    goal = (draw(st.floats(-0.6, 0.6)), draw(st.floats(-0.6, 0.6)), draw(st.floats(-3.1, 3.1)))
    car = {"W": draw(st.floats(2.0, 6.0)), "d": draw(st.floats(0.03, 0.09)), "R": draw(st.floats(0.02, 0.05)),
           "controls": draw(st.sampled_from(["box", "reeds_shepp"]))}
    return boxes, goal, car


def make(world):
    boxes, goal, car = world
    try:
        world_map = Map("random", obstacles=tuple(boxes), goals=(goal,), grid_shape=(41, 41, 24))
        return gym.make("HJCar-v0", map=world_map, car=car, min_start_time=0.0)
    except ValueError:
        return None  # the goal pose is inadmissible for this map: refused, as it should be


actions = st.lists(st.tuples(st.floats(-2, 2), st.floats(-2, 2)), min_size=1, max_size=30)


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(world=worlds(), seed=st.integers(0, 2**31 - 1), steps=actions)
# a float64 action that is -0.0 as float32: the check must judge the action the env was given
@example(world=([], (0.0, 0.0, 0.0), {"W": 2.0, "d": 0.0625, "R": 0.03125, "controls": "reeds_shepp"}), seed=1,
         steps=[(0.0, 0.0), (-1.1125369292536007e-308, 0.0)])
def test_random_worlds_keep_the_invariants_and_replay(world, seed, steps):
    env = make(world)
    if env is None:
        return
    try:
        first = run_episode(env, seed, steps)
    except RuntimeError as err:  # no start can reach the goal on this map
        assert "no admissible start" in str(err)
        return
    again = run_episode(env, seed, steps)
    assert len(first) == len(again)
    for (o1, r1), (o2, r2) in zip(first, again):
        np.testing.assert_array_equal(o1, o2)
        assert r1 == r2

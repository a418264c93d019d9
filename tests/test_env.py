"""HJCar environments: Gymnasium/SB3 conformance, collision truth, invariants, fuzzing."""

import math

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import hjenv
from hjenv.physics import CollisionWorld

from conftest import solid

# Small grids keep first-use solves short; the registered defaults are finer.
SMALL = {"grid_shape": (61, 61, 48)}


@pytest.fixture(scope="module")
def env():
    e = gym.make("HJCar-v0", **SMALL)
    yield e
    e.close()


@pytest.mark.parametrize("env_id", sorted(hjenv.ENV_IDS))
def test_env_checkers_pass(env_id):
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    # the tight slots need finer grids than SMALL (two thirds of their own per side)
    tight = {"HJCarParallelParking-v0": (101, 101, 72), "HJCarNarrowSpot-v0": (81, 76, 72)}
    kwargs = dict(SMALL, goal_index=0)
    if env_id in tight:
        kwargs["grid_shape"] = tight[env_id]
    e = gym.make(env_id, **kwargs)
    check_env(e.unwrapped, skip_render_check=True)
    sb3_check_env(e.unwrapped, warn=True)
    e.close()


def test_make_without_import_and_registration_is_idempotent():
    import importlib
    import subprocess
    import sys

    importlib.reload(hjenv)
    assert gym.spec("HJCar-v0").max_episode_steps == hjenv.MAX_EPISODE_STEPS
    code = "import gymnasium as gym; e = gym.make('hjenv:HJCar-v0', grid_shape=(41, 41, 24)); print(type(e.unwrapped).__name__)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "HJCarEnv"


def test_info_keys_are_the_same_every_step(env):
    obs, info = env.reset(seed=1)
    keys = set(info)
    assert {"is_success", "collision", "time_to_go", "optimal_time", "state"} <= keys
    assert info["time_to_go"] == info["optimal_time"] and np.isfinite(info["optimal_time"])
    for _ in range(20):
        obs, r, term, trunc, info = env.step(env.action_space.sample())
        assert set(info) == keys and env.observation_space.contains(obs)
        if term:
            break


def test_collision_agrees_with_the_solver_mask(env):
    """The env's collision rule, the solver's mask and pymunk's overlap test agree on nodes
    (pymunk counts touching as overlap; no node lies within a micrometre of an obstacle here)."""
    e = env.unwrapped
    e.reset(seed=0)
    world = CollisionWorld(e.car, e.map.workspace())
    mask = e.problem.admissible_mask(e.grid)
    rng = np.random.default_rng(0)
    idx = [rng.integers(0, n, 2000) for n in e.grid.shape]
    poses = np.stack([e.grid.x[idx[0]], e.grid.y[idx[1]], e.grid.theta[idx[2]]], -1)
    assert 0.1 < mask[tuple(idx)].mean() < 0.95
    assert np.array_equal(~world.collides_many(poses), mask[tuple(idx)])
    assert np.array_equal(~e.problem.collides(*poses.T), mask[tuple(idx)])


def test_steps_collide_exactly_when_the_motion_does(env):
    """Each step's motion is checked exactly: against 2001 instants of the exact flow checked by
    pymunk, a step that overlaps something at any instant ends in a collision, and a step that
    ends in a collision comes within a few micrometres of something (shapely's distance)."""
    import shapely

    e = env.unwrapped
    rng = np.random.default_rng(2)
    world = CollisionWorld(e.car, e.map.workspace())
    things = solid(e.workspace)
    hits = 0
    for n in range(50):
        env.reset(seed=n)
        s = e.state
        a = rng.uniform(-1, 1, 2).astype(np.float32)
        for _ in range(15):
            _, _, term, _, info = env.step(a)
            fine = e.car.flow(s, a.astype(float), np.linspace(0, e.dt, 2001))
            overlap = bool(world.collides_many(fine).any())
            if overlap:
                assert info["collision"]
            if info["collision"]:
                near = shapely.distance(e.car.polygons_at(*fine.T), things).min()
                assert near < 5e-6
            hits += info["collision"]
            if term:
                break
            s = e.state
    assert hits > 5


def test_a_post_thinner_than_a_step_is_not_passed_through():
    """A 1.3 mm post across the car's path: one step of 0.02 moves every corner past it, and
    the step must still end at the post."""
    from hjenv.maps import Map

    post = ((0.3, -0.05), (0.3013, -0.05), (0.3013, 0.05), (0.3, 0.05))
    scenario = Map("post", obstacles=(post,), goals=((-0.5, 0.5, 0.0),), grid_shape=(101, 101, 36))
    e = gym.make("HJCar-v0", map=scenario).unwrapped
    e.reset(options={"start": (0.3 - 0.07 - 0.015, 0.0, 0.0)})
    _, _, term, _, info = e.step(np.array([1.0, 0.0], np.float32))
    assert term and info["collision"]
    nose = e.car.footprint_at(*info["state"])[:, 0].max()
    assert 0.3 - 1e-5 < nose <= 0.3


def test_range_sensors_measure_distance_to_the_walls():
    e = gym.make("HJCarFree-v0", n_rays=4, ray_length=2.5, **SMALL)
    obs, _ = e.reset(options={"start": (0.2, -0.3, 0.0), "goal_index": 0})
    np.testing.assert_allclose(obs[8:], [0.8, 1.3, 1.2, 0.7], atol=1e-5)  # +x, +y, -x, -y


def test_goal_env_honours_n_rays_with_the_same_readings_as_the_env():
    kwargs = dict(n_rays=4, ray_length=2.5, **SMALL)
    plain, goal = gym.make("HJCarFree-v0", **kwargs), gym.make("HJCarGoal-v0", map="free", **kwargs)
    start = {"start": (0.2, -0.3, 0.0), "goal_index": 0}
    obs, _ = goal.reset(options=start)
    assert obs["observation"].shape == (8,) and goal.observation_space["observation"].shape == (8,)
    np.testing.assert_allclose(obs["observation"][4:], [0.8, 1.3, 1.2, 0.7], atol=1e-5)  # +x, +y, -x, -y
    np.testing.assert_allclose(obs["observation"][4:], plain.reset(options=start)[0][8:], atol=1e-6)


@pytest.mark.parametrize("level", ["reach", "near", "park", "precise"])
def test_levels_set_the_goal_set_the_step_and_the_starts(level):
    from hjenv.levels import LEVELS

    spec = LEVELS[level]
    env = gym.make("HJCarFree-v0", level=level, grid_shape=(41, 41, 24))
    base = env.unwrapped
    assert (base.goal.position_tol, base.goal.heading_tol, base.dt) == (spec.position_tol, spec.heading_tol, spec.dt)
    for seed in range(5):
        _, info = env.reset(seed=seed)
        assert base.min_start_time <= info["optimal_time"] <= spec.max_start_time
    # explicit arguments override the level
    assert gym.make("HJCarFree-v0", level=level, dt=0.03, **SMALL).unwrapped.dt == 0.03
    with pytest.raises(ValueError, match="level must be one of"):
        gym.make("HJCarFree-v0", level="expert", **SMALL)


def test_driving_into_a_wall_ends_with_collision(env):
    env.reset(seed=0, options={"start": (0.85, 0.0, 0.0), "goal_index": 0})
    for _ in range(100):
        obs, r, term, trunc, info = env.step(np.array([1.0, 0.0], np.float32))
        if term:
            break
    assert term and info["collision"] and not info["is_success"]
    assert r == pytest.approx(-env.unwrapped.dt - env.unwrapped.collision_penalty)
    corners = env.unwrapped.car.footprint_at(*info["state"])
    assert corners[:, 0].max() <= 1.0 + 1e-9  # stopped at the wall, not through it


def test_same_seed_same_episode():
    runs = []
    for _ in range(2):
        e = gym.make("HJCar-v0", **SMALL)
        obs, _ = e.reset(seed=123)
        e.action_space.seed(7)
        traj = [obs]
        for _ in range(30):
            obs, *_ = e.step(e.action_space.sample())
            traj.append(obs)
        runs.append(np.array(traj))
    np.testing.assert_array_equal(runs[0], runs[1])


def test_time_to_go_falls_by_dt_along_the_solver_path(env):
    e = env.unwrapped
    _, info = env.reset(seed=0, options={"start": (-0.5, -0.6, math.pi / 2), "goal_index": 0})
    vf = e.value_function()
    u0 = info["time_to_go"]
    drops = []
    for _ in range(60):
        a = vf.control(*e.state)
        obs, r, term, trunc, info = env.step(a.astype(np.float32))
        drops.append(u0 - info["time_to_go"])
        u0 = info["time_to_go"]
        if term:
            break
    assert not info["collision"]
    drops = np.array(drops)
    finite = np.isfinite(drops)
    assert finite.mean() > 0.8
    assert abs(np.mean(drops[finite]) - e.dt) < 0.25 * e.dt


def test_the_env_reads_time_to_go_as_the_value_function_does_next_to_walls():
    """``info["time_to_go"]`` and the env's ``time_to_go`` are ``ValueFunction.time_to_go``
    (one rule, ``planners.time_to_go``) at every pose of expert episodes in the narrow spot,
    where every pose near the goal lies within a cell of a wall: the same values to the bit,
    finite all along, and 0 where the episodes end in the goal set."""
    from agents.evaluation import run_episode
    from agents.expert import HJExpert

    env = gym.make("HJCarNarrowSpot-v0", grid_shape=(61, 57, 48))
    expert = HJExpert(env)
    for seed in range(4):
        e = run_episode(env, expert, seed=seed)
        vf = env.unwrapped.value_function()
        assert e.success
        mine = np.array([env.unwrapped.time_to_go(*s) for s in e.states])
        np.testing.assert_array_equal(mine, vf.time_to_go(*e.states.T))
        assert np.isfinite(mine).all() and mine[-1] == 0.0 and e.final_time_to_go == 0.0


def test_bad_actions_raise_and_large_ones_are_clipped(env):
    env.reset(seed=0, options={"start": (-0.5, -0.6, 0.0), "goal_index": 0})
    for bad in ([np.nan, 0.0], [0.0, np.inf]):
        with pytest.raises(ValueError, match="finite"):
            env.step(np.array(bad, np.float32))
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(3, np.float32))
    s0 = env.unwrapped.state
    env.step(np.array([5.0, -9.0], np.float32))
    clipped = env.unwrapped.state
    env.reset(options={"start": tuple(s0), "goal_index": 0})
    env.step(np.array([1.0, -1.0], np.float32))
    np.testing.assert_allclose(env.unwrapped.state, clipped)


def test_shaped_reward_is_time_plus_potential_difference():
    e = gym.make("HJCar-v0", reward_mode="shaped", **SMALL)
    _, info = e.reset(options={"start": (-0.5, -0.6, math.pi / 2), "goal_index": 0})
    for _ in range(5):
        u = info["time_to_go"]
        obs, r, term, trunc, info = e.step(np.array([1.0, 0.3], np.float32))
        assert not term and math.isfinite(u) and math.isfinite(info["time_to_go"])
        assert r == pytest.approx(-e.unwrapped.dt + u - info["time_to_go"])


def test_a_shaped_collision_costs_the_penalty_and_the_potential_difference():
    """Driving into the right wall with the shaped reward: the car stops where it first touches
    it (the contact time's pose, still clear by the collision rule's margin, so its time-to-go
    is finite), and the step's reward is the time and the penalty plus ``u(s) - u(s')``."""
    e = gym.make("HJCar-v0", reward_mode="shaped", **SMALL)
    _, info = e.reset(options={"start": (0.85, 0.0, 0.0), "goal_index": 0})
    for _ in range(100):
        u = info["time_to_go"]
        _, r, term, _, info = e.step(np.array([1.0, 0.0], np.float32))
        if term:
            break
    assert term and info["collision"] and math.isfinite(info["time_to_go"])
    assert r == pytest.approx(-e.unwrapped.dt - e.unwrapped.collision_penalty + u - info["time_to_go"])


def test_goal_env_reward_is_zero_exactly_on_success_and_success_ends_the_episode():
    """The goal env judges success on the numbers it observes: reward 0 iff ``is_success``, and
    success terminates, also for starts a hair inside and outside the goal's radius."""
    e = gym.make("HJCarGoal-v0", **SMALL)
    base = e.unwrapped
    obs, info = e.reset(seed=0, options={"goal_index": 0})
    g = base.goal
    seen = {True: 0, False: 0}
    for offset in (-5e-7, -1e-9, 1e-9, 5e-7):
        # start behind the goal, heading at it, so that one forward step ends at the radius + offset
        start = (g.x - g.position_tol - offset - base.dt, g.y, g.theta)
        obs, info = e.reset(options={"start": start, "goal_index": 0})
        obs, r, term, trunc, info = e.step(np.array([1.0, 0.0], np.float32))
        assert (r == 0.0) == info["is_success"]
        assert info["is_success"] == (offset < 0)
        assert term == info["is_success"]
        assert r == float(base.compute_reward(obs["achieved_goal"], obs["desired_goal"], info))
        seen[info["is_success"]] += 1
    assert seen[True] == seen[False] == 2
    for _ in range(20):
        obs, r, term, trunc, info = e.step(e.action_space.sample())
        assert r == float(base.compute_reward(obs["achieved_goal"], obs["desired_goal"], info))
        assert (r == 0.0) == info["is_success"] and (not info["is_success"] or term)
        if term:
            break
    batch = base.compute_reward(np.stack([obs["desired_goal"]] * 3), np.stack([obs["desired_goal"]] * 3), np.array([{"collision": False}] * 3))
    np.testing.assert_array_equal(batch, np.zeros(3))


def test_rgb_array_render_draws_the_car():
    e = gym.make("HJCar-v0", render_mode="rgb_array", render_field=True, **SMALL)
    e.reset(seed=0)
    frame = e.render()
    assert frame.shape == (600, 600, 3) and frame.dtype == np.uint8
    assert ((frame[..., 2] > 180) & (frame[..., 0] < 60)).sum() > 20  # the blue car body
    e.close()


def test_record_video_writes_an_episode(tmp_path):
    pytest.importorskip("moviepy")
    from gymnasium.wrappers import RecordVideo

    folder = tmp_path / "videos"  # a folder RecordVideo makes itself: an existing one draws a warning
    e = RecordVideo(gym.make("HJCar-v0", render_mode="rgb_array", **SMALL), str(folder), episode_trigger=lambda _: True)
    e.reset(seed=0)
    for _ in range(10):
        e.step(e.action_space.sample())
    e.close()
    videos = list(folder.glob("*.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 1000


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), actions=st.lists(st.tuples(st.floats(-3, 3), st.floats(-3, 3)), min_size=1, max_size=40))
def test_fuzz_seeds_and_actions(env, seed, actions):
    obs, info = env.reset(seed=seed)
    assert info["optimal_time"] >= env.unwrapped.min_start_time == 0.25
    assert not env.unwrapped.goal.contains(*info["state"])
    for a in actions:
        obs, r, term, trunc, info = env.step(np.array(a, np.float32))
        assert np.all(np.isfinite(obs)) and math.isfinite(r) and env.observation_space.contains(obs)
        if term:
            break


def test_obstacle_course_times_are_times_and_thin_fronts_are_reached():
    """Finite values are times: mixtures of the solver's large number (up to 1000) once held
    hundreds of nodes next to the walls; what is left are single nodes in pockets of the grid's
    configuration space too small for any stencil. A pose in the 0.2-wide passage, sideways, whose
    stencils all touch the obstacles, gets a time a collision-free rollout achieves. (At
    101 x 101 x 72, where the passage is ten cells wide; the map's own grid is finer. The first
    goal only: a solve each, and the slowest test of the run with all three.)"""
    env = gym.make("HJCar-v0", grid_shape=(101, 101, 72)).unwrapped
    u = env.value_function(0).values
    assert np.count_nonzero(u[np.isfinite(u)] > 5.0) <= 5
    # in the passage between the bar (x <= -0.1) and the wall (x >= 0.1), across it
    _, info = env.reset(options={"start": (0.0, 0.15, 0.0), "goal_index": 0})
    start = info["state"]
    out = env.value_function().rollout(start)
    assert out.reached and not out.collided
    assert info["optimal_time"] < 1.1 * out.time and out.time < 1.1 * info["optimal_time"]


@pytest.mark.parametrize("kwargs, name", [({"min_start_time": -1.0}, "min_start_time"), ({"dt": 0.0}, "dt"), ({"reward_mode": "fast"}, "reward_mode"),
                                          ({"reward_scale": 0.0}, "reward_scale"), ({"max_start_time": 0.1}, "max_start_time")])
def test_bad_env_arguments_raise_naming_the_argument(kwargs, name):
    with pytest.raises(ValueError, match=name):
        gym.make("HJCar-v0", **SMALL, **kwargs)

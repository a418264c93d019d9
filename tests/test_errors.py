"""Nothing silent: each bad input is a clear error naming the value, or a correct result."""

import math
import re
import warnings

import gymnasium as gym
import numpy as np
import pytest

import hjenv
from planners import Car, Grid, UnconvergedWarning, ValueFunction, solve

SMALL = {"grid_shape": (41, 41, 24)}


@pytest.fixture(scope="module")
def env():
    e = gym.make("HJCarFree-v0", **SMALL)
    e.reset(seed=0)
    return e


@pytest.mark.parametrize("start", [(5.0, 5.0, 0.0), (2.5, 0.0, 0.0), (0.999, 0.0, 0.0)])
def test_starts_beyond_or_on_the_walls_are_refused(env, start):
    with pytest.raises(ValueError, match="outside the walls|inadmissible"):
        env.reset(options={"start": start})


def test_shaped_reward_is_never_nan():
    e = gym.make("HJCar-v0", reward_mode="shaped", **SMALL)
    rng = np.random.default_rng(0)
    for seed in range(20):
        e.reset(seed=seed)
        for _ in range(30):
            _, r, term, trunc, _ = e.step(rng.uniform(-1, 1, 2).astype(np.float32))
            assert math.isfinite(r)
            if term or trunc:
                break


def test_a_damaged_cache_file_of_the_same_size_is_detected_and_solved_again(tmp_path, monkeypatch):
    from hjenv import cache

    monkeypatch.setattr(cache, "_LOADED", {})
    car, grid = Car(), Grid((31, 31, 16))
    from planners import Goal, Workspace

    goal, ws = Goal(0.5, 0.5, 0.0, 0.05, 0.2), Workspace()
    vf = cache.cached_value_function(car, grid, goal, ws, directory=tmp_path, quiet=True)
    good = np.array(vf.values)
    path = next(tmp_path.glob("vf-*.npz"))
    raw = bytearray(path.read_bytes())
    raw[2000:3000] = b"\x01" * 1000  # overwrite part of the values, size unchanged
    path.write_bytes(bytes(raw))
    monkeypatch.setattr(cache, "_LOADED", {})
    with pytest.warns(UserWarning, match="checksum"):
        again = cache.cached_value_function(car, grid, goal, ws, directory=tmp_path, quiet=True)
    finite = np.isfinite(good)
    assert np.array_equal(finite, np.isfinite(again.values))
    # the same solve again (the parallel sweep's order between threads moves the last digits)
    np.testing.assert_allclose(np.asarray(again.values)[finite], good[finite], atol=1e-6)
    assert ValueFunction.load(path).info is not None  # replaced by a whole file


def test_equal_problems_have_equal_cache_keys():
    from hjenv.cache import cache_key
    from planners import Goal, Workspace

    g, w = Goal(0.5, 0.5, 0.0), Workspace()
    assert cache_key(Car(W=4), Grid(), g, w, {}) == cache_key(Car(W=4.0), Grid(), g, w, {})
    assert cache_key(Car(W=np.float32(4)), Grid(), g, w, {}) == cache_key(Car(), Grid(), g, w, {})


@pytest.mark.parametrize("kwargs, match", [({"R": 0.0}, "R > 0"), ({"d": 0.0}, "d > 0"), ({"W": "4"}, "Car.W must be a real number")])
def test_degenerate_or_mistyped_cars_are_refused(kwargs, match):
    with pytest.raises((ValueError, TypeError), match=match):
        Car(**kwargs)


def test_an_unconverged_solve_warns_and_is_not_cached(tmp_path, monkeypatch):
    from hjenv import cache
    from planners import Goal, Workspace

    with pytest.warns(UnconvergedWarning, match="max_iterations=3"):
        vf = solve(Car(), Grid((31, 31, 16)), max_iterations=3, quiet=True)
    assert not vf.info.converged
    monkeypatch.setattr(cache, "_LOADED", {})
    with pytest.warns(UnconvergedWarning):
        cache.cached_value_function(Car(), Grid((31, 31, 16)), Goal(0.5, 0.5, 0.0), Workspace(), directory=tmp_path, quiet=True, max_iterations=3)
    assert not list(tmp_path.glob("vf-*.npz"))


@pytest.mark.parametrize("goal_index", [-1, 5, 1.5, True])
def test_goal_index_out_of_range_is_refused(goal_index):
    with pytest.raises(ValueError, match="goal_index"):
        gym.make("HJCar-v0", goal_index=goal_index, **SMALL)


def test_a_scenario_object_is_accepted():
    scenario = hjenv.load_map("free")
    e = gym.make("HJCar-v0", map=scenario, **SMALL)
    assert e.unwrapped.map is scenario


@pytest.mark.parametrize("action", [["0.5", "0.5"], np.array([0.5 + 1j, 0.0]), ["a", "b"], {"v": 1}])
def test_non_numeric_actions_are_refused(env, action):
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(action)


def test_step_before_reset_is_a_clear_error():
    from hjenv import HJCarEnv

    with pytest.raises(RuntimeError, match="reset"):
        HJCarEnv(map="free", **SMALL).step(np.zeros(2, np.float32))


def test_loading_what_is_not_a_value_function_says_so(tmp_path):
    text = tmp_path / "notes.txt"
    text.write_text("hello")
    with pytest.raises(ValueError, match="not a value-function file"):
        ValueFunction.load(text)
    array = tmp_path / "a.npy"
    np.save(array, np.zeros(3))
    with pytest.raises(ValueError, match="not a value-function file"):
        ValueFunction.load(array)
    with pytest.raises(FileNotFoundError, match="missing.npz"):
        ValueFunction.load(tmp_path / "missing.npz")


def test_a_point_goal_with_nothing_seeded_is_refused_not_left_infinite():
    with pytest.raises(ValueError, match="seed_horizon"):
        solve(Car(), Grid((31, 31, 16)), goal=(0.5, 0.5, 0.0), seed_horizon=0.0, quiet=True)
    # a goal set needs no seeding
    vf = solve(Car(), Grid((31, 31, 16)), goal=(0.5, 0.5, 0.0, 0.1, 0.3), seed_horizon=0.0, quiet=True)
    assert np.isfinite(vf.values).mean() > 0.5


@pytest.mark.parametrize("horizon", [-0.1, float("inf"), float("nan"), True, "0.15"])
def test_bad_hop_horizons_are_refused_naming_the_value(horizon):
    with pytest.raises(ValueError, match=r"hop_horizon must be a finite number >= 0 .*got " + re.escape(repr(horizon))):
        solve(Car(), Grid((31, 31, 16)), hop_horizon=horizon, quiet=True)


@pytest.mark.parametrize("steps", [0, 2.5, True, "3"])
def test_bad_backup_steps_are_refused(steps):
    with pytest.raises(ValueError, match="backup_steps"):
        solve(Car(), Grid((31, 31, 16)), backup_steps=steps, quiet=True)
    with pytest.raises(ValueError, match="backup_steps"):
        solve(Car(), Grid((31, 31, 16)), backup_steps=3, scheme="paper", quiet=True)


def test_warnings_are_not_raised_by_a_good_solve():
    with warnings.catch_warnings():
        warnings.simplefilter("error", UnconvergedWarning)
        solve(Car(), Grid((31, 31, 16)), quiet=True)


def test_concurrent_first_use_of_one_key_ends_with_one_valid_file(tmp_path):
    """Two processes ask for the same value function at once: the file lock lets one solve and
    the other wait and load."""
    import subprocess
    import sys

    code = (
        "import sys; from hjenv.cache import cached_value_function; from planners import Car, Goal, Grid, Workspace; "
        "vf = cached_value_function(Car(), Grid((41, 41, 24)), Goal(0.5, 0.5, 0.0, 0.05, 0.2), Workspace(), "
        "directory=sys.argv[1], quiet=True); print('solved' if not vf.memory_mapped else 'mapped', vf.info.seconds)"
    )
    procs = [subprocess.Popen([sys.executable, "-c", code, str(tmp_path)], stdout=subprocess.PIPE, text=True) for _ in range(2)]
    outs = [p.communicate(timeout=300)[0] for p in procs]
    assert all(p.returncode == 0 for p in procs), outs
    files = list(tmp_path.glob("vf-*.npz"))
    assert len(files) == 1 and ValueFunction.load(files[0]).info.converged
    seconds = sorted(float(o.split()[-1]) for o in outs)
    assert seconds[0] == seconds[1]  # both hold the one solve's record: nobody solved twice


def test_cache_command_lists_and_prunes_stale_and_damaged_files(tmp_path, monkeypatch, capsys):
    import json as _json

    from agents.cli import main
    from hjenv import cache
    from planners import Goal, Workspace

    monkeypatch.setenv("HJCAR_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(cache, "_LOADED", {})
    vf = cache.cached_value_function(Car(), Grid((31, 31, 16)), Goal(0.5, 0.5, 0.0, 0.05, 0.2), Workspace(), quiet=True)
    good = next(tmp_path.glob("vf-*.npz"))
    stale = tmp_path / "vf-stale.npz"
    meta = vf.metadata()
    meta["solver_version"] = 1
    np.savez(stale, values=np.ascontiguousarray(vf.theta_major), meta=np.array(_json.dumps(meta)))
    (tmp_path / "vf-damaged.npz").write_bytes(b"not a zip")
    assert main(["cache", "list"]) == 0
    out = capsys.readouterr().out
    assert "3 value functions" in out and "stale (solver version 1)" in out and "damaged" in out and "current" in out
    assert main(["cache", "prune"]) == 0
    assert sorted(p.name for p in tmp_path.glob("vf-*.npz")) == [good.name]
    assert main(["cache", "clear"]) == 0
    assert not list(tmp_path.glob("vf-*.npz"))

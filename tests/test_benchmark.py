"""The RL benchmark end to end in its quick mode."""

import csv
import dataclasses
import json

import pytest

from agents.benchmark import GRIDS, load_hyperparams, main, make_env, plan


@pytest.mark.slow
def test_quick_grid_runs_on_local_ray_and_keeps_finished_cells(tmp_path):
    pytest.importorskip("sb3_contrib")
    pytest.importorskip("rliable")
    out = tmp_path / "bench"
    assert main(["--grid", "quick", "--out", str(out), "--num-cpus", "2", "--quiet"]) == 0
    cells = plan("quick")
    assert sorted(p.stem for p in (out / "cells").glob("*.json")) == sorted(c.key for c in cells)
    rows = list(csv.DictReader(open(out / "results.csv")))
    assert len(rows) == len(cells) and {r["method"] for r in rows} == set(GRIDS["quick"]["methods"])
    for r in rows:
        if r["method"] == "expert":  # the optimum's own policy reaches the goal, as fast as the optimum
            assert float(r["success"]) == 1.0 and float(r["collision"]) == 0.0 and 0.95 < float(r["ratio_mean"]) < 1.1
        if r["method"] == "sac":
            assert int(r["env_steps"]) == 1000
    data = json.load(open(out / "results.json"))
    summary = {(s["method"], s["level"]): s for s in data["summary"]}
    point, low, high = summary[("expert", "reach")]["success"]
    assert point == low == high == 1.0  # every seed succeeds on every start: an interval of width 0
    rnd = summary[("random", "reach")]["success"]
    assert rnd[1] <= rnd[0] <= rnd[2] < 1.0
    for name in ("results.md", "learning_curves.png", "performance_profiles.png"):
        assert (out / name).stat().st_size > 100
    # a rerun finds every cell done and runs none; the results are the same
    before = (out / "results.csv").read_text()
    (out / "results.csv").unlink()
    assert main(["--grid", "quick", "--out", str(out), "--num-cpus", "2", "--quiet"]) == 0
    assert (out / "results.csv").read_text() == before


def test_the_default_grid_has_five_seeds_of_every_cell_and_its_own_folder():
    cells = plan("default")
    assert len({c.key for c in cells}) == len(cells)
    per = {}
    for c in cells:
        per.setdefault((c.method, c.env_id, c.level, c.reward_mode), set()).add(c.seed)
    assert all(len(seeds) == 5 for seeds in per.values())
    assert {c.level for c in cells} == {"reach", "near", "park", "precise"}
    with pytest.raises(ValueError, match="grid must be one of"):
        plan("huge")


def test_hyperparameter_files_cover_every_cell():
    for cell in plan("full"):
        if cell.method in ("sac_her", "tqc_her"):
            params = load_hyperparams(cell.method.split("_")[0], "HJCarGoal-v0")
            assert params["policy"] == "MultiInputPolicy"
            assert "copy_info_dict=True" in params["replay_buffer_kwargs"]  # else compute_reward sees no collisions
        elif cell.method in ("ppo", "sac", "td3"):
            assert load_hyperparams(cell.method, cell.env_id)["n_timesteps"] > 0


def test_her_trains_on_an_env_that_runs_on_after_success_and_scores_in_steps():
    cell = dataclasses.replace(plan("quick", methods=["sac_her"])[0], env_kwargs={"grid_shape": (41, 41, 24)})
    train_env, eval_env = make_env(cell, training=True), make_env(cell)
    goal = train_env.unwrapped.goal
    outside = (goal.x - 0.3, goal.y, goal.theta)
    for env, ends in ((train_env, False), (eval_env, True)):
        env.reset(seed=0, options={"start": outside})
        # in training a step costs 1 (-dt / dt); in evaluation the env's own -dt
        assert env.step([0.0, 0.0])[1] == (-1.0 if env is train_env else -env.unwrapped.dt)
        env.reset(seed=0, options={"start": (goal.x, goal.y, goal.theta)})
        obs, reward, terminated, truncated, info = env.step([0.0, 0.0])
        assert info["is_success"] and reward == 0.0 and terminated == ends

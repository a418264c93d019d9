"""The RL benchmark end to end in its quick mode."""

import csv
import dataclasses
import json
import math

import numpy as np
import pytest

from agents.benchmark import GRIDS, load_hyperparams, main, make_env, plan
from planners import flow_rows, free_space_time
from planners.truth import verified_rows_time


def load_bench_truth():
    """``benchmarks/bench_truth.py`` as a module (the benchmarks are scripts, not a package)."""
    import importlib.util
    from pathlib import Path

    spec = importlib.util.spec_from_file_location("bench_truth", Path(__file__).parents[1] / "benchmarks" / "bench_truth.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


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


def test_aggregate_gives_the_iqm_with_an_interval_and_time_left_where_episodes_ran_out_of_time():
    from scipy.stats import trim_mean

    from agents.benchmark import aggregate

    def run(seed, success, remaining, collision):
        eps = [{"success": s, "collision": c, "remaining": r} for s, r, c in zip(success, remaining, collision)]
        return {"env_id": "HJCarFree-v0", "level": "reach", "method": "sac", "reward_mode": "time", "seed": seed,
                "success": float(np.mean(success)), "best_success": 1.0, "ratio_mean": 1.2 if any(success) else math.nan,
                "collision": float(np.mean(collision)), "episodes": eps}

    rates = [[1, 0, 0, 0], [1, 1, 0, 0], [0, 0, 0, 0], [1, 1, 1, 0], [1, 1, 1, 1]]
    results = [run(k, s, [0.0 if x else 0.5 + 0.1 * k for x in s], [0] * len(s)) for k, s in enumerate(rates)]
    # a collision's pose touches a wall, where the grid may have no time-to-go: not "time left"
    results[2]["episodes"][0].update(collision=1, remaining=math.inf)
    [row] = aggregate(results, reps=200)
    success = [np.mean(s) for s in rates]
    assert row["seeds"] == 5 and row["success"][0] == pytest.approx(trim_mean(success, 0.25))
    assert row["success"][1] <= row["success"][0] <= row["success"][2]
    assert row["best_success"][0] == 1.0
    assert row["ratio"][0] == pytest.approx(1.2)  # the seed with no success has no ratio
    left = [0.5, 0.6, 0.7, 0.8]  # per seed with a timed-out episode; the last seed has none
    assert row["left"][0] == pytest.approx(trim_mean(left, 0.25)) and math.isfinite(row["left"][2])


@pytest.mark.slow
def test_probe_critic_script_runs_tiny():
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).parents[1] / "benchmarks" / "probe_critic.py"
    out = subprocess.run([sys.executable, str(script), "--steps", "1200", "--starts", "3"], capture_output=True, text=True,
                         timeout=600, check=True).stdout
    stop = next(line for line in out.splitlines() if "Q(s, stop)" in line)
    assert float(stop.split()[-1]) == pytest.approx(-100.0)  # -1 / (1 - 0.99): the true value of stopping
    assert "ranks stopping above the expert's action" in out


@pytest.mark.slow
def test_truth_script_runs_tiny_and_checks_its_rollouts(tmp_path):
    """bench_truth on one scene in its quick mode: a row per version on the quick grid, OMPL's
    answers and the shortest verified rollouts cached per start, the rollouts set against OMPL's
    paths, and a later run's best path bounded by the cached rollouts; a bad option is a usage
    error."""
    import subprocess
    import sys
    from pathlib import Path

    pytest.importorskip("ompl")
    script = Path(__file__).parents[1] / "benchmarks" / "bench_truth.py"
    root = Path(__file__).parents[1]
    base = [sys.executable, str(script), "--scenarios", "post_and_bar", "--quick", "--starts", "2",
            "--truth-cache", str(tmp_path / "cache.json"), "--paths", str(tmp_path / "paths.json")]
    args = base + ["--save-paths", "--against", str(root), "--option", "tau_cells=2.0"]
    out = subprocess.run(args, capture_output=True, text=True, timeout=600, check=True, cwd=tmp_path).stdout
    rows = [line for line in out.splitlines() if line.startswith("| post_and_bar |")]
    assert len(rows) == 2 and rows[0].split("|")[3].strip() == "81x81x48"
    assert "post_and_bar: a rollout beat OMPL's path at" in out
    cache = json.loads((tmp_path / "cache.json").read_text())
    bench_truth = load_bench_truth()
    queries = {k: v for k, v in cache.items() if not bench_truth.is_rollout_key(k)}
    rollouts = {k: v for k, v in cache.items() if bench_truth.is_rollout_key(k)}
    assert len(queries) == 5  # --quick's random starts (post_and_bar has no named ones)
    assert rollouts and all(v["upper"] > 0 for v in rollouts.values())
    # the kept paths: one per blocked start, the shortest of the start's query and rollout, and
    # as the car's controls it verifies at that time
    problem = bench_truth.scenario_problem("post_and_bar")[0]
    kept = bench_truth.load_paths(tmp_path / "paths.json")
    where = {bench_truth.start_key("post_and_bar", v["start"]) for v in queries.values() if not v["clear"]}
    uppers = {}
    for v in cache.values():
        key = bench_truth.start_key("post_and_bar", v["start"])
        if key in where and v["upper"] is not None:
            uppers[key] = min(uppers.get(key, np.inf), v["upper"])
    assert len(kept) == len(uppers) > 0
    for entry in kept:
        t = verified_rows_time(problem, entry["start"], entry["rows"])
        assert t == pytest.approx(uppers[bench_truth.start_key("post_and_bar", entry["start"])], abs=1e-9)
    # a cached rollout far shorter than any path bounds a later run's best path: its ratio shows it
    blocked = [v["start"] for v in queries.values() if not v["clear"]]
    assert blocked  # the quick starts' free paths are mostly blocked by the post and the bar
    cache[bench_truth.rollout_key("post_and_bar", blocked[0])] = {"start": blocked[0], "upper": 1e-3}
    (tmp_path / "cache.json").write_text(json.dumps(cache))
    # a kept path that no longer ends in the goal set is named and not used
    kept[0]["rows"][-1][2] *= 0.5
    (tmp_path / "paths.json").write_text(json.dumps({"format": bench_truth.PATHS_FORMAT, "paths": kept}))
    again = subprocess.run(base, capture_output=True, text=True, timeout=600, check=True, cwd=tmp_path)
    row = next(line for line in again.stdout.splitlines() if line.startswith("| post_and_bar | this |"))
    assert float(row.split("|")[7].split("/")[-1]) > 100  # the max of u / best path: u over 1e-3
    assert f"path of post_and_bar from {kept[0]['start']} does not verify" in again.stderr
    bad = subprocess.run(args[:-1] + ["tau_cells"], capture_output=True, text=True, timeout=60, cwd=tmp_path)
    assert bad.returncode != 0 and "--option must be NAME=VALUE" in bad.stderr


def test_the_truth_scripts_worst_starts_are_the_highest_counted_ratios_above_its_bar():
    bench_truth = load_bench_truth()
    ratio = np.array([1.02, 1.5, 1.005, np.nan, 1.2, 1.011, 1.3, np.nan])
    counted = np.array([True, False, True, False, True, True, True, True])
    assert bench_truth.worst_starts(ratio, counted) == [6, 4, 0]  # 1.5 is not counted, 1.005 is below the bar
    assert bench_truth.worst_starts(ratio, counted, n=10) == [6, 4, 0, 5]
    assert bench_truth.worst_starts(ratio, counted, above=1.25) == [6]
    assert bench_truth.worst_starts(ratio, np.zeros(8, bool)) == []


def test_the_kept_shortest_paths_reach_their_goal_sets_clear_and_no_shorter_than_reeds_shepp():
    """Every path in ``benchmarks/best_paths.json`` (the truth table's shortest known paths),
    integrated from its start as the car's controls, is clear of the walls and obstacles by
    shapely every millimetre and ends in its scene's goal set; and it takes no less than the
    Reeds-Shepp time between its two ends, which no path between them can beat."""
    bench_truth = load_bench_truth()
    kept = bench_truth.load_paths(bench_truth.PATHS)
    assert {"post_and_bar", "parallel_parking", "obstacles", "narrow_spot", "pocket"} <= {e["scene"] for e in kept}
    problems = {name: bench_truth.scenario_problem(name)[0] for name in {e["scene"] for e in kept}}
    for entry in kept:
        problem, start = problems[entry["scene"]], np.array(entry["start"])
        t = verified_rows_time(problem, start, entry["rows"])
        assert np.isfinite(t), entry
        end = flow_rows(problem.car, start, entry["rows"], np.inf)[0][-1]
        assert t >= float(free_space_time(problem.car, start, end)) - 1e-9, entry


def test_a_bad_kept_paths_file_is_an_error_naming_it_and_what_is_allowed(tmp_path):
    bench_truth = load_bench_truth()
    with pytest.raises(SystemExit, match="no file .*nope.json"):
        bench_truth.load_paths(tmp_path / "nope.json")
    assert bench_truth.load_paths(tmp_path / "nope.json", missing_ok=True) == []
    for text, message in (("[]", "not a kept-paths file of format 1"), ('{"format": 2, "paths": []}', "not a kept-paths file"),
                          ('{"format": 1, "paths": [{"scene": "pocket"}]}', "each path needs scene, start, source and rows")):
        (tmp_path / "bad.json").write_text(text)
        with pytest.raises(SystemExit, match=message):
            bench_truth.load_paths(tmp_path / "bad.json")


def test_refinement_script_runs_tiny_and_sets_each_grid_against_the_finest(tmp_path):
    """bench_refinement on the post and bar at two small grids: a row per grid, the finest one's
    ratios exactly 1, the coarser one's finite; OMPL's answers cached per start; one grid is a
    usage error."""
    import subprocess
    import sys
    from pathlib import Path

    pytest.importorskip("ompl")
    script = Path(__file__).parents[1] / "benchmarks" / "bench_refinement.py"
    args = [sys.executable, str(script), "--scenario", "post_and_bar", "--grids", "31x31x16", "41x41x24", "--starts", "3",
            "--time-limit", "0.5", "--truth-cache", str(tmp_path / "cache.json")]
    out = subprocess.run(args, capture_output=True, text=True, timeout=600, check=True, cwd=tmp_path).stdout
    rows = [line.split("|")[1:-1] for line in out.splitlines() if line.startswith("| 31x31x16 |") or line.startswith("| 41x41x24 |")]
    assert [r[0].strip() for r in rows] == ["31x31x16", "41x41x24"]
    assert rows[1][2].strip() == "1.0000 / 1.0000 / 1.0000"
    coarse = [float(v) for v in rows[0][2].split("/")]
    assert all(np.isfinite(coarse)) and coarse[1] <= coarse[0] <= coarse[2]
    assert len(json.loads((tmp_path / "cache.json").read_text())) == 3
    bad = subprocess.run(args[:6] + args[7:], capture_output=True, text=True, timeout=60, cwd=tmp_path)
    assert bad.returncode != 0 and "at least two grids" in bad.stderr

"""The RL benchmark end to end in its quick mode."""

import csv
import json

import pytest

from agents.benchmark import METHODS, load_hyperparams, main, plan


@pytest.mark.slow
def test_quick_benchmark_runs_end_to_end(tmp_path):
    pytest.importorskip("sb3_contrib")
    assert main(["--quick", "--out", str(tmp_path), "--jobs", "2"]) == 0
    rows = list(csv.DictReader(open(tmp_path / "results.csv")))
    assert {r["method"] for r in rows} == set(METHODS)
    assert {r["reward"] for r in rows if r["method"] == "sac"} == {"time", "shaped"}
    expert = next(r for r in rows if r["method"] == "expert")
    rnd = next(r for r in rows if r["method"] == "random")
    assert float(expert["success"]) == 1.0 and float(expert["collision"]) == 0.0
    assert float(rnd["success"]) == 0.0
    # the expert ends inside the goal; random play ends about where it started
    assert float(expert["remaining_median"]) < 0.05 < float(rnd["remaining_median"])
    data = json.load(open(tmp_path / "results.json"))
    sac = next(r for r in data["results"] if r["method"] == "sac")
    assert sac["env_steps"] == 1000 and [p["steps"] for p in sac["curve"]][-1] == 1000
    for name in ("results.md", "learning_curves.png", "paths.png"):
        assert (tmp_path / name).stat().st_size > 100
    summary = (tmp_path / "results.md").read_text()
    assert "| expert | time | 100% (0%), " in summary and "| random | time | 0% (" in summary
    # --update reruns one method and keeps every other row
    assert main(["--quick", "--methods", "random", "--out", str(tmp_path), "--jobs", "1", "--update"]) == 0
    again = list(csv.DictReader(open(tmp_path / "results.csv")))
    assert [(r["method"], r["reward"]) for r in again] == [(r["method"], r["reward"]) for r in rows]
    assert [r for r in again if r["method"] != "random"] == [r for r in rows if r["method"] != "random"]


def test_hyperparameter_files_cover_every_run():
    for run in plan(quick=False):
        if run.method in ("sac_her", "tqc_her"):
            assert load_hyperparams(run.method.split("_")[0], "HJCarGoal-v0")["policy"] == "MultiInputPolicy"
        elif run.method in ("ppo", "sac", "td3"):
            assert load_hyperparams(run.method, run.env_id)["n_timesteps"] > 0


def test_scaling_benchmark_runs_tiny(capsys):
    import importlib.util
    from pathlib import Path

    spec = importlib.util.spec_from_file_location("bench_scaling", Path(__file__).parents[1] / "benchmarks" / "bench_scaling.py")
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    bench.main(["--sides", "31", "--headings", "16", "--threads", "1"])
    rows = [line for line in capsys.readouterr().out.splitlines() if line.startswith("| 31x31x16")]
    assert len(rows) == 1
    cells = [c.strip() for c in rows[0].strip("|").split("|")]
    assert cells[1] == "15,376" and cells[2] == "1" and int(cells[3]) > 0 and float(cells[4]) > 0

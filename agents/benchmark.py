"""RL baselines against the exact optimum, on a ladder of levels, run on Ray.

A grid of cells (method x scenario x level x seed, and reward for the shapeable methods); each
cell trains one method with one seed and evaluates it on the same seeded held-out starts as every
other cell of its scenario and level. The methods: PPO, SAC and TD3 on the HJCar env, SAC+HER
and TQC+HER (sb3-contrib) on the goal-conditioned env, behaviour cloning and DAgger, the HJB
expert and a random policy. Levels are those of :mod:`hjenv.levels`, from ``reach`` to the
default ``precise``. Hyperparameters are rl-zoo3's format in ``agents/hyperparams/*.yml``; the
grid sets the budgets.

What the learners see: rewards are scaled by ``1 / dt`` (a step costs 1, a collision
``collision_penalty / dt``), the scale the algorithms' defaults are tuned for; at ``-dt = -0.02``
a step's reward is lost beside SAC's entropy bonus, of order 1 per step. HER trains on the goal
env with ``terminate_on_success=False`` and keeps the infos (``copy_info_dict=True``): SB3's
``HerReplayBuffer`` keeps each transition's stored ``done`` when it relabels, and without the
infos ``compute_reward`` cannot see collisions.

Reported as Agarwal et al. (2021) recommend, with ``rliable``: per method, scenario and level
the interquartile mean over seeds of the success rate (last and best evaluation) and of achieved
/ optimal time over successes, each with a 95% stratified-bootstrap interval; performance
profiles and learning curves with bands as figures.

Each cell is a Ray task with one CPU. ``hjcar bench`` starts a local Ray (``--num-cpus``, default
all), or joins a cluster with ``--address``; finished cells are kept in ``OUT/cells`` and skipped
on a rerun; everything gathers in ``OUT/results.json``, ``results.csv`` and ``results.md``.

    hjcar bench --grid quick          # a minute or two; writes runs/bench-quick
    hjcar bench                       # the default grid: 140 cells, 81 minutes on 2 cores (measured)
    hjcar bench --grid full --address auto
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import platform
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import gymnasium as gym
import numpy as np

import hjenv
from hjenv.levels import LEVELS

HYPERPARAMS = Path(__file__).with_name("hyperparams")
SCENARIOS = ["HJCarFree-v0", "HJCar-v0", "HJCarParallelParking-v0", "HJCarNarrowSpot-v0"]
RL = ["ppo", "sac", "td3", "sac_her", "tqc_her"]
SHAPEABLE = ["ppo", "sac", "td3"]  # the goal-conditioned env has its own sparse reward
GOAL_CONDITIONED = ["sac_her", "tqc_her"]
METHODS = [*RL, "bc", "dagger", "expert", "random"]
HELD_OUT_SEED = 100_000  # held-out starts: resets seeded HELD_OUT_SEED + k, the same for every method

# The grids. timesteps: per RL method; rewards: the reward modes of the shapeable methods, one list
# for all or a list per method (others: "time"); levels and scenarios in order of difficulty.
GRIDS = {
    "quick": dict(methods=["ppo", "sac", "sac_her", "bc", "expert", "random"], scenarios=["HJCarFree-v0"], levels=["reach"],
                  seeds=2, rewards=["time"], timesteps=dict.fromkeys(RL, 1000), eval_episodes=5, curve_every=500,
                  curve_episodes=3, imitation_scale=0.1),
    "default": dict(methods=["ppo", "sac", "sac_her", "bc", "expert", "random"], scenarios=["HJCarFree-v0"],
                    levels=list(LEVELS), seeds=5, rewards={"ppo": ["time", "shaped"]},
                    timesteps={"ppo": 60_000, "sac": 30_000, "td3": 30_000, "sac_her": 30_000, "tqc_her": 30_000},
                    eval_episodes=50, curve_every=6_000, curve_episodes=10, imitation_scale=1.0),
    "full": dict(methods=METHODS, scenarios=SCENARIOS, levels=list(LEVELS), seeds=10, rewards=["time", "shaped"],
                 timesteps=None, eval_episodes=100, curve_every=10_000, curve_episodes=20, imitation_scale=1.0),
}


@dataclass(frozen=True)
class Cell:
    """One training run and its evaluation."""

    method: str
    env_id: str
    level: str = "precise"
    seed: int = 0
    reward_mode: str = "time"
    timesteps: int | None = None  # None: the budget from the yml file
    eval_episodes: int = 50
    curve_every: int = 10_000
    curve_episodes: int = 10
    imitation_scale: float = 1.0  # shrinks the imitation budgets (quick grid)
    env_kwargs: dict = field(default_factory=dict)

    @property
    def key(self) -> str:
        return f"{self.method}-{self.env_id}-{self.level}-{self.reward_mode}-s{self.seed}"


def plan(grid: str = "default", seeds: int | None = None, methods=None, scenarios=None, levels=None) -> list[Cell]:
    """The cells of ``grid`` ("quick", "default" or "full"), optionally narrowed."""
    if grid not in GRIDS:
        raise ValueError(f"grid must be one of {list(GRIDS)}, got {grid!r}")
    g = GRIDS[grid]
    cells = []
    # seed by seed: Ray starts tasks in this order, so a grid stopped part way has every scenario,
    # level and method at fewer seeds rather than the last levels at none
    for seed in range(seeds or g["seeds"]):
        for env_id in scenarios or g["scenarios"]:
            for level in levels or g["levels"]:
                for method in methods or g["methods"]:
                    for reward in _rewards(g["rewards"], method):
                        steps = (g["timesteps"] or {}).get(method) if method in RL else None
                        cells.append(Cell(method, env_id, level, seed, reward, steps, g["eval_episodes"], g["curve_every"],
                                          g["curve_episodes"], g["imitation_scale"]))
    return cells


def _rewards(rewards, method: str) -> list[str]:
    """The reward modes a grid trains ``method`` with."""
    if method not in SHAPEABLE:
        return ["time"]
    return list(rewards.get(method, ["time"]) if isinstance(rewards, dict) else rewards)


def load_hyperparams(algo: str, env_id: str) -> dict:
    """The rl-zoo3-style entry for ``env_id`` in ``hyperparams/<algo>.yml``."""
    import yaml

    with open(HYPERPARAMS / f"{algo}.yml") as f:
        table = yaml.safe_load(f)
    if env_id not in table:
        raise ValueError(f"no hyperparameters for {env_id!r} in {algo}.yml; it has {sorted(table)}")
    return dict(table[env_id])


def _sb3_kwargs(params: dict, n_actions: int) -> dict:
    """Turn an rl-zoo3 entry into SB3 constructor kwargs (what rl-zoo3's ExperimentManager does)."""
    from stable_baselines3 import HerReplayBuffer
    from stable_baselines3.common.noise import NormalActionNoise

    kw = {k: v for k, v in params.items() if k not in ("n_timesteps", "n_envs", "noise_type", "noise_std")}
    for key in ("policy_kwargs", "replay_buffer_kwargs"):
        if isinstance(kw.get(key), str):
            kw[key] = eval(kw[key], {"dict": dict})  # rl-zoo3 writes these as Python literals
    if kw.get("replay_buffer_class") == "HerReplayBuffer":
        kw["replay_buffer_class"] = HerReplayBuffer
    if params.get("noise_type") == "normal":
        kw["action_noise"] = NormalActionNoise(np.zeros(n_actions), params["noise_std"] * np.ones(n_actions))
    return kw


def _map(env_id: str) -> str:
    return hjenv.ENV_IDS[env_id][1]


def env_kwargs(cell: Cell, training: bool) -> dict:
    """The env's arguments: the level, and for training the reward in steps (scaled by 1 / dt)."""
    kwargs = {"level": cell.level, **cell.env_kwargs}
    if training:
        kwargs["reward_scale"] = 1.0 / LEVELS[cell.level].dt
    return kwargs


def make_env(cell: Cell, training: bool = False) -> gym.Env:
    """The cell's env: goal-conditioned for the HER methods (while training, it runs on after a
    success, see the module docstring), the scenario's id otherwise."""
    kwargs = {**env_kwargs(cell, training), "max_episode_steps": LEVELS[cell.level].max_episode_steps}
    if cell.method in GOAL_CONDITIONED:
        return gym.make("HJCarGoal-v0", map=_map(cell.env_id), terminate_on_success=not training, **kwargs)
    return gym.make(cell.env_id, reward_mode=cell.reward_mode, **kwargs)


class CurveCallback:
    """Every ``curve_every`` env steps: success and achieved / optimal time on the first
    ``curve_episodes`` held-out starts."""

    def __init__(self, cell: Cell):
        from stable_baselines3.common.callbacks import BaseCallback

        outer = self
        self.points: list[dict] = []
        self.env = make_env(cell)
        self.cell = cell

        class _CB(BaseCallback):
            def _on_step(self) -> bool:
                if self.num_timesteps % outer.cell.curve_every < self.training_env.num_envs:
                    outer.record(self.model, self.num_timesteps)
                return True

        self.callback = _CB()

    def record(self, policy, steps: int) -> None:
        from .evaluation import evaluate

        stats, _ = evaluate(policy, self.env, self.cell.curve_episodes, seed=HELD_OUT_SEED, progress=False)
        self.points.append({"steps": int(steps), "success": stats["success"], "ratio_mean": stats["ratio_mean"]})


def train(cell: Cell):
    """Train ``cell.method``; returns ``(policy, env_steps, seconds, curve)``."""
    import torch

    from .evaluation import RandomPolicy
    from .expert import HJExpert
    from .imitation import behaviour_cloning, dagger

    torch.set_num_threads(1)
    t0 = time.perf_counter()
    if cell.method in ("expert", "random"):
        env = make_env(cell)
        policy = HJExpert(env) if cell.method == "expert" else RandomPolicy(env.action_space, seed=cell.seed)
        return policy, 0, 0.0, []
    if cell.method in ("bc", "dagger"):
        import yaml

        with open(HYPERPARAMS / "imitation.yml") as f:
            params = yaml.safe_load(f)[cell.env_id][cell.method]
        params = {k: max(1, int(round(v * cell.imitation_scale))) for k, v in params.items()}
        kwargs = {"reward_mode": cell.reward_mode, "max_episode_steps": LEVELS[cell.level].max_episode_steps,
                  **env_kwargs(cell, training=False)}
        if cell.method == "bc":
            policy = behaviour_cloning(cell.env_id, seed=cell.seed, env_kwargs=kwargs, **params)
            steps = 0
        else:
            policy = dagger(cell.env_id, seed=cell.seed, env_kwargs=kwargs, **params)
            steps = params["rounds"] * params["episodes_per_round"] * hjenv.MAX_EPISODE_STEPS  # an upper bound
        return policy, steps, time.perf_counter() - t0, []

    from sb3_contrib import TQC
    from stable_baselines3 import PPO, SAC, TD3
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.logger import Logger

    algo = {"ppo": PPO, "sac": SAC, "td3": TD3, "sac_her": SAC, "tqc_her": TQC}[cell.method]
    goal_conditioned = cell.method in GOAL_CONDITIONED
    params = load_hyperparams(cell.method.split("_")[0], "HJCarGoal-v0" if goal_conditioned else cell.env_id)
    timesteps = int(cell.timesteps or params["n_timesteps"])
    if goal_conditioned:
        env = make_env(cell, training=True)
    else:
        env = make_vec_env(lambda **kw: make_env(cell, training=True), n_envs=int(params.get("n_envs", 1)), seed=cell.seed)
    kwargs = _sb3_kwargs(params, 2)
    if "learning_starts" in kwargs:
        # learn after one whole episode at least (HER samples finished episodes), within the budget
        kwargs["learning_starts"] = min(kwargs["learning_starts"], max(timesteps // 10, hjenv.MAX_EPISODE_STEPS + 1))
    model = algo(env=env, seed=cell.seed, verbose=0, **kwargs)
    # the learning curve is the cell's record (CurveCallback); SB3's own logger would leave an
    # empty SB3-<date> directory in the temporary folder for every cell
    model.set_logger(Logger(folder=None, output_formats=[]))
    curve = CurveCallback(cell)
    model.learn(total_timesteps=timesteps, callback=curve.callback)
    curve.record(model, timesteps)
    return model, timesteps, time.perf_counter() - t0, curve.points


def execute(cell: Cell) -> dict:
    """Train and evaluate one cell on the held-out starts: a flat dict of results, with each
    evaluation episode."""
    import numba

    from .evaluation import evaluate

    numba.set_num_threads(1)  # one cell, one CPU
    policy, steps, seconds, curve = train(cell)
    stats, episodes = evaluate(policy, make_env(cell), cell.eval_episodes, seed=HELD_OUT_SEED, progress=False)
    # best: the best of the curve's evaluations (on its first curve_episodes starts) and the last
    best = max([p["success"] for p in curve] + [stats["success"]])
    return {
        **asdict(cell),
        "key": cell.key,
        **stats,
        "best_success": best,
        "train_seconds": seconds,
        "env_steps": steps,
        "curve": curve,
        "episodes": [{"success": e.success, "collision": e.collision, "time": e.time, "optimal_time": e.optimal_time,
                      "remaining": e.remaining} for e in episodes],
        "path": episodes[0].states.tolist(),
    }


def _execute_or_report(cell: Cell) -> dict:
    try:
        return execute(cell)
    except Exception as err:  # reported per cell; the others go on
        return {**asdict(cell), "key": cell.key, "error": f"{type(err).__name__}: {err}"}


def prepare_value_functions(cells: list[Cell], progress: bool = True) -> None:
    """Solve (or load) each scenario and level's value functions once, before workers share the cache."""
    for env_id, level in sorted({(c.env_id, c.level) for c in cells}):
        base = gym.make(env_id, level=level).unwrapped
        for goal_id in range(len(base.goals)):
            base.value_function(goal_id)


def run_cells(cells: list[Cell], out: Path, address: str | None = None, num_cpus: int | None = None,
              progress: bool = True) -> tuple[list[dict], dict]:
    """Every cell as a Ray task with one CPU; cells already in ``out/cells`` are read, not rerun.
    Returns the results in the order of ``cells`` and a report (``ran``, ``skipped``, ``failed``,
    ``workers``, ``wall_seconds``)."""
    import ray
    from tqdm.auto import tqdm

    from hjenv.cache import cache_dir
    from planners.atomic import atomic_write

    started = time.perf_counter()
    folder = out / "cells"
    folder.mkdir(parents=True, exist_ok=True)
    done = {c.key: json.loads((folder / f"{c.key}.json").read_text()) for c in cells if (folder / f"{c.key}.json").exists()}
    todo = [c for c in cells if c.key not in done]
    report = {"ran": 0, "skipped": len(done), "failed": {}, "workers": 0}
    if todo:
        prepare_value_functions(todo, progress)
        ours = not ray.is_initialized()
        if ours:
            ray.init(address=address, num_cpus=None if address else num_cpus, include_dashboard=False, log_to_driver=False,
                     configure_logging=False,
                     runtime_env={"env_vars": {"HJCAR_CACHE_DIR": str(cache_dir())}} if address is None else None)
        try:
            report["workers"] = int(ray.cluster_resources().get("CPU", 0))
            task = ray.remote(num_cpus=1)(_execute_or_report)
            pending = {task.remote(c): c for c in todo}
            with tqdm(total=len(todo), desc="benchmark cells", unit="cell", disable=not progress) as bar:
                while pending:
                    ready, _ = ray.wait(list(pending), num_returns=1)
                    cell = pending.pop(ready[0])
                    r = ray.get(ready[0])
                    if "error" in r:
                        report["failed"][cell.key] = r["error"]
                    else:
                        with atomic_write(folder / f"{cell.key}.json") as f:
                            f.write(json.dumps(r).encode())
                        done[cell.key] = r
                        report["ran"] += 1
                    bar.set_postfix_str(f"{cell.key} {'failed' if 'error' in r else 'done'}")
                    bar.update(1)
        finally:
            if ours:
                ray.shutdown()
    report["wall_seconds"] = time.perf_counter() - started
    return [done[c.key] for c in cells if c.key in done], report


# -- reporting ----------------------------------------------------------------------------------

def _groups(results: list[dict]) -> dict[tuple, list[dict]]:
    groups: dict[tuple, list[dict]] = {}
    for r in results:
        groups.setdefault((r["env_id"], r["level"], r["method"], r["reward_mode"]), []).append(r)
    return groups


def _iqm_interval(values: np.ndarray, reps: int = 2000, seed: int = 0) -> tuple[float, float, float]:
    """The interquartile mean of ``values`` (one per seed) and its 95% stratified-bootstrap interval."""
    from rliable import library as rly
    from rliable import metrics

    scores = {"m": np.asarray(values, dtype=float).reshape(-1, 1)}
    point, interval = rly.get_interval_estimates(scores, lambda x: np.array([metrics.aggregate_iqm(x)]), reps=reps,
                                                 random_state=np.random.RandomState(seed))
    return float(point["m"][0]), float(interval["m"][0, 0]), float(interval["m"][1, 0])


def aggregate(results: list[dict], reps: int = 2000) -> list[dict]:
    """Per scenario, level, method and reward: the IQM over seeds of the last and the best
    success rate, of achieved / optimal time (over each seed's successes; seeds with none left
    out) and of the fraction of the optimal time left where episodes ran out of time, each with
    its 95% interval."""
    rows = []
    for (env_id, level, method, reward), runs in _groups(results).items():
        row = {"env_id": env_id, "level": level, "method": method, "reward_mode": reward, "seeds": len(runs)}
        row["success"] = _iqm_interval([r["success"] for r in runs], reps)
        row["best_success"] = _iqm_interval([r["best_success"] for r in runs], reps)
        ratios = [r["ratio_mean"] for r in runs if r["success"] > 0 and math.isfinite(r["ratio_mean"])]
        row["ratio"] = _iqm_interval(ratios, reps) if ratios else None
        # episodes that ran out of time; a collision ends touching a wall or obstacle, where the
        # grid often has no finite time-to-go (collisions have their own column)
        timed_out = [[e["remaining"] for e in r["episodes"] if not (e["success"] or e["collision"])] for r in runs]
        left = [float(np.median(t)) for t in timed_out if t]
        row["left"] = _iqm_interval(left, reps) if left else None
        row["collision"] = float(np.mean([r["collision"] for r in runs]))
        rows.append(row)
    return rows


def _fmt(iv, pct: bool) -> str:
    if iv is None:
        return "-"
    p, lo, hi = iv
    return f"{100 * p:.0f}% [{100 * lo:.0f}, {100 * hi:.0f}]" if pct else f"{p:.3f} [{lo:.3f}, {hi:.3f}]"


def summary_table(rows: list[dict]) -> str:
    """Markdown, a row per scenario, level, method and reward: IQM [95% interval] of success
    (last, best), achieved / optimal over successes, and time left where episodes ran out of time."""
    lines = ["| scenario | level | method | reward | seeds | success (last) | success (best) | achieved / optimal | "
             "time left (timed out) | collisions |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['env_id']} | {r['level']} | {r['method']} | {r['reward_mode']} | {r['seeds']} | "
                     f"{_fmt(r['success'], True)} | {_fmt(r['best_success'], True)} | {_fmt(r['ratio'], False)} | "
                     f"{_fmt(r['left'], False)} | {r['collision']:.0%} |")
    return "\n".join(lines)


def write_results(results: list[dict], out: Path, machine: str, wall_seconds: float | None = None, reps: int = 2000) -> str:
    """results.json (everything), results.csv (a row per cell), results.md (the table) and the
    figures; returns the table."""
    from planners.atomic import atomic_write

    rows = aggregate(results, reps)
    table = summary_table(rows)
    with atomic_write(out / "results.json") as f:
        f.write(json.dumps({"machine": machine, "wall_seconds": wall_seconds, "summary": rows, "results": results}).encode())
    cols = ["env_id", "level", "method", "reward_mode", "seed", "success", "best_success", "collision", "ratio_mean",
            "ratio_p90", "regret_mean", "remaining_median", "train_seconds", "env_steps"]
    with open(out / "results.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=cols, extrasaction="ignore")
        w.writeheader()
        w.writerows(results)
    wall = "" if wall_seconds is None else f", {wall_seconds / 60:.1f} min wall"
    (out / "results.md").write_text(f"Machine: {machine}{wall}\n\nIQM over seeds [95% stratified-bootstrap interval]\n\n{table}\n")
    _figures(results, out, reps)
    return table


def _figures(results: list[dict], out: Path, reps: int) -> None:
    """performance_profiles.png (success over every scenario and level) and learning_curves.png
    (IQM of success over seeds against env steps, 95% bands), per level."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from rliable import library as rly
    from rliable import metrics

    # scenarios and levels in order of difficulty, as the grids list them
    rank = {name: i for i, name in enumerate([*SCENARIOS, *LEVELS])}
    tasks = sorted({(r["env_id"], r["level"]) for r in results}, key=lambda t: (rank.get(t[0], len(rank)), rank.get(t[1], len(rank))))
    methods = sorted({(r["method"], r["reward_mode"]) for r in results})
    seeds = sorted({r["seed"] for r in results})
    by = {(r["env_id"], r["level"], r["method"], r["reward_mode"], r["seed"]): r for r in results}
    scores = {}
    for m in methods:
        mat = np.array([[by[(e, lv, *m, s)]["success"] if (e, lv, *m, s) in by else np.nan for (e, lv) in tasks] for s in seeds])
        if not np.isnan(mat).any():
            scores[" ".join(m) if m[1] != "time" else m[0]] = mat
    thresholds = np.linspace(0.0, 1.0, 21)
    fig, ax = plt.subplots(figsize=(6, 4))
    if scores:
        profiles, cis = rly.create_performance_profile(scores, thresholds, reps=reps)
        for name, p in profiles.items():
            ax.plot(thresholds, p, label=name)
            ax.fill_between(thresholds, cis[name][0], cis[name][1], alpha=0.2)
    ax.set_xlabel(r"success rate $\tau$")
    ax.set_ylabel(r"fraction of runs with success $> \tau$")
    ax.set_title(f"performance profiles over {len(tasks)} scenario-levels")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "performance_profiles.png", dpi=100)
    plt.close(fig)

    fig, axes = plt.subplots(1, len(tasks), figsize=(4.5 * len(tasks), 3.5), squeeze=False)
    for col, (env_id, level) in enumerate(tasks):
        ax = axes[0, col]
        for method, reward in methods:
            runs = [by[k] for k in by if k[:4] == (env_id, level, method, reward) and by[k]["curve"]]
            if not runs:
                continue
            n = min(len(r["curve"]) for r in runs)
            steps = [p["steps"] for p in runs[0]["curve"][:n]]
            curves = np.array([[p["success"] for p in r["curve"][:n]] for r in runs])[:, None, :]  # seeds, 1 task, points
            point, iv = rly.get_interval_estimates({"m": curves}, lambda x: np.array([metrics.aggregate_iqm(x[..., t]) for t in range(x.shape[-1])]), reps=min(reps, 500))
            ax.plot(steps, point["m"], label=method if reward == "time" else f"{method} {reward}")
            ax.fill_between(steps, iv["m"][0], iv["m"][1], alpha=0.2)
        ax.set_title(f"{env_id} {level}")
        ax.set_xlabel("env steps")
        ax.set_ylabel("success (IQM over seeds)")
        ax.set_ylim(-0.02, 1.02)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "learning_curves.png", dpi=100)
    plt.close(fig)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="hjcar bench", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--grid", default="default", choices=list(GRIDS), help="which grid (default: default, 140 cells, about 80 min on 2 cores)")
    p.add_argument("--quick", action="store_true", help="the same as --grid quick")
    p.add_argument("--methods", nargs="*", default=None, choices=METHODS)
    p.add_argument("--envs", nargs="*", default=None, choices=SCENARIOS)
    p.add_argument("--levels", nargs="*", default=None, choices=list(LEVELS))
    p.add_argument("--seeds", type=int, default=None, help="seeds per cell (default: the grid's)")
    p.add_argument("--address", default=None, help="join a running Ray cluster (e.g. auto); default: start a local one")
    p.add_argument("--num-cpus", type=int, default=None, help="CPUs of the local Ray (default: all)")
    p.add_argument("--out", type=Path, default=None, help="results and figures (default: runs/bench-GRID)")
    p.add_argument("--quiet", action="store_true")
    args = p.parse_args(argv)
    grid = "quick" if args.quick else args.grid
    out = args.out or Path(f"runs/bench-{grid}")  # each grid its own folder: --quick never writes over a full run
    cells = plan(grid, args.seeds, args.methods, args.envs, args.levels)
    machine = f"{platform.node()} {platform.machine()} cores={os.cpu_count()} python={platform.python_version()}, {time.strftime('%Y-%m-%d')}"
    results, report = run_cells(cells, out, args.address, args.num_cpus, progress=not args.quiet)
    table = write_results(results, out, machine, report["wall_seconds"], reps=200 if grid == "quick" else 2000)
    print(table)
    print(f"{len(cells)} cells: {report['ran']} ran, {report['skipped']} kept from an earlier run, {len(report['failed'])} failed, "
          f"on {report['workers']} CPUs in {report['wall_seconds']:.0f} s; results in {out}")
    for key, err in report["failed"].items():
        print(f"  failed: {key}: {err}")
    return 1 if report["failed"] else 0


if __name__ == "__main__":
    raise SystemExit(main())

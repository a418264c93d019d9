"""RL baselines against the exact optimum.

Per scenario: PPO, SAC and TD3 on the HJCar env, SAC+HER and TQC+HER (sb3-contrib) on the
goal-conditioned env, behaviour cloning and DAgger, the HJB expert and a random policy. Every
method is evaluated on the same seeded held-out starts: success, collisions, achieved / optimal
time (mean and 90th percentile over successes), mean regret, training wall time and env steps.
Budgets and hyperparameters are in ``agents/hyperparams/*.yml`` (rl-zoo3's format).

``python -m agents.benchmark --quick`` runs end to end in a couple of minutes;
``hjcar bench`` without ``--quick`` runs the whole grid (about 2 hours on 2 cores).
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import platform
import time
from dataclasses import dataclass, field
from pathlib import Path

import gymnasium as gym
import numpy as np

import hjenv  # noqa: F401  (registers the ids)

HYPERPARAMS = Path(__file__).with_name("hyperparams")
SCENARIOS = ["HJCarFree-v0", "HJCar-v0", "HJCarParallelParking-v0", "HJCarNarrowSpot-v0"]
RL = ["ppo", "sac", "td3", "sac_her", "tqc_her"]
SHAPEABLE = ["ppo", "sac", "td3"]  # the goal-conditioned env has its own sparse reward
METHODS = [*RL, "bc", "dagger", "expert", "random"]
HELD_OUT_SEED = 100_000  # held-out starts: resets seeded HELD_OUT_SEED + k, the same for every method


@dataclass(frozen=True)
class Run:
    method: str
    env_id: str
    seed: int = 0
    reward_mode: str = "time"
    timesteps: int | None = None  # None: the budget from the yml file
    eval_episodes: int = 50
    curve_every: int = 10_000
    curve_episodes: int = 10
    env_kwargs: dict = field(default_factory=dict)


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


def _make(run: Run, goal_conditioned: bool) -> gym.Env:
    kwargs = {"reward_mode": run.reward_mode, **run.env_kwargs} if not goal_conditioned else dict(run.env_kwargs)
    if goal_conditioned:
        return gym.make("HJCarGoal-v0", map=_map(run.env_id), **kwargs)
    return gym.make(run.env_id, **kwargs)


class CurveCallback:
    """Every ``every`` env steps: success rate and mean time / optimal on a few held-out starts."""

    def __init__(self, run: Run, goal_conditioned: bool):
        from stable_baselines3.common.callbacks import BaseCallback

        outer = self
        self.points: list[dict] = []
        self.env = _make(run, goal_conditioned)
        self.run = run

        class _CB(BaseCallback):
            def _on_step(self) -> bool:
                if self.num_timesteps % outer.run.curve_every < self.training_env.num_envs:
                    outer.record(self.model, self.num_timesteps, self.logger)
                return True

        self.callback = _CB()

    def record(self, policy, steps: int, logger=None) -> None:
        from .evaluation import evaluate

        stats, _ = evaluate(policy, self.env, self.run.curve_episodes, seed=HELD_OUT_SEED, progress=False)
        self.points.append({"steps": int(steps), "success": stats["success"], "ratio_mean": stats["ratio_mean"]})
        if logger is not None:
            logger.record("eval/success", stats["success"])
            logger.record("eval/ratio_mean", stats["ratio_mean"])


def train(run: Run, log_dir: Path | None = None):
    """Train ``run.method``; returns ``(policy, env_steps, seconds, curve)``."""
    import torch

    from .expert import HJExpert
    from .evaluation import RandomPolicy
    from .imitation import behaviour_cloning, dagger

    torch.set_num_threads(1)
    t0 = time.perf_counter()
    if run.method in ("expert", "random"):
        env = _make(run, False)
        policy = HJExpert(env) if run.method == "expert" else RandomPolicy(env.action_space, seed=run.seed)
        return policy, 0, 0.0, []
    if run.method in ("bc", "dagger"):
        import yaml

        with open(HYPERPARAMS / "imitation.yml") as f:
            params = yaml.safe_load(f)[run.env_id][run.method]
        if run.timesteps is not None:  # quick mode: shrink the budgets
            params = {k: max(1, min(v, 3)) for k, v in params.items()}
        kwargs = {"reward_mode": run.reward_mode, **run.env_kwargs}
        if run.method == "bc":
            policy = behaviour_cloning(run.env_id, seed=run.seed, env_kwargs=kwargs, **params)
            steps = 0
        else:
            policy = dagger(run.env_id, seed=run.seed, env_kwargs=kwargs, **params)
            steps = params["rounds"] * params["episodes_per_round"] * 400  # an upper bound
        return policy, steps, time.perf_counter() - t0, []

    from sb3_contrib import TQC
    from stable_baselines3 import PPO, SAC, TD3
    from stable_baselines3.common.env_util import make_vec_env

    algo, goal_conditioned = {"ppo": (PPO, False), "sac": (SAC, False), "td3": (TD3, False), "sac_her": (SAC, True), "tqc_her": (TQC, True)}[run.method]
    params = load_hyperparams(run.method.split("_")[0], "HJCarGoal-v0" if goal_conditioned else run.env_id)
    timesteps = int(run.timesteps or params["n_timesteps"])
    if goal_conditioned:
        env = _make(run, True)
    else:
        env = make_vec_env(run.env_id, n_envs=int(params.get("n_envs", 1)), seed=run.seed, env_kwargs={"reward_mode": run.reward_mode, **run.env_kwargs})
    kwargs = _sb3_kwargs(params, 2)
    if run.timesteps is not None and "learning_starts" in kwargs:
        # quick mode: learn early, but after one whole episode (HER samples finished episodes)
        kwargs["learning_starts"] = min(kwargs["learning_starts"], hjenv.MAX_EPISODE_STEPS + 1)
    model = algo(env=env, seed=run.seed, verbose=0, tensorboard_log=str(log_dir) if log_dir else None, **kwargs)
    curve = CurveCallback(run, goal_conditioned)
    model.learn(total_timesteps=timesteps, callback=curve.callback, tb_log_name=f"{run.method}-{run.env_id}-{run.reward_mode}-s{run.seed}")
    curve.record(model, timesteps)
    return model, timesteps, time.perf_counter() - t0, curve.points


def execute(run: Run, log_dir: Path | None = None) -> dict:
    """Train and evaluate one run on the held-out starts; a flat dict of results."""
    from .evaluation import evaluate

    policy, steps, seconds, curve = train(run, log_dir)
    env = _make(run, run.method in ("sac_her", "tqc_her"))
    stats, episodes = evaluate(policy, env, run.eval_episodes, seed=HELD_OUT_SEED, progress=False)
    return {
        "method": run.method,
        "env": run.env_id,
        "reward": run.reward_mode,
        "seed": run.seed,
        **stats,
        "train_seconds": seconds,
        "env_steps": steps,
        "curve": curve,
        "path": episodes[0].states.tolist(),
    }


def plan(quick: bool, methods=METHODS, scenarios=None, seeds=(0,), reward_modes=("time", "shaped")) -> list[Run]:
    """The grid of runs. Quick: free space, one seed, tiny budgets, few episodes."""
    if quick:
        scenarios = scenarios or ["HJCarFree-v0"]
        return [
            Run(m, e, s, r, timesteps=1000, eval_episodes=4, curve_every=500, curve_episodes=2)
            for e in scenarios for m in methods for s in seeds for r in (reward_modes if m in SHAPEABLE else ("time",))
        ]
    scenarios = scenarios or SCENARIOS
    return [
        Run(m, e, s, r, eval_episodes=100)
        for e in scenarios for m in methods for s in seeds for r in (reward_modes if m in SHAPEABLE else ("time",))
    ]


def merge_results(earlier: list[dict], new: list[dict]) -> list[dict]:
    """``earlier`` with the rows of ``new`` put in place (same method, env, reward and seed) or
    appended, ordered by scenario as in a full run."""
    key = lambda r: (r["env"], r["method"], r["reward"], r["seed"])  # noqa: E731
    rows = {key(r): r for r in earlier} | {key(r): r for r in new}
    order = {e: i for i, e in enumerate(SCENARIOS)}
    methods = {m: i for i, m in enumerate(METHODS)}
    return sorted(rows.values(), key=lambda r: (order.get(r["env"], len(order)), methods.get(r["method"], 0), r["seed"], r["reward"] != "time"))


def write_results(results: list[dict], out: Path, machine: str) -> None:
    """results.json (everything), results.csv and results.md (the table), and two figures."""
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "results.json", "w") as f:
        json.dump({"machine": machine, "results": results}, f, indent=1)
    cols = ["env", "method", "reward", "seed", "success", "collision", "ratio_mean", "ratio_p90", "regret_mean", "remaining_median", "train_seconds", "env_steps"]
    with open(out / "results.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=cols, extrasaction="ignore")
        w.writeheader()
        w.writerows(results)
    fmt = lambda v: f"{v:.3f}" if isinstance(v, float) else str(v)  # noqa: E731
    lines = [f"Machine: {machine}", "", summary_table(results), ""]
    lines += ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    lines += ["| " + " | ".join(fmt(r[c]) for c in cols) + " |" for r in results]
    (out / "results.md").write_text("\n".join(lines) + "\n")
    _plots(results, out)


def summary_table(results: list[dict]) -> str:
    """Markdown: a row per method (and reward), a column per scenario, each cell
    ``success (collisions), time / optimal`` (over successes) or, where nothing succeeded,
    ``success (collisions), remaining left`` (the median fraction of the optimal time still to go
    at the end)."""
    envs = [e for e in SCENARIOS if any(r["env"] == e for r in results)]
    rows: dict[tuple[str, str], dict[str, str]] = {}
    for r in results:
        cell = f"{r['success']:.0%} ({r['collision']:.0%})"
        if r["success"] > 0:
            cell += f", {r['ratio_mean']:.3f}"
        elif np.isfinite(r.get("remaining_median", np.inf)):
            cell += f", {r['remaining_median']:.2f} left"
        rows.setdefault((r["method"], r["reward"]), {})[r["env"]] = cell
    lines = ["| method | reward | " + " | ".join(envs) + " |", "|---|---|" + "---|" * len(envs)]
    for (method, reward), cells in rows.items():
        lines.append(f"| {method} | {reward} | " + " | ".join(cells.get(e, "") for e in envs) + " |")
    return "\n".join(lines)


def _plots(results: list[dict], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    envs = sorted({r["env"] for r in results})
    fig, axes = plt.subplots(2, len(envs), figsize=(5 * len(envs), 7), squeeze=False)
    for col, env_id in enumerate(envs):
        for r in results:
            if r["env"] == env_id and r["curve"]:
                steps = [p["steps"] for p in r["curve"]]
                label = f"{r['method']} ({r['reward']})"
                axes[0, col].plot(steps, [p["success"] for p in r["curve"]], label=label)
                axes[1, col].plot(steps, [p["ratio_mean"] for p in r["curve"]], label=label)
        axes[0, col].set_title(env_id)
        axes[0, col].set_ylabel("success rate")
        axes[1, col].set_ylabel("time / optimal (successes)")
        axes[1, col].set_xlabel("env steps")
        axes[0, col].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "learning_curves.png", dpi=100)
    plt.close(fig)

    fig, axes = plt.subplots(1, len(envs), figsize=(5 * len(envs), 5), squeeze=False)
    for col, env_id in enumerate(envs):
        ax = axes[0, col]
        from .figures import draw_obstacles

        draw_obstacles(ax, hjenv.load_map(_map(env_id)).obstacles)
        for r in results:
            if r["env"] == env_id and r["reward"] == "time" and r["seed"] == results[0]["seed"]:
                p = np.array(r["path"])
                style = dict(color="red", lw=2.5, zorder=5) if r["method"] == "expert" else dict(lw=1)
                ax.plot(p[:, 0], p[:, 1], label=("optimal (expert)" if r["method"] == "expert" else r["method"]), **style)
        ax.set_xlim(-1, 1)
        ax.set_ylim(-1, 1)
        ax.set_aspect("equal")
        ax.set_title(f"{env_id}: first held-out start")
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "paths.png", dpi=100)
    plt.close(fig)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="hjcar bench", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--quick", action="store_true", help="free space, tiny budgets: a couple of minutes")
    p.add_argument("--methods", nargs="*", default=METHODS, choices=METHODS)
    p.add_argument("--envs", nargs="*", default=None, choices=SCENARIOS)
    p.add_argument("--seeds", nargs="*", type=int, default=[0])
    p.add_argument("--reward-modes", nargs="*", default=["time", "shaped"], choices=["time", "shaped"])
    p.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="parallel processes")
    p.add_argument("--out", type=Path, default=Path("runs/bench"), help="results, figures and tensorboard logs")
    p.add_argument("--update", action="store_true", help="keep the rows of OUT/results.json that this call does not rerun")
    args = p.parse_args(argv)
    from joblib import Parallel, delayed

    runs = plan(args.quick, args.methods, args.envs, tuple(args.seeds), tuple(args.reward_modes))
    machine = f"{platform.node()} {platform.machine()} cores={os.cpu_count()} python={platform.python_version()}, {time.strftime('%Y-%m-%d')}"
    # solve (or load) every value function once before the workers share the cache
    for env_id in sorted({r.env_id for r in runs}):
        base = gym.make(env_id).unwrapped
        for goal_id in range(len(base.goals)):
            base.value_function(goal_id)
    t = time.perf_counter()
    results = Parallel(n_jobs=args.jobs, verbose=10)(delayed(execute)(r, args.out / "tensorboard") for r in runs)
    if args.update and (args.out / "results.json").exists():
        results = merge_results(json.loads((args.out / "results.json").read_text())["results"], results)
    write_results(results, args.out, machine)
    print((args.out / "results.md").read_text())
    print(f"{len(runs)} runs in {time.perf_counter() - t:.0f} s; results in {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

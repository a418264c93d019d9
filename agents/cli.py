"""The ``hjcar`` command line: ``hjcar solve``, ``hjcar rollout``, ``hjcar evaluate``, ``hjcar cache``."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np


def _solve(args) -> int:
    from hjenv.scenarios import get_scenario
    from planners import Car, free_space_time, solve

    scenario = get_scenario(args.scenario)
    grid = scenario.grid(args.grid)
    car = Car(controls=args.controls)
    goal = scenario.goals[0]
    vf = solve(car, grid, goal=goal, workspace=scenario.workspace(), scheme=args.scheme, tol=args.tol, quiet=args.quiet)
    i = vf.info
    print(f"scenario {scenario.name}: {scenario.description}; goal {goal}; grid {'x'.join(map(str, grid.shape))}")
    print(f"scheme {i.scheme}: {i.iterations} passes, residual {i.residuals[-1]:.2e} "
          f"({'converged' if i.converged else 'NOT converged'} to tol {i.tol:g}), {i.seconds:.2f} s "
          f"({i.ns_per_node_update:.1f} ns per node update, {i.threads} threads)")
    finite = np.isfinite(vf.values)
    print(f"reachable nodes {finite.mean():.1%}; max time-to-go {vf.values[finite].max():.3f}")
    if not scenario.obstacles:
        rng = np.random.default_rng(0)
        s = np.stack([rng.uniform(-0.5, 0.7, 2000), rng.uniform(-0.5, 0.7, 2000), rng.uniform(0, 2 * np.pi, 2000)], -1)
        exact = free_space_time(car, s, np.array(goal))
        u = vf.time_to_go(*s.T)
        ok = np.isfinite(u) & (exact > 0.3)
        rel = (u[ok] - exact[ok]) / exact[ok]
        print(f"error vs exact Reeds-Shepp time ({ok.sum()} starts): mean {100 * rel.mean():+.2f}%, "
              f"p95 {100 * np.percentile(rel, 95):+.2f}% (starts near walls included)")
    for name, start in scenario.starts.items():
        r = vf.rollout(start)
        print(f"start {name} {tuple(round(float(v), 3) for v in start)}: u={vf.time_to_go(*start):.3f}, "
              f"rollout {'reached' if r.reached else 'FAILED'} in {r.time:.3f} with {r.kinks} kinks")
    print(f"saved {vf.save(args.out or Path(f'{scenario.name}.npz'))}")
    return 0


def _rollout(args) -> int:
    from .rollouts import collect, save_npz, to_minari

    kwargs = json.loads(args.env_kwargs) if args.env_kwargs else {}
    episodes = collect(args.env, args.episodes, seed=args.seed, env_kwargs=kwargs, progress=not args.quiet)
    ok = episodes.terminations.sum()
    print(f"{args.env}: {args.episodes} expert episodes, {int(episodes.lengths.sum())} steps, "
          f"{int(ok)} terminated (success or collision), mean return {episodes.rewards.sum() / args.episodes:.3f}")
    print(f"saved {save_npz(episodes, args.out)}")
    if args.minari:
        dataset = to_minari(args.minari, args.env, args.episodes, seed=args.seed, env_kwargs=kwargs, progress=not args.quiet)
        print(f"Minari dataset {args.minari}: {dataset.total_episodes} episodes, {dataset.total_steps} steps")
    return 0


def _evaluate(args) -> int:
    import gymnasium as gym

    import hjenv  # noqa: F401

    from .evaluation import RandomPolicy, evaluate
    from .expert import HJExpert

    print(f"{'env':<26}{'policy':<8}{'success':>9}{'collisions':>11}{'mean':>8}{'p90':>8}{'max':>8}")
    for env_id in args.envs:
        env = gym.make(env_id)
        policies = {"expert": HJExpert(env), "random": RandomPolicy(env.action_space, seed=args.seed)}
        if args.policy:
            from stable_baselines3.common.policies import ActorCriticPolicy

            policies = {"loaded": ActorCriticPolicy.load(args.policy)}
        for name, policy in policies.items():
            s, _ = evaluate(policy, env, n_episodes=args.episodes, seed=args.seed, progress=not args.quiet)
            print(f"{env_id:<26}{name:<8}{s['success']:>9.1%}{round(s['collision'] * s['episodes']):>11d}"
                  f"{s['ratio_mean']:>8.3f}{s['ratio_p90']:>8.3f}{s['ratio_max']:>8.3f}")
    print("ratios: achieved time / the solver's optimal time from the same start (successes only)")
    return 0


def _figures(args) -> int:
    from .figures import make_all

    numbers = make_all(args.out, quiet=args.quiet)
    print(f"figures in {args.out}:")
    for name in ("isosurface", "contour", "three_paths", "three_paths_obstacles", "parallel_parking", "narrow_spot", "energy_tradeoff"):
        print(f"  {name}.png: {numbers[name]}")
    print(f"  expert.gif: {numbers['expert_gif']}")
    print(f"free-space solve: {numbers['solve']['free']['iterations']} passes (the paper: roughly 25)")
    return 0


def _cache(args) -> int:
    from hjenv.cache import cache_dir, cache_entries, prune_cache

    directory = cache_dir()
    if args.action == "list":
        entries = cache_entries(directory)
        print(f"{directory}: {len(entries)} value functions, {sum(e['bytes'] for e in entries) / 2**20:.1f} MiB")
        for e in entries:
            state = "current" if e["current"] and e["valid"] else ("damaged" if not e["valid"] else f"stale (solver version {e['solver_version']})")
            shape = "x".join(map(str, e.get("grid", ()))) or "?"
            print(f"  {e['path'].name}  {e['bytes'] / 2**20:7.1f} MiB  grid {shape:>12}  {state}")
        return 0
    removed = prune_cache(directory, everything=args.action == "clear")
    print(f"removed {len(removed)} files from {directory}")
    return 0


def _grid_shape(text: str) -> tuple[int, int, int]:
    try:
        shape = tuple(int(v) for v in text.lower().split("x"))
    except ValueError:
        shape = ()
    if len(shape) != 3 or min(shape[:2]) < 3 or shape[2] < 4:
        raise argparse.ArgumentTypeError(f"expected NXxNYxNT with NX, NY >= 3 and NT >= 4, e.g. 101x101x72, got {text!r}")
    return shape


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ["bench"]:  # its own parser: python -m agents.benchmark --help
        from .benchmark import main as bench

        return bench(argv[1:])
    parser = argparse.ArgumentParser(prog="hjcar", description="Time-optimal car paths by HJB sweeping.")
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("bench", help="RL baselines against the optimum (hjcar bench --help)", add_help=False)
    from hjenv.scenarios import SCENARIOS

    p = sub.add_parser("solve", help="solve a built-in scenario and print a summary",
                       formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--scenario", default="free", choices=sorted(SCENARIOS), help="the built-in scenario")
    p.add_argument("--scheme", default="semi_lagrangian", choices=["semi_lagrangian", "paper"], help="the numerical scheme")
    p.add_argument("--grid", type=_grid_shape, default=None, help="NXxNYxNT, e.g. 101x101x72 (default: the scenario's)")
    p.add_argument("--controls", default="box", choices=["box", "reeds_shepp", "dubins"], help="the car's control set")
    p.add_argument("--tol", type=float, default=1e-6, help="stop when a pass changes no value by more than this")
    p.add_argument("--out", type=Path, default=None, help="where to write the value function (default SCENARIO.npz here)")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=_solve)

    p = sub.add_parser("cache", help="list the cached value functions, or remove stale or all of them")
    p.add_argument("action", choices=["list", "prune", "clear"], help="list; prune: remove stale and damaged files; clear: remove all")
    p.set_defaults(func=_cache)

    p = sub.add_parser("figures", help="regenerate the paper's figures from the solver")
    p.add_argument("--out", type=Path, default=Path("figures"))
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=_figures)

    p = sub.add_parser("rollout", help="collect expert episodes into an npz file (and a Minari dataset)")
    p.add_argument("--env", default="HJCar-v0", help="a registered id (default HJCar-v0)")
    p.add_argument("--episodes", "-n", type=int, default=10)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=Path("episodes.npz"))
    p.add_argument("--minari", default=None, metavar="DATASET_ID", help="also write a Minari dataset, e.g. hjcar/HJCar/expert-v0")
    p.add_argument("--env-kwargs", default=None, help="JSON kwargs for gym.make")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=_rollout)

    p = sub.add_parser("evaluate", help="success, collisions and time / optimal of the expert and a random policy")
    p.add_argument("--envs", nargs="*", default=["HJCarFree-v0", "HJCar-v0"])
    p.add_argument("--episodes", "-n", type=int, default=50)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--policy", default=None, help="evaluate a saved SB3 ActorCriticPolicy instead")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=_evaluate)
    args = parser.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())

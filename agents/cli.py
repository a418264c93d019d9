"""The ``hjcar`` command line: ``hjcar solve``, ``hjcar rollout``, ``hjcar evaluate``, ``hjcar cache``."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np


def _solve(args) -> int:
    from planners import Goal, free_space_time, solve

    m = args.map
    grid = m.grid(args.grid)
    car = args.car
    goal = Goal(*(args.goal or m.goals[0]), position_tol=args.position_tol, heading_tol=args.heading_tol)
    label = f"{m.name}, {'x'.join(map(str, grid.shape))}"
    settings = m.solver if args.scheme == "semi_lagrangian" else {}  # the map's settings are the default scheme's
    vf = solve(car, grid, goal=goal, workspace=m.workspace(), scheme=args.scheme, tol=args.tol, quiet=args.quiet, label=label,
               **settings)
    i = vf.info
    print(f"map {m.name}: {m.description or 'no description'}; goal {goal.pose.tolist()}; grid {'x'.join(map(str, grid.shape))}")
    print(f"car W={car.W:g}, d={car.d:g}, R={car.R:g}, controls {car.controls}")
    print(f"scheme {i.scheme}: {i.iterations} passes, residual {i.residuals[-1]:.2e} "
          f"({'converged' if i.converged else 'NOT converged'} to tol {i.tol:g}), {i.seconds:.2f} s "
          f"({i.ns_per_node_update:.1f} ns per node update, {i.threads} threads)")
    finite = np.isfinite(vf.values)
    print(f"reachable nodes {finite.mean():.1%}; max time-to-go {vf.values[finite].max():.3f}")
    if not m.obstacles and goal.is_point:
        rng = np.random.default_rng(0)
        x0, x1, y0, y1 = m.bounds
        s = np.stack([rng.uniform(x0 + 0.25 * (x1 - x0), x1 - 0.15 * (x1 - x0), 2000),
                      rng.uniform(y0 + 0.25 * (y1 - y0), y1 - 0.15 * (y1 - y0), 2000), rng.uniform(0, 2 * np.pi, 2000)], -1)
        exact = free_space_time(car, s, goal.pose)
        u = vf.time_to_go(*s.T)
        ok = np.isfinite(u) & (exact > 0.3)
        rel = (u[ok] - exact[ok]) / exact[ok]
        print(f"error vs exact Reeds-Shepp time ({ok.sum()} starts): mean {100 * rel.mean():+.2f}%, "
              f"p95 {100 * np.percentile(rel, 95):+.2f}% (starts near walls included)")
    for name, start in m.starts.items():
        if not vf.problem.admissible(*start):
            print(f"start {name} {tuple(round(float(v), 3) for v in start)}: inadmissible for this car")
            continue
        r = vf.rollout(start)
        print(f"start {name} {tuple(round(float(v), 3) for v in start)}: u={vf.time_to_go(*start):.3f}, "
              f"rollout {'reached' if r.reached else 'FAILED'} in {r.time:.3f} with {r.kinks} kinks")
    print(f"saved {vf.save(args.out or Path(f'{m.name}.npz'))}")
    if args.plot:
        from .figures import map_value

        map_value(vf, m.starts, args.plot)
        print(f"plotted {args.plot}")
    return 0


def _solve_many(args) -> int:
    from .solve_many import solve_family

    report = solve_family(args.family, args.seeds, grid_shape=args.grid, address=args.address,
                          num_cpus=args.num_cpus, progress=not args.quiet)
    print(f"{args.family}: {report['solved']} solved, {report['skipped']} already cached, {len(report['failed'])} failed "
          f"in {report['wall_seconds']:.1f} s wall ({report['solve_seconds_mean']:.1f} s per map solved, "
          f"{report['workers']} workers); cache {report['cache_dir']}")
    for seed, error in sorted(report["failed"].items()):
        print(f"  seed {seed}: FAILED: {error}")
    return 1 if report["failed"] else 0


def _rollout(args) -> int:
    from .rollouts import collect, save_npz, to_minari

    kwargs = args.env_kwargs or {}
    dataset = None
    if args.minari:  # the same episodes go to the npz file and the dataset: collected once
        episodes, dataset = to_minari(args.minari, args.env, args.episodes, seed=args.seed, env_kwargs=kwargs,
                                      progress=not args.quiet, author=args.author, author_email=args.author_email)
    else:
        episodes = collect(args.env, args.episodes, seed=args.seed, env_kwargs=kwargs, progress=not args.quiet)
    ok = episodes.terminations.sum()
    print(f"{args.env}: {args.episodes} expert episodes, {int(episodes.lengths.sum())} steps, "
          f"{int(ok)} terminated (success or collision), mean return {episodes.rewards.sum() / args.episodes:.3f}")
    print(f"saved {save_npz(episodes, args.out)}")
    if dataset is not None:
        print(f"Minari dataset {args.minari}: {dataset.total_episodes} episodes, {dataset.total_steps} steps")
    return 0


def _evaluate(args) -> int:
    import gymnasium as gym

    import hjenv  # noqa: F401

    from .evaluation import RandomPolicy, evaluate
    from .expert import HJExpert

    print(f"{'env':<26}{'policy':<8}{'success':>9}{'collisions':>11}{'mean':>8}{'p90':>8}{'max':>8}")
    for env_id in args.envs:
        env = gym.make(env_id, **({"map": args.map} if args.map else {}))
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


def _map(text: str):
    from hjenv.maps import load_map

    try:
        return load_map(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def _pose(text: str) -> tuple[float, float, float]:
    try:
        pose = tuple(float(v) for v in text.split(","))
    except ValueError:
        pose = ()
    if len(pose) != 3 or not np.isfinite(pose).all():
        raise argparse.ArgumentTypeError(f"expected X,Y,THETA (three numbers, theta in radians), got {text!r}")
    return pose


def _car(text: str):
    from planners import Car

    fields = {}
    for part in filter(None, text.split(",")):
        key, _, value = part.partition("=")
        if key not in ("W", "d", "R", "controls") or not value:
            raise argparse.ArgumentTypeError(f"expected KEY=VALUE pairs among W, d, R, controls, e.g. W=4,d=0.07,R=0.04, got {text!r}")
        try:
            fields[key] = value if key == "controls" else float(value)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{key} must be a number, got {value!r}") from None
    try:
        return Car(**fields)
    except (TypeError, ValueError) as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def _seeds(text: str) -> range:
    start, sep, stop = text.partition(":")
    try:
        seeds = range(int(start), int(stop)) if sep else range(int(start), int(start) + 1)
    except ValueError:
        seeds = range(0)
    if len(seeds) == 0 or seeds.start < 0:
        raise argparse.ArgumentTypeError(f"expected START:STOP (STOP excluded, 0 <= START < STOP) or one seed, got {text!r}")
    return seeds


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("hjcar")
    except PackageNotFoundError:
        return "unknown (not installed)"


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ["bench"]:  # its own parser: python -m agents.benchmark --help
        from .benchmark import main as bench

        return bench(argv[1:])
    args = build_parser().parse_args(argv)
    if getattr(args, "car_controls", None):
        from dataclasses import replace

        args.car = replace(args.car, controls=args.car_controls)
    return args.func(args)


def build_parser() -> argparse.ArgumentParser:
    """The ``hjcar`` parser (``bench`` has its own: ``hjcar bench --help``)."""
    from hjenv.maps import builtin_maps

    fmt = argparse.ArgumentDefaultsHelpFormatter
    parser = argparse.ArgumentParser(prog="hjcar", description="Time-optimal car paths by HJB sweeping.", formatter_class=fmt)
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    sub.add_parser("bench", help="RL baselines against the optimum (hjcar bench --help)", add_help=False)

    p = sub.add_parser("solve", help="solve a map for one goal and print a summary", formatter_class=fmt,
                       description="Solve the time-to-go to a goal on a built-in map or your own (JSON, YAML, or a ROS "
                                   "map_server occupancy-grid YAML), print what it found and save the value function.")
    p.add_argument("--map", type=_map, default="free", help=f"a built-in map {sorted(builtin_maps())} or a map file")
    p.add_argument("--scenario", type=_map, dest="map", help=argparse.SUPPRESS)  # the older name of --map
    p.add_argument("--goal", type=_pose, default=None, help="X,Y,THETA (default: the map's first goal)")
    p.add_argument("--position-tol", type=float, default=0.0, help="goal set: centre within this of the goal's (0: a point goal)")
    p.add_argument("--heading-tol", type=float, default=0.0, help="goal set: heading within this of the goal's")
    p.add_argument("--car", type=_car, default="W=4,d=0.07,R=0.04", help="the car: W (turning rate), d (half length), R (half width), controls")
    p.add_argument("--controls", dest="car_controls", default=None, choices=["box", "reeds_shepp", "dubins"], help="the car's control set (as controls= in --car)")
    p.add_argument("--scheme", default="semi_lagrangian", choices=["semi_lagrangian", "paper"], help="the numerical scheme")
    p.add_argument("--grid", type=_grid_shape, default=None, help="NXxNYxNT, e.g. 161x161x96 (default: the map's)")
    p.add_argument("--tol", type=float, default=1e-6, help="stop when a pass changes no value by more than this")
    p.add_argument("--out", type=Path, default=None, help="where to write the value function (default: MAP.npz here)")
    p.add_argument("--plot", type=Path, default=None, help="also draw the solved map (least time-to-go, paths from its starts) to this PNG")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_solve)

    p = sub.add_parser("solve-many", help="solve a seeded family of maps on Ray, into the cache", formatter_class=fmt,
                       description="Solve every map of a family (one Ray task per map) into the value-function cache; "
                                   "maps already cached are skipped, failures are reported per seed.")
    p.add_argument("--family", default="parking-lot", choices=["parking-lot"], help="the family of maps")
    p.add_argument("--seeds", type=_seeds, default="0:10", help="START:STOP, the map seeds (STOP excluded)")
    p.add_argument("--grid", type=_grid_shape, default=None, help="NXxNYxNT (default: the family's)")
    p.add_argument("--address", default=None, help="join this Ray cluster (e.g. auto or ray://host:10001); default: start a local Ray")
    p.add_argument("--num-cpus", type=int, default=None, help="CPUs of the local Ray (default: all)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_solve_many)

    p = sub.add_parser("cache", help="list the cached value functions, or remove stale or all of them", formatter_class=fmt)
    p.add_argument("action", choices=["list", "prune", "clear"], help="list; prune: remove stale and damaged files; clear: remove all")
    p.set_defaults(func=_cache)

    p = sub.add_parser("figures", help="regenerate the paper's figures from the solver", formatter_class=fmt)
    p.add_argument("--out", type=Path, default=Path("figures"), help="folder for the PNG and GIF files")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=_figures)

    p = sub.add_parser("rollout", help="collect expert episodes into an npz file (and a Minari dataset)", formatter_class=fmt)
    p.add_argument("--env", default="HJCar-v0", help="a registered id, e.g. HJCarGoal-v0 or HJCarParkingLot-v0")
    p.add_argument("--episodes", "-n", type=_positive, default=10, help="number of episodes")
    p.add_argument("--seed", type=int, default=0, help="episode k is reset with seed SEED + k")
    p.add_argument("--out", type=Path, default=Path("episodes.npz"), help="the npz file to write")
    p.add_argument("--minari", default=None, metavar="DATASET_ID", help="also write a Minari dataset of the same episodes, e.g. hjcar/HJCar/expert-v0")
    p.add_argument("--author", default="HJCar developers", help="the Minari dataset's author")
    p.add_argument("--author-email", default=None, help="the Minari dataset's author e-mail")
    p.add_argument("--env-kwargs", type=_json_dict, default=None, help='JSON kwargs for gym.make, e.g. \'{"map": "free"}\'')
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_rollout)

    p = sub.add_parser("evaluate", help="success, collisions and time / optimal of the expert and a random policy", formatter_class=fmt)
    p.add_argument("--envs", nargs="*", default=["HJCarFree-v0", "HJCar-v0"], help="registered ids")
    p.add_argument("--episodes", "-n", type=_positive, default=50, help="episodes per env")
    p.add_argument("--seed", type=int, default=0, help="episode k is reset with seed SEED + k")
    p.add_argument("--policy", default=None, help="evaluate a saved SB3 ActorCriticPolicy instead")
    p.add_argument("--map", default=None, help="drive every id on this map (a built-in name or a map file) instead of its own")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_evaluate)
    return parser


def _positive(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        n = 0
    if n < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {text!r}")
    return n


def _json_dict(text: str) -> dict:
    try:
        value = json.loads(text)
    except json.JSONDecodeError as err:
        raise argparse.ArgumentTypeError(f"not valid JSON ({err}): {text!r}") from None
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError(f"expected a JSON object of keyword arguments, got {text!r}")
    return value


if __name__ == "__main__":
    sys.exit(main())

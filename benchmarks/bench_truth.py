"""The solver's time-to-go against independent truth, per scenario.

For each scenario: its named starts and ``--starts`` random admissible ones, and for each of
them the free-space optimal time to the goal set (a lower bound, over a dense sample of the
set) and the shortest collision-free path known (an upper bound): the shortest Reeds-Shepp path
of the rear axle that OMPL's AORRTC finds (each query in a process of its own, the path checked
every millimetre after simplifying), or the rollout of any version's value function where that
is shorter, verified independently with shapely every millimetre of the footprint's motion
(:func:`planners.truth.verified_time`), this run's or one kept from an earlier run. In tight
spots the rollouts are often the shorter: OMPL's
AORRTC finds paths slowly where a car must reverse several times, and its Reeds-Shepp paths
never turn on the spot, which the car can. Starts whose free-space path
to the set is collision-free have an exact value: the lower bound; the others are where the
scheme alone decides. Prints the machine and a table of ``u / exact`` and ``u / best path``
(median / p90 / max), the least ``u / lower`` (below 1 the solver undercuts the free-space
time, which cannot be), the starts with ``u = inf`` although a path is known, and those whose
``u`` exceeds the version's own verified rollout (there ``u`` is provably too high); then, per
scenario, the three blocked starts with the highest ``u / best path`` above 1.01 (this
checkout's), with ``u``, OMPL's path and the rollout, to follow a maximum to its start.

The random starts are drawn without the solver, so ``--against DIR`` (another checkout, e.g.
``git worktree add DIR <commit>``) evaluates that version's solve on the same starts against the
same OMPL paths, in a fresh process, row beside row. OMPL's answers are kept in ``--truth-cache``
(default ``runs/truth-cache.json``), keyed by scenario, start, time limit and seed; a start's
best OMPL path is the shortest of every query kept for it, so a run with a longer
``--time-limit`` tightens the bounds of every later run. The shortest verified rollout from each
start, of every version run so far, is kept there too: a table does not depend on which
checkouts ran beside each other. The shortest verified path known from each blocked start is kept
in the repository, as the car's controls (``benchmarks/best_paths.json``, ``--paths``), and
verified again before each use, so that every machine's table sets u against the same paths;
``--save-paths`` writes the shortest of this run's, the cache's and the kept ones there.

    python benchmarks/bench_truth.py                      # every built-in map and post_and_bar, 50 random starts
    python benchmarks/bench_truth.py --quick              # small grids, few starts, short queries
    python benchmarks/bench_truth.py --scenarios parallel_parking --against ../main-before
    python benchmarks/bench_truth.py --scenarios narrow_spot --option factor_horizon=0.6 --against .   # a solve option
    python benchmarks/bench_truth.py --time-limit 10 --save-paths   # longer queries, their paths kept
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numba
import numpy as np

from hjenv.maps import builtin_maps
from planners import Car, Goal, Problem, Workspace, free_space_path, free_space_time
from planners.atomic import atomic_write
from planners.truth import best_path, control_rows, verified_rows_time, verified_time

POSITION_TOL, HEADING_TOL = 0.02, 0.1
PATHS = Path(__file__).with_name("best_paths.json")
PATHS_FORMAT = 1


def dense_goal_samples(goal: Goal, n_angle: int = 64, n_radius: int = 5, n_heading: int = 21) -> np.ndarray:
    """Poses filling the goal set (its edge densely): for the free-space lower bound."""
    if goal.is_point:
        return goal.pose[None, :]
    a = np.linspace(0, 2 * np.pi, n_angle, endpoint=False)
    r = goal.position_tol * np.linspace(0, 1, n_radius)
    h = goal.theta + goal.heading_tol * np.linspace(-1, 1, n_heading)
    A, R, H = np.meshgrid(a, r, h, indexing="ij")
    return np.stack([goal.x + R * np.cos(A), goal.y + R * np.sin(A), H], -1).reshape(-1, 3)


def free_space_bound(problem: Problem, start, samples: np.ndarray) -> tuple[float, bool]:
    """The free-space time from ``start`` to the nearest sample (``~`` the set's lower bound),
    and whether that path is collision-free (then it is the exact value, up to the sampling)."""
    times = free_space_time(problem.car, np.asarray(start)[None, :], samples)
    n = int(np.argmin(times))
    clear = problem.rows_clear(start, free_space_path(problem.car, np.asarray(start), samples[n]))
    return float(times[n]), clear


def random_starts(problem: Problem, samples: np.ndarray, n: int, seed: int, box, min_time: float = 0.25) -> np.ndarray:
    """``n`` admissible poses in ``box`` (x0, x1, y0, y1) outside the goal set at least
    ``min_time`` from it in free space; drawn without the solver, so every version is judged on
    the same ones."""
    rng = np.random.default_rng(seed)
    x0, x1, y0, y1 = box
    out = []
    while len(out) < n:
        s = np.array([rng.uniform(x0, x1), rng.uniform(y0, y1), rng.uniform(-np.pi, np.pi)])
        if problem.admissible(*s) and not problem.reached(*s) and free_space_time(problem.car, s[None], samples).min() >= min_time:
            out.append(s)
    return np.array(out).reshape(-1, 3)


# A point goal with obstacles beside it: a post 0.05 behind the parked car's rear bumper and a
# bar above it (the solver factors point goals; the maps' goal sets it does not).
POST_AND_BAR = {"goal": [0.5, 0.5, 0.0], "obstacles": [[[0.36, 0.49], [0.38, 0.49], [0.38, 0.51], [0.36, 0.51]],
                                                      [[0.3, 0.59], [0.7, 0.59], [0.7, 0.61], [0.3, 0.61]]],
                "shape": [101, 101, 72], "box": [0.0, 0.9, 0.1, 0.9]}
SCENES = sorted(builtin_maps()) + ["post_and_bar"]


def scene_spec(name: str) -> dict:
    """What a solve needs to build the scene's problem, in JSON (for another checkout too)."""
    if name == "post_and_bar":
        return dict(POST_AND_BAR)
    return {"map": name, "goal_set": [POSITION_TOL, HEADING_TOL]}


def scenario_problem(name: str) -> tuple[Problem, np.ndarray, tuple]:
    """The scene's problem, its named starts and the box random starts are drawn in."""
    spec = scene_spec(name)
    if "map" in spec:
        sc = builtin_maps()[name]
        goal = Goal(*sc.goals[0], *spec["goal_set"])
        return Problem(Car(), sc.workspace(), goal), np.array(list(sc.starts.values())).reshape(-1, 3), sc.workspace().bounds
    workspace = Workspace(obstacles=tuple(tuple(map(tuple, o)) for o in spec["obstacles"]))
    return Problem(Car(), workspace, Goal(*spec["goal"])), np.zeros((0, 3)), tuple(spec["box"])


def _start(start) -> list[float]:
    """A start as the cache's keys write it."""
    return [round(float(v), 12) for v in start]


def truth_key(name: str, start, time_limit: float, seed: int) -> str:
    """The cache's key of one OMPL query."""
    return json.dumps([name, _start(start), time_limit, seed])


def start_key(name: str, start) -> str:
    """One start of one scene, as the cache's keys and the kept paths name it."""
    return json.dumps([name, _start(start)])


def rollout_key(name: str, start) -> str:
    """The cache's key of the shortest verified rollout from a start, of any version run so far."""
    return json.dumps([name, _start(start), "rollout"])


def is_rollout_key(key: str) -> bool:
    return json.loads(key)[2:3] == ["rollout"]


def load_paths(path: Path, missing_ok: bool = False) -> list[dict]:
    """The kept shortest paths (``--paths``): entries ``{"scene", "start", "source", "rows"}``;
    none if the file is missing and ``missing_ok`` (a file ``--save-paths`` is to start)."""
    if not path.exists():
        if missing_ok:
            return []
        raise SystemExit(f"--paths: no file {path} (--save-paths starts one)")
    data = json.loads(path.read_text())
    if not isinstance(data, dict) or data.get("format") != PATHS_FORMAT or not isinstance(data.get("paths"), list):
        raise SystemExit(f"{path}: not a kept-paths file of format {PATHS_FORMAT} "
                         f"(a JSON object with \"format\": {PATHS_FORMAT} and a \"paths\" list)")
    for entry in data["paths"]:
        if not (isinstance(entry, dict) and {"scene", "start", "source", "rows"} <= entry.keys()):
            raise SystemExit(f"{path}: each path needs scene, start, source and rows; got {str(entry)[:200]}")
    return data["paths"]


def kept_times(problem: Problem, name: str, paths: list[dict]) -> dict[str, tuple[float, dict]]:
    """The scene's kept paths, each verified now (a path is evidence, its stored time is not):
    per start, the time of the shortest that verifies and its entry. One that does not verify is
    named on stderr and not used."""
    out: dict[str, tuple[float, dict]] = {}
    for entry in paths:
        if entry["scene"] != name:
            continue
        t = verified_rows_time(problem, entry["start"], entry["rows"])
        if not np.isfinite(t):
            print(f"warning: the kept {entry['source']} path of {name} from {entry['start']} does not verify: not used", file=sys.stderr)
            continue
        key = start_key(name, entry["start"])
        if t < out.get(key, (np.inf,))[0]:
            out[key] = (t, entry)
    return out


def known_paths(problem: Problem, name: str, rows: list[dict], cache: dict, paths: list[dict]):
    """Per start of ``rows`` (:func:`truth`'s): the shortest OMPL path in the cache, the shortest
    verified rollout in the cache (of any version run before: a path once verified bounds the
    time from its start whichever version drove it), and the kept path's time, verified now
    (``inf`` where none); and the kept paths by start (:func:`kept_times`)."""
    starts = [r["start"] for r in rows]
    ompl = np.array([np.inf if r["upper"] is None else r["upper"] for r in rows])
    earlier = np.array([cache.get(rollout_key(name, s), {}).get("upper", np.inf) for s in starts])
    kept = kept_times(problem, name, paths)
    reference = np.array([kept.get(start_key(name, s), (np.inf,))[0] for s in starts])
    return ompl, earlier, kept, reference


def shortest_verified(problem: Problem, name: str, start, cache: dict, kept: dict) -> dict | None:
    """The shortest path from ``start`` that verifies now, of the kept one and those in the
    cache (OMPL's, the rollouts), as a kept entry; ``None`` if none does."""
    best, best_entry = kept.get(start_key(name, start), (np.inf, None))
    for key, entry in cache.items():
        if start_key(*json.loads(key)[:2]) != start_key(name, start) or "rows" not in entry or entry["upper"] is None or entry["upper"] >= best - 1e-12:
            continue
        t = verified_rows_time(problem, start, entry["rows"])
        if t < best - 1e-12:
            source = entry.get("source", "rollout") if is_rollout_key(key) else f"AORRTC {json.loads(key)[2]:g} s, seed {json.loads(key)[3]}"
            best, best_entry = t, {"scene": name, "start": _start(start), "source": source, "rows": entry["rows"]}
    return best_entry


def truth(name: str, n_random: int, time_limit: float, seed: int, cache: dict, jobs: int = 1) -> list[dict]:
    """Per start: the lower bound, whether its path is clear, and the shortest path OMPL found
    (blocked starts): this run's query, or any other kept in ``cache`` for the same start (a
    longer one, another seed), each a verified upper bound."""
    problem, named, box = scenario_problem(name)
    samples = dense_goal_samples(problem.goal)
    starts = np.concatenate([named, random_starts(problem, samples, n_random, seed, box)])
    known: dict[str, float] = {}  # the shortest cached OMPL path per (scenario, start)
    for key, entry in cache.items():
        if is_rollout_key(key):
            continue
        where = start_key(*json.loads(key)[:2])
        if entry["upper"] is not None:
            known[where] = min(known.get(where, np.inf), entry["upper"])
    missing = [s for s in starts if truth_key(name, s, time_limit, seed) not in cache]
    bounds = [free_space_bound(problem, s, samples) for s in missing]
    blocked = [n for n, (_, clear) in enumerate(bounds) if not clear]
    with ThreadPoolExecutor(jobs) as pool:  # each query runs in a process of its own
        found = dict(zip(blocked, pool.map(lambda n: best_path(problem, missing[n], time_limit=time_limit, seed=seed), blocked)))
    for n, (s, (low, clear)) in enumerate(zip(missing, bounds)):
        entry = {"start": s.tolist(), "lower": low, "clear": bool(clear), "upper": None}
        if n in found and np.isfinite(found[n].length):
            entry |= {"upper": found[n].length, "rows": found[n].rows.tolist()}
        cache[truth_key(name, s, time_limit, seed)] = entry
    rows = []
    for s in starts:
        key = truth_key(name, s, time_limit, seed)
        entry = dict(cache[key])
        if not entry["clear"]:
            best = min(known.get(start_key(name, s), np.inf), np.inf if entry["upper"] is None else entry["upper"])
            entry["upper"] = None if best == np.inf else best
        rows.append(entry)
    return rows


SOLVE = """
import json, sys
import numpy as np
sys.path.insert(0, sys.argv[1])
from hjenv.maps import builtin_maps
from planners import Car, Goal, Grid, Workspace, solve
spec, shape = json.loads(sys.argv[2]), sys.argv[3]
options = json.loads(sys.argv[5])
if "map" in spec:
    sc = builtin_maps()[spec["map"]]
    goal, workspace = Goal(*sc.goals[0], *spec["goal_set"]), sc.workspace()
    grid = sc.grid(tuple(int(v) for v in shape.split("x")) if shape != "-" else None)
    options = {**getattr(sc, "solver", {}), **options}  # the map's settings (none in older checkouts), then --option's
else:
    goal = tuple(spec["goal"])
    workspace = Workspace(obstacles=tuple(tuple(map(tuple, o)) for o in spec["obstacles"]))
    grid = Grid(tuple(int(v) for v in shape.split("x")) if shape != "-" else tuple(spec["shape"]))
solve(Car(), Grid((21, 21, 8), grid.xlim, grid.ylim), goal=goal, workspace=workspace, quiet=True)  # compile
vf = solve(Car(), grid, goal=goal, workspace=workspace, quiet=True, **options)
starts = np.load(sys.argv[4])
paths = []
for s in starts:
    ro = vf.rollout(s)  # the solver's own policy: a path to verify, not a truth
    paths.append({"states": ro.states.tolist(), "controls": ro.controls.tolist(), "times": ro.times.tolist()} if ro.reached else None)
print(json.dumps({"grid": "x".join(map(str, grid.shape)), "seconds": vf.info.seconds, "u": vf.time_to_go(*starts.T).tolist(), "paths": paths}))
"""


def solve_at(root: str, name: str, shape: str, starts: np.ndarray, options: dict | None = None) -> dict:
    """The time-to-go at ``starts`` of the checkout at ``root``, solved in a fresh process with
    ``options`` (keyword arguments of ``solve``)."""
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "starts.npy")
        np.save(path, starts)
        out = subprocess.run([sys.executable, "-c", SOLVE, root, json.dumps(scene_spec(name)), shape, path, json.dumps(options or {})],
                             cwd=os.path.dirname(root), capture_output=True, text=True)
    if out.returncode:
        raise RuntimeError(f"the solve with {root} failed:\n{out.stderr[-2000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def solve_options(pairs: list[str]) -> dict:
    """``["factor_horizon=0.6", ...]`` as keyword arguments of ``solve``."""
    options = {}
    for pair in pairs:
        name, sep, value = pair.partition("=")
        if not sep or not name.isidentifier():
            raise SystemExit(f"--option must be NAME=VALUE with VALUE in JSON, got {pair!r}")
        try:
            options[name] = json.loads(value)
        except json.JSONDecodeError as err:
            raise SystemExit(f"--option {name}: {value!r} is not JSON ({err})") from None
    return options


def worst_starts(ratio: np.ndarray, counted: np.ndarray, n: int = 3, above: float = 1.01) -> list[int]:
    """The indices of the ``n`` highest ``ratio`` among the ``counted`` starts that exceed
    ``above``, highest first."""
    order = [int(q) for q in np.argsort(-np.where(counted, ratio, -np.inf), kind="stable") if counted[q] and ratio[q] > above]
    return order[:n]


def summary(ratios) -> str:
    if not len(ratios):
        return "-"
    r = np.asarray(ratios)
    return f"{np.median(r):.3f} / {np.percentile(r, 90):.3f} / {r.max():.3f}"


def row(name: str, version: str, result: dict, rows: list[dict], best: np.ndarray, own: np.ndarray) -> str:
    """One version's line: ``best`` is the shortest path known from each start (OMPL's, every
    version's verified rollout), ``own`` this version's verified rollout times."""
    u = np.array(result["u"])
    lower = np.array([r["lower"] for r in rows])
    clear = np.array([r["clear"] for r in rows])
    found = ~clear & np.isfinite(best)
    finite = np.isfinite(u)
    least = np.min(u[finite] / lower[finite]) if finite.any() else np.nan
    above = int((found & finite & (u > 1.005 * own)).sum())
    return (f"| {name} | {version} | {result['grid']} | {result['seconds']:.1f} | {clear.sum()} / {(~clear).sum()} | "
            f"{summary(u[clear & finite] / lower[clear & finite])} | {summary(u[found & finite] / best[found & finite])} | "
            f"{least:.3f} | {int((found & ~finite).sum())} | {above} | {int((~clear & ~np.isfinite(best)).sum())} |")


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenarios", nargs="+", default=SCENES, choices=SCENES)
    parser.add_argument("--starts", type=int, default=50, help="random starts per scenario (default 50)")
    parser.add_argument("--time-limit", type=float, default=3.0, help="seconds per OMPL query (default 3)")
    parser.add_argument("--grid", default=None, help="NXxNYxNT for every scenario (default: each scenario's own)")
    parser.add_argument("--quick", action="store_true", help="81x81x48 grids, 5 starts, 1 s queries")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--jobs", type=int, default=1, help="OMPL queries run at once (default 1)")
    parser.add_argument("--against", help="another checkout of this project, solved on the same starts")
    parser.add_argument("--option", action="append", default=[], metavar="NAME=VALUE",
                        help="a keyword argument of solve for this checkout (VALUE in JSON), e.g. factor_horizon=0.6; repeatable")
    parser.add_argument("--truth-cache", type=Path, default=Path("runs/truth-cache.json"))
    parser.add_argument("--paths", type=Path, default=PATHS,
                        help=f"the kept shortest verified paths, each verified again before use (default {PATHS.relative_to(PATHS.parents[1])})")
    parser.add_argument("--save-paths", action="store_true",
                        help="write every blocked start's shortest verified path known (this run's, the cache's, the kept one) to --paths")
    args = parser.parse_args(argv)
    if args.quick:
        args.starts, args.time_limit, args.grid = 5, 1.0, "81x81x48"
    here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    versions = {"this": here} | ({f"against {args.against}": os.path.abspath(args.against)} if args.against else {})
    cache = json.loads(args.truth_cache.read_text()) if args.truth_cache.exists() else {}
    paths = load_paths(args.paths, missing_ok=args.save_paths)
    print(f"machine: {platform.node()} {platform.machine()} {os.cpu_count()} cores, numba {numba.__version__} "
          f"threads {numba.get_num_threads()}, {time.strftime('%Y-%m-%d %H:%M')}")
    print(f"the maps' goal sets ({POSITION_TOL}, {HEADING_TOL}), post_and_bar's point goal; OMPL AORRTC {args.time_limit:g} s per query, seed {args.seed}; "
          "ratios median / p90 / max")
    print("u / exact: starts with a clear free path; u / best path: blocked starts against the shortest verified path known "
          "(OMPL's or a version's verified rollout, of this run or an earlier one); least u / lower: against the free-space time (never below 1); "
          "u = inf: blocked starts with a known path; u > own path: blocked starts whose u exceeds the version's own "
          "verified rollout by more than 0.5% (u is too high there)\n")
    print("| scenario | version | grid | solve s | starts clear / blocked | u / exact | u / best path | least u / lower | u = inf | u > own path | no path found |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    notes = []
    for name in args.scenarios:
        rows = truth(name, args.starts, args.time_limit, args.seed, cache, args.jobs)
        with atomic_write(args.truth_cache) as f:
            f.write(json.dumps(cache).encode())
        problem = scenario_problem(name)[0]
        starts = np.array([r["start"] for r in rows])
        results = {}
        for version, root in versions.items():
            options = solve_options(args.option) if version == "this" else {}
            results[version] = solve_at(root, name, args.grid or "-", starts, options)
        own = {v: np.array([np.inf if p is None else verified_time(problem, p["states"], p["controls"], p["times"]) for p in r["paths"]])
               for v, r in results.items()}
        ompl, earlier, kept, reference = known_paths(problem, name, rows, cache, paths)
        for n, s in enumerate(starts):
            version, t = min(own.items(), key=lambda item: item[1][n])
            if t[n] < earlier[n]:
                p = results[version]["paths"][n]
                cache[rollout_key(name, s)] = {"start": s.tolist(), "upper": float(t[n]), "rows": control_rows(p["controls"], p["times"]).tolist(),
                                               "source": f"rollout on {results[version]['grid']}"}
        rollouts = np.minimum(earlier, np.min(list(own.values()), axis=0))
        with atomic_write(args.truth_cache) as f:
            f.write(json.dumps(cache).encode())
        best = np.minimum(np.minimum(ompl, rollouts), reference)
        blocked = ~np.array([r["clear"] for r in rows])
        notes.append(f"{name}: a rollout beat OMPL's path at {int((blocked & (rollouts < ompl - 1e-9)).sum())} of {int(blocked.sum())} blocked starts; "
                     f"a kept path ({args.paths.name}) is the shortest known at {int((blocked & np.isfinite(reference) & (reference <= np.minimum(ompl, rollouts))).sum())}")
        if args.save_paths:
            shortest = {start_key(name, s): shortest_verified(problem, name, s, cache, kept) for s in starts[blocked]}
            paths = [e for e in paths if not (e["scene"] == name and start_key(name, e["start"]) in shortest)]
            paths += [e for e in shortest.values() if e is not None]
            paths.sort(key=lambda e: (e["scene"], e["start"]))
            with atomic_write(args.paths) as f:  # a path a line, for readable diffs
                f.write(("{\"format\": %d, \"paths\": [\n%s\n]}\n" % (PATHS_FORMAT, ",\n".join(json.dumps(e) for e in paths))).encode())
        u = np.array(results["this"]["u"])
        with np.errstate(invalid="ignore", divide="ignore"):
            ratio = u / best
        for n in worst_starts(ratio, blocked & np.isfinite(best) & np.isfinite(u)):
            source = kept[start_key(name, starts[n])][1]["source"] if start_key(name, starts[n]) in kept else "none kept"
            notes.append(f"  u / best path {ratio[n]:.3f} at ({', '.join(f'{v:.4f}' for v in starts[n])}): u {u[n]:.4f}, "
                         f"OMPL {ompl[n]:.4f}, this version's rollout {own['this'][n]:.4f}, the shortest earlier rollout {earlier[n]:.4f}, "
                         f"the kept path {reference[n]:.4f} ({source})")
        for version, result in results.items():
            print(row(name, version, result, rows, best, own[version]), flush=True)
    print()
    print("\n".join(notes))


if __name__ == "__main__":
    main()

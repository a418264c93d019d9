"""How the time-to-go moves as the grid refines, at the blocked starts of ``bench_truth.py``.

A scheme that converges from above gives values that fall as the grid refines; one that
undershoots somewhere gives values that rise there. Where the shortest paths known (OMPL's,
the rollouts) are loose, as in the parking slot, this tells whether ``u`` below them is the
truth or an undershoot. Solves each scenario on each ``--grids`` (coarse to fine) in a fresh
process with this checkout (or ``--root``), on the starts ``bench_truth.py`` draws, and prints per
grid ``u / u(finest)`` over the blocked starts (median / min / max) and ``u / best path`` against
the shortest verified path known from each start, as ``bench_truth.py`` knows it without solving:
OMPL's in its cache, the rollouts in its cache, and the kept ones (``--paths``) (median / p90 / max).

    python benchmarks/bench_refinement.py --scenario parallel_parking --grids 161x161x96 241x241x144
    python benchmarks/bench_refinement.py --scenario parallel_parking --grids 161x161x96 241x241x144 --option backup_steps=1
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import numba
import numpy as np

from bench_truth import PATHS, SCENES, known_paths, load_paths, scenario_problem, solve_at, solve_options, summary, truth
from planners.atomic import atomic_write


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="parallel_parking", choices=SCENES)
    parser.add_argument("--grids", nargs="+", required=True, help="NXxNYxNT, coarse to fine")
    parser.add_argument("--starts", type=int, default=20, help="random starts (bench_truth's, default 20)")
    parser.add_argument("--time-limit", type=float, default=2.0, help="bench_truth's OMPL query for starts not in the cache")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--option", action="append", default=[], metavar="NAME=VALUE", help="a keyword argument of solve")
    parser.add_argument("--root", default=str(Path(__file__).resolve().parents[1]), help="the checkout to solve with")
    parser.add_argument("--truth-cache", type=Path, default=Path("runs/truth-cache.json"))
    parser.add_argument("--paths", type=Path, default=PATHS, help="bench_truth's kept shortest paths")
    args = parser.parse_args(argv)
    if len(args.grids) < 2:
        parser.error("--grids needs at least two grids, coarse to fine")

    print(f"machine: {platform.node()} {platform.machine()} {os.cpu_count()} cores, numba {numba.__version__} "
          f"threads {numba.get_num_threads()}, {time.strftime('%Y-%m-%d %H:%M')}")
    cache = json.loads(args.truth_cache.read_text()) if args.truth_cache.exists() else {}
    rows = truth(args.scenario, args.starts, args.time_limit, args.seed, cache)
    args.truth_cache.parent.mkdir(parents=True, exist_ok=True)
    with atomic_write(args.truth_cache) as f:  # the queries this run made, for the next
        f.write(json.dumps(cache).encode())
    blocked = ~np.array([r["clear"] for r in rows])
    starts = np.array([r["start"] for r in rows])[blocked]
    ompl, rollouts, _, kept = known_paths(scenario_problem(args.scenario)[0], args.scenario, rows, cache, load_paths(args.paths))
    best = np.minimum(np.minimum(ompl, rollouts), kept)[blocked]
    options = solve_options(args.option)
    results = [solve_at(args.root, args.scenario, grid, starts, options) for grid in args.grids]
    finest = np.array(results[-1]["u"])

    print(f"{args.scenario}, {len(starts)} blocked starts, options {options or 'default'}\n")
    print("| grid | solve s | u / u(finest): median / min / max | u / best path: median / p90 / max |")
    print("|---|---|---|---|")
    for result in results:
        u = np.array(result["u"])
        known = np.isfinite(best) & np.isfinite(u)
        r = u[np.isfinite(u)] / finest[np.isfinite(u)]
        print(f"| {result['grid']} | {result['seconds']:.1f} | {np.median(r):.4f} / {r.min():.4f} / {r.max():.4f} | "
              f"{summary(u[known] / best[known])} |")


if __name__ == "__main__":
    main()

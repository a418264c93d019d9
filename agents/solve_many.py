"""Solve a seeded family of maps on Ray: ``hjcar solve-many --family parking-lot --seeds 0:100``.

One Ray task per map (one CPU, one numba thread each), into the value-function cache the envs
read (:func:`hjenv.cache.cached_value_function`). Maps already cached are skipped, so a rerun
only solves what is missing; a map that fails (an error, or a solve that did not converge) is
reported with its seed and the others go on. By default a local Ray is started on this machine;
``address`` joins a running cluster (its workers must see the same cache folder: set
``HJCAR_CACHE_DIR`` to a shared filesystem there).
"""

from __future__ import annotations

import time

FAMILIES = ("parking-lot",)


def family_problem(family: str, seed: int, grid_shape=None):
    """The (car, grid, goal, workspace) of map ``seed`` of ``family``, as the env builds them."""
    from hjenv.parking_lot import parking_lot
    from planners import Car, Goal

    if family not in FAMILIES:
        raise ValueError(f"unknown family {family!r}; choose from {list(FAMILIES)}")
    m = parking_lot(seed)
    # the env's default goal set (position_tol=0.02, heading_tol=0.1) and car
    return Car(), m.grid(grid_shape), Goal(*m.goals[0], position_tol=0.02, heading_tol=0.1), m.workspace()


def family_settings(family: str, seed: int) -> dict:
    """The solver settings of map ``seed`` of ``family`` (its ``Map.solver``), as the env solves
    it with them."""
    from hjenv.parking_lot import parking_lot

    if family not in FAMILIES:
        raise ValueError(f"unknown family {family!r}; choose from {list(FAMILIES)}")
    return parking_lot(seed).solver


def _solve_one(family: str, seed: int, grid_shape, directory: str) -> dict:
    import numba

    from hjenv.cache import cached_value_function

    numba.set_num_threads(1)  # one task, one CPU
    start = time.perf_counter()
    try:
        car, grid, goal, workspace = family_problem(family, seed, grid_shape)
        label = f"{family} seed {seed}, {'x'.join(map(str, grid.shape))}"
        vf = cached_value_function(car, grid, goal, workspace, directory=directory, quiet=True, label=label,
                                   **family_settings(family, seed))
        info = vf.info
        if info is not None and not info.converged:
            return {"seed": seed, "error": f"not converged after {info.iterations} passes"}
        return {"seed": seed, "seconds": time.perf_counter() - start,
                "iterations": None if info is None else info.iterations}
    except Exception as err:  # reported per seed; the other maps go on
        return {"seed": seed, "error": f"{type(err).__name__}: {err}"}


def solve_family(
    family: str,
    seeds,
    grid_shape=None,
    address: str | None = None,
    num_cpus: int | None = None,
    progress: bool = True,
    directory=None,
) -> dict:
    """Solve every map of ``family`` for ``seeds`` into the cache; returns a report: ``solved``,
    ``skipped`` (already cached), ``failed`` (seed -> error), ``wall_seconds``,
    ``solve_seconds_mean`` (per map solved), ``workers`` (Ray CPUs) and ``cache_dir``."""
    import ray
    from tqdm.auto import tqdm

    from hjenv.cache import cache_dir, cache_path

    directory = str(cache_dir() if directory is None else directory)
    seeds = [int(s) for s in seeds]
    started = time.perf_counter()
    todo, skipped = [], 0
    for s in seeds:
        if cache_path(*family_problem(family, s, grid_shape), directory=directory, **family_settings(family, s)).exists():
            skipped += 1
        else:
            todo.append(s)
    report = {"solved": 0, "skipped": skipped, "failed": {}, "solve_seconds_mean": 0.0, "cache_dir": directory, "workers": 0}
    if todo:
        ours = not ray.is_initialized()
        if ours:
            ray.init(address=address, num_cpus=None if address else num_cpus, include_dashboard=False,
                     log_to_driver=False, configure_logging=False,
                     runtime_env={"env_vars": {"HJCAR_CACHE_DIR": directory}} if address is None else None)
        try:
            report["workers"] = int(ray.cluster_resources().get("CPU", 0))
            task = ray.remote(num_cpus=1)(_solve_one)
            pending = [task.remote(family, s, grid_shape, directory) for s in todo]
            times = []
            with tqdm(total=len(todo), desc=f"solving {family} maps", unit="map", disable=not progress) as bar:
                while pending:
                    done, pending = ray.wait(pending, num_returns=1)
                    r = ray.get(done[0])
                    if "error" in r:
                        report["failed"][r["seed"]] = r["error"]
                    else:
                        report["solved"] += 1
                        times.append(r["seconds"])
                    bar.set_postfix_str(f"seed {r['seed']} {'failed' if 'error' in r else 'done'}")
                    bar.update(1)
            report["solve_seconds_mean"] = sum(times) / len(times) if times else 0.0
        finally:
            if ours:
                ray.shutdown()
    report["wall_seconds"] = time.perf_counter() - started
    return report


if __name__ == "__main__":  # python -m agents.solve_many: the same as hjcar solve-many
    import sys

    from .cli import main

    sys.exit(main(["solve-many", *sys.argv[1:]]))

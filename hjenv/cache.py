"""Value functions solved once and kept on disk, keyed by everything that affects them."""

from __future__ import annotations

import hashlib
import json
import os
import warnings
from pathlib import Path

import platformdirs

from planners import Car, Goal, Grid, ValueFunction, Workspace, solve
from planners.solver import SOLVER_VERSION
from planners.value_function import FORMAT_VERSION

_LOADED: dict[Path, ValueFunction] = {}


def cache_dir() -> Path:
    """``$HJCAR_CACHE_DIR``, else the user cache directory for ``hjcar``."""
    return Path(os.environ.get("HJCAR_CACHE_DIR") or platformdirs.user_cache_dir("hjcar"))


def cache_key(car: Car, grid: Grid, goal: Goal, workspace: Workspace, solver: dict) -> str:
    spec = {
        "format_version": FORMAT_VERSION,
        "solver_version": SOLVER_VERSION,
        "car": car.to_dict(),
        "grid": grid.to_dict(),
        "goal": goal.to_dict(),
        "workspace": workspace.to_dict(),
        "solver": solver,
    }
    return hashlib.sha256(json.dumps(spec, sort_keys=True).encode()).hexdigest()[:24]


def cached_value_function(
    car: Car,
    grid: Grid,
    goal: Goal,
    workspace: Workspace,
    directory: Path | None = None,
    quiet: bool = False,
    **solver,
) -> ValueFunction:
    """Load the value function from the cache (memory-mapped), solving and saving it on a miss.

    A damaged or stale file is solved again, with a warning. Within a process each file is
    loaded once and shared.
    """
    directory = cache_dir() if directory is None else Path(directory)
    path = directory / f"vf-{cache_key(car, grid, goal, workspace, solver)}.npz"
    if path in _LOADED:
        return _LOADED[path]
    if path.exists():
        try:
            vf = ValueFunction.load(path, mmap=True, car=car, grid=grid, goal=goal, workspace=workspace)
            _LOADED[path] = vf
            return vf
        except ValueError as err:
            warnings.warn(f"recomputing the cached value function: {err}", stacklevel=2)
    vf = solve(car, grid, goal=goal, workspace=workspace, quiet=quiet, **solver)
    vf.save(path)
    vf = ValueFunction.load(path, mmap=True)
    _LOADED[path] = vf
    return vf

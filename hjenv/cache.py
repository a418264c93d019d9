"""Value functions solved once and kept on disk, keyed by everything that affects them.

Files are ``vf-<key>.npz`` in :func:`cache_dir`; each records the solver version and a SHA-256
of its values, so a damaged or stale file is detected on load, solved again (with a warning)
and replaced atomically. A file lock per key makes concurrent first uses solve once: the second
process waits and loads. An unconverged solve warns and is never cached.
"""

from __future__ import annotations

import hashlib
import json
import os
import warnings
from pathlib import Path

import platformdirs
from filelock import FileLock

from planners import Car, Goal, Grid, ValueFunction, Workspace, solve
from planners.solver import SOLVER_VERSION
from planners.value_function import FORMAT_VERSION

_LOADED: dict[Path, ValueFunction] = {}


def cache_dir() -> Path:
    """``$HJCAR_CACHE_DIR``, else the user cache directory for ``hjcar``."""
    return Path(os.environ.get("HJCAR_CACHE_DIR") or platformdirs.user_cache_dir("hjcar"))


def cache_key(car: Car, grid: Grid, goal: Goal, workspace: Workspace, solver: dict) -> str:
    """Equal problems give equal keys: every part is normalised to floats before hashing."""
    spec = {
        "format_version": FORMAT_VERSION,
        "solver_version": SOLVER_VERSION,
        "car": car.to_dict(),
        "grid": grid.to_dict(),
        "goal": goal.to_dict(),
        "workspace": workspace.to_dict(),
        "solver": {k: (float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else v) for k, v in sorted(solver.items())},
    }
    return hashlib.sha256(json.dumps(spec, sort_keys=True).encode()).hexdigest()[:24]


def cache_path(car: Car, grid: Grid, goal: Goal, workspace: Workspace, directory: Path | None = None, **solver) -> Path:
    """Where :func:`cached_value_function` keeps this problem's value function."""
    directory = cache_dir() if directory is None else Path(directory)
    return directory / f"vf-{cache_key(car, grid, goal, workspace, solver)}.npz"


def cached_value_function(
    car: Car,
    grid: Grid,
    goal: Goal,
    workspace: Workspace,
    directory: Path | None = None,
    quiet: bool = False,
    label: str | None = None,
    **solver,
) -> ValueFunction:
    """Load the value function from the cache (memory-mapped), solving and saving it on a miss.

    Within a process each file is loaded once and shared. ``label`` names the solve on its
    progress bar; ``solver`` keyword arguments go to :func:`planners.solve` and into the key.
    """
    path = cache_path(car, grid, goal, workspace, directory, **solver)
    path.parent.mkdir(parents=True, exist_ok=True)
    if path in _LOADED:
        return _LOADED[path]
    with FileLock(str(path) + ".lock"):
        if path.exists():
            try:
                vf = ValueFunction.load(path, mmap=True, car=car, grid=grid, goal=goal, workspace=workspace)
                _LOADED[path] = vf
                return vf
            except ValueError as err:
                warnings.warn(f"recomputing the cached value function: {err}", stacklevel=2)
        vf = solve(car, grid, goal=goal, workspace=workspace, quiet=quiet, label=label, **solver)
        if not vf.info.converged:
            return vf  # solve() has warned; an unconverged solve is not kept
        vf.save(path)
    vf = ValueFunction.load(path, mmap=True)
    _LOADED[path] = vf
    return vf


def cache_entries(directory: Path | None = None) -> list[dict]:
    """The cached files: path, size, solver version, and whether this version of hjcar uses it
    (``current``) and the file is whole (``valid``)."""
    directory = cache_dir() if directory is None else Path(directory)
    out = []
    for path in sorted(directory.glob("vf-*.npz")):
        entry = {"path": path, "bytes": path.stat().st_size, "solver_version": None, "current": False, "valid": False}
        try:
            vf = ValueFunction.load(path, mmap=True)
            entry.update(valid=True, grid=vf.grid.shape, goal=vf.goal.pose.tolist())
        except (ValueError, OSError):
            pass
        entry["solver_version"] = _solver_version(path)
        entry["current"] = entry["solver_version"] == SOLVER_VERSION
        out.append(entry)
    return out


def _solver_version(path: Path):
    import numpy as np

    try:
        with np.load(path, allow_pickle=False) as data:
            return json.loads(str(data["meta"])).get("solver_version")
    except Exception:
        return None


def prune_cache(directory: Path | None = None, everything: bool = False) -> list[Path]:
    """Remove stale (other solver versions), damaged and, with ``everything``, all cached files;
    returns what was removed."""
    removed = []
    for entry in cache_entries(directory):
        if everything or not (entry["valid"] and entry["current"]):
            entry["path"].unlink(missing_ok=True)
            Path(str(entry["path"]) + ".lock").unlink(missing_ok=True)
            removed.append(entry["path"])
    return removed

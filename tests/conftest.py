import os

import numba
import numpy as np
import pytest

from planners import Car, Grid, solve

GOAL = (0.5, 0.5, 0.0)


@pytest.fixture(scope="session", autouse=True)
def _value_function_cache(tmp_path_factory):
    """One value-function cache for the whole run, away from the user's, shared by the
    pytest-xdist workers (the cache takes concurrent writers: one of them writes a key, the
    others wait for it and read it)."""
    root = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        root = root.parent  # each worker's base lies in the run's
    cache = root / "hjcar-cache"
    cache.mkdir(exist_ok=True)
    mp = pytest.MonkeyPatch()
    mp.setenv("HJCAR_CACHE_DIR", str(cache))
    mp.setenv("MINARI_DATASETS_PATH", str(tmp_path_factory.mktemp("minari")))
    yield
    mp.undo()


@pytest.fixture(scope="session", autouse=True)
def _threads_per_worker():
    """The pytest-xdist workers share the cores: a numba thread per core each, not one per core
    for each of them (they would take turns on the same cores)."""
    workers = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1"))
    numba.set_num_threads(max(1, min(numba.config.NUMBA_NUM_THREADS, (os.cpu_count() or 1) // workers)))


@pytest.fixture(scope="session")
def car():
    return Car()


@pytest.fixture(scope="session")
def free_vf(car):
    """The paper's free-space problem, accurate scheme, 101 x 101 x 72."""
    return solve(car, Grid((101, 101, 72)), goal=GOAL, quiet=True)


def reeds_shepp_oracle(car, starts, goal):
    """OMPL's exact Reeds-Shepp length between rear-axle poses, radius 1/W."""
    ob = pytest.importorskip("ompl.base")
    space = ob.ReedsSheppStateSpace(1.0 / car.W)
    return _ompl_distances(space, car, starts, goal)


def dubins_oracle(car, starts, goal):
    ob = pytest.importorskip("ompl.base")
    space = ob.DubinsStateSpace(1.0 / car.W)
    return _ompl_distances(space, car, starts, goal)


def _ompl_distances(space, car, starts, goal):
    a, b = space.allocState(), space.allocState()
    gx, gy = car.rear_axle(goal[0], goal[1], goal[2])
    b.setX(gx), b.setY(gy), b.setYaw(goal[2])
    out = []
    for x, y, th in np.asarray(starts, dtype=float).reshape(-1, 3):
        rx, ry = car.rear_axle(x, y, th)
        a.setX(rx), a.setY(ry), a.setYaw(th)
        out.append(space.distance(a, b))
    return np.array(out)


def interior_starts(rng, n, car, goal=GOAL, clearance=0.08, min_time=0.3):
    """Random starts whose free-space optimal path keeps the car ``clearance`` from the walls."""
    from planners import free_space_states, free_space_time

    out = []
    while len(out) < n:
        s = np.array([rng.uniform(-0.8, 0.9), rng.uniform(-0.8, 0.9), rng.uniform(0, 2 * np.pi)])
        if free_space_time(car, s, np.array(goal)) < min_time:
            continue
        corners = car.footprint_at(*free_space_states(car, s, np.array(goal)).T)
        if np.abs(corners).max() < 1.0 - clearance:
            out.append(s)
    return np.array(out)


def solid(workspace):
    """The walls (a frame round the workspace's bounds) and the obstacles, as one shapely
    geometry: what a footprint placed by shapely must stay off."""
    import shapely

    x0, x1, y0, y1 = workspace.bounds
    walls = shapely.Polygon([(x0 - 1, y0 - 1), (x1 + 1, y0 - 1), (x1 + 1, y1 + 1), (x0 - 1, y1 + 1)], [[(x0, y0), (x1, y0), (x1, y1), (x0, y1)]])
    return shapely.union_all([walls, workspace.obstacle_union])

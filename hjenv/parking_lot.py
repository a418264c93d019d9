"""A seeded family of parking lots: ``parking_lot(seed)`` is one :class:`~hjenv.maps.Map`.

Each lot is ``1.6 x 1.2`` (the paper's car is ``0.14 x 0.08``): a row of perpendicular bays
along a kerb at the bottom, a row of kerbside (parallel) spaces along a kerb at the top, and an
island between them that splits the lot into two aisles joined at its ends. The parked cars vary
in length, width and placement within their bays; a few bays are empty. One free space is the
goal: a perpendicular bay (nose in or reversed in, as the seed draws) or a kerbside gap 1.5 to
1.8 car lengths long. The same seed gives the same lot on every machine (``numpy``'s
``default_rng``).

Seeds ``0 <= seed < 1000`` are the training lots (:data:`TRAIN_SEEDS`), ``1000 <= seed < 1100``
the held-out ones (:data:`TEST_SEEDS`); any seed ``>= 0`` makes a lot.
"""

from __future__ import annotations

import math

import numpy as np

from planners import Car, Goal, Problem

from .maps import Map, box

BOUNDS = (-0.8, 0.8, -0.6, 0.6)
# 1.25 cm cells: the narrowest bay leaves the car 2 cm a side, 1.6 cells
GRID_SHAPE = (129, 97, 72)
TRAIN_SEEDS = range(0, 1000)
TEST_SEEDS = range(1000, 1100)
KERB = 0.03
_CAR = Car()


def _parked(rng, x0: float, x1: float, y0: float, y1: float):
    """A car of random size parked nose to the kerb in the bay ``[x0, x1] x [y0, y1]``, a little
    off-centre."""
    width, length = rng.uniform(0.07, 0.09), rng.uniform(0.12, 0.16)
    width, length = min(width, x1 - x0 - 0.01), min(length, y1 - y0 - 0.01)
    cx = rng.uniform(x0 + width / 2 + 0.005, x1 - width / 2 - 0.005) if x1 - x0 - width > 0.01 else (x0 + x1) / 2
    cy = rng.uniform(y0 + length / 2, y1 - length / 2)
    return box(cx - width / 2, cx + width / 2, cy - length / 2, cy + length / 2)


def parking_lot(seed: int) -> Map:
    """The parking lot of ``seed`` (an integer ``>= 0``)."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"map_seed must be an integer >= 0, got {seed!r}")
    rng = np.random.default_rng([int(seed), 0x4C07])
    x_min, x_max, y_min, y_max = BOUNDS
    obstacles = [box(x_min, x_max, y_min, y_min + KERB), box(x_min, x_max, y_max - KERB, y_max)]

    # bottom: perpendicular bays off the kerb
    bay_w, bay_d = rng.uniform(0.12, 0.15), rng.uniform(0.19, 0.22)
    n_bays = int((x_max - x_min - 0.1) // bay_w)
    left = x_min + rng.uniform(0.02, (x_max - x_min) - n_bays * bay_w - 0.02)
    bay_y0 = y_min + KERB
    bays = [(left + k * bay_w, left + (k + 1) * bay_w) for k in range(n_bays)]

    # top: kerbside cars nose to tail, gaps too short to park in but the free one
    lane_y1 = y_max - KERB
    parallel = bool(rng.integers(2))
    free_index = int(rng.integers(2, 5)) if parallel else -1
    x, index, goal = x_min + rng.uniform(0.01, 0.05), 0, None
    while True:
        if index == free_index:
            gap = rng.uniform(1.5, 1.8) * 2 * _CAR.d
            theta = 0.0 if rng.integers(2) else math.pi
            goal = (x + gap / 2, lane_y1 - 0.005 - _CAR.R, theta)
            x += gap
        else:
            length, width = rng.uniform(0.12, 0.16), rng.uniform(0.07, 0.09)
            if x + length > x_max - 0.005:
                break
            y1 = lane_y1 - rng.uniform(0.0, 0.012)
            obstacles.append(box(x, x + length, y1 - width, y1))
            x += length
        x += rng.uniform(0.02, 0.06)
        index += 1

    if not parallel:  # the free space: one perpendicular bay, nose in or reversed in
        k = int(rng.integers(1, n_bays - 1))
        x0, x1 = bays.pop(k)
        theta = -math.pi / 2 if rng.integers(2) else math.pi / 2
        goal = ((x0 + x1) / 2, bay_y0 + bay_d - _CAR.d - 0.01, theta)
    for x0, x1 in bays:
        if rng.uniform() > 0.12:  # a few bays stand empty
            obstacles.append(_parked(rng, x0 + 0.01, x1 - 0.01, bay_y0 + 0.005, bay_y0 + bay_d))

    # the island between the aisles, with a way round at each end
    island_y = rng.uniform(-0.03, 0.06)
    island_x0, island_x1 = x_min + rng.uniform(0.35, 0.5), x_max - rng.uniform(0.35, 0.5)
    obstacles.append(box(island_x0, island_x1, island_y - 0.03, island_y + 0.03))

    starts = {"aisle": (x_min + 0.2, island_y + 0.19, 0.0), "far aisle": (x_max - 0.2, island_y - 0.19, math.pi)}
    m = Map(
        name=f"parking-lot-{int(seed)}",
        bounds=BOUNDS,
        obstacles=tuple(obstacles),
        goals=(goal,),
        grid_shape=GRID_SHAPE,
        starts=starts,
        description=f"parking lot {int(seed)}: the free space is a {'kerbside gap' if parallel else 'perpendicular bay'}",
    )
    problem = Problem(_CAR, m.workspace(), Goal(*goal))  # raises if the car does not fit the free space
    for name, s in starts.items():
        if problem.collides(*s):
            raise AssertionError(f"parking lot {seed}: the {name} start {s} collides")  # a generator bug, not user input
    return m

"""Built-in scenarios from the paper: domain [-1, 1]^2, goal (0.5, 0.5, 0), car W=4, d=0.07, R=0.04.

The paper gives no obstacle coordinates; these layouts are ours, made to show what its
figures show:

``free``
    No obstacles, walls on the domain's edge.
``obstacles`` (``HJCar-v0``)
    The three-path course: a vertical wall below-left of the goal (x in [0.1, 0.2], y in
    [-0.6, 0.3]), a horizontal bar to its left (x in [-0.6, -0.1], y in [0.1, 0.2]) and a block
    below the goal (x in [0.4, 0.8], y in [-0.5, -0.3]). The paper's three starts (blue, green,
    pink) reach the goal round them by three different routes.
``parallel_parking``
    The goal is a kerbside slot between two parked cars (each the size of ours) with a kerb
    below; the slot is 1.6 car lengths long. The paper's start is ``(x_f + 2d, y_f + 3R, 0)``.
``narrow_spot``
    A pocket 0.1 wide (our car is 0.08 wide), open to the left, ending 0.03 in front of the
    goal pose; the car must pull in straight. Solved with the real footprint, no buffering.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from planners import Car, Goal, Grid, Workspace


def box(x0: float, x1: float, y0: float, y1: float) -> tuple[tuple[float, float], ...]:
    return ((x0, y0), (x1, y0), (x1, y1), (x0, y1))


@dataclass(frozen=True)
class Scenario:
    """A workspace, goal(s), default grid and named starts."""

    name: str
    obstacles: tuple = ()
    goals: tuple[tuple[float, float, float], ...] = ((0.5, 0.5, 0.0),)
    bounds: tuple[float, float, float, float] = (-1.0, 1.0, -1.0, 1.0)
    grid_shape: tuple[int, int, int] = (101, 101, 72)
    starts: dict = field(default_factory=dict)
    description: str = ""

    def workspace(self, margin: float = 0.0) -> Workspace:
        return Workspace(bounds=self.bounds, obstacles=self.obstacles, margin=margin)

    def grid(self, shape=None) -> Grid:
        x0, x1, y0, y1 = self.bounds
        return Grid(shape=tuple(shape or self.grid_shape), xlim=(x0, x1), ylim=(y0, y1))


_CAR = Car()
_d, _R = _CAR.d, _CAR.R

PAPER_STARTS = {
    "blue": (-0.5, -0.6, np.pi / 2),
    "green": (-0.7, 0.6, 0.0),
    "pink": (0.7, -0.75, np.pi),
}

# Parallel parking: parked cars ahead and behind a slot 1.6 car lengths long, kerb below.
_slot = 1.6 * 2 * _d
_park_y = (0.5 - _R, 0.5 + _R)
_PARKED = (
    box(0.5 - _slot / 2 - 2 * _d, 0.5 - _slot / 2, *_park_y),
    box(0.5 + _slot / 2, 0.5 + _slot / 2 + 2 * _d, *_park_y),
    box(0.0, 1.0, 0.5 - _R - 0.08, 0.5 - _R - 0.02),
)
# Narrow spot: walls 0.1 apart around y = 0.5, back wall 0.03 ahead of the car's nose.
_NARROW = (
    box(0.3, 0.8, 0.55, 0.75),
    box(0.3, 0.8, 0.25, 0.45),
    box(0.5 + _d + 0.03, 0.8, 0.45, 0.55),
)

SCENARIOS: dict[str, Scenario] = {
    "free": Scenario("free", starts=dict(PAPER_STARTS), description="free space"),
    "obstacles": Scenario(
        "obstacles",
        obstacles=(box(0.1, 0.2, -0.6, 0.3), box(-0.6, -0.1, 0.1, 0.2), box(0.4, 0.8, -0.5, -0.3)),
        goals=((0.5, 0.5, 0.0), (-0.5, -0.2, np.pi / 2), (0.6, -0.8, 0.0)),
        starts=dict(PAPER_STARTS),
        # the 0.2-wide passage leaves a car 0.08 wide 0.06 each side: 3 cells at 161, 2 at 101,
        # where the expert dithered (1.6x the optimal time from one start in 200)
        grid_shape=(161, 161, 96),
        description="three-path obstacle course",
    ),
    "parallel_parking": Scenario(
        "parallel_parking",
        obstacles=_PARKED,
        starts={"paper": (0.5 + 2 * _d, 0.5 + 3 * _R, 0.0)},
        grid_shape=(161, 161, 96),
        description="kerbside slot between two parked cars",
    ),
    "narrow_spot": Scenario(
        "narrow_spot",
        obstacles=_NARROW,
        starts={"paper": (0.0, 0.0, np.pi / 2)},
        grid_shape=(241, 241, 96),
        description="pocket 0.1 wide for a car 0.08 wide",
    ),
}


def get_scenario(name: str) -> Scenario:
    try:
        return SCENARIOS[name]
    except KeyError:
        raise ValueError(f"unknown scenario {name!r}; choose from {sorted(SCENARIOS)}") from None

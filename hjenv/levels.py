"""Difficulty levels: from "reach the spot" to the default "park precisely".

A level fixes the goal set (position and heading tolerance), how far random starts may lie from
it (optimal time-to-go) and the control step. Each level's goal set is its own problem, with its
own solved value function, so ``optimal_time`` is the optimum of that level.

=========== ========= ========= ============= ====== ======== ==================================
level       position  heading   starts within dt     steps    what it asks
=========== ========= ========= ============= ====== ======== ==================================
``reach``   0.10      any       1.0 s         0.1    100      get near the spot, any heading
``near``    0.10      0.5 rad   1.5 s         0.05   200      near the spot, roughly aligned
``park``    0.05      0.25 rad  any           0.02   400      park loosely, from anywhere
``precise`` 0.02      0.1 rad   any           0.02   400      the default: 2 cm and 0.1 rad
=========== ========= ========= ============= ====== ======== ==================================

``steps`` is the level's episode limit, ``max_episode_steps`` (20 s of driving at ``park``, 10 s
at ``reach``); ``gym.make(..., level=...)`` keeps the id's registered limit (400) unless given
``max_episode_steps=level.max_episode_steps``, as the benchmark does.

The control step grows on the easy levels so that one action moves the car by a sizeable part of
the goal region (0.1 of 0.2 at ``reach``): at 0.02 a learner's critic sees little difference
between actions. """

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Level:
    """A goal set, a bound on how far random starts lie from it, and a control step."""

    name: str
    position_tol: float
    heading_tol: float
    max_start_time: float
    dt: float
    max_episode_steps: int
    description: str


LEVELS = {
    "reach": Level("reach", 0.1, math.pi, 1.0, 0.1, 100, "get near the spot, any heading"),
    "near": Level("near", 0.1, 0.5, 1.5, 0.05, 200, "near the spot, roughly aligned"),
    "park": Level("park", 0.05, 0.25, math.inf, 0.02, 400, "park loosely, from anywhere"),
    "precise": Level("precise", 0.02, 0.1, math.inf, 0.02, 400, "2 cm and 0.1 rad, from anywhere (the default)"),
}
DEFAULT_LEVEL = "precise"


def get_level(name) -> Level:
    """The level called ``name`` (a :class:`Level` is returned as it is)."""
    if isinstance(name, Level):
        return name
    if name not in LEVELS:
        raise ValueError(f"level must be one of {list(LEVELS)}, got {name!r}")
    return LEVELS[name]

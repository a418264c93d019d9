"""The problem: a car with its control set, a workspace, a goal set and the collision rule.

One :class:`Problem` is what the solver solves, what the environment steps and what the expert
checks its moves against, so that none of them can disagree on where the car may be, how it
moves, what counts as touching an obstacle and what counts as arriving.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import geometry
from .car import Car
from .geometry import CONTACT, Geometry
from .goal import Goal
from .grid import Grid
from .workspace import Workspace


@dataclass(frozen=True)
class Problem:
    """Drive ``car`` inside ``workspace`` to ``goal`` in least time.

    The collision rule (:mod:`planners.geometry`): a pose collides when its footprint comes
    within ``CONTACT`` (1 micrometre) of an obstacle or a wall, the obstacles grown and the walls
    moved in by the workspace's margin; a motion collides when any instant of it does, checked
    exactly by conservative advancement.
    """

    car: Car = field(default_factory=Car)
    workspace: Workspace = field(default_factory=Workspace)
    goal: Goal = field(default_factory=lambda: Goal(0.5, 0.5, 0.0))
    _geometry: Geometry = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for name, kind in (("car", Car), ("workspace", Workspace), ("goal", Goal)):
            if not isinstance(getattr(self, name), kind):
                raise TypeError(f"Problem.{name} must be a {kind.__name__}, got {type(getattr(self, name)).__name__}")
        object.__setattr__(self, "_geometry", Geometry.build(self.car, self.workspace.inner_bounds, self.workspace.obstacle_union))
        g = self.goal
        if not (self.workspace.bounds[0] <= g.x <= self.workspace.bounds[1] and self.workspace.bounds[2] <= g.y <= self.workspace.bounds[3]):
            raise ValueError(f"goal position ({g.x}, {g.y}) lies outside the workspace bounds {self.workspace.bounds}")
        if self.collides(g.x, g.y, g.theta):
            raise ValueError(
                f"goal pose ({g.x}, {g.y}, {g.theta}) is inadmissible: the car there meets an obstacle or a "
                f"wall (or comes within the workspace margin {self.workspace.margin} of one)"
            )

    @property
    def geometry(self) -> Geometry:
        """The packed arrays of the collision rule, for numba code."""
        return self._geometry

    # -- the collision rule ------------------------------------------------------------------
    def clearance(self, x, y, theta) -> np.ndarray:
        """Distance from the footprint to the nearest wall or obstacle (``<= 0`` on contact)."""
        x, y, theta = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (x, y, theta)))
        out = geometry.clearances(*(np.ascontiguousarray(a.ravel()) for a in (x, y, theta)), *self._geometry.args)
        return out.reshape(x.shape) if x.shape else float(out[0])

    def collides(self, x, y, theta):
        """Whether the footprint at each pose comes within ``CONTACT`` of a wall or obstacle."""
        c = self.clearance(x, y, theta)
        return c <= CONTACT

    def admissible(self, x, y, theta):
        """``not collides``: the pose is one the car may be in."""
        return ~np.asarray(self.collides(x, y, theta)) if np.ndim(x) else not self.collides(x, y, theta)

    def first_contact(self, state, controls, duration) -> np.ndarray:
        """The first time within ``duration`` at which the constant ``controls`` (``(..., 2)``)
        from ``state`` (``(..., 3)``) touch something, ``inf`` if they never do."""
        state = np.asarray(state, dtype=float)
        controls = np.asarray(controls, dtype=float)
        shape = np.broadcast_shapes(state.shape[:-1], controls.shape[:-1], np.shape(duration))
        s = np.broadcast_to(state, shape + (3,)).reshape(-1, 3)
        c = np.broadcast_to(controls, shape + (2,)).reshape(-1, 2)
        t = np.broadcast_to(np.asarray(duration, dtype=float), shape).ravel()
        out = geometry.first_contacts(
            *(np.ascontiguousarray(a) for a in (s[:, 0], s[:, 1], s[:, 2], c[:, 0], c[:, 1], t)),
            *self._geometry.motion_args,
        )
        return out.reshape(shape)

    def motion_clear(self, state, controls, duration) -> np.ndarray:
        """Whether each motion under constant ``controls`` for ``duration`` is collision-free."""
        return ~np.isfinite(self.first_contact(state, controls, duration))

    def rows_clear(self, state, rows) -> bool:
        """Whether piecewise-constant controls ``(v, omega, duration)`` from ``state`` are
        collision-free all the way."""
        s = np.asarray(state, dtype=float)
        for v, w, duration in rows:
            if np.isfinite(self.first_contact(s, (v, w), duration)):
                return False
            s = self.car.flow(s, (v, w), duration)
        return True

    def admissible_mask(self, grid: Grid) -> np.ndarray:
        """Boolean array of ``grid.shape``: node ``(i, j, k)`` is admissible."""
        grid.check_memory()
        out = geometry.admissible_slices(grid.x, grid.y, grid.theta, *self._geometry.args)
        return np.ascontiguousarray(out.transpose(1, 2, 0))  # C order: the paper scheme sweeps theta innermost

    # -- the goal ----------------------------------------------------------------------------
    def reached(self, x, y, theta):
        """Whether poses lie in the goal set."""
        return self.goal.contains(x, y, theta)

    def to_dict(self) -> dict:
        return {"car": self.car.to_dict(), "workspace": self.workspace.to_dict(), "goal": self.goal.to_dict()}

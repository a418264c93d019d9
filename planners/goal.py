"""Goal targets: a pose, or the set of poses near it (position within eps, heading within delta)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

# Slack of the goal test: a pose this far outside the set still counts (the float rounding of a
# pose computed to land on its edge).
GOAL_SLACK = 1e-12


@njit(cache=True, inline="always")
def in_goal_set(x, y, theta, goal):
    """Whether the pose lies in the goal set ``goal = (x, y, theta, position_tol, heading_tol)``
    (:attr:`Goal.row`): the test of :meth:`Goal.contains`, for numba kernels."""
    dtheta = (theta - goal[2] + math.pi) % (2.0 * math.pi) - math.pi
    return math.hypot(x - goal[0], y - goal[1]) <= goal[3] + GOAL_SLACK and abs(dtheta) <= goal[4] + GOAL_SLACK


def wrap_angle(a):
    """Angle(s) wrapped to ``[-pi, pi)``."""
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


@dataclass(frozen=True)
class Goal:
    """The target set ``{|(x, y) - (x_f, y_f)| <= position_tol, |theta - theta_f| <= heading_tol}``.

    With both tolerances 0 it is the single pose ``(x_f, y_f, theta_f)``; with ``heading_tol = pi``
    any heading will do.
    """

    x: float
    y: float
    theta: float
    position_tol: float = 0.0
    heading_tol: float = 0.0

    def __post_init__(self) -> None:
        for name in ("x", "y", "theta", "position_tol", "heading_tol"):
            value = float(getattr(self, name))
            if not np.isfinite(value):
                raise ValueError(f"Goal.{name} must be finite, got {getattr(self, name)!r}")
            object.__setattr__(self, name, value)
        if self.position_tol < 0 or not 0 <= self.heading_tol <= np.pi:
            raise ValueError(
                f"Goal tolerances need position_tol >= 0 and 0 <= heading_tol <= pi (pi: any heading), got "
                f"position_tol={self.position_tol!r}, heading_tol={self.heading_tol!r}"
            )

    @classmethod
    def coerce(cls, goal) -> "Goal":
        """A ``Goal`` from a ``Goal``, a pose ``(x, y, theta)`` or ``(x, y, theta, eps, delta)``."""
        if isinstance(goal, Goal):
            return goal
        values = tuple(np.asarray(goal, dtype=float).ravel())
        if len(values) not in (3, 5):
            raise ValueError(
                f"goal must be (x, y, theta) or (x, y, theta, position_tol, heading_tol), got {goal!r}"
            )
        return cls(*values)

    @property
    def pose(self) -> np.ndarray:
        return np.array([self.x, self.y, self.theta])

    @property
    def is_point(self) -> bool:
        return self.position_tol == 0 and self.heading_tol == 0

    def contains(self, x, y, theta) -> np.ndarray:
        """Whether poses lie in the target set (a point goal contains only itself)."""
        if isinstance(x, float) and isinstance(y, float) and isinstance(theta, float):
            # one pose, as in every env step: plain floats are some 20x quicker than numpy here
            dtheta = (theta - self.theta + math.pi) % (2 * math.pi) - math.pi
            return (
                math.hypot(x - self.x, y - self.y) <= self.position_tol + GOAL_SLACK
                and abs(dtheta) <= self.heading_tol + GOAL_SLACK
            )
        near = np.hypot(np.asarray(x) - self.x, np.asarray(y) - self.y) <= self.position_tol + GOAL_SLACK
        return near & (np.abs(wrap_angle(np.asarray(theta) - self.theta)) <= self.heading_tol + GOAL_SLACK)

    @property
    def row(self) -> np.ndarray:
        """``(x, y, theta, position_tol, heading_tol)``: the set as numba kernels take it (see
        :func:`in_goal_set`)."""
        return np.array([self.x, self.y, self.theta, self.position_tol, self.heading_tol])

    def samples(self, n_ring: int = 8, shrink: float = 1.0, n_heading: int = 3) -> np.ndarray:
        """Poses in the set: its centre and ``n_ring`` positions on a ring at ``shrink`` times its
        radius, each at ``n_heading`` headings evenly from ``-shrink delta`` to ``shrink delta``
        (an odd number takes in the goal's own)."""
        if n_ring < 1 or n_heading < 1:
            raise ValueError(f"samples needs n_ring >= 1 and n_heading >= 1, got n_ring={n_ring!r}, n_heading={n_heading!r}")
        positions = [(self.x, self.y)]
        r, h = shrink * self.position_tol, shrink * self.heading_tol
        if r > 0:
            a = 2 * np.pi * np.arange(n_ring) / n_ring
            positions += list(zip(self.x + r * np.cos(a), self.y + r * np.sin(a)))
        headings = [self.theta] if h == 0 else list(self.theta + np.linspace(-h, h, n_heading))
        return np.array([(px, py, q) for px, py in positions for q in headings])

    def to_dict(self) -> dict:
        return {
            "x": self.x,
            "y": self.y,
            "theta": self.theta,
            "position_tol": self.position_tol,
            "heading_tol": self.heading_tol,
        }

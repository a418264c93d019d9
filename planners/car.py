"""The car: kinematics of the paper, its footprint and its control sets.

State ``s = (x, y, theta)``: ``(x, y)`` is the centre of mass, ``theta`` the heading.
With controls ``(v, omega)`` the paper's equations of motion are::

    x' = v cos(theta) - omega W d sin(theta)
    y' = v sin(theta) + omega W d cos(theta)
    theta' = omega W

The rear-axle point ``r = (x, y) - d (cos theta, sin theta)`` then moves as a unicycle,
``r' = v (cos theta, sin theta)``, which gives the exact flow of a constant control below.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import shapely

CONTROL_SETS: dict[str, np.ndarray] = {
    # The paper's box [-1, 1]^2 discretised to its extreme and middle points (no standing still).
    "box": np.array(
        [(v, w) for v in (-1.0, 0.0, 1.0) for w in (-1.0, 0.0, 1.0) if (v, w) != (0.0, 0.0)]
    ),
    # The box at steps of 1/2, for running costs whose minimiser is not bang-bang (energy).
    "box_fine": np.array(
        [(v, w) for v in np.linspace(-1, 1, 5) for w in np.linspace(-1, 1, 5) if (v, w) != (0.0, 0.0)]
    ),
    # |v| = 1: the Reeds-Shepp car.
    "reeds_shepp": np.array([(v, w) for v in (-1.0, 1.0) for w in (-1.0, 0.0, 1.0)]),
    # v = 1: the Dubins car.
    "dubins": np.array([(1.0, w) for w in (-1.0, 0.0, 1.0)]),
}


# Turning rates between the control set's, at each of its speeds: a step of the env holds one
# control for dt, and where an optimal path switches inside a step its average control over the
# step is one of these (the sign of the switch's share of the step).
TURNS = (-0.75, -0.5, -0.25, 0.25, 0.5, 0.75)


def _rectangle(d: float, R: float) -> tuple[tuple[float, float], ...]:
    return ((-d, -R), (d, -R), (d, R), (-d, R))


@dataclass(frozen=True)
class Car:
    """A rectangular (or polygonal) nonholonomic car.

    Parameters
    ----------
    W : float
        Maximum angular velocity; the minimum turning radius of the rear axle is ``1 / W``.
    d : float
        Distance from the rear-axle centre to the centre of mass ``(x, y)``.
    R : float
        Half the width of the default footprint.
    footprint : sequence of (x, y), optional
        A simple polygon in the body frame (centre of mass at the origin, heading along +x).
        Default: the paper's rectangle, ``2d`` long and ``2R`` wide, centred at ``(x, y)``.
    controls : {"box", "box_fine", "reeds_shepp", "dubins"}
        The control set: the paper's box ``(v, omega) in [-1, 1]^2`` (its corners and edge
        midpoints; ``box_fine`` adds the half steps), ``|v| = 1`` or ``v = 1``.
    """

    W: float = 4.0
    d: float = 0.07
    R: float = 0.04
    footprint: tuple[tuple[float, float], ...] | None = None
    controls: str = "box"
    _polygon: shapely.Polygon = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for name in ("W", "d", "R"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
                raise TypeError(f"Car.{name} must be a real number, got {value!r} ({type(value).__name__})")
            if not np.isfinite(value):
                raise ValueError(f"Car.{name} must be finite, got {value!r}")
            object.__setattr__(self, name, float(value))  # Car(W=4) == Car(W=4.0), one cache key
        if self.W <= 0:
            raise ValueError(f"Car.W must be > 0 (the maximum angular velocity), got {self.W!r}")
        if self.d < 0 or self.R < 0:
            raise ValueError(f"Car.d and Car.R must be >= 0, got d={self.d!r}, R={self.R!r}")
        if self.controls not in CONTROL_SETS:
            raise ValueError(
                f"Car.controls must be one of {sorted(CONTROL_SETS)}, got {self.controls!r}"
            )
        if self.footprint is None and (self.d <= 0 or self.R <= 0):
            raise ValueError(
                f"the default footprint is a rectangle 2d long and 2R wide and needs d > 0 and R > 0, got "
                f"d={self.d!r}, R={self.R!r}; pass a footprint for another shape"
            )
        points = self.footprint
        if points is None:
            points = _rectangle(self.d, self.R)
        try:
            points = tuple((float(px), float(py)) for px, py in points)
        except (TypeError, ValueError) as err:
            raise ValueError(f"Car.footprint must be a sequence of (x, y) points, got {self.footprint!r}") from err
        polygon = shapely.Polygon(points)
        if len(points) < 3 or not polygon.is_valid or polygon.area <= 0:
            raise ValueError(
                f"Car.footprint must be a simple polygon with positive area, got {points!r}"
                f" ({shapely.is_valid_reason(polygon)})"
            )
        object.__setattr__(self, "footprint", points)
        object.__setattr__(self, "_polygon", polygon)

    @property
    def control_set(self) -> np.ndarray:
        """The discrete controls ``(v, omega)``, shape ``(n, 2)``."""
        return CONTROL_SETS[self.controls].copy()

    @property
    def step_controls(self) -> np.ndarray:
        """The control set, then at each of its nonzero speeds the turning rates ``TURNS`` (those
        not in it already): what a held step of the env may take where the switching time of
        an optimal path matters, beside obstacles. Shape ``(n, 2)``, the control set first."""
        base = CONTROL_SETS[self.controls]
        speeds = np.unique(base[:, 0])
        known = {tuple(c) for c in base}
        extra = [(v, w) for v in speeds[speeds != 0] for w in TURNS if (v, w) not in known]
        return np.concatenate([base, np.array(extra, dtype=float).reshape(-1, 2)])

    @property
    def control_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """The least and greatest ``(v, omega)`` of the control set (the env's action box)."""
        c = CONTROL_SETS[self.controls]
        return c.min(axis=0), c.max(axis=0)

    def project_control(self, v: float, omega: float) -> tuple[float, float]:
        """The admissible control nearest ``(v, omega)``: clipped to the box; ``|v| = 1`` for the
        Reeds-Shepp car (the sign of ``v``, forwards at 0), ``v = 1`` for the Dubins car."""
        v = min(max(float(v), -1.0), 1.0)
        omega = min(max(float(omega), -1.0), 1.0)
        if self.controls == "reeds_shepp":
            v = 1.0 if v >= 0 else -1.0
        elif self.controls == "dubins":
            v = 1.0
        return v, omega

    @property
    def turning_radius(self) -> float:
        """Minimum turning radius of the rear axle, ``1 / W``."""
        return 1.0 / self.W

    @property
    def polygon(self) -> shapely.Polygon:
        """The footprint in the body frame as a shapely polygon."""
        return self._polygon

    @property
    def vertices(self) -> np.ndarray:
        """Footprint vertices in the body frame, shape ``(m, 2)``."""
        return np.asarray(self.footprint, dtype=float)

    @property
    def reach(self) -> float:
        """Largest distance from the rear axle to a point of the footprint."""
        return float(np.max(np.hypot(self.vertices[:, 0] + self.d, self.vertices[:, 1])))

    def to_dict(self) -> dict:
        """JSON-serialisable parameters (the inverse of ``Car(**d)``)."""
        return {
            "W": self.W,
            "d": self.d,
            "R": self.R,
            "footprint": [list(p) for p in self.footprint],
            "controls": self.controls,
        }

    def rear_axle(self, x, y, theta) -> tuple[np.ndarray, np.ndarray]:
        """The rear-axle point ``(x, y) - d (cos theta, sin theta)``."""
        return x - self.d * np.cos(theta), y - self.d * np.sin(theta)

    def from_rear_axle(self, rx, ry, theta) -> tuple[np.ndarray, np.ndarray]:
        """The centre ``(x, y)`` from the rear-axle point."""
        return rx + self.d * np.cos(theta), ry + self.d * np.sin(theta)

    def velocity(self, state, control) -> np.ndarray:
        """Right-hand side of the paper's equations of motion, broadcast over leading axes."""
        state = np.asarray(state, dtype=float)
        control = np.asarray(control, dtype=float)
        theta = state[..., 2]
        v, w = control[..., 0], control[..., 1]
        c, s = np.cos(theta), np.sin(theta)
        return np.stack(
            [v * c - w * self.W * self.d * s, v * s + w * self.W * self.d * c, w * self.W + 0 * v],
            axis=-1,
        )

    def flow(self, state, control, t) -> np.ndarray:
        """Exact state after applying a constant control for time ``t`` (closed form).

        Arcs of radius ``|v| / (|omega| W)`` for the rear axle, straight lines for
        ``omega = 0`` and turning in place about the rear axle for ``v = 0``.
        Broadcasts over the leading axes of ``state`` (``(..., 3)``), ``control`` (``(..., 2)``)
        and ``t``; ``theta`` is not wrapped.
        """
        state = np.asarray(state, dtype=float)
        control = np.asarray(control, dtype=float)
        x, y, theta = state[..., 0], state[..., 1], state[..., 2]
        v, w = control[..., 0], control[..., 1]
        rx, ry = self.rear_axle(x, y, theta)
        rate = w * self.W
        theta1 = theta + rate * t
        turning = np.abs(rate) > 1e-12
        safe = np.where(turning, rate, 1.0)
        # Rear-axle displacement: arc for omega != 0, straight segment otherwise.
        dx = np.where(turning, v / safe * (np.sin(theta1) - np.sin(theta)), v * t * np.cos(theta))
        dy = np.where(turning, v / safe * (np.cos(theta) - np.cos(theta1)), v * t * np.sin(theta))
        x1, y1 = self.from_rear_axle(rx + dx, ry + dy, theta1)
        return np.stack(np.broadcast_arrays(x1, y1, theta1), axis=-1)

    def footprint_at(self, x, y, theta) -> np.ndarray:
        """World coordinates of the footprint vertices, shape ``(..., m, 2)``."""
        x, y, theta = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (x, y, theta)))
        c, s = np.cos(theta)[..., None], np.sin(theta)[..., None]
        vx, vy = self.vertices[:, 0], self.vertices[:, 1]
        return np.stack([x[..., None] + c * vx - s * vy, y[..., None] + s * vx + c * vy], axis=-1)

    def polygons_at(self, x, y, theta) -> np.ndarray:
        """The footprint at each pose as an array of shapely polygons."""
        return shapely.polygons(self.footprint_at(x, y, theta))


def running_cost(controls: np.ndarray, energy_weight: float = 0.0, mass: float = 1.0, inertia: float = 1.0) -> np.ndarray:
    """Cost rate ``lambda + (1 - lambda) E(v, omega)`` with ``E = m v^2 / 2 + I omega^2 / 2``.

    ``energy_weight`` is ``1 - lambda``: 0 gives the time-optimal cost 1.
    """
    controls = np.asarray(controls, dtype=float)
    v, w = controls[..., 0], controls[..., 1]
    energy = 0.5 * mass * v**2 + 0.5 * inertia * w**2
    return (1.0 - energy_weight) + energy_weight * energy


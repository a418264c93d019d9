"""The workspace: walls and polygon obstacles (the collision rule is :mod:`planners.geometry`'s,
applied by :class:`planners.Problem`)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import shapely

from .grid import Grid

Polygon = tuple[tuple[float, float], ...]


def _as_polygon(points, what: str) -> shapely.Polygon:
    try:
        poly = shapely.Polygon(points)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{what} must be a sequence of (x, y) points, got {points!r}") from err
    if not poly.is_valid or poly.area <= 0:
        raise ValueError(
            f"{what} must be a simple polygon with positive area, got {points!r}"
            f" ({shapely.is_valid_reason(poly)})"
        )
    return poly


@dataclass(frozen=True)
class Workspace:
    """A rectangle of walls with polygon obstacles.

    Parameters
    ----------
    bounds : (xmin, xmax, ymin, ymax)
        The walls: the footprint must stay strictly inside.
    obstacles : sequence of polygons
        Each a sequence of ``(x, y)`` vertices of a simple polygon.
    margin : float
        Safety margin: obstacles grow and walls move inward by this much when judging
        admissibility, so that motion between admissible nodes stays collision-free.
    """

    bounds: tuple[float, float, float, float] = (-1.0, 1.0, -1.0, 1.0)
    obstacles: tuple[Polygon, ...] = ()
    margin: float = 0.0
    _union: shapely.Geometry = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        b = tuple(float(v) for v in self.bounds)
        if len(b) != 4 or not all(np.isfinite(b)) or b[1] <= b[0] or b[3] <= b[2]:
            raise ValueError(f"Workspace.bounds must be (xmin, xmax, ymin, ymax), got {self.bounds!r}")
        if not np.isfinite(self.margin) or self.margin < 0:
            raise ValueError(f"Workspace.margin must be finite and >= 0, got {self.margin!r}")
        obstacles = tuple(
            tuple((float(px), float(py)) for px, py in _as_polygon(o, f"Workspace.obstacles[{n}]").exterior.coords[:-1])
            for n, o in enumerate(self.obstacles)
        )
        object.__setattr__(self, "bounds", b)
        object.__setattr__(self, "obstacles", obstacles)
        polys = [shapely.Polygon(o) for o in obstacles]
        union = shapely.union_all(polys) if polys else shapely.Polygon()
        if self.margin > 0 and not union.is_empty:
            union = union.buffer(self.margin, join_style="mitre")
        shapely.prepare(union)
        object.__setattr__(self, "_union", union)

    @classmethod
    def free(cls, grid: Grid, margin: float = 0.0) -> "Workspace":
        """Walls on the grid's extent and no obstacles."""
        return cls(bounds=(*grid.xlim, *grid.ylim), margin=margin)

    @property
    def obstacle_union(self) -> shapely.Geometry:
        """All obstacles (grown by the margin) as one shapely geometry."""
        return self._union

    def to_dict(self) -> dict:
        return {
            "bounds": list(self.bounds),
            "obstacles": [[list(p) for p in o] for o in self.obstacles],
            "margin": self.margin,
        }

    @property
    def inner_bounds(self) -> tuple[float, float, float, float]:
        """The walls moved in by the margin: the footprint must stay strictly inside."""
        m = self.margin
        x0, x1, y0, y1 = self.bounds
        return x0 + m, x1 - m, y0 + m, y1 - m

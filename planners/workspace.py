"""The workspace: walls and polygon obstacles (the collision rule is :mod:`planners.geometry`'s,
applied by :class:`planners.Problem`)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import shapely

from .grid import Grid

Points = tuple[tuple[float, float], ...]


def _points(ring) -> Points:
    return tuple((float(px), float(py)) for px, py in np.asarray(ring.coords)[:-1, :2])


def as_polygon(spec, what: str = "obstacle") -> shapely.Polygon:
    """A valid shapely polygon from ``spec``: a sequence of ``(x, y)`` vertices, a mapping
    ``{"exterior": points, "holes": [points, ...]}`` or a shapely ``Polygon``.

    Raises ``ValueError`` naming ``what`` and the reason where the polygon is not simple (a
    self-intersecting outline, a hole outside its exterior) or has no area.
    """
    if isinstance(spec, dict) and (set(spec) - {"exterior", "holes"} or "exterior" not in spec):
        raise ValueError(f"{what} as a mapping needs 'exterior' (and optionally 'holes'), got keys {sorted(spec)}")
    try:
        if isinstance(spec, shapely.Polygon):
            poly = spec
        elif isinstance(spec, dict):
            poly = shapely.Polygon(spec["exterior"], spec.get("holes") or None)
        else:
            poly = shapely.Polygon(spec)
    except (TypeError, ValueError, AttributeError, shapely.errors.GEOSException) as err:
        raise ValueError(f"{what} must be a sequence of (x, y) points, got {spec!r}") from err
    if poly.is_empty or not poly.is_valid or poly.area <= 0:
        reason = shapely.is_valid_reason(poly) if not poly.is_empty else "empty"
        raise ValueError(f"{what} must be a simple polygon with positive area ({reason}), got {spec!r}")
    # normalised: floats, the exterior counter-clockwise, holes clockwise
    return shapely.geometry.polygon.orient(
        shapely.Polygon(_points(poly.exterior), [_points(h) for h in poly.interiors]), 1.0
    )


def polygon_spec(poly: shapely.Polygon):
    """The plain form of a polygon: its vertex list, or ``{"exterior", "holes"}`` with holes."""
    exterior = [list(p) for p in _points(poly.exterior)]
    if not poly.interiors:
        return exterior
    return {"exterior": exterior, "holes": [[list(p) for p in _points(h)] for h in poly.interiors]}


@dataclass(frozen=True)
class Workspace:
    """A rectangle of walls with polygon obstacles.

    Parameters
    ----------
    bounds : (xmin, xmax, ymin, ymax)
        The walls: the footprint must stay strictly inside.
    obstacles : sequence of polygons
        Each a sequence of ``(x, y)`` vertices of a simple polygon, a mapping
        ``{"exterior": points, "holes": [points, ...]}``, or a shapely ``Polygon`` (holes are
        free space). Stored as shapely polygons.
    margin : float
        Safety margin: obstacles grow and walls move inward by this much when judging
        admissibility, so that motion between admissible nodes stays collision-free.
    """

    bounds: tuple[float, float, float, float] = (-1.0, 1.0, -1.0, 1.0)
    obstacles: tuple[shapely.Polygon, ...] = ()
    margin: float = 0.0
    _union: shapely.Geometry = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        b = tuple(float(v) for v in self.bounds)
        if len(b) != 4 or not all(np.isfinite(b)) or b[1] <= b[0] or b[3] <= b[2]:
            raise ValueError(f"Workspace.bounds must be (xmin, xmax, ymin, ymax), got {self.bounds!r}")
        if not np.isfinite(self.margin) or self.margin < 0:
            raise ValueError(f"Workspace.margin must be finite and >= 0, got {self.margin!r}")
        if isinstance(self.obstacles, (shapely.Polygon, dict)):
            raise TypeError("Workspace.obstacles must be a sequence of polygons, got a single polygon")
        obstacles = tuple(as_polygon(o, f"Workspace.obstacles[{n}]") for n, o in enumerate(self.obstacles))
        object.__setattr__(self, "bounds", b)
        object.__setattr__(self, "obstacles", obstacles)
        union = shapely.union_all(obstacles) if obstacles else shapely.Polygon()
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
            "obstacles": [polygon_spec(o) for o in self.obstacles],
            "margin": self.margin,
        }

    @property
    def inner_bounds(self) -> tuple[float, float, float, float]:
        """The walls moved in by the margin: the footprint must stay strictly inside."""
        m = self.margin
        x0, x1, y0, y1 = self.bounds
        return x0 + m, x1 - m, y0 + m, y1 - m

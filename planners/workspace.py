"""The workspace: walls, polygon obstacles, and the admissibility of poses.

A pose is *admissible* iff the car's footprint there lies strictly inside the walls and meets
no obstacle (touching counts as meeting). On the grid this is computed exactly per heading
slice from configuration-space obstacles: for a convex piece ``T`` of the footprint rotated by
``theta``, the centres that make ``T`` meet an obstacle ``O`` form the Minkowski sum
``O + (-T) = (O + c) U (dO + (-T))``, and ``dO + (-T)`` is a union of convex hulls, one per edge.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import shapely

from .car import Car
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

    def _inner_bounds(self) -> tuple[float, float, float, float]:
        m = self.margin
        x0, x1, y0, y1 = self.bounds
        return x0 + m, x1 - m, y0 + m, y1 - m

    def collides(self, car: Car, x, y, theta) -> np.ndarray:
        """Whether the footprint at each pose leaves the walls or meets an obstacle (direct test)."""
        corners = car.footprint_at(x, y, theta)
        x0, x1, y0, y1 = self._inner_bounds()
        out = (
            (corners[..., 0].min(-1) <= x0)
            | (corners[..., 0].max(-1) >= x1)
            | (corners[..., 1].min(-1) <= y0)
            | (corners[..., 1].max(-1) >= y1)
        )
        if self._union.is_empty:
            return out
        return out | shapely.intersects(shapely.polygons(corners), self._union)

    def admissible(self, car: Car, x, y, theta) -> np.ndarray:
        """``~collides``: the footprint is inside the walls and meets no obstacle."""
        return ~self.collides(car, x, y, theta)

    def configuration_obstacle(self, car: Car, theta: float) -> shapely.Geometry:
        """Centres ``(x, y)`` at which the footprint, heading ``theta``, meets an obstacle."""
        if self._union.is_empty:
            return shapely.Polygon()
        c, s = np.cos(theta), np.sin(theta)
        rot = np.array([[c, -s], [s, c]])
        pieces = _convex_pieces(car.polygon)
        obstacle_parts = list(getattr(self._union, "geoms", [self._union]))
        rings = []
        for part in obstacle_parts:
            rings.append(np.asarray(part.exterior.coords))
            rings.extend(np.asarray(h.coords) for h in part.interiors)
        edges = np.concatenate([np.stack([r[:-1], r[1:]], axis=1) for r in rings])  # (E, 2, 2)
        shapes = []
        for piece in pieces:
            neg = -(np.asarray(piece.exterior.coords[:-1]) @ rot.T)  # vertices of -R T, (m, 2)
            shapes.append(shapely.affinity.translate(self._union, *neg[0]))
            # each edge swept by the convex piece: hull of both translated copies
            pts = np.concatenate([edges[:, :1, :] + neg[None], edges[:, 1:, :] + neg[None]], axis=1)
            shapes.extend(shapely.convex_hull(shapely.multipoints(pts)))
        cobs = shapely.union_all(shapes)
        shapely.prepare(cobs)
        return cobs

    def admissible_mask(self, car: Car, grid: Grid) -> np.ndarray:
        """Boolean array of ``grid.shape``: node ``(i, j, k)`` is admissible."""
        grid.check_memory()
        X, Y = np.meshgrid(grid.x, grid.y, indexing="ij")
        x0, x1, y0, y1 = self._inner_bounds()
        mask = np.empty(grid.shape, dtype=bool)
        verts = car.vertices
        for k, th in enumerate(grid.theta):
            c, s = np.cos(th), np.sin(th)
            vx = c * verts[:, 0] - s * verts[:, 1]
            vy = s * verts[:, 0] + c * verts[:, 1]
            inside = (X + vx.min() > x0) & (X + vx.max() < x1) & (Y + vy.min() > y0) & (Y + vy.max() < y1)
            if not self._union.is_empty:
                cobs = self.configuration_obstacle(car, th)
                idx = np.nonzero(inside)
                hit = shapely.intersects_xy(cobs, X[idx], Y[idx])
                inside[idx[0][hit], idx[1][hit]] = False
            mask[:, :, k] = inside
        return mask


def _convex_pieces(poly: shapely.Polygon) -> list[shapely.Polygon]:
    """The polygon itself if convex, else its triangles."""
    if abs(poly.convex_hull.area - poly.area) <= 1e-12 * max(poly.area, 1.0):
        return [poly]
    triangles = shapely.constrained_delaunay_triangles(poly)
    return list(triangles.geoms)

"""pymunk: the range sensors, and an independent overlap test of the footprint.

The environment's collision rule is the problem's (:class:`planners.Problem`, exact in time);
this pymunk world casts the range rays and serves as an independent check of that rule."""

from __future__ import annotations

import numpy as np
import pymunk
import shapely

from planners import Car, Workspace

CAR_CATEGORY = 0b10  # pymunk filter category of the car's shapes (range sensors ignore it)


def convex_pieces(polygon) -> list[list[tuple[float, float]]]:
    """Convex polygons covering a polygon (a shapely one, holes kept, or a vertex list): itself if
    convex, else its triangles."""
    poly = polygon if isinstance(polygon, shapely.Polygon) else shapely.Polygon(polygon)
    if not poly.interiors and abs(poly.convex_hull.area - poly.area) <= 1e-12 * max(poly.area, 1.0):
        return [list(poly.exterior.coords[:-1])]
    return [list(t.exterior.coords[:-1]) for t in shapely.constrained_delaunay_triangles(poly).geoms]


class CollisionWorld:
    """A pymunk Space with the car as a Poly on a kinematic body, obstacles and walls static.

    Walls are thick boxes just outside the workspace bounds, so a footprint that crosses or
    leaves the bounds overlaps one. Build a new world for each episode: pymunk keeps contact
    state between queries.
    """

    def __init__(self, car: Car, workspace: Workspace, wall_thickness: float = 1.0):
        self.car = car
        self.space = pymunk.Space()
        static = self.space.static_body
        x0, x1, y0, y1 = workspace.bounds
        t = wall_thickness
        walls = [
            [(x0 - t, y0 - t), (x0, y0 - t), (x0, y1 + t), (x0 - t, y1 + t)],
            [(x1, y0 - t), (x1 + t, y0 - t), (x1 + t, y1 + t), (x1, y1 + t)],
            [(x0 - t, y0 - t), (x1 + t, y0 - t), (x1 + t, y0), (x0 - t, y0)],
            [(x0 - t, y1), (x1 + t, y1), (x1 + t, y1 + t), (x0 - t, y1 + t)],
        ]
        self.static_shapes = []
        for poly in walls + [p for o in workspace.obstacles for p in convex_pieces(o)]:
            shape = pymunk.Poly(static, poly)
            self.static_shapes.append(shape)
        self.space.add(*self.static_shapes)
        self.body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        self.shapes = [pymunk.Poly(self.body, p) for p in convex_pieces(car.footprint)]
        for shape in self.shapes:
            shape.filter = pymunk.ShapeFilter(categories=CAR_CATEGORY)
        self.space.add(self.body, *self.shapes)

        self._static_only = pymunk.ShapeFilter(mask=pymunk.ShapeFilter.ALL_MASKS() ^ CAR_CATEGORY)

    def ray(self, x: float, y: float, angle: float, length: float) -> float:
        """Distance along a ray from ``(x, y)`` to the first wall or obstacle, capped at ``length``."""
        end = (x + length * np.cos(angle), y + length * np.sin(angle))
        hit = self.space.segment_query_first((float(x), float(y)), end, 0.0, self._static_only)
        return length if hit is None else hit.alpha * length

    def place(self, x: float, y: float, theta: float) -> None:
        self.body.position = (float(x), float(y))
        self.body.angle = float(theta)
        self.space.reindex_shapes_for_body(self.body)

    def collides(self, x: float, y: float, theta: float) -> bool:
        """Whether the footprint at the pose overlaps (or touches) a wall or an obstacle."""
        self.place(x, y, theta)
        mine = set(self.shapes)
        return any(q.shape not in mine for s in self.shapes for q in self.space.shape_query(s))

    def collides_many(self, poses) -> np.ndarray:
        poses = np.asarray(poses, dtype=float).reshape(-1, 3)
        return np.array([self.collides(*p) for p in poses], dtype=bool)

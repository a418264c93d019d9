"""The collision rule: the footprint's clearance from walls and obstacles, and motions checked
exactly.

A pose *collides* when its footprint comes within ``CONTACT`` of an obstacle or a wall (touching
counts as meeting). A motion under a constant control is checked without sampling. Every
footprint vertex moves on a line or on a circle about the turning centre, so the first contact
with a wall is found in closed form. Against obstacles, every point of the body moves at most
``speed`` (the turning rate times its farthest distance from the turning centre, or ``|v|``
on a straight line), so a pose with clearance ``c`` stays clear for ``c / speed``: stepping by
that much at a time (conservative advancement) never steps over an obstacle, however thin, and
settles most motions in a step or two. A motion still near an obstacle after a few steps is
finished in closed form, against the obstacle edges it can reach: a footprint vertex on its line
or circle against each edge inflated by ``CONTACT``, each edge's ends against the footprint's
edges.

Plain numba functions over packed arrays (see :class:`Geometry`), shared by the solver's mask
and exact seeding, the environment's steps and the expert's checks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely
from numba import njit, prange, types
from numba.extending import overload

# Closer than this counts as contact: a motion that grazes an obstacle within a micrometre is
# treated as touching it (and conservative advancement cannot reach zero clearance).
CONTACT = 1e-6
TWO_PI = 2.0 * math.pi
# Conservative advancement steps before the closed form takes over (see first_contact), and
# after it where it cannot (a motion that stays within a few micrometres of an obstacle for
# MAX_ADVANCES steps is reported as touching it).
ADVANCES = 4
MAX_ADVANCES = 200_000
# Arcs whose vertices turn farther than this from the centre are nearly straight: on them the
# closed form's angles lose the digits a micrometre needs, and the steps go on instead.
ARC_RADIUS = 10.0


@dataclass(frozen=True)
class Geometry:
    """The arrays the kernels read: walls, obstacle edges and the footprint.

    ``bounds``: ``(xmin, xmax, ymin, ymax)`` of the walls; ``edges``: ``(E, 4)`` segments
    ``x0, y0, x1, y1`` of every ring of the obstacles (exteriors and holes, so the even-odd rule
    tells inside from outside); ``footprint``: ``(m, 2)`` body-frame vertices; ``radius``: the
    largest distance from the centre to a vertex; ``d``, ``W``, ``reach``: the car's.
    """

    bounds: np.ndarray
    edges: np.ndarray
    footprint: np.ndarray
    radius: float
    d: float
    W: float
    reach: float

    @classmethod
    def build(cls, car, bounds, obstacles: shapely.Geometry) -> "Geometry":
        rings = []
        for part in getattr(obstacles, "geoms", [obstacles]):
            if part.is_empty:
                continue
            rings.append(np.asarray(part.exterior.coords))
            rings.extend(np.asarray(h.coords) for h in part.interiors)
        edges = (
            np.concatenate([np.concatenate([r[:-1], r[1:]], axis=1) for r in rings])
            if rings
            else np.zeros((0, 4))
        )
        fp = np.ascontiguousarray(car.vertices, dtype=np.float64)
        return cls(
            bounds=np.asarray(bounds, dtype=np.float64),
            edges=np.ascontiguousarray(edges, dtype=np.float64),
            footprint=fp,
            radius=float(np.max(np.hypot(fp[:, 0], fp[:, 1]))),
            d=float(car.d),
            W=float(car.W),
            reach=float(car.reach),
        )

    @property
    def args(self) -> tuple:
        """The positional arguments of :func:`clearance` after the pose."""
        return self.bounds, self.edges, self.footprint, self.radius

    @property
    def motion_args(self) -> tuple:
        """The positional arguments of :func:`first_contact` after the pose and control."""
        return self.bounds, self.edges, self.footprint, self.radius, self.W, self.d, self.reach


@njit(cache=True, inline="always")
def _point_segment(px, py, ax, ay, bx, by):
    ex, ey = bx - ax, by - ay
    ll = ex * ex + ey * ey
    t = 0.0 if ll == 0.0 else ((px - ax) * ex + (py - ay) * ey) / ll
    t = min(max(t, 0.0), 1.0)
    dx, dy = px - ax - t * ex, py - ay - t * ey
    return math.sqrt(dx * dx + dy * dy)


@njit(cache=True, inline="always")
def _cross(ax, ay, bx, by, cx, cy):
    return (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)


@njit(cache=True)
def _segment_segment(ax, ay, bx, by, cx, cy, dx, dy):
    """Distance between segments ab and cd (0 where they meet)."""
    d1 = _cross(ax, ay, bx, by, cx, cy)
    d2 = _cross(ax, ay, bx, by, dx, dy)
    d3 = _cross(cx, cy, dx, dy, ax, ay)
    d4 = _cross(cx, cy, dx, dy, bx, by)
    if ((d1 > 0.0 and d2 < 0.0) or (d1 < 0.0 and d2 > 0.0)) and ((d3 > 0.0 and d4 < 0.0) or (d3 < 0.0 and d4 > 0.0)):
        return 0.0
    return min(
        min(_point_segment(ax, ay, cx, cy, dx, dy), _point_segment(bx, by, cx, cy, dx, dy)),
        min(_point_segment(cx, cy, ax, ay, bx, by), _point_segment(dx, dy, ax, ay, bx, by)),
    )


@njit(cache=True)
def _inside_footprint(px, py, x, y, c, s, footprint):
    """Even-odd test of a point against the footprint placed at ``(x, y)`` turned by ``(c, s)``."""
    # the point in the body frame
    qx = c * (px - x) + s * (py - y)
    qy = -s * (px - x) + c * (py - y)
    inside = False
    m = footprint.shape[0]
    j = m - 1
    for i in range(m):
        xi, yi, xj, yj = footprint[i, 0], footprint[i, 1], footprint[j, 0], footprint[j, 1]
        if (yi > qy) != (yj > qy):
            if qx < xj + (qy - yj) * (xi - xj) / (yi - yj):
                inside = not inside
        j = i
    return inside


@njit(cache=True)
def _inside_edges(px, py, edges):
    """Even-odd test of a point against all obstacle rings."""
    inside = False
    for e in range(edges.shape[0]):
        ax, ay, bx, by = edges[e, 0], edges[e, 1], edges[e, 2], edges[e, 3]
        if (ay > py) != (by > py):
            xc = ax + (py - ay) * (bx - ax) / (by - ay)
            if px < xc:
                inside = not inside
    return inside


@njit(cache=True)
def _obstacle_clearance(x, y, c, s, best, edges, footprint, radius):
    """The least of ``best`` and the footprint's distance to the obstacles (``<= 0`` on contact),
    the footprint placed at ``(x, y)`` turned by ``(c, s) = (cos, sin)``."""
    m = footprint.shape[0]
    for e in range(edges.shape[0]):
        ax, ay, bx, by = edges[e, 0], edges[e, 1], edges[e, 2], edges[e, 3]
        # the centre's distance less the footprint's radius bounds the footprint's from below
        if _point_segment(x, y, ax, ay, bx, by) - radius >= best:
            continue
        px = x + c * footprint[m - 1, 0] - s * footprint[m - 1, 1]
        py = y + s * footprint[m - 1, 0] + c * footprint[m - 1, 1]
        for q in range(m):
            qx = x + c * footprint[q, 0] - s * footprint[q, 1]
            qy = y + s * footprint[q, 0] + c * footprint[q, 1]
            best = min(best, _segment_segment(px, py, qx, qy, ax, ay, bx, by))
            px, py = qx, qy
        if best <= 0.0:
            return 0.0
        # an obstacle vertex inside the footprint without its edges crossing: all of it inside
        if _inside_footprint(ax, ay, x, y, c, s, footprint):
            return -1.0
    if edges.shape[0] > 0:
        vx = x + c * footprint[0, 0] - s * footprint[0, 1]
        vy = y + s * footprint[0, 0] + c * footprint[0, 1]
        if _inside_edges(vx, vy, edges):
            return -1.0  # the whole footprint inside an obstacle
    return best


@njit(cache=True)
def clearance(x, y, theta, bounds, edges, footprint, radius):
    """Distance from the footprint at ``(x, y, theta)`` to the nearest wall or obstacle; ``<= 0``
    where it touches, overlaps or leaves the walls."""
    c, s = math.cos(theta), math.sin(theta)
    best = wall_clearance(x, y, c, s, bounds, footprint)
    if best <= 0.0:
        return best
    return _obstacle_clearance(x, y, c, s, best, edges, footprint, radius)


@njit(cache=True)
def paths_clear(ax, ay, gx, gy, length, bounds, edges, reach):
    """Whether every path of the rear axle from ``(ax, ay)`` to ``(gx, gy)`` no longer than
    ``length``, at any headings, is proven collision-free without following it: the rear axle
    stays in the ellipse ``|P - A| + |P - G| <= length`` and the footprint within ``reach`` of
    it. The ellipse, widened by ``reach``, must lie inside the walls, and the disc about its
    centre through its vertices, widened likewise, must meet no obstacle edge and start outside
    the obstacles; each with a margin of a few ``CONTACT`` (so that no exact check of such a
    path can find one). ``False`` says nothing."""
    cx, cy = 0.5 * (ax + gx), 0.5 * (ay + gy)
    a = 0.5 * length
    focal = 0.5 * math.hypot(gx - ax, gy - ay)
    if a < focal:
        return False  # no path is that short
    margin = reach + 4.0 * CONTACT
    # the ellipse's half-widths along x and y: its support along the axes
    b2 = a * a - focal * focal
    if focal > 0.0:
        ux, uy = (gx - ax) / (2.0 * focal), (gy - ay) / (2.0 * focal)
    else:
        ux, uy = 1.0, 0.0
    hx = math.sqrt(a * a * ux * ux + b2 * uy * uy)
    hy = math.sqrt(a * a * uy * uy + b2 * ux * ux)
    if (cx - hx - margin <= bounds[0] or cx + hx + margin >= bounds[1] or cy - hy - margin <= bounds[2]
            or cy + hy + margin >= bounds[3]):
        return False
    if edges.shape[0] == 0:
        return True
    for e in range(edges.shape[0]):
        if _point_segment(cx, cy, edges[e, 0], edges[e, 1], edges[e, 2], edges[e, 3]) <= a + margin:
            return False
    return not _inside_edges(cx, cy, edges)


@njit(cache=True)
def collides(x, y, theta, bounds, edges, footprint, radius):
    """Whether the footprint at ``(x, y, theta)`` collides: ``clearance(...) <= CONTACT``, without
    the distances to the obstacles that lie farther than that (most of them, from most poses)."""
    c, s = math.cos(theta), math.sin(theta)
    if wall_clearance(x, y, c, s, bounds, footprint) <= CONTACT:
        return True
    return _obstacle_clearance(x, y, c, s, 2.0 * CONTACT, edges, footprint, radius) <= CONTACT


@njit(cache=True, inline="always")
def flow_pose(x, y, theta, v, w, t, W, d):
    """Exact flow of one pose under a constant control (the scalar form of ``Car.flow``)."""
    rx = x - d * math.cos(theta)
    ry = y - d * math.sin(theta)
    rate = w * W
    theta1 = theta + rate * t
    if abs(rate) > 1e-12:
        rx += v / rate * (math.sin(theta1) - math.sin(theta))
        ry += v / rate * (math.cos(theta) - math.cos(theta1))
    else:
        rx += v * t * math.cos(theta)
        ry += v * t * math.sin(theta)
    return rx + d * math.cos(theta1), ry + d * math.sin(theta1), theta1


@njit(cache=True, inline="always")
def _first_cos_below(g0, sigma, a):
    """The least ``s >= 0`` with ``cos(g0 + sigma s) <= a`` (``inf`` if none)."""
    if a >= 1.0:
        return 0.0
    if a < -1.0:
        return np.inf
    c = math.acos(a)
    g = g0 % TWO_PI
    if c <= g <= TWO_PI - c:
        return 0.0
    if sigma > 0:
        return c - g if g < c else c + TWO_PI - g
    return g + c if g < c else g - (TWO_PI - c)


@njit(cache=True)
def wall_contact(x, y, theta, v, w, duration, bounds, footprint, W, d):
    """The first time in ``[0, duration]`` at which a footprint vertex comes within ``CONTACT``
    of a wall under the constant control ``(v, w)``, or ``inf``: in closed form, as every vertex
    moves on a line or on a circle about the turning centre (the footprint's extreme points
    towards a wall are vertices)."""
    c, s = math.cos(theta), math.sin(theta)
    lo_x, hi_x, lo_y, hi_y = bounds[0] + CONTACT, bounds[1] - CONTACT, bounds[2] + CONTACT, bounds[3] - CONTACT
    rate = w * W
    best = np.inf
    if abs(rate) <= 1e-12:
        ux, uy = v * c, v * s
        for q in range(footprint.shape[0]):
            px = x + c * footprint[q, 0] - s * footprint[q, 1]
            py = y + s * footprint[q, 0] + c * footprint[q, 1]
            if px <= lo_x or px >= hi_x or py <= lo_y or py >= hi_y:
                return 0.0
            if ux < 0:
                best = min(best, (lo_x - px) / ux)
            elif ux > 0:
                best = min(best, (hi_x - px) / ux)
            if uy < 0:
                best = min(best, (lo_y - py) / uy)
            elif uy > 0:
                best = min(best, (hi_y - py) / uy)
        return best if best <= duration else np.inf
    # the turning centre: the rear axle plus v / rate to the left (the rear axle itself for v = 0)
    cx = x - d * c - v / rate * s
    cy = y - d * s + v / rate * c
    sigma = 1.0 if rate > 0 else -1.0
    for q in range(footprint.shape[0]):
        px = x + c * footprint[q, 0] - s * footprint[q, 1]
        py = y + s * footprint[q, 0] + c * footprint[q, 1]
        rho = math.hypot(px - cx, py - cy)
        if rho == 0.0:
            if px <= lo_x or px >= hi_x or py <= lo_y or py >= hi_y:
                return 0.0
            continue
        g = math.atan2(py - cy, px - cx)
        # x = cx + rho cos(g'), y = cy + rho cos(g' - pi/2), with g' = g + sigma * angle
        a = min(
            _first_cos_below(g, sigma, (lo_x - cx) / rho),
            _first_cos_below(g + math.pi, sigma, -(hi_x - cx) / rho),
            _first_cos_below(g - 0.5 * math.pi, sigma, (lo_y - cy) / rho),
            _first_cos_below(g + 0.5 * math.pi, sigma, -(hi_y - cy) / rho),
        )
        best = min(best, a / abs(rate))
    return best if best <= duration else np.inf


@njit(cache=True)
def first_contact(x, y, theta, v, w, duration, bounds, edges, footprint, radius, W, d, reach):
    """The first time in ``[0, duration]`` at which the motion under ``(v, w)`` from the pose
    comes within ``CONTACT`` of a wall or obstacle, or ``inf`` if it never does.

    Walls in closed form (:func:`wall_contact`). Obstacles by conservative advancement for a
    few steps (between the poses it visits the clearance provably stays above ``CONTACT / 2``),
    then in closed form (:func:`_edges_contact`); the time returned is one at which the
    clearance is at most ``CONTACT``.
    """
    c, s = math.cos(theta), math.sin(theta)
    clear = obstacle_clearance(x, y, c, s, edges, footprint, radius)
    return contact_from(x, y, theta, v, w, duration, wall_clearance(x, y, c, s, bounds, footprint), clear, bounds, edges,
                        footprint, radius, W, d, reach)


@njit(cache=True)
def obstacle_clearance(x, y, c, s, edges, footprint, radius):
    """The footprint's distance to the obstacles at ``(x, y)`` turned by ``(c, s)`` (``<= 0`` on
    contact, ``inf`` without obstacles)."""
    return _obstacle_clearance(x, y, c, s, np.inf, edges, footprint, radius) if edges.shape[0] > 0 else np.inf


@njit(cache=True, inline="always")
def wall_clearance(x, y, c, s, bounds, footprint):
    """The footprint's distance to the walls at ``(x, y)`` turned by ``(c, s)`` (``<= 0``
    where a vertex leaves them)."""
    best = np.inf
    for q in range(footprint.shape[0]):
        vx = x + c * footprint[q, 0] - s * footprint[q, 1]
        vy = y + s * footprint[q, 0] + c * footprint[q, 1]
        best = min(best, vx - bounds[0], bounds[1] - vx, vy - bounds[2], bounds[3] - vy)
    return best


def inward_offsets(footprint: np.ndarray) -> np.ndarray:
    """Per vertex, the displacement that moves the footprint's edges inward by 1: the footprint
    shrunk by ``delta`` is ``footprint + delta * inward_offsets(footprint)`` (each vertex where
    its two edges, moved in by ``delta``, meet; exact for small ``delta``)."""
    fp = np.asarray(footprint, dtype=np.float64)
    area = 0.5 * np.sum(fp[:, 0] * np.roll(fp[:, 1], -1) - np.roll(fp[:, 0], -1) * fp[:, 1])
    edge = np.roll(fp, -1, axis=0) - fp  # edge q runs from vertex q to vertex q + 1
    edge /= np.hypot(edge[:, 0], edge[:, 1])[:, None]
    normal = np.sign(area) * np.stack([-edge[:, 1], edge[:, 0]], axis=1)  # to the inside
    before, after = np.roll(normal, 1, axis=0), normal
    return np.ascontiguousarray((before + after) / (1.0 + np.sum(before * after, axis=1))[:, None])


@njit(cache=True, inline="always")
def _shrunk(footprint, offsets, delta, out):
    """``out = footprint + delta * offsets`` (see :func:`inward_offsets`), in place."""
    for q in range(footprint.shape[0]):
        out[q, 0] = footprint[q, 0] + delta * offsets[q, 0]
        out[q, 1] = footprint[q, 1] + delta * offsets[q, 1]


@njit(cache=True, inline="always")
def _keeps_clear(x, y, c, s, bounds, edges, footprint, radius, margin):
    """Whether the footprint at ``(x, y)`` turned by ``(c, s)`` keeps more than ``margin`` clear
    of the walls and the obstacles. Only that is asked, so the obstacles' distance starts from
    twice the margin: the edges farther than that from the footprint are passed over."""
    best = min(wall_clearance(x, y, c, s, bounds, footprint), 2.0 * margin)
    return best > margin and _obstacle_clearance(x, y, c, s, best, edges, footprint, radius) > margin


@njit(cache=True)
def penetration(x, y, theta, bounds, edges, footprint, offsets, radius, limit, margin):
    """The least ``delta`` (to within ``margin / 4``) by which the footprint at ``(x, y, theta)``
    must shrink (:func:`inward_offsets`) to keep ``margin`` clear of walls and obstacles: 0 where
    it already does, ``-1`` where even ``limit`` does not."""
    c, s = math.cos(theta), math.sin(theta)
    if _keeps_clear(x, y, c, s, bounds, edges, footprint, radius, margin):
        return 0.0
    lo, hi = 0.0, limit
    fp = np.empty_like(footprint)  # one array for every shrink tried (see contact_from on allocating)
    _shrunk(footprint, offsets, hi, fp)
    if not _keeps_clear(x, y, c, s, bounds, edges, fp, radius, margin):
        return -1.0
    while hi - lo > 0.25 * margin:
        mid = 0.5 * (lo + hi)
        _shrunk(footprint, offsets, mid, fp)
        if _keeps_clear(x, y, c, s, bounds, edges, fp, radius, margin):
            hi = mid
        else:
            lo = mid
    return hi


@njit(cache=True)
def contact_from(x, y, theta, v, w, duration, wall_clear, clear, bounds, edges, footprint, radius, W, d, reach):
    """:func:`first_contact` given the pose's clearance from the walls (:func:`wall_clearance`)
    and from the obstacles (``inf`` without any): a caller that checks several motions from one
    pose works them out once. A motion whose every point moves less than its clearance from the
    walls (less a margin) cannot reach them, and is spared the closed form."""
    rate = w * W
    c, s = math.cos(theta), math.sin(theta)
    far = 0.0  # the largest vertex distance from the turning centre
    cx = cy = 0.0
    if abs(rate) <= 1e-12:
        speed = abs(v)
    else:
        # every point turns about the centre: its speed is |rate| times its distance from it
        cx = x - d * c - v / rate * s
        cy = y - d * s + v / rate * c
        for q in range(footprint.shape[0]):
            far = max(far, math.hypot(x + c * footprint[q, 0] - s * footprint[q, 1] - cx,
                                      y + s * footprint[q, 0] + c * footprint[q, 1] - cy))
        speed = abs(rate) * far
    if wall_clear - 2.0 * CONTACT > speed * duration:
        t_wall = np.inf  # no vertex comes within CONTACT of a wall (they are the extreme points)
    else:
        t_wall = wall_contact(x, y, theta, v, w, duration, bounds, footprint, W, d)
    if edges.shape[0] == 0:
        return t_wall
    end = min(duration, t_wall)
    if clear <= CONTACT:
        return 0.0
    if speed == 0.0 or (clear - 0.5 * CONTACT) / speed >= end:
        return t_wall  # no point of the body covers its clearance in time
    # Only the edges that the swept footprint can come near are checked after the first pose:
    # within the largest vertex distance from the turning centre, or the footprint's radius from
    # the centre's straight path. Between poses no edge is crossed (the clearance stays above
    # CONTACT / 2), so the footprint's distance to those edges is its clearance. Up to
    # NEAR_BITS edges the set is the bits of an integer, else an array of their indices: an
    # array allocated per motion checked costs little on one thread, but threads that allocate
    # at once wait on each other (replayed, the narrow spot's 16-env expert batches ran 1.33
    # times as fast on two threads as on one with the array, 1.7 times with the bits).
    n_edges = edges.shape[0]
    straight = abs(rate) <= 1e-12
    ex, ey = x + v * end * c, y + v * end * s
    if n_edges <= NEAR_BITS:
        bits = np.uint64(0)
        for e in range(n_edges):
            if _edge_is_near(edges, e, straight, x, y, ex, ey, cx, cy, radius, far):
                bits |= np.uint64(1) << np.uint64(e)
        if bits == 0:
            return t_wall
        return _near_contact(x, y, theta, v, w, rate, end, t_wall, clear, speed, far, edges, bits, n_edges, footprint, W, d)
    near = np.empty(n_edges, np.int64)
    n_near = 0
    for e in range(n_edges):
        if _edge_is_near(edges, e, straight, x, y, ex, ey, cx, cy, radius, far):
            near[n_near] = e
            n_near += 1
    if n_near == 0:
        return t_wall
    return _near_contact(x, y, theta, v, w, rate, end, t_wall, clear, speed, far, edges, near, n_near, footprint, W, d)


# At most this many obstacle edges are held as the bits of an integer (see contact_from).
NEAR_BITS = 64


@njit(cache=True, inline="always")
def _edge_is_near(edges, e, straight, x, y, ex, ey, cx, cy, radius, far):
    """Whether the motion's swept footprint can come near edge ``e`` (see :func:`contact_from`)."""
    if straight:
        return _segment_segment(x, y, ex, ey, edges[e, 0], edges[e, 1], edges[e, 2], edges[e, 3]) <= radius + 2.0 * CONTACT
    return _point_segment(cx, cy, edges[e, 0], edges[e, 1], edges[e, 2], edges[e, 3]) <= far + 2.0 * CONTACT


def near_edge(near, n):
    """Item ``n`` of a set of edges scanned by :func:`contact_from`'s helpers: with ``near`` the
    bits of an integer, edge ``n`` if its bit is set, else -1 (``n`` runs over every edge);
    with ``near`` an array of indices, ``near[n]`` (``n`` runs over its first entries)."""
    if isinstance(near, (int, np.integer)):
        return n if (int(near) >> n) & 1 else -1
    return int(near[n])


@overload(near_edge, inline="always")
def _near_edge(near, n):
    if isinstance(near, types.Integer):
        def bit(near, n):
            return n if (near >> np.uint64(n)) & np.uint64(1) else -1
        return bit

    def index(near, n):
        return near[n]
    return index


@njit(cache=True)
def _near_contact(x, y, theta, v, w, rate, end, t_wall, clear, speed, far, edges, near, n_near, footprint, W, d):
    """:func:`contact_from`'s search against the edges ``near`` (see :func:`near_edge`; ``n_near``
    items) once the motion may reach them."""
    # Conservative advancement while it settles the motion in a few steps (far from obstacles,
    # the usual case), then the closed form from where it got to (a motion that grazes an
    # obstacle would otherwise take steps ever shorter as it nears it), where it is well
    # conditioned: not on a nearly straight arc (its radius large, the angles lose digits), and
    # a contact it finds confirmed by the distance there; else the steps go on.
    t, clear, settled = _advance(x, y, theta, v, w, 0.0, clear, speed, end, edges, near, n_near, footprint, W, d, ADVANCES)
    if settled:
        return t if clear <= CONTACT else t_wall
    if far <= ARC_RADIUS:
        px, py, pt = flow_pose(x, y, theta, v, w, t, W, d)
        hit = _edges_contact(px, py, pt, v, rate, end - t, edges, near, n_near, footprint, d)
        if hit == np.inf:
            return t_wall
        qx, qy, qt = flow_pose(x, y, theta, v, w, t + hit, W, d)
        if _edges_distance(qx, qy, math.cos(qt), math.sin(qt), edges, near, n_near, footprint) <= 2.0 * CONTACT:
            return t + hit
    t, clear, settled = _advance(x, y, theta, v, w, t, clear, speed, end, edges, near, n_near, footprint, W, d, MAX_ADVANCES)
    return t if not settled or clear <= CONTACT else t_wall


@njit(cache=True)
def _advance(x, y, theta, v, w, t, clear, speed, end, edges, near, n_near, footprint, W, d, steps):
    """Up to ``steps`` steps of conservative advancement from time ``t`` with clearance
    ``clear`` (to the edges ``near``, see :func:`near_edge`): ``(t, clear, settled)``, settled where the
    clearance fell to ``CONTACT`` (at ``t``) or the motion reached ``end`` clear of them. Between
    the poses it visits the clearance stays above ``CONTACT / 2``: no point moves faster than
    ``speed``."""
    for _ in range(steps):
        t += (clear - 0.5 * CONTACT) / speed
        if t >= end:
            return end, np.inf, True
        px, py, pt = flow_pose(x, y, theta, v, w, t, W, d)
        clear = _edges_distance(px, py, math.cos(pt), math.sin(pt), edges, near, n_near, footprint)
        if clear <= CONTACT:
            return t, clear, True
    return t, clear, False


@njit(cache=True)
def _edges_distance(x, y, c, s, edges, near, n_near, footprint):
    """The footprint's distance to the edges ``near`` (see :func:`near_edge`; outside every obstacle), placed
    at ``(x, y)`` turned by ``(c, s)``."""
    m = footprint.shape[0]
    best = np.inf
    for q in range(m):
        ax = x + c * footprint[q - 1, 0] - s * footprint[q - 1, 1]
        ay = y + s * footprint[q - 1, 0] + c * footprint[q - 1, 1]
        bx = x + c * footprint[q, 0] - s * footprint[q, 1]
        by = y + s * footprint[q, 0] + c * footprint[q, 1]
        for n in range(n_near):
            e = near_edge(near, n)
            if e < 0:
                continue
            best = min(best, _segment_segment(ax, ay, bx, by, edges[e, 0], edges[e, 1], edges[e, 2], edges[e, 3]))
    return best


@njit(cache=True)
def _edges_contact(x, y, theta, v, rate, end, edges, near, n_near, footprint, d):
    """The first time in ``[0, end]`` at which the footprint, clear of the edges ``near`` (see :func:`near_edge`)
    at ``(x, y, theta)`` and moving at speed ``v`` and turning rate ``rate``, comes within
    ``CONTACT`` of them, or ``inf``. From a clear pose the distance first falls to ``CONTACT``
    where a footprint vertex meets an edge inflated by ``CONTACT`` (its two offset lines, or the
    discs about its ends) or an edge's end meets a footprint edge's offset lines: each in
    closed form, the vertex moving on a line or on a circle about the turning centre."""
    c, s = math.cos(theta), math.sin(theta)
    straight = abs(rate) <= 1e-12
    ux, uy = v * c, v * s
    cx = x - d * c - (0.0 if straight else v / rate * s)
    cy = y - d * s + (0.0 if straight else v / rate * c)
    sigma = 1.0 if rate > 0 else -1.0
    limit = abs(rate) * end  # the angle turned
    best = np.inf  # a time on a line, an angle on an arc
    for q in range(footprint.shape[0]):
        px = x + c * footprint[q, 0] - s * footprint[q, 1]
        py = y + s * footprint[q, 0] + c * footprint[q, 1]
        qx = x + c * footprint[q - 1, 0] - s * footprint[q - 1, 1]
        qy = y + s * footprint[q - 1, 0] + c * footprint[q - 1, 1]
        for n in range(n_near):
            e = near_edge(near, n)
            if e < 0:
                continue
            ax, ay, bx, by = edges[e, 0], edges[e, 1], edges[e, 2], edges[e, 3]
            # the vertex against the edge; the edge's ends against the footprint edge, in the
            # body's frame (where they move the other way)
            if straight:
                best = min(best, _line_entry(px, py, ux, uy, ax, ay, bx, by, end), _disc_entry(px, py, ux, uy, ax, ay, end),
                           _line_entry(ax, ay, -ux, -uy, qx, qy, px, py, end), _line_entry(bx, by, -ux, -uy, qx, qy, px, py, end))
            else:
                best = min(best, _arc_line_entry(px, py, cx, cy, sigma, ax, ay, bx, by, limit),
                           _arc_disc_entry(px, py, cx, cy, sigma, ax, ay, limit),
                           _arc_line_entry(ax, ay, cx, cy, -sigma, qx, qy, px, py, limit),
                           _arc_line_entry(bx, by, cx, cy, -sigma, qx, qy, px, py, limit))
    if straight:
        return best if best <= end else np.inf
    return best / abs(rate) if best <= limit else np.inf


@njit(cache=True, inline="always")
def _on_segment(px, py, ax, ay, bx, by):
    """Whether the foot of ``p`` on the line ``ab`` lies within the segment."""
    ex, ey = bx - ax, by - ay
    along = (px - ax) * ex + (py - ay) * ey
    return 0.0 <= along <= ex * ex + ey * ey


@njit(cache=True)
def _line_entry(px, py, ux, uy, ax, ay, bx, by, end):
    """The first ``t`` in ``[0, end]`` at which ``p + t u`` crosses a line offset by ``CONTACT``
    from the segment ``ab`` at a point beside the segment, or ``inf``."""
    ex, ey = bx - ax, by - ay
    length = math.hypot(ex, ey)
    if length == 0.0:
        return np.inf
    nx, ny = -ey / length, ex / length
    rate = nx * ux + ny * uy
    if rate == 0.0:
        return np.inf
    offset = nx * (px - ax) + ny * (py - ay)
    best = np.inf
    for side in (CONTACT, -CONTACT):
        t = (side - offset) / rate
        if 0.0 <= t <= end and t < best and _on_segment(px + t * ux, py + t * uy, ax, ay, bx, by):
            best = t
    return best


@njit(cache=True)
def _disc_entry(px, py, ux, uy, ax, ay, end):
    """The first ``t`` in ``[0, end]`` at which ``p + t u`` comes within ``CONTACT`` of ``a``,
    or ``inf`` (``p`` starts farther)."""
    fx, fy = px - ax, py - ay
    a2 = ux * ux + uy * uy
    b = fx * ux + fy * uy
    c0 = fx * fx + fy * fy - CONTACT * CONTACT
    disc = b * b - a2 * c0
    if a2 == 0.0 or disc < 0.0:
        return np.inf
    t = (-b - math.sqrt(disc)) / a2
    return t if 0.0 <= t <= end else np.inf


@njit(cache=True)
def _arc_line_entry(px, py, cx, cy, sigma, ax, ay, bx, by, limit):
    """The first angle in ``[0, limit]`` at which ``p``, turning about ``c`` (anticlockwise
    for ``sigma = 1``), crosses a line offset by ``CONTACT`` from the segment ``ab`` at a point
    beside the segment, or ``inf``."""
    ex, ey = bx - ax, by - ay
    length = math.hypot(ex, ey)
    rho = math.hypot(px - cx, py - cy)
    if length == 0.0 or rho == 0.0:
        return np.inf
    nx, ny = -ey / length, ex / length
    start = math.atan2(py - cy, px - cx)
    g0 = start - math.atan2(ny, nx)
    best = np.inf
    for side in (CONTACT, -CONTACT):
        # n . p(s) = n . c + rho cos(g0 + sigma s) = n . a + side
        a = (nx * (ax - cx) + ny * (ay - cy) + side) / rho
        if a < -1.0 or a > 1.0:
            continue
        root = math.acos(a)
        for target in (root, -root):
            turn = (sigma * (target - g0)) % TWO_PI
            while turn <= limit and turn < best:
                g = start + sigma * turn
                if _on_segment(cx + rho * math.cos(g), cy + rho * math.sin(g), ax, ay, bx, by):
                    best = turn
                    break
                turn += TWO_PI
    return best


@njit(cache=True)
def _arc_disc_entry(px, py, cx, cy, sigma, ax, ay, limit):
    """The first angle in ``[0, limit]`` at which ``p``, turning about ``c``, comes within
    ``CONTACT`` of ``a``, or ``inf`` (``p`` starts farther)."""
    rho = math.hypot(px - cx, py - cy)
    dist = math.hypot(ax - cx, ay - cy)
    if rho == 0.0 or dist == 0.0:
        return np.inf
    # |p(s) - a|^2 = rho^2 + dist^2 - 2 rho dist cos(g0 + sigma s - psi) <= CONTACT^2
    a = (rho * rho + dist * dist - CONTACT * CONTACT) / (2.0 * rho * dist)
    g0 = math.atan2(py - cy, px - cx) - math.atan2(ay - cy, ax - cx)
    turn = _first_cos_below(g0 + math.pi, sigma, -a)
    return turn if turn <= limit else np.inf


@njit(parallel=True, cache=True)
def clearances(x, y, theta, bounds, edges, footprint, radius):
    """:func:`clearance` at many poses."""
    n = x.shape[0]
    out = np.empty(n)
    for q in prange(n):
        out[q] = clearance(x[q], y[q], theta[q], bounds, edges, footprint, radius)
    return out


@njit(parallel=True, cache=True)
def first_contacts(x, y, theta, v, w, duration, bounds, edges, footprint, radius, W, d, reach):
    """:func:`first_contact` for many poses and controls (all arrays of one length)."""
    n = x.shape[0]
    out = np.empty(n)
    for q in prange(n):
        out[q] = first_contact(x[q], y[q], theta[q], v[q], w[q], duration[q], bounds, edges, footprint, radius, W, d, reach)
    return out


@njit(parallel=True, cache=True)
def admissible_slices(xg, yg, theta, bounds, edges, footprint, radius):
    """``out[k, i, j]``: the pose ``(xg[i], yg[j], theta[k])`` is admissible (clearance above
    ``CONTACT``)."""
    nt, nx, ny = theta.shape[0], xg.shape[0], yg.shape[0]
    out = np.empty((nt, nx, ny), dtype=np.bool_)
    for kk in prange(nt * nx):
        k = kk // nx
        i = kk % nx
        for j in range(ny):
            out[k, i, j] = clearance(xg[i], yg[j], theta[k], bounds, edges, footprint, radius) > CONTACT
    return out

"""Maps: the walls, the obstacles (polygons, holes kept), the goals and the named starts.

A :class:`Map` comes from a built-in name, a dict, a JSON or YAML file, or an occupancy grid in
the ROS ``map_server`` convention (a YAML file with ``image``, ``resolution``, ``origin``,
``negate``, ``occupied_thresh``, ``free_thresh``, and the PNG/PGM image it names)::

    >>> from hjenv.maps import load_map
    >>> m = load_map("parallel_parking")                  # built in
    >>> m = load_map({"bounds": [-1, 1, -1, 1], "goals": [[0.5, 0.5, 0]],
    ...               "obstacles": [[[0, 0], [0.2, 0], [0.2, 0.2], [0, 0.2]]]})
    >>> m = load_map("examples/warehouse.yaml")           # doctest: +SKIP

The file format (JSON, or the same keys in YAML)::

    name: warehouse                      # optional (default: the file's stem)
    bounds: [xmin, xmax, ymin, ymax]     # the walls (an occupancy grid's default: its extent)
    obstacles:                           # polygons: vertex lists, or exterior + holes
      - [[0.1, -0.6], [0.2, -0.6], [0.2, 0.3], [0.1, 0.3]]
      - {exterior: [[...], ...], holes: [[[...], ...]]}
    goals: [[0.5, 0.5, 0.0]]             # parking poses (x, y, theta); at least one
    starts: {paper: [-0.5, -0.6, 1.5708]}  # optional named starts
    grid_shape: [161, 161, 96]           # optional: the solver's default grid
    solver: {seed_horizon: 0.3}          # optional: the scheme's settings for this map (see below)
    description: ...                     # optional

``solver`` takes the default scheme's settings that a map may need (keyword arguments of
:func:`planners.solve`: ``seed_horizon``, ``factor_horizon``, ``hop_horizon``, ``backup_steps``, ``tau_cells``);
every solve of the map's problems with that scheme uses them (the env's value functions, ``hjcar
solve`` and ``hjcar solve-many``, the benchmarks), and the value-function cache keys them.

An occupancy grid YAML takes the ROS keys plus the keys above (``goals`` required). Cells whose
occupancy probability exceeds ``occupied_thresh`` are obstacles, and so are the unknown cells
between the two thresholds (a planner must not drive where nobody looked); each obstacle is the
exact union of its cells' squares, so enclosed free areas stay holes. ``mode`` may be
``trinary`` (default) or ``scale``, which read the thresholds the same way here; ``origin``'s yaw
must be 0.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np
import shapely
import shapely.affinity

from planners import Grid, Workspace
from planners.workspace import polygon_spec

MAP_KEYS = {"name", "bounds", "obstacles", "goals", "starts", "grid_shape", "solver", "description"}
# the settings of the default scheme a map may fix (keyword arguments of planners.solve)
SOLVER_KEYS = {"seed_horizon": float, "factor_horizon": float, "hop_horizon": float, "backup_steps": int, "tau_cells": float}
ROS_KEYS = {"image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh", "mode"}
DEFAULT_GRID = (101, 101, 72)


def box(x0: float, x1: float, y0: float, y1: float) -> tuple[tuple[float, float], ...]:
    """The rectangle ``[x0, x1] x [y0, y1]`` as a vertex list (counter-clockwise)."""
    return ((x0, y0), (x1, y0), (x1, y1), (x0, y1))


def _pose(value, what: str) -> tuple[float, float, float]:
    try:
        pose = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        pose = ()
    if len(pose) != 3 or not all(math.isfinite(v) for v in pose):
        raise ValueError(f"{what} must be a finite pose [x, y, theta], got {value!r}")
    return pose


@dataclass(frozen=True)
class Map:
    """A workspace, its goal poses, the solver's default grid and settings, and named starts.

    ``obstacles`` are shapely polygons (holes are free space); ``goals`` a tuple of ``(x, y,
    theta)``; ``starts`` a dict name -> pose; ``solver`` a dict of the default scheme's settings
    (:data:`SOLVER_KEYS`). Built by :func:`load_map` or directly; checked on
    construction: bounds ordered, polygons simple, goal positions inside the walls and outside
    every obstacle. (Whether the car fits at a goal depends on the car: the env's
    :class:`planners.Problem` checks that.)
    """

    name: str
    bounds: tuple[float, float, float, float] = (-1.0, 1.0, -1.0, 1.0)
    obstacles: tuple = ()
    goals: tuple[tuple[float, float, float], ...] = ((0.5, 0.5, 0.0),)
    grid_shape: tuple[int, int, int] = DEFAULT_GRID
    starts: dict = field(default_factory=dict)
    description: str = ""
    solver: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        ws = Workspace(bounds=self.bounds, obstacles=self.obstacles)  # validates bounds and polygons
        object.__setattr__(self, "bounds", ws.bounds)
        object.__setattr__(self, "obstacles", ws.obstacles)
        goals = tuple(_pose(g, f"map {self.name!r}: goals[{n}]") for n, g in enumerate(self.goals))
        if not goals:
            raise ValueError(f"map {self.name!r} has no goals: give at least one [x, y, theta]")
        x0, x1, y0, y1 = ws.bounds
        for n, (gx, gy, _) in enumerate(goals):
            if not (x0 < gx < x1 and y0 < gy < y1):
                raise ValueError(f"map {self.name!r}: goals[{n}] = {goals[n]} lies outside the bounds {ws.bounds}")
            if ws.obstacle_union.intersects(shapely.Point(gx, gy)):
                raise ValueError(f"map {self.name!r}: goals[{n}] = {goals[n]} lies in an obstacle")
        object.__setattr__(self, "goals", goals)
        if not isinstance(self.starts, dict):
            raise ValueError(f"map {self.name!r}: starts must be a mapping name -> [x, y, theta], got {self.starts!r}")
        object.__setattr__(self, "starts", {str(k): _pose(v, f"map {self.name!r}: starts[{k!r}]") for k, v in self.starts.items()})
        try:
            shape = tuple(int(v) for v in self.grid_shape)
        except (TypeError, ValueError):
            shape = ()
        if len(shape) != 3 or min(shape[:2]) < 3 or shape[2] < 4 or shape != tuple(self.grid_shape):
            raise ValueError(f"map {self.name!r}: grid_shape must be 3 integers [nx, ny, ntheta] with nx, ny >= 3, "
                             f"ntheta >= 4, got {self.grid_shape!r}")
        object.__setattr__(self, "grid_shape", shape)
        object.__setattr__(self, "solver", _solver_settings(self.solver, self.name))

    def workspace(self, margin: float = 0.0) -> Workspace:
        return Workspace(bounds=self.bounds, obstacles=self.obstacles, margin=margin)

    def grid(self, shape=None) -> Grid:
        x0, x1, y0, y1 = self.bounds
        return Grid(shape=tuple(shape or self.grid_shape), xlim=(x0, x1), ylim=(y0, y1))

    def to_dict(self) -> dict:
        """The map in the file format (JSON-serialisable)."""
        return {
            "name": self.name,
            "bounds": list(self.bounds),
            "obstacles": [polygon_spec(o) for o in self.obstacles],
            "goals": [list(g) for g in self.goals],
            "starts": {k: list(v) for k, v in self.starts.items()},
            "grid_shape": list(self.grid_shape),
            **({"solver": dict(self.solver)} if self.solver else {}),
            "description": self.description,
        }

    def save(self, path) -> Path:
        """Write the map as JSON (or YAML for ``.yaml`` / ``.yml``), atomically."""
        from planners.atomic import atomic_write

        path = Path(path)
        if path.suffix in (".yaml", ".yml"):
            import yaml

            text = yaml.safe_dump(self.to_dict(), sort_keys=False)
        else:
            # a key a line, each value on one line: readable and diffable
            text = "{\n" + ",\n".join(f" {json.dumps(k)}: {json.dumps(v)}" for k, v in self.to_dict().items()) + "\n}\n"
        with atomic_write(path) as f:
            f.write(text.encode())
        return path

    @classmethod
    def from_dict(cls, data: dict, name: str = "map", base: Path | None = None) -> "Map":
        """A map from the file format; an occupancy grid where ``data`` has ``image``."""
        if not isinstance(data, dict):
            raise ValueError(f"a map must be a mapping of {sorted(MAP_KEYS)}, got {type(data).__name__}")
        if "image" in data:
            return _from_occupancy(data, name, Path(".") if base is None else base)
        unknown = set(data) - MAP_KEYS
        if unknown:
            raise ValueError(f"map {data.get('name', name)!r}: unknown keys {sorted(unknown)}; allowed: {sorted(MAP_KEYS)}"
                             " (or an occupancy grid's: 'image', 'resolution', 'origin', ...)")
        kwargs = {k: data[k] for k in MAP_KEYS if k in data}
        kwargs.setdefault("name", name)
        if "goals" not in kwargs:
            raise ValueError(f"map {kwargs['name']!r} has no goals: give at least one [x, y, theta]")
        for key in ("bounds", "goals", "obstacles", "grid_shape"):
            if key in kwargs and isinstance(kwargs[key], list):
                kwargs[key] = tuple(kwargs[key])
        return cls(**kwargs)


def _solver_settings(value, name: str) -> dict:
    """A map's ``solver`` entry, checked: known settings, each a number of its type."""
    if not isinstance(value, dict):
        raise ValueError(f"map {name!r}: solver must be a mapping of {sorted(SOLVER_KEYS)} to numbers, got {value!r}")
    unknown = set(value) - set(SOLVER_KEYS)
    if unknown:
        raise ValueError(f"map {name!r}: unknown solver settings {sorted(unknown)}; allowed: {sorted(SOLVER_KEYS)}")
    out = {}
    for key, kind in SOLVER_KEYS.items():
        if key not in value:
            continue
        v = value[key]
        fits = isinstance(v, (int, float)) and not isinstance(v, bool) and (kind is float or float(v).is_integer())
        if not fits or not math.isfinite(v) or v < 0:
            raise ValueError(f"map {name!r}: solver setting {key} must be a finite number >= 0"
                             f"{' (an integer)' if kind is int else ''}, got {v!r}")
        out[key] = kind(v)
    return out


def occupancy_polygons(occupied: np.ndarray, resolution: float, origin=(0.0, 0.0)) -> list[shapely.Polygon]:
    """The obstacles of a boolean occupancy image (row 0 at the top, as images are stored):
    the exact union of the occupied cells' squares, holes kept, collinear vertices removed."""
    occupied = np.asarray(occupied, dtype=bool)
    h, _ = occupied.shape
    boxes = []  # in whole pixels, so that neighbouring cells share their edges exactly
    for r in range(h):
        row = np.concatenate([[False], occupied[r], [False]])
        edges = np.flatnonzero(row[1:] != row[:-1])
        for c0, c1 in zip(edges[::2], edges[1::2]):  # runs of occupied cells [c0, c1)
            boxes.append(shapely.box(c0, h - 1 - r, c1, h - r))
    if not boxes:
        return []
    union = shapely.union_all(boxes).simplify(0.0)
    union = shapely.affinity.affine_transform(union, [resolution, 0.0, 0.0, resolution, float(origin[0]), float(origin[1])])
    return [p for p in getattr(union, "geoms", [union]) if p.area > 0]


def _from_occupancy(data: dict, name: str, base: Path) -> Map:
    unknown = set(data) - ROS_KEYS - (MAP_KEYS - {"obstacles"})
    if unknown:
        raise ValueError(f"occupancy map {name!r}: unknown keys {sorted(unknown)}; allowed: {sorted(ROS_KEYS | MAP_KEYS - {'obstacles'})}")
    image = base / str(data["image"])
    if not image.is_file():
        raise ValueError(f"occupancy map {name!r}: image {str(data['image'])!r} not found (looked for {image})")
    try:
        resolution = float(data.get("resolution"))
    except (TypeError, ValueError):
        resolution = math.nan
    if not math.isfinite(resolution) or resolution <= 0:
        raise ValueError(f"occupancy map {name!r}: resolution must be a number > 0 (metres per pixel), got {data.get('resolution')!r}")
    origin = _pose(data.get("origin", (0.0, 0.0, 0.0)), f"occupancy map {name!r}: origin")
    if origin[2] != 0.0:
        raise ValueError(f"occupancy map {name!r}: origin yaw must be 0 (rotated maps are not supported), got {origin[2]!r}")
    mode = data.get("mode", "trinary")
    if mode not in ("trinary", "scale"):
        raise ValueError(f"occupancy map {name!r}: mode must be 'trinary' or 'scale', got {mode!r}")
    occ_t, free_t = float(data.get("occupied_thresh", 0.65)), float(data.get("free_thresh", 0.196))
    if not 0.0 <= free_t <= occ_t <= 1.0:
        raise ValueError(f"occupancy map {name!r}: need 0 <= free_thresh <= occupied_thresh <= 1, got {free_t!r}, {occ_t!r}")
    negate = data.get("negate", 0)
    if negate not in (0, 1, False, True):
        raise ValueError(f"occupancy map {name!r}: negate must be 0 or 1, got {negate!r}")
    from PIL import Image

    with Image.open(image) as img:
        pixels = np.asarray(img.convert("L"), dtype=float)  # ROS averages the channels; alpha is ignored here
    p = pixels / 255.0 if negate else (255.0 - pixels) / 255.0
    blocked = p > free_t  # occupied, or unknown (between the thresholds)
    h, w = blocked.shape
    bounds = (origin[0], origin[0] + w * resolution, origin[1], origin[1] + h * resolution)
    fields = {k: data[k] for k in MAP_KEYS - {"obstacles"} if k in data}
    fields.setdefault("name", name)
    fields.setdefault("bounds", bounds)
    fields["obstacles"] = occupancy_polygons(blocked, resolution, origin[:2])
    return Map.from_dict(fields, name)


def read_map_file(path) -> Map:
    """A map from a ``.json``, ``.yaml`` or ``.yml`` file (an occupancy grid's image is looked
    for beside the YAML file)."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"map file {str(path)!r} not found")
    text = path.read_text()
    if path.suffix in (".yaml", ".yml"):
        import yaml

        try:
            data = yaml.safe_load(text)
        except yaml.YAMLError as err:
            raise ValueError(f"map file {str(path)!r} is not valid YAML: {err}") from None
    elif path.suffix == ".json":
        try:
            data = json.loads(text)
        except json.JSONDecodeError as err:
            raise ValueError(f"map file {str(path)!r} is not valid JSON: {err}") from None
    else:
        raise ValueError(f"map file {str(path)!r}: expected a .json, .yaml or .yml file")
    return Map.from_dict(data, name=path.stem, base=path.parent)


def builtin_maps() -> dict[str, Map]:
    """The built-in maps, read from the package's ``map_data`` folder."""
    if not _BUILTIN:
        folder = resources.files("hjenv") / "map_data"
        for entry in sorted(folder.iterdir(), key=lambda e: e.name):
            if entry.name.endswith(".json"):
                m = Map.from_dict(json.loads(entry.read_text()), name=entry.name[:-5])
                _BUILTIN[m.name] = m
    return _BUILTIN


_BUILTIN: dict[str, Map] = {}


def load_map(source) -> Map:
    """A :class:`Map` from a built-in name, a dict, a ``Map``, or a JSON / YAML file path."""
    if isinstance(source, Map):
        return source
    if isinstance(source, dict):
        return Map.from_dict(source)
    if isinstance(source, (str, Path)):
        maps = builtin_maps()
        if isinstance(source, str) and source in maps:
            return maps[source]
        if Path(source).suffix in (".json", ".yaml", ".yml"):
            return read_map_file(source)
        raise ValueError(f"unknown map {str(source)!r}: a built-in name {sorted(maps)} or a .json / .yaml file")
    raise TypeError(f"map must be a built-in name, a file path, a dict or a Map, got {type(source).__name__}")

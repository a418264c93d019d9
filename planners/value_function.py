"""The solved value function: time-to-go, its gradient, optimal controls and rollouts."""

from __future__ import annotations

import hashlib
import json
import struct
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import seeding
from .atomic import atomic_write
from .car import Car, running_cost
from .exact import flow_rows, free_space_path, free_space_time
from .geometry import CONTACT
from .goal import Goal
from .grid import Grid
from .problem import Problem
from .solve_info import SolveInfo
from .time_to_go import times_to_go
from .workspace import Workspace

FORMAT_VERSION = 1
# Lookahead horizons, in scheme steps. Beside obstacles the foot one step ahead can sit in a cell
# with an unreachable corner (inf) while the same control is fine a step or two further.
LOOKAHEAD_STEPS = 3
# The lookahead holds a control for up to LOOKAHEAD_STEPS scheme steps, the env for dt: a step is
# valued again by what its end leaves (see ValueFunction.onward_value) where that exceeds its
# lookahead by more than this many dt; below it the two differ by interpolation, and re-ranking
# on that noise lost a step from the narrow spot's aisle start (0.62 s against 0.58 s). On 30
# expert episodes it took the narrow spot's achieved / optimal from 1.072 / 1.092 / 1.983 (mean
# / p90 / max) to 1.032 / 1.060 / 1.159; in the parking slot 4 episodes of 30 changed, 49.12 s in
# all against 49.04 (docs/expert.md, with the margins tried).
TRAP_MARGIN = 0.5
# A driving run shorter than this is not counted between kinks: two rollout steps of 0.01 s
MIN_RUN = 0.02


@dataclass(frozen=True)
class Rollout:
    """A trajectory: ``states[n]`` at ``times[n]``; ``controls[n]`` acts from ``times[n]`` on."""

    times: np.ndarray
    states: np.ndarray
    controls: np.ndarray
    reached: bool
    collided: bool

    @property
    def time(self) -> float:
        """Duration of the trajectory."""
        return float(self.times[-1])

    def kink_indices(self, min_run: float = MIN_RUN) -> np.ndarray:
        """Indices into ``states`` where the driving direction reverses.

        A kink is a reversal between two driving runs (``v != 0``) that each last at least
        ``min_run`` seconds. Turning in place (``v = 0``) is not driving, and shorter runs are
        left out: the greedy steps on interpolated values jitter for a step now and then, which
        no optimal path does.
        """
        v = np.sign(self.controls[:, 0])
        if len(v) == 0:
            return np.zeros(0, dtype=int)
        steps = np.diff(self.times)
        starts = np.flatnonzero(np.r_[True, v[1:] != v[:-1]])  # where each run of one sign begins
        ends = np.r_[starts[1:], len(v)]
        length = np.array([steps[a:b].sum() for a, b in zip(starts, ends)])
        keep = (v[starts] != 0) & (length >= min_run - 1e-12)
        runs, signs = starts[keep], v[starts][keep]
        return runs[1:][signs[1:] != signs[:-1]]

    @property
    def kinks(self) -> int:
        """Number of direction reversals (cusps) along the path (:meth:`kink_indices`)."""
        return int(len(self.kink_indices()))


class ValueFunction:
    """Time-to-go ``u(x, y, theta)`` on a grid, with what is needed to act on it.

    Build one with :func:`planners.solve` or :meth:`load`. ``values`` has ``grid.shape``
    (``np.inf`` at unreachable and inadmissible nodes).
    """

    def __init__(self, problem: Problem, grid: Grid, theta_major: np.ndarray, info: SolveInfo | None = None):
        self.problem = problem
        self.grid = grid
        # (nt, nx, ny), each heading slice contiguous for the kernels; a plain ndarray view of a
        # memory map, since numba dispatches slowly on the np.memmap subclass
        self._u = np.asarray(theta_major)
        self.memory_mapped = isinstance(theta_major, np.memmap)
        self.info = info
        dx, dy, dt = grid.spacing
        # The lookahead compares values one scheme step ahead: far enough that interpolation
        # noise does not decide, near enough to be the scheme's own policy.
        self.lookahead = float(getattr(info, "tau", 0.0) or 1.5 / max(1.0 / min(dx, dy), problem.car.W / dt))
        self.energy_weight = float((getattr(info, "extra", None) or {}).get("energy_weight", 0.0))
        self.cost_rate = running_cost(problem.car.control_set, self.energy_weight)  # per unit time, per control
        controls = np.ascontiguousarray(problem.car.control_set, dtype=float)
        # what planners.time_to_go.time_to_go_at reads after the pose
        self.time_to_go_args = (self._u, grid.xlim[0], grid.ylim[0], dx, dy, dt, problem.goal.row, controls,
                                np.ascontiguousarray(self.cost_rate, dtype=float), self.lookahead,
                                *seeding.reach_limits(controls, problem.car.W, problem.car.d), *problem.geometry.motion_args)

    @property
    def car(self) -> Car:
        return self.problem.car

    @property
    def goal(self) -> Goal:
        return self.problem.goal

    @property
    def workspace(self) -> Workspace:
        return self.problem.workspace

    @property
    def theta_major(self) -> np.ndarray:
        """``u`` laid out ``(theta, x, y)``, each heading slice contiguous (read-only use)."""
        return self._u

    # -- values ------------------------------------------------------------------------------
    @property
    def values(self) -> np.ndarray:
        """``u`` at the nodes, shape ``grid.shape`` (a view)."""
        return self._u.transpose(1, 2, 0)

    def time_to_go(self, x, y, theta, check_collision: bool = True) -> np.ndarray:
        """Interpolated optimal time to the goal (``np.inf`` where unreachable or inadmissible).

        Trilinear between nodes, periodic in theta. With ``check_collision`` poses whose
        footprint meets an obstacle or wall are ``inf``, and an admissible pose whose cell has
        unreached corners (within a cell of a wall) interpolates over its reached corners alone;
        without it, ``inf`` wherever any interpolation corner is unreached.
        """
        x, y, theta = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (x, y, theta)))
        shape = x.shape
        px, py, pt = (np.ascontiguousarray(a.ravel()) for a in (x, y, theta))
        out = times_to_go(px, py, pt, check_collision, *self.time_to_go_args).reshape(shape)
        return out if shape else float(out)

    def gradient(self, x, y, theta) -> np.ndarray:
        """``(u_x, u_y, u_theta)`` by central differences of the interpolant, shape ``(..., 3)``."""
        x, y, theta = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (x, y, theta)))
        steps = [0.5 * h for h in self.grid.spacing]
        parts = []
        for axis, h in enumerate(steps):
            e = np.zeros(3)
            e[axis] = h
            plus = self.time_to_go(x + e[0], y + e[1], theta + e[2], check_collision=False)
            minus = self.time_to_go(x - e[0], y - e[1], theta - e[2], check_collision=False)
            parts.append((plus - minus) / (2 * h))
        return np.stack(np.broadcast_arrays(*parts), axis=-1)

    # -- controls ------------------------------------------------------------------------------
    def lookahead_values(self, x, y, theta, controls=None) -> np.ndarray:
        """``min_h [h L_c + u(Phi_c(s, h))]`` over ``h = tau, 2 tau, 3 tau`` for every control
        ``c`` (``L_c`` its running cost, 1 for time) of ``controls`` (default: the control set),
        a horizon counting only while every foot up to it is clear (one inside an obstacle would
        read the ghosts' values), shape ``(..., n_controls)``."""
        states = np.stack(np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (x, y, theta))), axis=-1)
        controls = self.car.control_set if controls is None else np.asarray(controls, dtype=float)
        rate = running_cost(controls, self.energy_weight)
        best = np.full(states.shape[:-1] + (len(controls),), np.inf)
        clear = np.ones(best.shape, dtype=bool)
        for n in range(1, LOOKAHEAD_STEPS + 1):
            h = n * self.lookahead
            feet = self.car.flow(states[..., None, :], controls, h)
            clear &= ~self.problem.collides(feet[..., 0], feet[..., 1], feet[..., 2])
            q = h * rate + self.time_to_go(feet[..., 0], feet[..., 1], feet[..., 2], check_collision=False)
            best = np.where(clear, np.minimum(best, q), best)
        return best

    def control(self, x, y, theta, method: str = "lookahead") -> np.ndarray:
        """The optimal control ``(v, omega)`` at poses, shape ``(..., 2)``.

        ``"lookahead"``: the control whose one-step foot has the least time-to-go (the scheme's
        own minimiser). ``"sign"``: the paper's rule ``v = -sign(u_x cos + u_y sin)``,
        ``omega = -sign(-d u_x sin + d u_y cos + u_theta)`` on the interpolated gradient.
        """
        if method == "lookahead":
            q = self.lookahead_values(x, y, theta)
            return self.car.control_set[np.argmin(q, axis=-1)]
        if method == "sign":
            g = self.gradient(x, y, theta)
            th = np.asarray(theta, dtype=float)
            c, s = np.cos(th), np.sin(th)
            v = -np.sign(g[..., 0] * c + g[..., 1] * s)
            w = -np.sign(self.car.d * (-g[..., 0] * s + g[..., 1] * c) + g[..., 2])
            if self.car.controls != "box":
                v = np.where(v == 0, 1.0, v)
            if self.car.controls == "dubins":
                v = np.ones_like(v)
            return np.nan_to_num(np.stack([v, w], axis=-1))
        raise ValueError(f"method must be 'lookahead' or 'sign', got {method!r}")

    def choose(self, q: np.ndarray, previous=None, hysteresis: float = 0.1, controls=None) -> np.ndarray:
        """The control of ``controls`` (default: the control set) with the least lookahead value
        ``q`` (one pose, ``(n_controls,)``).

        Given the ``previous`` control: reversing costs no time in this model, so near-ties
        would make the car dither between directions; the best control driving in
        ``previous``'s direction is kept if it is within ``hysteresis`` lookahead steps' worth
        of time-to-go of the best.
        """
        controls = self.car.control_set if controls is None else np.asarray(controls, dtype=float)
        best = int(np.argmin(q))
        direction = 0.0 if previous is None else np.sign(previous[0])
        signs = np.sign(controls[:, 0])
        if direction != 0 and signs[best] != direction:
            same = np.nonzero(signs == direction)[0]
            alt = same[np.argmin(q[same])]
            if q[alt] <= q[best] + hysteresis * self.lookahead:
                best = alt
        return controls[best]

    def step_clear(self, state, controls, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Whether each control's step of ``dt`` from ``state`` is collision-free (checked exactly,
        :meth:`Problem.motion_clear`), and the pose where each step ends."""
        state = np.asarray(state, dtype=float)
        controls = np.asarray(controls, dtype=float)
        clear = self.problem.motion_clear(state, controls, dt)
        return clear, self.car.flow(state, controls, dt)

    def steps_proven_clear(self, state, dt: float) -> bool:
        """Whether the pose's clearance proves every step of ``dt`` from it clear: no point of
        the body moves faster than ``|v| + W |omega|`` times its distance from the rear axle."""
        steps = self.car.step_controls
        fastest = np.max(np.abs(steps[:, 0]) + self.car.W * np.abs(steps[:, 1]) * self.car.reach)
        return bool(self.problem.clearance(*state) - fastest * dt > CONTACT)

    def step_controls(self, state, dt: float) -> np.ndarray:
        """The controls the lookahead weighs at ``state`` for a step of ``dt``: the control set
        where :meth:`steps_proven_clear`, else the car's :attr:`~planners.car.Car.step_controls`:
        beside obstacles a step's switching time decides whether the car fits."""
        return self.car.control_set if self.steps_proven_clear(state, dt) else self.car.step_controls

    def safe_control(self, state, dt: float, previous=None, hysteresis: float = 0.1, recent=None) -> np.ndarray:
        """The lookahead control (:meth:`choose`) among those whose step of ``dt`` is
        collision-free: between nodes the footprint can clip a corner that the grid's values do
        not see. A step that ends within a quarter cell of one of the ``recent`` poses (rows
        ``(x, y, theta)``) is left out while another is open: the exact reverse of the last step
        undoes it, and a deterministic policy then repeats itself. The lookahead holds a control
        for a few scheme steps, the env for ``dt``: the step about to be chosen is valued again
        by ``dt`` plus :meth:`onward_value` at its end where that exceeds its lookahead by more
        than ``TRAP_MARGIN`` steps, and the choice made again (without it the expert drove into
        the narrow spot's mouth a few degrees off its axis, where only reversing is clear). Where no
        clear control has a finite lookahead value, the one whose step ends at the least
        time-to-go; ``(0, 0)`` (stand still) if every step collides. The expert's numba kernel
        (:func:`planners.policy.expert_control`) makes the same choice.
        """
        state = np.asarray(state, dtype=float)
        controls = self.step_controls(state, dt)
        rate = running_cost(controls, self.energy_weight)
        clear, end = self.step_clear(state, controls, dt)
        if not clear.any():
            return np.zeros(2)
        q = np.where(clear, self.lookahead_values(*state, controls=controls), np.inf)
        back = np.zeros(len(controls), dtype=bool)
        if recent is not None and len(recent):
            gap = np.abs(end[:, None, :] - np.asarray(recent, dtype=float)[None, :, :])
            gap[..., 2] = np.abs((gap[..., 2] + np.pi) % (2 * np.pi) - np.pi)
            back = np.any(np.all(gap <= 0.25 * np.array(self.grid.spacing), axis=-1), axis=-1)
        weighed = np.zeros(len(controls), dtype=bool)
        while np.isfinite(q).any():
            ahead = np.isfinite(q) & ~back
            pick = int(np.argmin(np.where(ahead if ahead.any() else np.isfinite(q), q, np.inf)))
            if weighed[pick]:
                break
            weighed[pick] = True
            onward = dt * rate[pick] + self.onward_value(end[pick], dt)
            if not onward > q[pick] + TRAP_MARGIN * dt:
                break
            q[pick] = onward
        if np.isfinite(q).any():
            if (np.isfinite(q) & ~back).any():
                q = np.where(back, np.inf, q)
            return self.choose(q, previous, hysteresis, controls)
        q = np.where(clear, self.time_to_go(end[:, 0], end[:, 1], end[:, 2], check_collision=False), np.inf)
        return controls[np.argmin(q)] if np.isfinite(q).any() else controls[np.argmax(clear)]

    def onward_value(self, state, dt: float) -> float:
        """The least lookahead value at ``state`` among the :meth:`step_controls` whose step of
        ``dt`` is collision-free (``inf`` if none is); ``-inf`` where the pose's clearance proves
        every step clear (then those are the control set)."""
        state = np.asarray(state, dtype=float)
        if self.steps_proven_clear(state, dt):
            return -np.inf
        controls = self.car.step_controls
        clear, _ = self.step_clear(state, controls, dt)
        q = np.where(clear, self.lookahead_values(*state, controls=controls), np.inf)
        return float(q.min())

    def handover_target(self, state, radius: float) -> np.ndarray | None:
        """The goal pose to hand over to: the quickest, within ``radius`` of free-space time, whose
        exact free-space manoeuvre is collision-free (checked exactly).

        For a point goal the only candidate is the goal; for a target set, poses spread over the
        set just inside its boundary, so that a car beside the goal need not reach its centre.
        """
        if self.energy_weight:
            return None  # the free-space time is not the energy-weighted value
        state = np.asarray(state, dtype=float)
        targets = self.goal.samples(shrink=0.9)
        times = free_space_time(self.car, state, targets)
        for n in np.argsort(times):
            if times[n] > radius:
                return None
            if self.problem.rows_clear(state, free_space_path(self.car, state, targets[n])):
                return targets[n]
        return None

    def handover_path(self, state, radius: float) -> np.ndarray | None:
        """The manoeuvre to :meth:`handover_target` as rows ``(v, omega, duration)``, or ``None``."""
        target = self.handover_target(state, radius)
        return None if target is None else free_space_path(self.car, np.asarray(state, dtype=float), target)

    def rollout(
        self,
        start,
        dt: float = 0.01,
        max_time: float | None = None,
        handover: float = 0.3,
        method: str = "lookahead",
        hysteresis: float = 0.1,
    ) -> Rollout:
        """Drive from ``start`` by the optimal control, integrating each step exactly.

        Within ``handover`` (time) of the goal pose it switches to the exact free-space path,
        if that path is collision-free: greedy steps on an interpolated ``u`` dither near the
        goal. Before that each step is :meth:`safe_control`. Stops on reaching the goal set, on a
        collision, when no step is collision-free, or after ``max_time`` (default
        ``(2 u(start) + 1)`` over the least running cost).
        """
        s = np.asarray(start, dtype=float).reshape(3)
        if not np.all(np.isfinite(s)):
            raise ValueError(f"start must be a finite pose (x, y, theta), got {start!r}")
        u0 = self.time_to_go(*s)
        if max_time is None:
            # u is a cost: at the cheapest rate it buys this much time
            max_time = (2 * u0 + 1) / self.cost_rate.min() if np.isfinite(u0) else 0.0
        states, controls, times = [s], [], [0.0]
        reached = bool(self.goal.contains(*s))
        collided = bool(self.problem.collides(*s))
        t = 0.0
        while not (reached or collided) and t < max_time:
            rows = self.handover_path(s, handover) if handover > 0 else None
            if rows is not None:
                path, ctrl, steps = flow_rows(self.car, s, rows, dt)
                inside = self.goal.contains(path[:, 0], path[:, 1], path[:, 2])
                end = int(np.argmax(inside)) + 1 if inside.any() else len(path)
                end = len(path) if self.goal.is_point else end
                states.extend(path[:end])
                controls.extend(ctrl[:end])
                times.extend(t + np.cumsum(steps[:end]))
                reached = True
                break
            if method == "lookahead":
                c = self.safe_control(s, dt, controls[-1] if controls else None, hysteresis)
                if not c.any():
                    break  # every control's step collides
            else:
                c = self.control(*s, method=method)
            contact = float(self.problem.first_contact(s, c, dt))
            collided = np.isfinite(contact)  # the car stops where it touches
            h = contact if collided else dt
            s = self.car.flow(s, c, h)
            t += h
            states.append(s)
            controls.append(c)
            times.append(t)
            reached = bool(self.goal.contains(*s))
        return Rollout(
            times=np.asarray(times),
            states=np.asarray(states).reshape(-1, 3),
            controls=np.asarray(controls, dtype=float).reshape(-1, 2),
            reached=reached and not collided,
            collided=collided,
        )

    # -- persistence ---------------------------------------------------------------------------
    def metadata(self) -> dict:
        from .solver import SOLVER_VERSION

        return {
            "format_version": FORMAT_VERSION,
            "solver_version": SOLVER_VERSION,
            "sha256": values_checksum(self._u),
            "car": self.car.to_dict(),
            "grid": self.grid.to_dict(),
            "goal": self.goal.to_dict(),
            "workspace": self.workspace.to_dict(),
            "info": None if self.info is None else self.info.to_dict(),
        }

    def save(self, path) -> Path:
        """Write an uncompressed ``.npz`` (values, their SHA-256 and JSON metadata) atomically."""
        path = Path(path)
        with atomic_write(path) as f:
            np.savez(f, values=np.ascontiguousarray(self._u), meta=np.array(json.dumps(self.metadata())))
        return path

    @classmethod
    def load(cls, path, mmap: bool = True, **expected) -> "ValueFunction":
        """Read a file written by :meth:`save`.

        ``mmap`` maps the values read-only instead of reading them (processes share the pages).
        Keyword arguments ``car``, ``grid``, ``goal``, ``workspace`` are checked against the
        file's. A missing file raises ``FileNotFoundError``; a file that is not a value function,
        a newer format, values whose checksum does not match (damaged bytes) or a mismatch with
        ``expected`` raise ``ValueError`` naming the file.
        """
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"no value-function file at {path}")
        for name in expected:
            if name not in ("car", "grid", "goal", "workspace"):
                raise TypeError(f"load() got an unexpected keyword argument {name!r}")
        if not zipfile.is_zipfile(path):
            raise ValueError(f"{path} is not a value-function file (an .npz written by ValueFunction.save)")
        try:
            with np.load(path, allow_pickle=False) as data:
                meta = json.loads(str(data["meta"]))
                values = _mmap_member(path, "values") if mmap else data["values"]
        except (OSError, ValueError, KeyError, zipfile.BadZipFile, json.JSONDecodeError, EOFError) as err:
            raise ValueError(f"{path} is not a readable value-function file: {err}") from err
        version = meta.get("format_version")
        if not isinstance(version, int) or version > FORMAT_VERSION:
            raise ValueError(
                f"{path} has format version {version!r}; this version of hjcar reads up to {FORMAT_VERSION}"
            )
        if meta.get("sha256") != values_checksum(values):
            raise ValueError(f"{path} is damaged: the checksum of its values does not match the one it records")
        try:
            car = Car(**{**meta["car"], "footprint": tuple(map(tuple, meta["car"]["footprint"]))})
            grid = Grid(shape=tuple(meta["grid"]["shape"]), xlim=tuple(meta["grid"]["xlim"]), ylim=tuple(meta["grid"]["ylim"]))
            goal = Goal(**meta["goal"])
            ws = meta["workspace"]
            workspace = Workspace(bounds=tuple(ws["bounds"]), obstacles=tuple(ws["obstacles"]), margin=ws["margin"])
        except (KeyError, TypeError) as err:
            raise ValueError(f"{path} has incomplete metadata: {err}") from err
        found = {"car": car, "grid": grid, "goal": goal, "workspace": workspace}
        for name, want in expected.items():
            if want is not None and want != found[name]:
                raise ValueError(f"{path} was made for {name}={found[name]!r}, not {want!r}")
        if values.shape != (grid.shape[2], grid.shape[0], grid.shape[1]):
            raise ValueError(f"{path} holds values of shape {values.shape}, not the grid's {grid.shape}")
        info = None
        if meta.get("info"):
            i = dict(meta["info"])
            i["residuals"] = tuple(i["residuals"])
            try:
                info = SolveInfo(**i)
            except TypeError as err:
                raise ValueError(f"{path} has solve information of another version: {err}") from err
        return cls(problem=Problem(car, workspace, goal), grid=grid, theta_major=values, info=info)


def values_checksum(values: np.ndarray) -> str:
    """SHA-256 of the values' bytes (C order)."""
    return hashlib.sha256(np.ascontiguousarray(values).view(np.uint8)).hexdigest()


def _mmap_member(path: Path, name: str) -> np.ndarray:
    """Memory-map an uncompressed ``.npy`` member of an ``.npz`` file."""
    with zipfile.ZipFile(path) as zf:
        info = zf.getinfo(name + ".npy")
    if info.compress_type != zipfile.ZIP_STORED:
        with np.load(path) as data:
            return data[name]
    with open(path, "rb") as f:
        f.seek(info.header_offset)
        local = f.read(30)
        name_len, extra_len = struct.unpack("<HH", local[26:30])
        f.seek(info.header_offset + 30 + name_len + extra_len)
        version = np.lib.format.read_magic(f)
        reader = np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
        shape, fortran, dtype = reader(f)
        offset = f.tell()
    return np.memmap(path, dtype=dtype, mode="r", offset=offset, shape=shape, order="F" if fortran else "C")

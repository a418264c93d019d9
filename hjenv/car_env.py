"""HJCar-v0: drive a rectangular nonholonomic car to a parking pose in minimum time."""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from planners import Car, Goal, Problem, geometry
from planners.time_to_go import time_to_go_at, time_to_go_clear

from .cache import cached_value_function
from .physics import CollisionWorld
from .levels import DEFAULT_LEVEL, get_level
from .maps import Map, load_map


class HJCarEnv(gym.Env):
    """
    ## Description

    The car of Parkinson, Bertozzi & Osher, *A Hamilton-Jacobi Formulation for Time-Optimal Paths
    of Rectangular Nonholonomic Vehicles*: a rectangle ``2d`` long and ``2R`` wide whose centre
    ``(x, y)`` and heading ``theta`` follow

        x' = v cos(theta) - omega W d sin(theta),  y' = v sin(theta) + omega W d cos(theta),
        theta' = omega W

    It must reach a goal pose without touching the walls or obstacles, as fast as possible. The
    HJB solver in :mod:`planners` gives the exact optimum: every step reports the optimal
    time-to-go, so returns can be compared with the true optimum.

    ## Action Space

    ``Box(float32)`` of ``(v, omega)``, the tangential and (normalised) angular velocity, held
    for ``dt``: the car's control set (``Car.control_bounds``), ``[-1, 1]^2`` for the paper's box
    car, ``v = 1`` for the Dubins car. The action is projected onto the control set
    (``Car.project_control``: clipped, and ``|v| = 1`` for the Reeds-Shepp car), so the env, the
    solver and the expert drive the same car. Non-numeric or non-finite values or a wrong shape
    raise ``ValueError``.

    ## Observation Space

    ``Box(float32)`` of 8 values: ``x, y, cos(theta), sin(theta)``, then the goal in the car's
    frame: ``dx, dy`` (rotated into the car's frame), ``cos(theta_g - theta), sin(theta_g - theta)``.
    With ``n_rays > 0``, ``n_rays`` range readings (distance to the first wall or obstacle along
    rays from the centre, evenly spread round the car, capped at ``ray_length``) follow.
    The exact pose is ``info["state"]``.

    ## Rewards

    ``reward_mode="time"`` (default): ``-dt`` every step; ``-collision_penalty`` more on a collision;
    both times ``reward_scale`` (default 1).
    The return of a successful episode is minus its duration. The penalty (10) exceeds the cost
    of a whole truncated episode (400 steps of 0.02 = 8): with 1, ending the episode on a wall
    beats driving on, and PPO learned exactly that (every held-out episode a collision).
    ``reward_mode="shaped"``: the time reward plus ``u(s) - u(s')`` with ``u`` the solver's
    time-to-go (potential-based shaping: the optimal policy is unchanged). Along an optimal path
    the shaped reward is about 0 per step.

    ## Starting State

    A random admissible pose whose optimal time-to-go lies between ``min_start_time`` and
    ``max_start_time``, drawn with ``self.np_random``; or ``reset(options={"start": (x, y, theta)})``, which must be
    inside the walls, admissible and able to reach the goal (finite time-to-go), else
    ``ValueError``. With several goals in the map one is drawn too, or chosen by
    ``options={"goal_index": i}``.

    ## Episode End

    Terminates on success (centre within ``position_tol`` of the goal's and heading within
    ``heading_tol``, the same target set the solver used) or on a collision: the motion of each
    step is checked exactly (``Problem.first_contact``: the footprint against walls in closed
    form, against obstacles by conservative advancement, so no obstacle is passed through however
    thin), and the car stops where it first comes within ``planners.CONTACT`` (1 micrometre) of
    something. Truncated by ``max_episode_steps`` (registered: 400).

    ## Arguments

    ``gym.make("HJCar-v0", map="obstacles", goal_index=None, car=None, grid_shape=None,
    dt=None, position_tol=None, heading_tol=None, reward_mode="time", collision_penalty=10.0,
    n_rays=0, ray_length=0.5, margin=0.0, min_start_time=None, render_mode=None,
    render_field=False, level="precise", max_start_time=None, reward_scale=1.0)``

    * ``level``: ``"reach"``, ``"near"``, ``"park"`` or ``"precise"`` (see :mod:`hjenv.levels`):
      the goal set (``position_tol``, ``heading_tol``), how far random starts may lie
      (``max_start_time``) and the control step ``dt``, each unless given explicitly. The
      default ``"precise"`` is 2 cm, 0.1 rad, any start, ``dt = 0.02``.

    * ``map``: a built-in map (``"free"``, ``"obstacles"``, ``"parallel_parking"``,
      ``"narrow_spot"``, ``"pocket"``), a JSON or YAML map file, a ROS ``map_server`` occupancy
      grid YAML, a dict in the map format, or a :class:`hjenv.Map` (see :mod:`hjenv.maps`).
    * ``goal_index``: fix one of the map's goals, ``0 <= goal_index < len(goals)`` (default:
      all of them, drawn each reset).
    * ``car``: ``Car`` parameters as a dict (``W``, ``d``, ``R``, ``footprint``, ``controls``).
    * ``grid_shape``: the solver's grid (default: the map's).
    * ``dt``: control period. 0.02 moves the car at most 0.02 per step, half the goal region's
      diameter, so a good policy can stop inside it.
    * ``margin``: safety margin: obstacles grow and walls move in by this much, for the solver,
      the collisions and the expert alike.
    * ``reward_scale``: every reward is multiplied by this (``1 / dt`` makes a step cost 1, the
      scale most RL algorithms' defaults are tuned for; returns are then minus the duration in
      steps).
    * ``min_start_time``: random starts lie at least this optimal time from the goal (default
      the larger of 0.25 s and 5 steps; 0.25 s is 12.5 steps of 0.02). An episode of n steps can only take whole steps, so its achieved / optimal
      time is quantised by up to 1/n: a start 7 steps away that needs 8 scores 1.14 whatever
      the policy. 0 allows any start outside the goal region.
    * ``render_field``: draw the time-to-go at the car's heading as background.

    All arguments are JSON-serialisable.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 50}

    def __init__(
        self,
        map: str | dict | Map = "obstacles",
        goal_index: int | None = None,
        car: dict | None = None,
        grid_shape: tuple[int, int, int] | None = None,
        dt: float | None = None,
        position_tol: float | None = None,
        heading_tol: float | None = None,
        reward_mode: str = "time",
        collision_penalty: float = 10.0,
        n_rays: int = 0,
        ray_length: float = 0.5,
        margin: float = 0.0,
        min_start_time: float | None = None,
        render_mode: str | None = None,
        render_field: bool = False,
        level: str = DEFAULT_LEVEL,
        max_start_time: float | None = None,
        reward_scale: float = 1.0,
    ):
        self.level = get_level(level)
        dt = self.level.dt if dt is None else dt
        position_tol = self.level.position_tol if position_tol is None else position_tol
        heading_tol = self.level.heading_tol if heading_tol is None else heading_tol
        max_start_time = self.level.max_start_time if max_start_time is None else max_start_time
        if min_start_time is None and isinstance(dt, (int, float, np.integer, np.floating)):
            min_start_time = max(0.25, 5 * float(dt))
        if reward_mode not in ("time", "shaped"):
            raise ValueError(f"reward_mode must be 'time' or 'shaped', got {reward_mode!r}")
        for name, value, low in (("dt", dt, 0.0), ("position_tol", position_tol, None), ("heading_tol", heading_tol, None),
                                 ("collision_penalty", collision_penalty, None), ("ray_length", ray_length, 0.0),
                                 ("min_start_time", min_start_time, None), ("reward_scale", reward_scale, 0.0)):
            if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) or not np.isfinite(value) \
                    or value < 0 or (low is not None and value <= low):
                raise ValueError(f"{name} must be a finite number {'>' if low is not None else '>='} 0, got {value!r}")
        if isinstance(n_rays, bool) or not isinstance(n_rays, (int, np.integer)) or n_rays < 0:
            raise ValueError(f"n_rays must be an integer >= 0, got {n_rays!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']}, got {render_mode!r}")
        if car is not None and not isinstance(car, (dict, Car)):
            raise TypeError(f"car must be a dict of Car parameters or a Car, got {type(car).__name__}")
        self.car = car if isinstance(car, Car) else Car(**(car or {}))
        self.dt = float(dt)
        self.min_start_time = float(min_start_time)
        if isinstance(max_start_time, bool) or not isinstance(max_start_time, (int, float, np.integer, np.floating)) \
                or not max_start_time > self.min_start_time:
            raise ValueError(f"max_start_time must be a number > min_start_time={self.min_start_time}, got {max_start_time!r}")
        self.max_start_time = float(max_start_time)
        self.reward_scale = float(reward_scale)
        self.reward_mode = reward_mode
        self.collision_penalty = float(collision_penalty)
        self.n_rays = int(n_rays)
        self.ray_length = float(ray_length)
        self.render_mode = render_mode
        self.render_field = bool(render_field)
        self.metadata = {**self.metadata, "render_fps": int(round(1 / self.dt))}
        self._grid_shape, self._margin, self._goal_index = grid_shape, margin, goal_index
        self._tolerances = (position_tol, heading_tol)
        self.use_map(load_map(map))

        x0, x1, y0, y1 = self.workspace.bounds
        diag = math.hypot(x1 - x0, y1 - y0)
        low = [x0, y0, -1, -1, -diag, -diag, -1, -1] + [0.0] * self.n_rays
        high = [x1, y1, 1, 1, diag, diag, 1, 1] + [self.ray_length] * self.n_rays
        self.observation_space = spaces.Box(np.array(low, np.float32), np.array(high, np.float32), dtype=np.float32)
        lo, hi = self.car.control_bounds
        self.action_space = spaces.Box(lo.astype(np.float32), hi.astype(np.float32), dtype=np.float32)
        self._world: CollisionWorld | None = None
        self._state: np.ndarray | None = None
        self._goal_id = 0
        self._trail: list[tuple[float, float]] = []
        self._renderer = None

    def use_map(self, new_map: Map) -> None:
        """Drive on ``new_map`` from the next reset: its workspace, goals, problems and value
        functions replace the current ones (the observation and action spaces stay)."""
        goal_index = self._goal_index
        n_goals = len(new_map.goals)
        if goal_index is None:
            goals = new_map.goals
        elif isinstance(goal_index, bool) or not isinstance(goal_index, (int, np.integer)) or not 0 <= goal_index < n_goals:
            raise ValueError(f"goal_index must be an integer in [0, {n_goals}) for map {new_map.name!r}, got {goal_index!r}")
        else:
            goals = (new_map.goals[int(goal_index)],)
        self.map = new_map
        self.grid = new_map.grid(self._grid_shape)
        self.workspace = new_map.workspace(self._margin)
        self.goals = [Goal(*g, position_tol=self._tolerances[0], heading_tol=self._tolerances[1]) for g in goals]
        # one problem per goal: the solver, the collisions, the goal test and the expert use it
        self.problems = [Problem(self.car, self.workspace, g) for g in self.goals]
        self._value_functions: dict[int, Any] = {}
        self._state = None

    # -- value functions ------------------------------------------------------------------------
    def value_function(self, goal_id: int | None = None):
        """The solver's value function for goal ``goal_id`` (the current one by default)."""
        goal_id = self._goal_id if goal_id is None else goal_id
        if goal_id not in self._value_functions:
            p = self.problems[goal_id]
            label = f"{self.map.name} goal {goal_id}, {'x'.join(map(str, self.grid.shape))}"
            self._value_functions[goal_id] = cached_value_function(p.car, self.grid, p.goal, p.workspace, label=label, **self.map.solver)
        return self._value_functions[goal_id]

    @property
    def goal(self) -> Goal:
        return self.goals[self._goal_id]

    @property
    def goal_id(self) -> int:
        """Which of :attr:`goals` this episode drives to."""
        return self._goal_id

    @property
    def state(self) -> np.ndarray | None:
        """The exact pose ``(x, y, theta)`` (a copy; ``None`` before the first reset)."""
        return None if self._state is None else self._state.copy()

    @property
    def problem(self) -> Problem:
        """The current goal's problem: car, workspace, goal set and collision rule."""
        return self.problems[self._goal_id]

    def time_to_go(self, x: float, y: float, theta: float) -> float:
        """The solver's optimal time from a pose to the current goal (``inf`` if unreachable or
        inadmissible): ``ValueFunction.time_to_go``'s rule (:mod:`planners.time_to_go`)."""
        return time_to_go_at(float(x), float(y), float(theta), *self.value_function().time_to_go_args)

    # -- gym API ------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = set(options) - {"start", "goal_index"}
        if unknown:
            raise ValueError(f"reset options are 'start' and 'goal_index', got {sorted(unknown)}")
        if "goal_index" in options:
            gi = options["goal_index"]
            if isinstance(gi, bool) or not isinstance(gi, (int, np.integer)) or not 0 <= gi < len(self.goals):
                raise ValueError(f"options['goal_index'] must be an integer in [0, {len(self.goals)}), got {gi!r}")
            self._goal_id = int(gi)
        else:
            self._goal_id = int(self.np_random.integers(len(self.goals)))
        # pymunk keeps contact state between queries: a fresh space makes episodes reproducible
        self._world = CollisionWorld(self.car, self.workspace)
        if "start" in options:
            self._state = self._checked_start(options["start"])
        else:
            self._state = self._random_start()
        self._optimal_time = self.time_to_go(*self._state)
        self._u = self._optimal_time
        self._trail = [tuple(self._state[:2])]
        if self.render_mode == "human":
            self.render()
        return self._observation(), self._info(False, False)

    def _checked_start(self, start) -> np.ndarray:
        try:
            s = np.asarray(start, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            s = np.zeros(0)
        if s.shape != (3,) or not np.isfinite(s).all():
            raise ValueError(f"options['start'] must be a finite pose (x, y, theta), got {start!r}")
        x0, x1, y0, y1 = self.workspace.bounds
        if not (x0 < s[0] < x1 and y0 < s[1] < y1):
            raise ValueError(f"options['start'] {tuple(s)} lies outside the walls x in ({x0}, {x1}), y in ({y0}, {y1})")
        if self.problem.collides(*s):
            raise ValueError(f"options['start'] {tuple(s)} is inadmissible: the car there touches an obstacle or wall")
        if not math.isfinite(self.time_to_go(*s)):
            raise ValueError(f"options['start'] {tuple(s)} cannot reach the goal: its time-to-go is inf on the solver's grid")
        s[2] = (s[2] + math.pi) % (2 * math.pi) - math.pi
        return s

    def _random_start(self) -> np.ndarray:
        x0, x1, y0, y1 = self.workspace.bounds
        for _ in range(10000):
            s = np.array([self.np_random.uniform(x0, x1), self.np_random.uniform(y0, y1), self.np_random.uniform(-math.pi, math.pi)])
            u = self.time_to_go(*s)
            if math.isfinite(u) and self.min_start_time <= u <= self.max_start_time and not self.goal.contains(*s) and not self.problem.collides(*s):
                return s
        raise RuntimeError(
            f"found no admissible start with time-to-go in [min_start_time, max_start_time] = "
            f"[{self.min_start_time}, {self.max_start_time}] in 10000 draws"
        )

    def _action(self, action) -> tuple[float, float]:
        a = np.asarray(action)
        if a.dtype.kind not in "fiu":
            raise ValueError(f"action must be real numbers (v, omega), got {action!r} of dtype {a.dtype}")
        if a.shape != (2,):
            raise ValueError(f"action must have shape (2,) = (v, omega), got shape {a.shape}")
        if not np.isfinite(a).all():
            raise ValueError(f"action must be finite, got {action!r}")
        return self.car.project_control(a[0], a[1])

    def step(self, action):
        if self._state is None:
            raise RuntimeError("call reset() before step()")
        v, w = self._action(action)
        x, y, th = self._state
        g = self.problem.geometry
        contact = geometry.first_contact(x, y, th, v, w, self.dt, *g.motion_args)
        collision = contact < math.inf
        # the car stops where it first touches something
        x, y, th = geometry.flow_pose(x, y, th, v, w, contact if collision else self.dt, self.car.W, self.car.d)
        th = (th + math.pi) % (2 * math.pi) - math.pi
        self._state = np.array([x, y, th])
        self._trail.append((x, y))
        success = self._success() and not collision
        # the step's end was checked exactly (where it collided, the car stopped at the contact)
        u_prev, self._u = self._u, time_to_go_clear(x, y, th, *self.value_function().time_to_go_args)
        reward = -self.dt - (self.collision_penalty if collision else 0.0)
        if self.reward_mode == "shaped":
            reward += self._potential(u_prev) - self._potential(self._u)
        reward *= self.reward_scale
        if self.render_mode == "human":
            self.render()
        return self._observation(), float(reward), success or collision, False, self._info(success, collision)

    def _success(self) -> bool:
        x, y, th = self._state
        return bool(self.goal.contains(float(x), float(y), float(th)))

    def _potential(self, u: float) -> float:
        # unreachable poses get the largest finite value, so the shaping stays finite
        return u if math.isfinite(u) else 2.0 * self._optimal_time + 1.0

    def _observation(self) -> np.ndarray:
        x, y, th = self._state
        g = self.goal
        c, s = math.cos(th), math.sin(th)
        dx, dy = g.x - x, g.y - y
        obs = [x, y, c, s, c * dx + s * dy, -s * dx + c * dy, math.cos(g.theta - th), math.sin(g.theta - th)]
        if self.n_rays:
            obs += self._ranges()
        # within the bounds by construction: the car never leaves the walls, rays are capped
        return np.clip(np.array(obs, dtype=np.float32), self.observation_space.low, self.observation_space.high)

    def _ranges(self) -> list[float]:
        x, y, th = self._state
        return [self._world.ray(x, y, th + 2 * math.pi * k / self.n_rays, self.ray_length) for k in range(self.n_rays)]

    def _info(self, success: bool, collision: bool) -> dict:
        return {
            "is_success": success,
            "collision": collision,
            "time_to_go": float(self._u),
            "optimal_time": float(self._optimal_time),
            "state": self._state.copy(),
            "goal": self.goal.pose,
        }

    # -- rendering ----------------------------------------------------------------------------
    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array' or 'human'")
            return None
        from .rendering import Renderer

        if self._renderer is None:
            self._renderer = Renderer(self, human=self.render_mode == "human")
        return self._renderer.draw()

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


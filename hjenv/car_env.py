"""HJCar-v0: drive a rectangular nonholonomic car to a parking pose in minimum time."""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from planners import Car, Goal, kernels

from .cache import cached_value_function
from .physics import CollisionWorld
from .scenarios import get_scenario

# A footprint point moves at most (1 + W * reach) per unit time; sub-steps keep each move below
# this, well under the car's width and the thinnest obstacle, so nothing is passed through.
MAX_SUBSTEP_TRAVEL = 0.01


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

    ``Box(-1, 1, (2,), float32)``: ``(v, omega)``, the tangential and (normalised) angular
    velocity, held for ``dt``. Values outside ``[-1, 1]`` are clipped; non-finite values or a
    wrong shape raise ``ValueError``.

    ## Observation Space

    ``Box(float32)`` of 8 values: ``x, y, cos(theta), sin(theta)``, then the goal in the car's
    frame: ``dx, dy`` (rotated into the car's frame), ``cos(theta_g - theta), sin(theta_g - theta)``.
    With ``n_rays > 0``, ``n_rays`` range readings (distance to the first wall or obstacle along
    rays from the centre, evenly spread round the car, capped at ``ray_length``) follow.
    The exact pose is ``info["state"]``.

    ## Rewards

    ``reward_mode="time"`` (default): ``-dt`` every step; ``-collision_penalty`` more on a collision.
    The return of a successful episode is minus its duration. The penalty (10) exceeds the cost
    of a whole truncated episode (400 steps of 0.02 = 8): with 1, ending the episode on a wall
    beats driving on, and PPO learned exactly that (every held-out episode a collision).
    ``reward_mode="shaped"``: the time reward plus ``u(s) - u(s')`` with ``u`` the solver's
    time-to-go (potential-based shaping: the optimal policy is unchanged). Along an optimal path
    the shaped reward is about 0 per step.

    ## Starting State

    A random admissible pose at least ``min_start_time`` (optimal time-to-go) from the goal,
    drawn with ``self.np_random``; or ``reset(options={"start": (x, y, theta)})``. With several
    goals in the scenario one is drawn too, or chosen by ``options={"goal_index": i}``.

    ## Episode End

    Terminates on success (centre within ``position_tol`` of the goal's and heading within
    ``heading_tol``, the same target set the solver used) or on a collision (the car stops at
    the first sub-step that touches something). Truncated by ``max_episode_steps`` (registered: 400).

    ## Arguments

    ``gym.make("HJCar-v0", scenario="obstacles", goal_index=None, car=None, grid_shape=None,
    dt=0.02, position_tol=0.02, heading_tol=0.1, reward_mode="time", collision_penalty=10.0,
    n_rays=0, ray_length=0.5, margin=0.0, min_start_time=0.25, render_mode=None, render_field=False)``

    * ``scenario``: ``"free"``, ``"obstacles"``, ``"parallel_parking"``, ``"narrow_spot"``.
    * ``goal_index``: fix one of the scenario's goals (default: all of them, drawn each reset).
    * ``car``: ``Car`` parameters as a dict (``W``, ``d``, ``R``, ``footprint``, ``controls``).
    * ``grid_shape``: the solver's grid (default: the scenario's).
    * ``dt``: control period. 0.02 moves the car at most 0.02 per step, half the goal region's
      diameter, so a good policy can stop inside it.
    * ``margin``: safety margin for the solver's admissibility (collisions use the true shapes).
    * ``min_start_time``: random starts lie at least this optimal time from the goal (0.25 s is
      12.5 steps). An episode of n steps can only take whole steps, so its achieved / optimal
      time is quantised by up to 1/n: a start 7 steps away that needs 8 scores 1.14 whatever
      the policy. 0 allows any start outside the goal region.
    * ``render_field``: draw the time-to-go at the car's heading as background.

    All arguments are JSON-serialisable.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 50}

    def __init__(
        self,
        scenario: str = "obstacles",
        goal_index: int | None = None,
        car: dict | None = None,
        grid_shape: tuple[int, int, int] | None = None,
        dt: float = 0.02,
        position_tol: float = 0.02,
        heading_tol: float = 0.1,
        reward_mode: str = "time",
        collision_penalty: float = 10.0,
        n_rays: int = 0,
        ray_length: float = 0.5,
        margin: float = 0.0,
        min_start_time: float = 0.25,
        render_mode: str | None = None,
        render_field: bool = False,
    ):
        if reward_mode not in ("time", "shaped"):
            raise ValueError(f"reward_mode must be 'time' or 'shaped', got {reward_mode!r}")
        if not (np.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be a positive number, got {dt!r}")
        if not (np.isfinite(min_start_time) and min_start_time >= 0):
            raise ValueError(f"min_start_time must be a number >= 0, got {min_start_time!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']}, got {render_mode!r}")
        self.scenario = get_scenario(scenario)
        self.car = Car(**(car or {}))
        self.grid = self.scenario.grid(grid_shape)
        self.workspace = self.scenario.workspace(margin)
        self.dt = float(dt)
        self.min_start_time = float(min_start_time)
        self.reward_mode = reward_mode
        self.collision_penalty = float(collision_penalty)
        self.n_rays = int(n_rays)
        self.ray_length = float(ray_length)
        self.render_mode = render_mode
        self.render_field = bool(render_field)
        self.metadata = {**self.metadata, "render_fps": int(round(1 / self.dt))}
        goals = self.scenario.goals if goal_index is None else (self.scenario.goals[int(goal_index)],)
        self.goals = [Goal(*g, position_tol=position_tol, heading_tol=heading_tol) for g in goals]
        self._value_functions: dict[int, Any] = {}
        speed = 1.0 + self.car.W * self.car.reach
        self.substeps = max(1, math.ceil(speed * self.dt / MAX_SUBSTEP_TRAVEL))

        x0, x1, y0, y1 = self.workspace.bounds
        diag = math.hypot(x1 - x0, y1 - y0)
        low = [x0, y0, -1, -1, -diag, -diag, -1, -1] + [0.0] * self.n_rays
        high = [x1, y1, 1, 1, diag, diag, 1, 1] + [self.ray_length] * self.n_rays
        self.observation_space = spaces.Box(np.array(low, np.float32), np.array(high, np.float32), dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self._world: CollisionWorld | None = None
        self._state = np.zeros(3)
        self._goal_id = 0
        self._trail: list[tuple[float, float]] = []
        self._renderer = None

    # -- value functions ------------------------------------------------------------------------
    def value_function(self, goal_id: int | None = None):
        """The solver's value function for goal ``goal_id`` (the current one by default)."""
        goal_id = self._goal_id if goal_id is None else goal_id
        if goal_id not in self._value_functions:
            self._value_functions[goal_id] = cached_value_function(self.car, self.grid, self.goals[goal_id], self.workspace)
        return self._value_functions[goal_id]

    @property
    def goal(self) -> Goal:
        return self.goals[self._goal_id]

    def time_to_go(self, x: float, y: float, theta: float) -> float:
        """The solver's optimal time from a pose to the current goal (``inf`` if unreachable)."""
        vf = self.value_function()
        dx, dy, dt = vf.grid.spacing
        u = kernels.interpolate_point(vf._u, vf.grid.xlim[0], vf.grid.ylim[0], dx, dy, dt, x, y, theta)
        return math.inf if u >= kernels.REACHABLE else u

    # -- gym API ------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = options or {}
        if "goal_index" in options:
            gi = int(options["goal_index"])
            if not 0 <= gi < len(self.goals):
                raise ValueError(f"goal_index must be in [0, {len(self.goals)}), got {gi}")
            self._goal_id = gi
        else:
            self._goal_id = int(self.np_random.integers(len(self.goals)))
        # pymunk keeps contact state between queries: a fresh space makes episodes reproducible
        self._world = CollisionWorld(self.car, self.scenario.workspace())
        if "start" in options:
            start = np.asarray(options["start"], dtype=float).reshape(-1)
            if start.shape != (3,) or not np.isfinite(start).all():
                raise ValueError(f"options['start'] must be a finite pose (x, y, theta), got {options['start']!r}")
            if self._world.collides(*start):
                raise ValueError(f"options['start'] {tuple(start)} is inadmissible: the car there touches an obstacle or wall")
            self._state = start
        else:
            self._state = self._random_start()
        self._optimal_time = self.time_to_go(*self._state)
        self._u = self._optimal_time
        self._trail = [tuple(self._state[:2])]
        if self.render_mode == "human":
            self.render()
        return self._observation(), self._info(False, False)

    def _random_start(self) -> np.ndarray:
        x0, x1, y0, y1 = self.workspace.bounds
        for _ in range(10000):
            s = np.array([self.np_random.uniform(x0, x1), self.np_random.uniform(y0, y1), self.np_random.uniform(-math.pi, math.pi)])
            u = self.time_to_go(*s)
            if np.isfinite(u) and u >= self.min_start_time and not self.goal.contains(*s) and not self._world.collides(*s):
                return s
        raise RuntimeError(
            f"found no admissible start with finite time-to-go of at least min_start_time={self.min_start_time} "
            "in 10000 draws"
        )

    def step(self, action):
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (2,):
            raise ValueError(f"action must have shape (2,) = (v, omega), got shape {a.shape}")
        if not np.isfinite(a).all():
            raise ValueError(f"action must be finite, got {action!r}")
        v = min(max(a[0], -1.0), 1.0)
        w = min(max(a[1], -1.0), 1.0)
        x, y, th = self._state
        collision = False
        # Every footprint point stays within radius + travel of the start centre during the
        # step; with that much clearance the step is collision-free and needs no sub-steps.
        reach = self._world.radius + (abs(v) + abs(w) * self.car.W * self.car.d) * self.dt
        if self._world.clearance(x, y, 2 * reach) > reach:
            x, y, th = kernels.flow_pose(x, y, th, v, w, self.dt, self.car.W, self.car.d)
        else:
            h = self.dt / self.substeps
            for _ in range(self.substeps):
                nx, ny, nth = kernels.flow_pose(x, y, th, v, w, h, self.car.W, self.car.d)
                if self._world.collides(nx, ny, nth):
                    collision = True
                    break
                x, y, th = nx, ny, nth
        th = (th + math.pi) % (2 * math.pi) - math.pi
        self._state = np.array([x, y, th])
        self._trail.append((x, y))
        success = bool(self.goal.contains(x, y, th)) and not collision
        u_prev, self._u = self._u, self.time_to_go(x, y, th)
        reward = -self.dt - (self.collision_penalty if collision else 0.0)
        if self.reward_mode == "shaped":
            reward += self._potential(u_prev) - self._potential(self._u)
        if self.render_mode == "human":
            self.render()
        return self._observation(), float(reward), success or collision, False, self._info(success, collision)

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
        return np.array(obs, dtype=np.float32)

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


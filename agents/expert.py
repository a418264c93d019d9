"""The HJB solver as an expert: an SB3-style policy that drives optimally in any HJCar env."""

from __future__ import annotations

import math

import numpy as np

from planners import free_space_time
from planners.geometry import flow_pose
from planners.policy import exact_candidates, expert_control, expert_controls

from hjenv.car_env import HJCarEnv


def base_env(env) -> HJCarEnv:
    """The ``HJCarEnv`` under wrappers, or under the first sub-env of a ``DummyVecEnv``."""
    if hasattr(env, "envs"):  # SB3 DummyVecEnv or Gymnasium SyncVectorEnv
        env = env.envs[0]
    base = getattr(env, "unwrapped", env)
    if not isinstance(base, HJCarEnv):
        raise TypeError(f"expected an HJCar environment, got {type(base).__name__}")
    return base


def pose_and_goal(observation) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """The exact pose and goal pose from one observation (Box or goal-conditioned Dict)."""
    if isinstance(observation, dict):
        o = np.asarray(observation["observation"], float).tolist()
        g = np.asarray(observation["desired_goal"], float).tolist()
        return (o[0], o[1], math.atan2(o[3], o[2])), (g[0], g[1], math.atan2(g[3], g[2]))
    x, y, c, s, dx, dy, gc, gs = np.asarray(observation, float)[:8].tolist()
    theta = math.atan2(s, c)
    c, s = math.cos(theta), math.sin(theta)
    return (x, y, theta), (x + c * dx - s * dy, y + s * dx + c * dy, theta + math.atan2(gs, gc))


class HJExpert:
    """Optimal controls from the solver's value functions, with SB3's ``predict`` interface.

    Far from the goal it takes the control whose one-step foot has the least time-to-go (the
    scheme's own minimiser). Within ``handover`` (time) of the goal, where the exact free-space
    manoeuvre into the goal set is collision-free, it steps down the exact time instead, so it
    never dithers at the goal region; and it never takes the exact reverse of its last step,
    which would undo it and repeat. The choice is :func:`planners.policy.expert_control`, in
    numba over all candidates at once; a batch of observations (a VecEnv's) is one parallel call
    per goal.

    Parameters
    ----------
    env : an HJCar env (wrapped or not), or a DummyVecEnv of them
        Supplies the car, the goals, their value functions and ``dt``.
    handover : float
        Free-space time to the goal below which the exact manoeuvre takes over (where it is
        collision-free it is the true optimum).
    hysteresis : float
        Reversing costs no time, so near-ties would make the car dither between directions: the
        best control in the previous action's direction is kept while it is within
        ``hysteresis`` lookahead steps of the best. The expert remembers its last action per
        VecEnv index and uses it only while the car is where that action took it.
    """

    def __init__(self, env, handover: float = 0.3, hysteresis: float = 0.1):
        self.env = base_env(env)
        self.handover = float(handover)
        self.hysteresis = float(hysteresis)
        self._last: dict[int, tuple[np.ndarray, np.ndarray]] = {}  # slot -> (expected pose, action)
        self._args: dict[int, tuple] = {}  # goal id -> (value function, policy_args)
        self.observation_space = self.env.observation_space
        self.action_space = self.env.action_space
        self._bounds = tuple(tuple(float(b) for b in bound) for bound in self.env.car.control_bounds)

    def goal_index(self, goal: np.ndarray) -> int:
        """Which of the env's goals an observed goal pose is (the nearest one)."""
        return int(self._goal_indices(np.asarray(goal, dtype=float)[None, :])[0])

    def _goal_indices(self, goals: np.ndarray) -> np.ndarray:
        g = np.array([gl.pose for gl in self.env.goals])
        d = np.hypot(goals[:, None, 0] - g[None, :, 0], goals[:, None, 1] - g[None, :, 1]) + \
            np.abs(np.sin(0.5 * (goals[:, None, 2] - g[None, :, 2])))
        return np.argmin(d, axis=1)

    def policy_args(self, goal_id: int) -> tuple:
        """The arrays :func:`planners.policy.expert_control` reads after the pose and the
        previous action, for goal ``goal_id`` (its value function, car, goal set, collision rule)."""
        vf = self.env.value_function(goal_id)
        cached = self._args.get(goal_id)
        if cached is None or cached[0] is not vf:  # a new map (parking lots) brings new value functions
            car, goal = vf.car, vf.goal
            targets = np.ascontiguousarray(goal.samples(shrink=0.9))
            dx, dy, dtheta = vf.grid.spacing
            cached = self._args[goal_id] = (vf, (
                vf.theta_major,
                np.array([vf.grid.xlim[0], vf.grid.ylim[0], dx, dy, dtheta]),
                np.ascontiguousarray(car.control_set, dtype=float),
                np.ascontiguousarray(vf.cost_rate, dtype=float),
                float(vf.lookahead),
                self.hysteresis,
                float(self.env.dt),
                np.array([goal.x, goal.y, goal.theta, goal.position_tol, goal.heading_tol]),
                targets,
                free_space_time(car, goal.pose, targets),
                0.0 if vf.energy_weight else self.handover,  # the free-space time is not the energy-weighted value
                exact_candidates(car.control_set, car.controls),
                car.controls == "dubins",
                *vf.problem.geometry.motion_args,
            ))
        return cached[1]

    def action(self, pose: np.ndarray, goal_id: int, previous: np.ndarray | None = None) -> np.ndarray:
        """The expert's ``(v, omega)`` at an exact pose for the env's goal ``goal_id``, given the
        ``previous`` action (or none)."""
        prev_v, prev_w, has_prev = (0.0, 0.0, False) if previous is None else (float(previous[0]), float(previous[1]), True)
        v, w = expert_control(float(pose[0]), float(pose[1]), float(pose[2]), prev_v, prev_w, has_prev, *self.policy_args(goal_id))
        return np.array([v, w])

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        """Actions for one observation or a batch (as from a VecEnv); returns ``(actions, state)``."""
        single = np.ndim(observation["observation"] if isinstance(observation, dict) else observation) == 1
        if single:
            return self._one(*pose_and_goal(observation)), state
        if isinstance(observation, dict):
            o = np.asarray(observation["observation"], dtype=float)
            g = np.asarray(observation["desired_goal"], dtype=float)
            batched = o.ndim == 2
            o, g = np.atleast_2d(o), np.atleast_2d(g)
            poses = np.column_stack([o[:, 0], o[:, 1], np.arctan2(o[:, 3], o[:, 2])])
            goals = np.column_stack([g[:, 0], g[:, 1], np.arctan2(g[:, 3], g[:, 2])])
        else:
            o = np.asarray(observation, dtype=float)
            batched = o.ndim == 2
            o = np.atleast_2d(o)
            theta = np.arctan2(o[:, 3], o[:, 2])
            c, s = np.cos(theta), np.sin(theta)
            poses = np.column_stack([o[:, 0], o[:, 1], theta])
            goals = np.column_stack([o[:, 0] + c * o[:, 4] - s * o[:, 5], o[:, 1] + s * o[:, 4] + c * o[:, 5],
                                     theta + np.arctan2(o[:, 7], o[:, 6])])
        n = len(poses)
        prev_v, prev_w, has_prev = np.zeros(n), np.zeros(n), np.zeros(n, dtype=bool)
        for slot in range(n):
            prev_v[slot], prev_w[slot], has_prev[slot] = self._previous(slot, *poses[slot].tolist())
        gids = self._goal_indices(goals)
        actions = np.empty((n, 2))
        for gid in np.unique(gids):
            rows = np.flatnonzero(gids == gid)
            actions[rows] = expert_controls(np.ascontiguousarray(poses[rows]), prev_v[rows], prev_w[rows], has_prev[rows],
                                            *self.policy_args(int(gid)))
        car = self.env.car
        ends = car.flow(poses, np.clip(actions, *self._bounds), self.env.dt)
        for slot in range(n):
            self._last[slot] = (ends[slot], actions[slot])
        actions = actions.astype(np.float32)
        return (actions if batched else actions[0]), state

    def _previous(self, slot: int, x: float, y: float, theta: float) -> tuple[float, float, bool]:
        """The last action of VecEnv index ``slot``, ``(v, omega, True)``, if the car is where it
        led (the same episode), else ``(0, 0, False)``."""
        last = self._last.get(slot)
        if last is not None and abs(last[0][0] - x) < 1e-4 and abs(last[0][1] - y) < 1e-4 and abs(math.sin(last[0][2] - theta)) < 1e-4:
            return float(last[1][0]), float(last[1][1]), True
        return 0.0, 0.0, False

    def _one(self, pose, goal) -> np.ndarray:
        """One observation's action, in plain floats (numpy's per-call costs dominate here)."""
        x, y, theta = float(pose[0]), float(pose[1]), float(pose[2])
        gid = 0
        if len(self.env.goals) > 1:
            gid = int(self._goal_indices(np.asarray(goal, dtype=float)[None, :])[0])
        v, w = expert_control(x, y, theta, *self._previous(0, x, y, theta), *self.policy_args(gid))
        car = self.env.car
        (v_lo, w_lo), (v_hi, w_hi) = self._bounds
        end = flow_pose(x, y, theta, min(max(v, v_lo), v_hi), min(max(w, w_lo), w_hi), self.env.dt, car.W, car.d)
        self._last[0] = (end, (v, w))
        return np.array([v, w], dtype=np.float32)

    def __call__(self, observation):
        """``policy(obs) -> action``, as Minari's ``expert_policy`` expects."""
        return self.predict(observation)[0]

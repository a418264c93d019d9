"""The HJB solver as an expert: an SB3-style policy that drives optimally in any HJCar env."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np

from planners import free_space_path, free_space_time

from hjenv.car_env import HJCarEnv


def base_env(env) -> HJCarEnv:
    """The ``HJCarEnv`` under wrappers, or under the first sub-env of a ``DummyVecEnv``."""
    if hasattr(env, "envs"):  # SB3 DummyVecEnv or Gymnasium SyncVectorEnv
        env = env.envs[0]
    base = getattr(env, "unwrapped", env)
    if not isinstance(base, HJCarEnv):
        raise TypeError(f"expected an HJCar environment, got {type(base).__name__}")
    return base


def pose_and_goal(observation) -> tuple[np.ndarray, np.ndarray]:
    """The exact pose and goal pose from one observation (Box or goal-conditioned Dict)."""
    if isinstance(observation, dict):
        o, g = np.asarray(observation["observation"], float), np.asarray(observation["desired_goal"], float)
        return np.array([o[0], o[1], math.atan2(o[3], o[2])]), np.array([g[0], g[1], math.atan2(g[3], g[2])])
    o = np.asarray(observation, float)
    x, y, c, s = o[0], o[1], o[2], o[3]
    theta = math.atan2(s, c)
    c, s = math.cos(theta), math.sin(theta)
    goal = (x + c * o[4] - s * o[5], y + s * o[4] + c * o[5], theta + math.atan2(o[7], o[6]))
    return np.array([x, y, theta]), np.array(goal)


class HJExpert:
    """Optimal controls from the solver's value functions, with SB3's ``predict`` interface.

    Far from the goal it takes the control whose one-step foot has the least time-to-go (the
    scheme's own minimiser). Within ``handover`` (time) of the goal, where the exact free-space
    manoeuvre into the goal set is collision-free, it steps down the exact time instead, so it
    never dithers at the goal region (see :meth:`action`).

    Parameters
    ----------
    env : an HJCar env (wrapped or not), or a DummyVecEnv of them
        Supplies the car, the goals, their value functions and ``dt``.
    handover : float
        Free-space time to the goal below which the exact manoeuvre takes over (where it is
        collision-free it is the true optimum).
    hysteresis : float
        See :meth:`ValueFunction.choose`; the expert remembers its last action per
        VecEnv index and uses it only while the car is where that action took it.
    """

    def __init__(self, env, handover: float = 0.3, hysteresis: float = 0.1):
        self.env = base_env(env)
        self.handover = float(handover)
        self.hysteresis = float(hysteresis)
        self._last: dict[int, tuple[np.ndarray, np.ndarray]] = {}  # slot -> (expected pose, action)
        grid = np.linspace(-1.0, 1.0, 21)
        self._candidates = np.stack(np.meshgrid(grid, grid, indexing="ij"), -1).reshape(-1, 2).astype(np.float32).astype(float)
        self.observation_space = self.env.observation_space
        self.action_space = self.env.action_space

    def goal_index(self, goal: np.ndarray) -> int:
        """Which of the env's goals an observed goal pose is (the nearest one)."""
        d = [math.hypot(g.x - goal[0], g.y - goal[1]) + abs(math.sin(0.5 * (g.theta - goal[2]))) for g in self.env.goals]
        return int(np.argmin(d))

    def action(self, pose: np.ndarray, goal_id: int, previous: np.ndarray | None = None) -> np.ndarray:
        """The expert's ``(v, omega)`` at an exact pose for the env's goal ``goal_id``.

        Near the goal, where the exact free-space manoeuvre is collision-free, the free-space
        time is the true time-to-go; the action is then the constant control (from a 21 x 21 grid
        of the box) whose step leaves the least exact time to the manoeuvre's target, or one that
        ends inside the goal set (:meth:`_exact_step`). A constant control cannot follow a
        manoeuvre's switch inside a step; this choice loses the least there. Elsewhere: the
        lookahead minimiser on the grid's values. Either way only controls whose step is
        collision-free are considered.
        """
        vf = self.env.value_function(goal_id)
        if self.handover > 0:
            target = vf.handover_target(pose, self.handover)
            if target is not None:
                action = self._exact_step(vf, pose, target)
                if action is not None:
                    return action
        return vf.safe_control(pose, self.env.dt, previous, self.hysteresis)

    def _exact_step(self, vf, pose: np.ndarray, target: np.ndarray) -> np.ndarray | None:
        """The candidate control that ends the step inside the goal set, or else leaves the least
        exact free-space time to ``target``, among those whose step and onward manoeuvre are
        collision-free; ``None`` if no candidate is."""
        c = self._candidates
        clear, after = vf.step_clear(pose, c, self.env.dt)
        inside = clear & vf.goal.contains(after[:, 0], after[:, 1], after[:, 2])
        if inside.any():
            return c[np.argmax(inside)]
        left = np.where(clear, free_space_time(vf.car, after, target), np.inf)
        for n in np.argsort(left)[:5]:
            if not np.isfinite(left[n]):
                break
            if vf.problem.rows_clear(after[n], free_space_path(vf.car, after[n], target)):
                return c[n]
        return None

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        """Actions for one observation or a batch (as from a VecEnv); returns ``(actions, state)``."""
        if isinstance(observation, dict):
            batched = np.ndim(observation["observation"]) == 2
            items = (
                [{k: v[i] for k, v in observation.items()} for i in range(len(observation["observation"]))]
                if batched
                else [observation]
            )
        else:
            batched = np.ndim(observation) == 2
            items = list(observation) if batched else [observation]
        actions = []
        for slot, obs in enumerate(items):
            pose, goal = pose_and_goal(obs)
            gid = self.goal_index(goal)
            # the previous action counts only if this pose is where it led (same episode)
            last = self._last.get(slot)
            previous = None
            if last is not None and np.abs(last[0][:2] - pose[:2]).max() < 1e-4 and abs(math.sin(last[0][2] - pose[2])) < 1e-4:
                previous = last[1]
            a = self.action(pose, gid, previous)
            self._last[slot] = (self.env.value_function(gid).car.flow(pose, np.clip(a, -1, 1), self.env.dt), a)
            actions.append(a)
        actions = np.asarray(actions, dtype=np.float32)
        return (actions if batched else actions[0]), state

    def __call__(self, observation):
        """``policy(obs) -> action``, as Minari's ``expert_policy`` expects."""
        return self.predict(observation)[0]

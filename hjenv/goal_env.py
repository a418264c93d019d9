"""HJCarGoal-v0: the goal-conditioned HJCar, for SB3's HerReplayBuffer."""

from __future__ import annotations

import math

import numpy as np
from gymnasium import spaces

from .car_env import HJCarEnv


class HJCarGoalEnv(HJCarEnv):
    """
    ## Description

    :class:`HJCarEnv` with a ``Dict`` observation, so that hindsight relabelling (SB3's
    ``HerReplayBuffer``) works with no glue. Goals are the scenario's finite set of parking
    poses, each with its own solved value function.

    ## Action Space

    As :class:`HJCarEnv`: ``Box(-1, 1, (2,), float32)`` = ``(v, omega)``, clipped.

    ## Observation Space

    ``Dict(observation=Box(4), achieved_goal=Box(4), desired_goal=Box(4))``: the pose as
    ``x, y, cos(theta), sin(theta)``; the achieved goal is the same pose, the desired goal the
    target pose in the same form.

    ## Rewards

    ``compute_reward(achieved_goal, desired_goal, info)``: ``0`` in the goal region, else
    ``-dt``; ``-collision_penalty`` more where ``info["collision"]``. ``step`` returns exactly
    this. Vectorised over leading axes.

    ## Starting State

    As :class:`HJCarEnv`.

    ## Episode End

    As :class:`HJCarEnv`: success or collision terminate; ``max_episode_steps`` truncates.

    ## Arguments

    Those of :class:`HJCarEnv` (``reward_mode`` is not used).
    """

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        x0, x1, y0, y1 = self.workspace.bounds
        box = spaces.Box(np.array([x0, y0, -1, -1], np.float32), np.array([x1, y1, 1, 1], np.float32), dtype=np.float32)
        self.observation_space = spaces.Dict({"observation": box, "achieved_goal": box, "desired_goal": box})

    def _observation(self):
        x, y, th = self._state
        g = self.goal
        pose = np.array([x, y, math.cos(th), math.sin(th)], dtype=np.float32)
        low, high = self.observation_space["observation"].low, self.observation_space["observation"].high
        pose = np.clip(pose, low, high)
        desired = np.array([g.x, g.y, math.cos(g.theta), math.sin(g.theta)], dtype=np.float32)
        return {"observation": pose, "achieved_goal": pose.copy(), "desired_goal": desired}

    def step(self, action):
        obs, _, terminated, truncated, info = super().step(action)
        reward = float(self.compute_reward(obs["achieved_goal"], obs["desired_goal"], info))
        return obs, reward, terminated, truncated, info

    def compute_reward(self, achieved_goal, desired_goal, info):
        a = np.asarray(achieved_goal, dtype=np.float64)
        d = np.asarray(desired_goal, dtype=np.float64)
        near = np.hypot(a[..., 0] - d[..., 0], a[..., 1] - d[..., 1]) <= self.goal.position_tol + 1e-6
        # heading difference from the (cos, sin) pairs
        dtheta = np.arctan2(a[..., 3] * d[..., 2] - a[..., 2] * d[..., 3], a[..., 2] * d[..., 2] + a[..., 3] * d[..., 3])
        success = near & (np.abs(dtheta) <= self.goal.heading_tol + 1e-6)
        if isinstance(info, dict):
            collision = np.asarray(info.get("collision", False))
        else:
            collision = np.array([bool(i.get("collision", False)) for i in np.asarray(info).ravel()]).reshape(np.shape(info))
        return np.where(success, 0.0, -self.dt) - self.collision_penalty * collision

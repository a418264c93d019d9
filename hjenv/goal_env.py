"""HJCarGoal-v0: the goal-conditioned HJCar, for SB3's HerReplayBuffer."""

from __future__ import annotations

import math

import numpy as np
from gymnasium import spaces

from planners import Goal

from .car_env import HJCarEnv


class HJCarGoalEnv(HJCarEnv):
    """
    ## Description

    :class:`HJCarEnv` with a ``Dict`` observation, so that hindsight relabelling (SB3's
    ``HerReplayBuffer``) works with no glue. Goals are the map's finite set of parking
    poses, each with its own solved value function.

    ## Action Space

    As :class:`HJCarEnv`.

    ## Observation Space

    ``Dict(observation=Box(4 + n_rays), achieved_goal=Box(4), desired_goal=Box(4))``, float64:
    the pose as ``x, y, cos(theta), sin(theta)`` followed by the ``n_rays`` range readings of
    :class:`HJCarEnv`; the achieved goal is the pose, the desired goal the target pose in the same
    form. Float64, so that the goals carry the pose exactly and the reward judges success on the
    same numbers as the episode's end.

    ## Rewards

    ``compute_reward(achieved_goal, desired_goal, info)``: ``0`` where :meth:`goal_reached`, else
    ``-dt``; ``-collision_penalty`` more where ``info["collision"]``; both times
    ``reward_scale``. ``step`` returns exactly this. Vectorised over leading axes (``info`` an array of dicts). For relabelling, keep the
    infos in the replay buffer (``HerReplayBuffer(copy_info_dict=True)``): without them the
    collision penalty is lost.

    ## Starting State

    As :class:`HJCarEnv`.

    ## Episode End

    Terminates where :meth:`goal_reached` holds for the observed achieved and desired goals
    (the reward's own test, so reward 0 and termination go together) or on a collision;
    ``max_episode_steps`` truncates. With ``terminate_on_success=False`` only a collision
    terminates: the episode runs on (reward 0 while in the goal set) until truncated. Train HER
    on that: its relabelled transitions keep the stored ``done``, so in an env that ends on
    success a relabelled success is not terminal, and a real success relabelled with another
    goal is.

    ## Arguments

    Those of :class:`HJCarEnv` (``reward_mode`` is not used), and ``terminate_on_success``
    (default ``True``).
    """

    def __init__(self, terminate_on_success: bool = True, **kwargs):
        super().__init__(**kwargs)
        self.terminate_on_success = bool(terminate_on_success)
        x0, x1, y0, y1 = self.workspace.bounds
        goal_box = spaces.Box(np.array([x0, y0, -1, -1]), np.array([x1, y1, 1, 1]), dtype=np.float64)
        pose_box = spaces.Box(
            np.array([x0, y0, -1, -1] + [0.0] * self.n_rays), np.array([x1, y1, 1, 1] + [self.ray_length] * self.n_rays), dtype=np.float64
        )
        self.observation_space = spaces.Dict({"observation": pose_box, "achieved_goal": goal_box, "desired_goal": goal_box})

    def _observation(self):
        x, y, th = self._state
        g = self.goal
        pose = np.array([x, y, math.cos(th), math.sin(th)])
        obs = np.concatenate([pose, self._ranges()]) if self.n_rays else pose.copy()
        desired = np.array([g.x, g.y, math.cos(g.theta), math.sin(g.theta)])
        return {"observation": obs, "achieved_goal": pose, "desired_goal": desired}

    def _success(self) -> bool:
        obs = self._observation()
        return bool(self.goal_reached(obs["achieved_goal"], obs["desired_goal"]))

    def goal_reached(self, achieved_goal, desired_goal) -> np.ndarray:
        """Whether achieved goals lie in the goal set around desired ones: the goal set's test
        (:meth:`planners.Goal.contains`) on poses given as ``x, y, cos, sin``."""
        a = np.asarray(achieved_goal, dtype=np.float64)
        d = np.asarray(desired_goal, dtype=np.float64)
        dtheta = np.arctan2(a[..., 3] * d[..., 2] - a[..., 2] * d[..., 3], a[..., 2] * d[..., 2] + a[..., 3] * d[..., 3])
        centre = Goal(0.0, 0.0, 0.0, self.goal.position_tol, self.goal.heading_tol)
        return centre.contains(a[..., 0] - d[..., 0], a[..., 1] - d[..., 1], dtheta)

    def step(self, action):
        obs, _, terminated, truncated, info = super().step(action)
        reward = float(self.compute_reward(obs["achieved_goal"], obs["desired_goal"], info))
        if not self.terminate_on_success:
            terminated = info["collision"]
        return obs, reward, terminated, truncated, info

    def compute_reward(self, achieved_goal, desired_goal, info):
        success = self.goal_reached(achieved_goal, desired_goal)
        if isinstance(info, dict):
            collision = np.asarray(info.get("collision", False))
        else:
            collision = np.array([bool(i.get("collision", False)) for i in np.asarray(info).ravel()]).reshape(np.shape(info))
        return self.reward_scale * (np.where(success, 0.0, -self.dt) - self.collision_penalty * collision)

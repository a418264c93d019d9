"""The HJB solver as an expert: an SB3-style policy that drives optimally in any HJCar env."""

from __future__ import annotations

import math

import numpy as np
from numba import get_num_threads, njit
from numba.typed import List

from planners import free_space_time, running_cost
from planners.geometry import flow_pose
from planners.policy import exact_candidates, expert_control, expert_controls

from hjenv.car_env import HJCarEnv

RECENT_STEPS = 32  # the poses the expert remembers per VecEnv index, against loops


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


@njit(cache=True)
def _decode_box(o):
    """Poses and goal poses from a batch of Box observations (see ``HJCarEnv``)."""
    n = o.shape[0]
    poses = np.empty((n, 3))
    goals = np.empty((n, 3))
    for q in range(n):
        theta = math.atan2(o[q, 3], o[q, 2])
        c, s = math.cos(theta), math.sin(theta)
        poses[q, 0], poses[q, 1], poses[q, 2] = o[q, 0], o[q, 1], theta
        goals[q, 0] = o[q, 0] + c * o[q, 4] - s * o[q, 5]
        goals[q, 1] = o[q, 1] + s * o[q, 4] + c * o[q, 5]
        goals[q, 2] = theta + math.atan2(o[q, 7], o[q, 6])
    return poses, goals


@njit(cache=True)
def _nearest_goals(goals, goal_poses):
    """For each row of ``goals``, the nearest of ``goal_poses``."""
    out = np.zeros(goals.shape[0], np.int64)
    for q in range(goals.shape[0]):
        best = np.inf
        for g in range(goal_poses.shape[0]):
            dist = math.hypot(goals[q, 0] - goal_poses[g, 0], goals[q, 1] - goal_poses[g, 1]) + abs(
                math.sin(0.5 * (goals[q, 2] - goal_poses[g, 2])))
            if dist < best:
                best, out[q] = dist, g
    return out


@njit(cache=True)
def _same_episode(end, x, y, theta):
    """Whether the car at ``(x, y, theta)`` is where the last action led, ``end``."""
    return abs(end[0] - x) < 1e-4 and abs(end[1] - y) < 1e-4 and abs(math.sin(end[2] - theta)) < 1e-4


@njit(cache=True)
def _batch_rows(poses, goals, goal_poses, last_end, last_action, has_last, pushed, recent_steps):
    """For each row: which of ``goal_poses`` its goal is (the nearest), the last action of its
    VecEnv index with ``True`` where the car is where it led (the same episode), else ``(0, 0,
    False)`` (``has_last`` is empty where the last batch was of another size), and how many of
    its recent poses count (those of its ring, ``pushed``, in the same episode). Also whether
    every row has goal 0."""
    n = poses.shape[0]
    gids = _nearest_goals(goals, goal_poses)
    prev_v = np.zeros(n)
    prev_w = np.zeros(n)
    has_prev = np.zeros(n, np.bool_)
    n_recent = np.zeros(n, np.int64)
    if has_last.shape[0] == n:
        for q in range(n):
            if has_last[q] and _same_episode(last_end[q], poses[q, 0], poses[q, 1], poses[q, 2]):
                prev_v[q], prev_w[q], has_prev[q] = last_action[q, 0], last_action[q, 1], True
                n_recent[q] = min(pushed[q], recent_steps)
    return gids, prev_v, prev_w, has_prev, n_recent, not gids.any()


@njit(cache=True)
def _box_rows(o, goal_poses, last_end, last_action, has_last, pushed, recent_steps):
    """:func:`_decode_box`, then :func:`_batch_rows`: the poses, then what that returns."""
    poses, goals = _decode_box(o)
    return (poses,) + _batch_rows(poses, goals, goal_poses, last_end, last_action, has_last, pushed, recent_steps)


@njit(cache=True)
def _remember(recent, pushed, poses, same):
    """Each row's pose into its ring of recent poses ``recent`` ``(n, k, 3)``, emptied first
    where the row is not in the same episode; ``pushed``: how many each ring has taken."""
    k = recent.shape[1]
    for q in range(poses.shape[0]):
        if not same[q]:
            pushed[q] = 0
        slot = pushed[q] % k
        recent[q, slot, 0], recent[q, slot, 1], recent[q, slot, 2] = poses[q, 0], poses[q, 1], poses[q, 2]
        pushed[q] += 1


@njit(cache=True)
def _step_ends(recent, pushed, poses, same, actions, lo_v, lo_w, hi_v, hi_w, dt, W, d):
    """:func:`_remember` the poses; then where each action leads in one step, as the env clips
    and integrates it, and the actions in float32 (the action space's type)."""
    _remember(recent, pushed, poses, same)
    n = poses.shape[0]
    ends = np.empty((n, 3))
    out = np.empty((n, 2), np.float32)
    for q in range(n):
        v = min(max(actions[q, 0], lo_v), hi_v)
        w = min(max(actions[q, 1], lo_w), hi_w)
        ends[q, 0], ends[q, 1], ends[q, 2] = flow_pose(poses[q, 0], poses[q, 1], poses[q, 2], v, w, dt, W, d)
        out[q, 0], out[q, 1] = actions[q, 0], actions[q, 1]
    return ends, out


class HJExpert:
    """Optimal controls from the solver's value functions, with SB3's ``predict`` interface.

    Far from the goal it takes the control whose one-step foot has the least time-to-go (the
    scheme's own minimiser). Within ``handover`` (time) of the goal, where the exact free-space
    manoeuvre into the goal set is collision-free, it steps down the exact time instead, so it
    never dithers at the goal region; and it never takes the exact reverse of its last step,
    which would undo it and repeat, nor any step back to within a quarter cell of the last
    ``RECENT_STEPS`` poses while another is open (a longer loop). A step whose end leaves well
    above what its lookahead promised is valued by what its end leaves
    (``ValueFunction.onward_value``, ``TRAP_MARGIN``): the env holds a control for ``dt``,
    longer than the lookahead's first horizon, and a slot's mouth entered a few degrees off its
    axis leaves only reversing clear. Beside obstacles it also weighs the turning rates between
    the control set's (``Car.step_controls``): where the optimal path switches inside a step of
    ``dt``, the step's average control keeps the car aligned. The choice is
    :func:`planners.policy.expert_control`, in
    numba over all candidates at once; a batch of observations (a VecEnv's) is one parallel call.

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
        ``hysteresis`` lookahead steps of the best. The expert remembers its last action and its
        recent poses per VecEnv index and uses them only while the car is where that action
        took it.
    """

    def __init__(self, env, handover: float = 0.3, hysteresis: float = 0.1):
        self.env = base_env(env)
        self.handover = float(handover)
        self.hysteresis = float(hysteresis)
        # per VecEnv index: where the last action led, the action, whether there is one
        self._last_end = np.zeros((0, 3))
        self._last_action = np.zeros((0, 2))
        self._has_last = np.zeros(0, dtype=bool)
        self._recent = np.zeros((0, RECENT_STEPS, 3))
        self._pushed = np.zeros(0, dtype=np.int64)
        self._work = np.zeros(0)  # per VecEnv index: what its last row cost, to share the next batch out
        self._args: dict[int, tuple] = {}  # goal id -> (value function, policy_args)
        self._stacks: dict[tuple, tuple] = {}  # goal ids -> (their policy_args, batch_args or None)
        self.observation_space = self.env.observation_space
        self.action_space = self.env.action_space
        self._bounds = tuple(tuple(float(b) for b in bound) for bound in self.env.car.control_bounds)
        self._goals, self._goal_array = None, np.zeros((0, 3))

    def goal_index(self, goal: np.ndarray) -> int:
        """Which of the env's goals an observed goal pose is (the nearest one)."""
        return int(self._goal_indices(np.asarray(goal, dtype=float)[None, :])[0])

    def _goal_indices(self, goals: np.ndarray) -> np.ndarray:
        return _nearest_goals(np.ascontiguousarray(goals, dtype=float), self._goal_poses())

    def _goal_poses(self) -> np.ndarray:
        """The env's goal poses ``(n, 3)`` (a new map brings new goals)."""
        if self._goals is not self.env.goals:
            self._goals, self._goal_array = self.env.goals, np.array([g.pose for g in self.env.goals], dtype=float)
        return self._goal_array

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
                goal.row,
                targets,
                free_space_time(car, goal.pose, targets),
                # between[q, k]: from target k to target q
                free_space_time(car, targets[None, :, :], targets[:, None, :]),
                0.0 if vf.energy_weight else self.handover,  # the free-space time is not the energy-weighted value
                exact_candidates(car),
                np.ascontiguousarray(car.step_controls),
                np.ascontiguousarray(running_cost(car.step_controls, vf.energy_weight)),
                car.controls == "dubins",
                *vf.problem.geometry.motion_args,
            ))
        return cached[1]

    def batch_args(self, goal_ids: tuple[int, ...]) -> tuple | None:
        """The arrays :func:`planners.policy.expert_controls` reads after the previous actions,
        for the goals ``goal_ids`` (row ``i`` of a batch then names its goal by its position in
        ``goal_ids``); ``None`` where the goals do not share the grid, controls and collision rule
        (then each goal is a batch of its own)."""
        per = [self.policy_args(g) for g in goal_ids]
        cached = self._stacks.get(goal_ids)
        if cached is not None and all(a is b for a, b in zip(cached[0], per)):
            return cached[1]
        first = per[0]
        own = (0, 7, 8, 9, 10, 11)  # value function, goal, targets, offsets, between, handover
        shared = [k for k in range(len(first)) if k not in own]
        same = all(np.shape(p[k]) == np.shape(first[k]) for p in per[1:] for k in own) and all(
            np.array_equal(p[k], first[k]) for p in per[1:] for k in shared)
        args = None
        if same:
            stacked = {0: List([p[0] for p in per])}
            for k in own[1:]:
                stacked[k] = np.ascontiguousarray(np.stack([np.asarray(p[k], dtype=float) for p in per]))
            args = tuple(stacked.get(k, first[k]) for k in range(len(first)))
        self._stacks[goal_ids] = (per, args)
        return args

    def action(self, pose: np.ndarray, goal_id: int, previous: np.ndarray | None = None) -> np.ndarray:
        """The expert's ``(v, omega)`` at an exact pose for the env's goal ``goal_id``, given the
        ``previous`` action (or none): the pose it came from is the one it will not go back to."""
        x, y, theta = float(pose[0]), float(pose[1]), float(pose[2])
        recent = np.zeros((1, 3))
        prev_v, prev_w, has_prev = (0.0, 0.0, False) if previous is None else (float(previous[0]), float(previous[1]), True)
        if has_prev:
            car = self.env.car
            (v_lo, w_lo), (v_hi, w_hi) = self._bounds
            recent[0] = flow_pose(x, y, theta, -min(max(prev_v, v_lo), v_hi), -min(max(prev_w, w_lo), w_hi), self.env.dt, car.W, car.d)
        v, w = expert_control(x, y, theta, prev_v, prev_w, has_prev, recent, int(has_prev), *self.policy_args(goal_id))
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
            n = len(o)
        else:
            o = np.ascontiguousarray(np.atleast_2d(observation), dtype=float)
            batched = np.ndim(observation) == 2
            n = len(o)
        if len(self._pushed) != n:
            self._recent, self._pushed, self._work = np.zeros((n, RECENT_STEPS, 3)), np.zeros(n, dtype=np.int64), np.zeros(n)
        # n_recent: the rings before this pose goes in, the poses the car was at before
        if isinstance(observation, dict):
            poses = np.column_stack([o[:, 0], o[:, 1], np.arctan2(o[:, 3], o[:, 2])])
            goals = np.column_stack([g[:, 0], g[:, 1], np.arctan2(g[:, 3], g[:, 2])])
            batch = _batch_rows(poses, goals, self._goal_poses(), self._last_end, self._last_action, self._has_last, self._pushed,
                                RECENT_STEPS)
        else:
            poses, *batch = _box_rows(o, self._goal_poses(), self._last_end, self._last_action, self._has_last, self._pushed,
                                     RECENT_STEPS)
        gids, prev_v, prev_w, has_prev, n_recent, one_goal = batch
        present = (0,) if one_goal else tuple(int(g) for g in np.unique(gids))
        args = self.batch_args(present)
        lanes = get_num_threads()
        if args is not None:
            actions = expert_controls(poses, gids if one_goal else np.searchsorted(present, gids), prev_v, prev_w, has_prev,
                                      self._recent, n_recent, self._work, lanes, *args)
        else:
            actions = np.empty((n, 2))
            for gid in present:
                rows = np.flatnonzero(gids == gid)
                work = self._work[rows]
                actions[rows] = expert_controls(poses[rows], np.zeros(len(rows), np.int64), prev_v[rows], prev_w[rows],
                                                has_prev[rows], self._recent[rows], n_recent[rows], work, lanes,
                                                *self.batch_args((gid,)))
                self._work[rows] = work
        car = self.env.car
        (lo_v, lo_w), (hi_v, hi_w) = self._bounds
        self._last_end, out = _step_ends(self._recent, self._pushed, poses, has_prev, actions, lo_v, lo_w, hi_v, hi_w,
                                         float(self.env.dt), car.W, car.d)
        self._last_action = actions
        if len(self._has_last) != n:  # after a first call it stays all True
            self._has_last = np.ones(n, dtype=bool)
        return (out if batched else out[0]), state

    def _one(self, pose, goal) -> np.ndarray:
        """One observation's action, in plain floats (numpy's per-call costs dominate here)."""
        x, y, theta = float(pose[0]), float(pose[1]), float(pose[2])
        gid = 0
        if len(self.env.goals) > 1:
            gid = int(self._goal_indices(np.asarray(goal, dtype=float)[None, :])[0])
        prev_v, prev_w, has_prev = 0.0, 0.0, False
        if len(self._has_last) == 1 and self._has_last[0] and _same_episode(self._last_end[0], x, y, theta):
            prev_v, prev_w, has_prev = float(self._last_action[0, 0]), float(self._last_action[0, 1]), True
        if len(self._pushed) != 1:
            self._recent, self._pushed = np.zeros((1, RECENT_STEPS, 3)), np.zeros(1, dtype=np.int64)
        n_recent = min(int(self._pushed[0]), RECENT_STEPS) if has_prev else 0
        v, w = expert_control(x, y, theta, prev_v, prev_w, has_prev, self._recent[0], n_recent, *self.policy_args(gid))
        _remember(self._recent, self._pushed, np.array([[x, y, theta]]), np.array([has_prev]))
        car = self.env.car
        (v_lo, w_lo), (v_hi, w_hi) = self._bounds
        end = flow_pose(x, y, theta, min(max(v, v_lo), v_hi), min(max(w, w_lo), w_hi), self.env.dt, car.W, car.d)
        self._last_end, self._last_action, self._has_last = np.array([end]), np.array([[v, w]]), np.ones(1, dtype=bool)
        return np.array([v, w], dtype=np.float32)

    def __call__(self, observation):
        """``policy(obs) -> action``, as Minari's ``expert_policy`` expects."""
        return self.predict(observation)[0]

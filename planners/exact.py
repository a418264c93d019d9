"""Exact free-space optimal times and paths between poses.

With no obstacles the rear axle is a unicycle of turning radius ``1 / W``, so the time-optimal
box and Reeds-Shepp cars follow Reeds-Shepp paths of the rear-axle poses, and the Dubins car
follows Dubins paths; time equals length at unit speed.
"""

from __future__ import annotations

import numpy as np

from . import reeds_shepp
from .car import Car

_LETTER_OMEGA = {1: 1.0, 2: 0.0, 3: -1.0}  # left, straight, right


def _relative(car: Car, start, goal) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Goal's rear-axle pose in the start's rear-axle frame, scaled to unit turning radius."""
    start = np.asarray(start, dtype=float)
    goal = np.asarray(goal, dtype=float)
    sx, sy = car.rear_axle(start[..., 0], start[..., 1], start[..., 2])
    gx, gy = car.rear_axle(goal[..., 0], goal[..., 1], goal[..., 2])
    c, s = np.cos(start[..., 2]), np.sin(start[..., 2])
    dx, dy = gx - sx, gy - sy
    x = (c * dx + s * dy) * car.W
    y = (-s * dx + c * dy) * car.W
    phi = goal[..., 2] - start[..., 2]
    return np.broadcast_arrays(x, y, phi)


def free_space_time(car: Car, start, goal) -> np.ndarray:
    """Optimal time from ``start`` to ``goal`` with no obstacles and no walls.

    ``start`` and ``goal`` are poses ``(x, y, theta)`` broadcast over leading axes.
    """
    x, y, phi = _relative(car, start, goal)
    shape = x.shape
    flat = [np.ascontiguousarray(a, dtype=float).ravel() for a in (x, y, phi)]
    fn = reeds_shepp.dubins_lengths if car.controls == "dubins" else reeds_shepp.reeds_shepp_lengths
    return (fn(*flat) / car.W).reshape(shape)


def free_space_path(car: Car, start, goal) -> np.ndarray:
    """The optimal free-space manoeuvre as rows ``(v, omega, duration)``, zero-length rows dropped."""
    x, y, phi = (float(a) for a in _relative(car, start, goal))
    if car.controls == "dubins":
        _, word, seg = reeds_shepp.dubins_path(x, y, phi)
        letters = reeds_shepp.DUBINS_WORDS[word]
    else:
        _, word, seg = reeds_shepp.reeds_shepp_path(x, y, phi)
        letters = reeds_shepp.RS_WORDS[word]
    rows = []
    for letter, length in zip(letters, seg):
        if letter == 0 or abs(length) < 1e-12:
            continue
        v = 1.0 if length > 0 else -1.0
        rows.append((v, v * _LETTER_OMEGA[int(letter)], abs(length) / car.W))
    return np.array(rows, dtype=float).reshape(-1, 3)


def flow_rows(car: Car, state, rows, dt: float):
    """Integrate piecewise-constant controls ``(v, omega, duration)`` exactly, sampled every ``dt``.

    Returns ``(states, controls, steps)``: the state after each step, the control of each step
    and its duration (each row is split into equal steps of at most ``dt``).
    """
    states, controls, steps = [], [], []
    s = np.asarray(state, dtype=float)
    for v, w, duration in rows:
        n = max(1, int(np.ceil(duration / dt - 1e-9)))
        h = duration / n
        for _ in range(n):
            s = car.flow(s, (v, w), h)
            states.append(s)
            controls.append((v, w))
            steps.append(h)
    return np.array(states).reshape(-1, 3), np.array(controls).reshape(-1, 2), np.array(steps)


def free_space_states(car: Car, start, goal, dt: float = 0.01) -> np.ndarray:
    """States along the optimal free-space path at most ``dt`` apart, ``start`` first, ``goal`` last."""
    s = np.asarray(start, dtype=float).reshape(3)
    out = [s[None]]
    for v, w, duration in free_space_path(car, s, goal):
        t = np.linspace(0.0, duration, max(2, int(np.ceil(duration / dt)) + 1))[1:]
        seg = car.flow(s, (v, w), t)
        out.append(seg)
        s = seg[-1]
    return np.concatenate(out)

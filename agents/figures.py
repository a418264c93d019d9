"""The paper's figures, regenerated from the solver: ``hjcar figures --out DIR``.

Each function draws one figure, saves it and returns the numbers it shows, so that the README
and the tests can quote them.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from hjenv.maps import builtin_maps
from planners import Car, Goal, Grid, ValueFunction, free_space_time, solve

GOAL = (0.5, 0.5, 0.0)
# the paper's three starts (blue, green, pink), shared by the free and obstacle maps
PAPER_STARTS = builtin_maps()["free"].starts
COLOURS = {"blue": "#1f4fd8", "green": "#1a9641", "pink": "#e7298a"}


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def draw_car(ax, car: Car, pose, colour: str, label: str | None = None, alpha: float = 1.0) -> None:
    """The footprint with two headlights at the front, as in the paper's figures."""
    from matplotlib.patches import Circle, Polygon

    ax.add_patch(Polygon(car.footprint_at(*pose), closed=True, facecolor=colour, edgecolor="black", lw=0.6, alpha=alpha, zorder=4))
    x, y, th = pose
    front = 0.85 * car.vertices[:, 0].max()
    half = 0.6 * car.vertices[:, 1].max()
    for side in (-half, half):
        p = (x + math.cos(th) * front - math.sin(th) * side, y + math.sin(th) * front + math.cos(th) * side)
        ax.add_patch(Circle(p, 0.012, color="gold", zorder=5, alpha=alpha))
    if label:
        ax.annotate(label, (x, y), xytext=(6, 6), textcoords="offset points", fontsize=9, zorder=6)


def draw_obstacles(ax, obstacles) -> None:
    """Obstacles in black, their holes (free space) left open."""
    from matplotlib.patches import PathPatch
    from matplotlib.path import Path as MplPath

    for o in obstacles:
        rings = [np.asarray(o.exterior.coords)] + [np.asarray(h.coords) for h in o.interiors]
        codes = [np.r_[MplPath.MOVETO, np.full(len(r) - 2, MplPath.LINETO), MplPath.CLOSEPOLY] for r in rings]
        ax.add_patch(PathPatch(MplPath(np.concatenate(rings), np.concatenate(codes)), facecolor="black", lw=0, zorder=2))


def _frame(ax, workspace, title: str) -> None:
    x0, x1, y0, y1 = workspace.bounds
    draw_obstacles(ax, workspace.obstacles)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.set_title(title)


def map_value(vf: ValueFunction, starts: dict, path) -> dict:
    """A solved map: the least time-to-go over headings at each position, the obstacles, the
    goal and the optimal paths from ``starts`` (name -> pose). Written to ``path`` (PNG)."""
    plt = _plt()
    x0, x1, y0, y1 = vf.workspace.bounds
    fig, ax = plt.subplots(figsize=(6.5, 6.5 * (y1 - y0) / (x1 - x0) + 0.6))
    u = np.asarray(vf.values).min(axis=2)  # inf where no heading is reachable
    u[~np.isfinite(u)] = np.nan  # drawn blank
    image = ax.imshow(u.T, origin="lower", extent=(*vf.grid.xlim, *vf.grid.ylim), cmap="viridis", zorder=1)
    fig.colorbar(image, ax=ax, shrink=0.8, label="least time-to-go over headings")
    _frame(ax, vf.workspace, "")
    draw_car(ax, vf.car, vf.goal.pose, "#1a9641", "goal")
    reached = {}
    for (name, start), colour in zip(starts.items(), ["#e7298a", "#1f4fd8", "#ff7f00", "#ffffff"] * 8):
        if not vf.problem.admissible(*start):
            continue
        r = vf.rollout(start)
        ax.plot(r.states[:, 0], r.states[:, 1], color=colour, lw=1.8, zorder=3)
        draw_car(ax, vf.car, start, colour, name)
        reached[name] = {"reached": bool(r.reached), "time": r.time, "kinks": r.kinks}
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return reached


def free_space(shape=(101, 101, 72), quiet: bool = True) -> ValueFunction:
    return solve(Car(), Grid(shape), goal=GOAL, quiet=quiet)


def isosurface(vf: ValueFunction, out: Path, level: float = 1.0) -> dict:
    """The isosurface u = level in (x, y, theta), by marching cubes."""
    from skimage.measure import marching_cubes

    plt = _plt()
    u = np.where(np.isfinite(vf.values), vf.values, 10.0)
    u = np.concatenate([u, u[:, :, :1]], axis=2)  # close the periodic heading
    dx, dy, dt = vf.grid.spacing
    verts, faces, _, _ = marching_cubes(u, level=level, spacing=(dx, dy, dt))
    verts += (vf.grid.xlim[0], vf.grid.ylim[0], 0.0)
    fig = plt.figure(figsize=(6, 5))
    ax = fig.add_subplot(projection="3d")
    ax.plot_trisurf(verts[:, 0], verts[:, 1], faces, verts[:, 2], cmap="viridis", lw=0, alpha=0.9)
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.set_zlabel("θ")
    ax.set_title(f"u(x, y, θ) = {level:g}, goal {GOAL}")
    fig.savefig(out / "isosurface.png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    return {"vertices": int(len(verts)), "faces": int(len(faces))}


def contour(vf: ValueFunction, out: Path) -> dict:
    """u(x, y, 0) with the goal as a red dot; checks u(x, 1/2, 0) = |x - 1/2| on the goal line."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(5.5, 5))
    X, Y = np.meshgrid(vf.grid.x, vf.grid.y, indexing="ij")
    cs = ax.contour(X, Y, vf.values[:, :, 0], levels=np.arange(0.25, 3.0, 0.25), cmap="viridis")
    ax.clabel(cs, fontsize=7)
    ax.plot(*GOAL[:2], "o", color="red", ms=8)
    ax.set_aspect("equal")
    ax.set_title("u(x, y, 0)")
    fig.savefig(out / "contour.png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    x = vf.grid.x[(vf.grid.x > -0.5) & (vf.grid.x < 0.8)]
    return {"goal_line_max_error": float(np.max(np.abs(vf.time_to_go(x, 0.5, 0.0) - np.abs(x - 0.5))))}


def three_paths(vf: ValueFunction, out: Path, name: str) -> dict:
    """Optimal paths from the paper's three starts, cars drawn along them."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(5.5, 5.5))
    _frame(ax, vf.workspace, "three optimal paths" + (" with obstacles" if vf.workspace.obstacles else ""))
    numbers = {}
    for colour, start in PAPER_STARTS.items():
        r = vf.rollout(start)
        ax.plot(r.states[:, 0], r.states[:, 1], color=COLOURS[colour], lw=1.2, zorder=3)
        for k in np.linspace(0, len(r.states) - 1, 6).astype(int):
            draw_car(ax, vf.car, r.states[k], COLOURS[colour], alpha=0.85)
        ax.annotate("start", start[:2], xytext=(-10, -14), textcoords="offset points", fontsize=8)
        entry = {"reached": r.reached, "time": r.time, "u_start": float(vf.time_to_go(*start)), "kinks": r.kinks}
        if not vf.workspace.obstacles:
            entry["reeds_shepp"] = float(free_space_time(vf.car, np.array(start), np.array(GOAL)))
        numbers[colour] = entry
    draw_car(ax, vf.car, GOAL, "white", label="goal")
    fig.savefig(out / f"{name}.png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    return numbers


def numbered_manoeuvre(vf: ValueFunction, start, out: Path, name: str, title: str) -> dict:
    """The car at the start, at each kink and at the end, numbered."""
    plt = _plt()
    r = vf.rollout(start)
    fig, ax = plt.subplots(figsize=(5.5, 5.5))
    _frame(ax, vf.workspace, title)
    ax.plot(r.states[:, 0], r.states[:, 1], color="gray", lw=1, zorder=3)
    marks = [0, *r.kink_indices().tolist(), len(r.states) - 1]
    for n, k in enumerate(marks, 1):
        draw_car(ax, vf.car, r.states[k], "#1f4fd8", label=str(n), alpha=0.8)
    pad = 0.25
    xs, ys = r.states[:, 0], r.states[:, 1]
    x0, x1, y0, y1 = vf.workspace.bounds
    ax.set_xlim(max(x0, xs.min() - pad), min(x1, xs.max() + pad))
    ax.set_ylim(max(y0, ys.min() - pad), min(y1, ys.max() + pad))
    fig.savefig(out / f"{name}.png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    return {"reached": r.reached, "collided": r.collided, "time": r.time, "u_start": float(vf.time_to_go(*start)), "kinks": r.kinks}


def running_cost_of(rollout, energy_weight: float) -> float:
    """The integral of ``lambda + (1 - lambda) E(v, omega)`` along a rollout (``m = I = 1``)."""
    from planners import running_cost

    return float(np.sum(np.diff(rollout.times) * running_cost(rollout.controls, energy_weight)))


def energy_tradeoff(out: Path, start=PAPER_STARTS["blue"], lambdas=(1.0, 0.5, 0.1), shape=(101, 101, 72)) -> dict:
    """Paths for the running cost ``lambda + (1 - lambda)(v^2 + omega^2) / 2`` (the paper's future
    work), solved with the finer control set ``box_fine``; the goal is the env's target set."""
    from planners import Goal

    plt = _plt()
    goal = Goal(*GOAL, position_tol=0.02, heading_tol=0.1)
    fig, ax = plt.subplots(figsize=(5.5, 5.5))
    numbers = {}
    for lam, colour in zip(lambdas, ("#1f4fd8", "#1a9641", "#e7298a")):
        vf = solve(Car(controls="box_fine"), Grid(shape), goal=goal, energy_weight=1.0 - lam, quiet=True)
        r = vf.rollout(start)
        ax.plot(r.states[:, 0], r.states[:, 1], color=colour, label=f"λ = {lam:g}: time {r.time:.2f}, mean |v| {np.abs(r.controls[:, 0]).mean():.2f}")
        numbers[f"lambda={lam:g}"] = {
            "reached": r.reached, "time": r.time, "cost": running_cost_of(r, 1.0 - lam),
            "u_start": float(vf.time_to_go(*start)), "mean_speed": float(np.abs(r.controls[:, 0]).mean()),
        }
    draw_car(ax, Car(), start, "white", label="start")
    draw_car(ax, Car(), GOAL, "white", label="goal")
    ax.set_aspect("equal")
    ax.set_xlim(-1, 1)
    ax.set_ylim(-1, 1)
    ax.legend(fontsize=8, loc="lower right")
    ax.set_title("time-energy trade-off")
    fig.savefig(out / "energy_tradeoff.png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    return numbers


def expert_gif(out: Path, env_id: str = "HJCar-v0", seed: int = 0) -> dict:
    """An expert episode in the environment as an animated GIF."""
    import gymnasium as gym
    import imageio

    from .expert import HJExpert

    env = gym.make(env_id, render_mode="rgb_array")
    expert = HJExpert(env)
    obs, info = env.reset(seed=seed, options={"start": PAPER_STARTS["blue"], "goal_index": 0})
    frames = [env.render()]
    done = False
    while not done:
        obs, _, terminated, truncated, info = env.step(expert.predict(obs)[0])
        frames.append(env.render())
        done = terminated or truncated
    imageio.mimsave(out / "expert.gif", frames[::2], duration=0.04, loop=0)
    env.close()
    return {"steps": len(frames) - 1, "success": bool(info["is_success"]), "optimal_time": info["optimal_time"]}


def make_all(out: Path, quiet: bool = True) -> dict:
    """Every figure into ``out``; returns (and writes ``numbers.json`` with) what they show."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    vf = free_space(quiet=quiet)
    obstacles = builtin_maps()["obstacles"]
    vf_obs = solve(Car(), obstacles.grid(), goal=GOAL, workspace=obstacles.workspace(), quiet=quiet, **obstacles.solver)
    narrow = builtin_maps()["narrow_spot"]
    # the env's goal set, as the tests check it
    narrow_goal = Goal(*narrow.goals[0], position_tol=0.02, heading_tol=0.1)
    vf_narrow = solve(Car(), narrow.grid(), goal=narrow_goal, workspace=narrow.workspace(), quiet=quiet, **narrow.solver)
    car = Car()
    numbers = {
        "solve": {"free": vf.info.to_dict() | {"residuals": None}},
        "isosurface": isosurface(vf, out),
        "contour": contour(vf, out),
        "three_paths": three_paths(vf, out, "three_paths"),
        "three_paths_obstacles": three_paths(vf_obs, out, "three_paths_obstacles"),
        "parallel_parking": numbered_manoeuvre(
            vf, (GOAL[0] + 2 * car.d, GOAL[1] + 3 * car.R, GOAL[2]), out, "parallel_parking", "parallel parking (free space)"
        ),
        "narrow_spot": numbered_manoeuvre(vf_narrow, narrow.starts["aisle"], out, "narrow_spot", "narrow spot: 0.1 wide, car 0.08"),
        "energy_tradeoff": energy_tradeoff(out),
        "expert_gif": expert_gif(out),
    }
    numbers["solve"]["obstacles"] = {"iterations": vf_obs.info.iterations, "seconds": vf_obs.info.seconds}
    numbers["solve"]["narrow_spot"] = {"iterations": vf_narrow.info.iterations, "seconds": vf_narrow.info.seconds}
    (out / "numbers.json").write_text(json.dumps(numbers, indent=1, default=float))
    return numbers

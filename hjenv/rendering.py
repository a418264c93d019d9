"""pygame drawing of the car, its goal, the obstacles and (optionally) the time-to-go field."""

from __future__ import annotations

import math
import os

import numpy as np

SIZE = 600


class Renderer:
    def __init__(self, env, human: bool = False, size: int = SIZE):
        if not human:
            os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
        import pygame

        self.pygame = pygame
        self.env = env
        self.human = human
        x0, x1, y0, y1 = env.workspace.bounds
        self.scale = size / max(x1 - x0, y1 - y0)
        self.origin = (x0, y1)
        # the longer side is ``size`` pixels; the frame keeps the map's aspect
        self.extent = (int(round((x1 - x0) * self.scale)), int(round((y1 - y0) * self.scale)))
        if human:
            pygame.display.init()
            self.window = pygame.display.set_mode(self.extent)
            pygame.display.set_caption("HJCar")
            self.clock = pygame.time.Clock()
        self.surface = pygame.Surface(self.extent)
        self._field_cache: dict[int, object] = {}

    def to_screen(self, points) -> list[tuple[float, float]]:
        p = np.asarray(points, dtype=float).reshape(-1, 2)
        sx = (p[:, 0] - self.origin[0]) * self.scale
        sy = (self.origin[1] - p[:, 1]) * self.scale
        return list(zip(sx.tolist(), sy.tolist()))

    def _field(self):
        """u at the grid heading nearest the car's, as a surface (cached per heading slice)."""
        from matplotlib import colormaps

        vf = self.env.value_function()
        k = int(round((self.env._state[2] % (2 * math.pi)) / vf.grid.spacing[2])) % vf.grid.shape[2]
        key = (id(vf), k)
        if key not in self._field_cache:
            u = np.asarray(vf.values[:, :, k], dtype=float)
            finite = np.isfinite(u)
            top = u[finite].max() if finite.any() else 1.0
            rgb = (colormaps["viridis"](np.where(finite, u / top, 0.0))[..., :3] * 255).astype(np.uint8)
            rgb[~finite] = (40, 40, 40)
            img = self.pygame.surfarray.make_surface(rgb[:, ::-1])  # (x, y) with y up
            self._field_cache[key] = self.pygame.transform.smoothscale(img, self.extent)
        return self._field_cache[key]

    def car_polygon(self, pose, colour, width=0):
        pg = self.pygame
        corners = self.env.car.footprint_at(*pose)
        pg.draw.polygon(self.surface, colour, self.to_screen(corners), width)

    def headlights(self, pose):
        """Two lamps at the front corners show the heading, as in the paper's figures."""
        car = self.env.car
        xs = car.vertices[:, 0]
        front = xs.max() * 0.85
        half = car.vertices[:, 1].max() * 0.6
        x, y, th = pose
        c, s = math.cos(th), math.sin(th)
        for side in (-half, half):
            p = (x + c * front - s * side, y + s * front + c * side)
            self.pygame.draw.circle(self.surface, (255, 220, 0), self.to_screen(p)[0], max(2, int(0.012 * self.scale)))

    def draw(self):
        pg = self.pygame
        env = self.env
        self.surface.fill((255, 255, 255))
        if env.render_field:
            self.surface.blit(self._field(), (0, 0))
        for o in env.map.obstacles:
            pg.draw.polygon(self.surface, (0, 0, 0), self.to_screen(o.exterior.coords))
            for hole in o.interiors:  # free space inside an obstacle
                pg.draw.polygon(self.surface, (255, 255, 255), self.to_screen(hole.coords))
        pg.draw.rect(self.surface, (90, 90, 90), pg.Rect(0, 0, *self.extent), 4)
        self.car_polygon(env.goal.pose, (0, 170, 0), 2)
        if len(env._trail) > 1:
            pg.draw.lines(self.surface, (80, 120, 255), False, self.to_screen(env._trail), 2)
        self.car_polygon(env._state, (30, 60, 220))
        self.headlights(env._state)
        if self.human:
            self.window.blit(self.surface, (0, 0))
            pg.event.pump()
            pg.display.flip()
            self.clock.tick(env.metadata["render_fps"])
            return None
        return np.transpose(pg.surfarray.array3d(self.surface), (1, 0, 2)).copy()

    def close(self):
        if self.human:
            self.pygame.display.quit()

"""A uniform grid over a rectangular workspace times the periodic heading."""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

# Bytes per node a solve holds at its peak: the value function and its working copy
# (float64), the admissibility and fixed-node masks, and the slice masks while they are built.
BYTES_PER_NODE = 8 + 8 + 1 + 1 + 8


def available_memory() -> int:
    """Physical memory available to this process in bytes (best effort)."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return 8 << 30


@dataclass(frozen=True)
class Grid:
    """Nodes ``x_i, y_j`` spanning ``xlim x ylim`` (ends included) and ``theta_k = 2 pi k / nt``.

    Parameters
    ----------
    shape : (nx, ny, nt)
        Number of nodes along x, y and theta (theta is periodic: ``theta_nt = theta_0``).
    xlim, ylim : (lo, hi)
        Extent of the workspace.
    """

    shape: tuple[int, int, int] = (101, 101, 72)
    xlim: tuple[float, float] = (-1.0, 1.0)
    ylim: tuple[float, float] = (-1.0, 1.0)

    def __post_init__(self) -> None:
        shape = tuple(int(n) for n in self.shape)
        if len(shape) != 3 or any(n != m for n, m in zip(shape, self.shape)):
            raise ValueError(f"Grid.shape must be three integers (nx, ny, nt), got {self.shape!r}")
        if min(shape[:2]) < 3 or shape[2] < 4:
            raise ValueError(f"Grid.shape needs nx, ny >= 3 and nt >= 4, got {shape!r}")
        for name in ("xlim", "ylim"):
            lo, hi = (float(v) for v in getattr(self, name))
            if not (np.isfinite(lo) and np.isfinite(hi) and hi > lo):
                raise ValueError(f"Grid.{name} must be finite with lo < hi, got {getattr(self, name)!r}")
            object.__setattr__(self, name, (lo, hi))
        object.__setattr__(self, "shape", shape)

    @property
    def size(self) -> int:
        return int(np.prod(self.shape))

    @property
    def spacing(self) -> tuple[float, float, float]:
        """``(dx, dy, dtheta)``."""
        nx, ny, nt = self.shape
        return (
            (self.xlim[1] - self.xlim[0]) / (nx - 1),
            (self.ylim[1] - self.ylim[0]) / (ny - 1),
            2 * np.pi / nt,
        )

    @property
    def x(self) -> np.ndarray:
        return np.linspace(*self.xlim, self.shape[0])

    @property
    def y(self) -> np.ndarray:
        return np.linspace(*self.ylim, self.shape[1])

    @property
    def theta(self) -> np.ndarray:
        return 2 * np.pi * np.arange(self.shape[2]) / self.shape[2]

    def nodes(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Coordinates of every node, each of shape ``self.shape``."""
        return np.meshgrid(self.x, self.y, self.theta, indexing="ij")

    def nearest(self, x, y, theta) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Indices of the node nearest each pose (theta wrapped)."""
        dx, dy, dt = self.spacing
        i = np.clip(np.rint((np.asarray(x) - self.xlim[0]) / dx), 0, self.shape[0] - 1).astype(int)
        j = np.clip(np.rint((np.asarray(y) - self.ylim[0]) / dy), 0, self.shape[1] - 1).astype(int)
        k = np.rint(np.asarray(theta) / dt).astype(int) % self.shape[2]
        return i, j, k

    def contains(self, x, y) -> np.ndarray:
        """Whether ``(x, y)`` lies inside the grid's extent."""
        x, y = np.asarray(x), np.asarray(y)
        return (x >= self.xlim[0]) & (x <= self.xlim[1]) & (y >= self.ylim[0]) & (y <= self.ylim[1])

    def memory_bytes(self) -> int:
        """Estimated peak memory of a solve on this grid."""
        return self.size * BYTES_PER_NODE

    def check_memory(self, limit: int | None = None) -> None:
        """Raise ``ValueError`` before allocating a grid that would not fit in memory."""
        need = self.memory_bytes()
        limit = int(0.8 * available_memory()) if limit is None else int(limit)
        if need > limit:
            raise ValueError(
                f"Grid.shape={self.shape} needs about {need / 2**30:.1f} GiB for a solve, more than "
                f"the {limit / 2**30:.1f} GiB allowed; use fewer nodes"
            )

    def to_dict(self) -> dict:
        return {"shape": list(self.shape), "xlim": list(self.xlim), "ylim": list(self.ylim)}

"""What a solve did: its scheme and parameters, passes, residuals and timings."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class SolveInfo:
    """What a solve did.

    ``seed_horizon``: free-space times up to this were checked for a collision-free path and,
    where clear, taken as exact; ``seeded``: how many nodes that gave. ``factor_horizon``: the
    semi-Lagrangian scheme interpolated ``u - u0`` (``u0`` the free-space time) at the nodes not
    seeded where ``u0`` is at most this; ``factored``: how many. ``strict_from``: the pass
    from which the semi-Lagrangian scheme was strict (see :class:`planners.semi_lagrangian.SemiLagrangian`).
    ``hop_horizon``: nodes not seeded took clear paths of up to this to the seeded nodes next
    to obstacles (:mod:`planners.hops`, within ``seed_seconds``); ``hopped``: how many it lowered.
    """

    scheme: str
    tol: float
    iterations: int
    converged: bool
    residuals: tuple[float, ...]
    seconds: float
    mask_seconds: float
    threads: int
    seed_horizon: float
    tau: float
    node_updates: int = 0
    seeded: int = 0
    seed_seconds: float = 0.0
    strict_from: int | None = None
    factor_horizon: float = 0.0
    factored: int = 0
    factor_seconds: float = 0.0
    hop_horizon: float = 0.0
    hopped: int = 0
    extra: dict = field(default_factory=dict)

    @property
    def ns_per_node_update(self) -> float:
        return 1e9 * (self.seconds - self.mask_seconds - self.seed_seconds - self.factor_seconds) / max(self.node_updates, 1)

    def to_dict(self) -> dict:
        return {
            "scheme": self.scheme,
            "tol": self.tol,
            "iterations": self.iterations,
            "converged": self.converged,
            "residuals": list(self.residuals),
            "seconds": self.seconds,
            "mask_seconds": self.mask_seconds,
            "threads": self.threads,
            "seed_horizon": self.seed_horizon,
            "tau": self.tau,
            "node_updates": self.node_updates,
            "seeded": self.seeded,
            "seed_seconds": self.seed_seconds,
            "strict_from": self.strict_from,
            "factor_horizon": self.factor_horizon,
            "factored": self.factored,
            "factor_seconds": self.factor_seconds,
            "hop_horizon": self.hop_horizon,
            "hopped": self.hopped,
            "extra": dict(self.extra),
        }

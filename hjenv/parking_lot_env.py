"""HJCarParkingLot-v0: park in the free space of a seeded parking lot, seen through range rays."""

from __future__ import annotations

import numpy as np
from gymnasium.utils import seeding

from .car_env import HJCarEnv
from .parking_lot import TEST_SEEDS, TRAIN_SEEDS, parking_lot


class HJCarParkingLotEnv(HJCarEnv):
    """
    ## Description

    :class:`HJCarEnv` on the family of parking lots of :func:`hjenv.parking_lot.parking_lot`:
    rows of parked cars of varied sizes and gaps, kerbs, two aisles round an island, and one
    free space (a perpendicular bay or a kerbside gap) as the goal. ``map_seed`` picks the lot,
    or a range of lots from which each reset draws one, so a policy can be trained on some lots
    and tested on others. Each lot's value function is solved on first use and cached (solve a
    range ahead of time with ``hjcar solve-many --family parking-lot --seeds 0:100``).

    ## Action Space

    As :class:`HJCarEnv`.

    ## Observation Space

    As :class:`HJCarEnv`, with ``n_rays`` (default 16) range readings, so that a policy sees the
    parked cars of a lot it has not met.

    ## Rewards

    As :class:`HJCarEnv`.

    ## Starting State

    As :class:`HJCarEnv`, on the lot of this episode. ``reset(options={"map_seed": s})`` drives
    on lot ``s`` (any seed ``>= 0``).

    ## Episode End

    As :class:`HJCarEnv`. ``info["map_seed"]`` names the lot.

    ## Arguments

    ``gym.make("HJCarParkingLot-v0", map_seed=0, n_rays=16, **kwargs)``

    * ``map_seed``: one lot (an integer ``>= 0``), or a sequence such as ``range(0, 1000)`` from
      which each reset draws one with ``self.np_random``. The training lots are
      ``TRAIN_SEEDS = range(0, 1000)``, the held-out ones ``TEST_SEEDS = range(1000, 1100)``
      (``hjenv.parking_lot``).
    * the other arguments of :class:`HJCarEnv` but ``map``; the lots' grid is ``129 x 97 x 72``
      on ``1.6 x 1.2`` (1.25 cm cells).
    """

    TRAIN_SEEDS = TRAIN_SEEDS
    TEST_SEEDS = TEST_SEEDS

    def __init__(self, map_seed=0, n_rays: int = 16, **kwargs):
        if "map" in kwargs:
            raise TypeError("HJCarParkingLot-v0 makes its own maps: pass map_seed, not map")
        if isinstance(map_seed, (int, np.integer)) and not isinstance(map_seed, bool):
            self.map_seeds = (int(map_seed),)
        else:
            try:
                self.map_seeds = tuple(int(s) for s in map_seed)
            except (TypeError, ValueError):
                raise ValueError(f"map_seed must be an integer >= 0 or a sequence of them, got {map_seed!r}") from None
            if not self.map_seeds:
                raise ValueError("map_seed must not be an empty sequence")
        for s in self.map_seeds:
            if s < 0:
                raise ValueError(f"map_seed must be an integer >= 0 or a sequence of them, got {s!r} in {map_seed!r}")
        self.map_seed = self.map_seeds[0]
        super().__init__(map=parking_lot(self.map_seed), n_rays=n_rays, **kwargs)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if seed is not None:  # seed the draw of the lot as the rest of the episode
            self._np_random, self._np_random_seed = seeding.np_random(seed)
        options = dict(options or {})
        if "map_seed" in options:
            lot = options.pop("map_seed")
            if isinstance(lot, bool) or not isinstance(lot, (int, np.integer)) or lot < 0:
                raise ValueError(f"options['map_seed'] must be an integer >= 0, got {lot!r}")
        elif len(self.map_seeds) > 1:
            lot = self.map_seeds[int(self.np_random.integers(len(self.map_seeds)))]
        else:
            lot = self.map_seed
        if int(lot) != self.map_seed:
            self.map_seed = int(lot)
            self.use_map(parking_lot(self.map_seed))
        return super().reset(options=options)

    def _info(self, success: bool, collision: bool) -> dict:
        return {**super()._info(success, collision), "map_seed": self.map_seed}

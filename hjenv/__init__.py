"""HJCar Gymnasium environments: the car of the paper, exact collisions, exact time-to-go.

``import hjenv`` registers the ids below (idempotently); ``gym.make("hjenv:HJCar-v0")`` works
without importing first. Every id takes ``map=`` (a built-in name, a map file, an occupancy grid
YAML, a dict or a :class:`Map`; see :mod:`hjenv.maps`) and ``level=`` (``"reach"``, ``"near"``,
``"park"`` or the default ``"precise"``; see :mod:`hjenv.levels`).

=========================== ============================================
id                          map
=========================== ============================================
``HJCar-v0``                ``obstacles``: the three-path obstacle course
``HJCarFree-v0``            ``free``: free space
``HJCarParallelParking-v0`` ``parallel_parking``: kerbside slot between two parked cars
``HJCarNarrowSpot-v0``      ``narrow_spot``: a spot 0.1 wide off a dead-end aisle (the real footprint)
``HJCarPocket-v0``          ``pocket``: a pocket 0.1 wide for a car 0.08 wide, open towards it
``HJCarGoal-v0``            goal-conditioned obstacle course (HER)
``HJCarParkingLot-v0``      a seeded family of parking lots (``map_seed=``)
=========================== ============================================
"""

from gymnasium.envs.registration import register, registry

from .car_env import HJCarEnv
from .goal_env import HJCarGoalEnv
from .levels import LEVELS, Level
from .maps import Map, builtin_maps, load_map
from .parking_lot import parking_lot
from .parking_lot_env import HJCarParkingLotEnv

MAX_EPISODE_STEPS = 400

ENV_IDS = {
    "HJCar-v0": ("hjenv.car_env:HJCarEnv", "obstacles"),
    "HJCarFree-v0": ("hjenv.car_env:HJCarEnv", "free"),
    "HJCarParallelParking-v0": ("hjenv.car_env:HJCarEnv", "parallel_parking"),
    "HJCarNarrowSpot-v0": ("hjenv.car_env:HJCarEnv", "narrow_spot"),
    "HJCarPocket-v0": ("hjenv.car_env:HJCarEnv", "pocket"),
    "HJCarGoal-v0": ("hjenv.goal_env:HJCarGoalEnv", "obstacles"),
    "HJCarParkingLot-v0": ("hjenv.parking_lot_env:HJCarParkingLotEnv", None),
}

for _id, (_entry, _map) in ENV_IDS.items():
    if _id not in registry:
        register(id=_id, entry_point=_entry, max_episode_steps=MAX_EPISODE_STEPS, kwargs={} if _map is None else {"map": _map})

__all__ = ["ENV_IDS", "HJCarEnv", "HJCarGoalEnv", "HJCarParkingLotEnv", "LEVELS", "Level", "MAX_EPISODE_STEPS", "Map",
           "builtin_maps", "load_map", "parking_lot"]

"""HJCar Gymnasium environments: the car of the paper, pymunk collision, exact time-to-go.

``import hjenv`` registers the ids below (idempotently); ``gym.make("hjenv:HJCar-v0")`` works
without importing first.

=========================== ============================================
id                          scenario
=========================== ============================================
``HJCar-v0``                the three-path obstacle course
``HJCarFree-v0``            free space
``HJCarParallelParking-v0`` kerbside slot between two parked cars
``HJCarNarrowSpot-v0``      pocket 0.1 wide for a car 0.08 wide
``HJCarGoal-v0``            goal-conditioned obstacle course (HER)
=========================== ============================================
"""

from gymnasium.envs.registration import register, registry

from .car_env import HJCarEnv
from .goal_env import HJCarGoalEnv
from .scenarios import SCENARIOS, Scenario, get_scenario

MAX_EPISODE_STEPS = 400

ENV_IDS = {
    "HJCar-v0": ("hjenv.car_env:HJCarEnv", "obstacles"),
    "HJCarFree-v0": ("hjenv.car_env:HJCarEnv", "free"),
    "HJCarParallelParking-v0": ("hjenv.car_env:HJCarEnv", "parallel_parking"),
    "HJCarNarrowSpot-v0": ("hjenv.car_env:HJCarEnv", "narrow_spot"),
    "HJCarGoal-v0": ("hjenv.goal_env:HJCarGoalEnv", "obstacles"),
}

for _id, (_entry, _scenario) in ENV_IDS.items():
    if _id not in registry:
        register(id=_id, entry_point=_entry, max_episode_steps=MAX_EPISODE_STEPS, kwargs={"scenario": _scenario})

__all__ = ["ENV_IDS", "HJCarEnv", "HJCarGoalEnv", "SCENARIOS", "Scenario", "get_scenario"]

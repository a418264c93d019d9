"""Time-optimal paths of rectangular nonholonomic cars by Hamilton-Jacobi-Bellman sweeping.

>>> from planners import Car, Grid, Workspace, solve
>>> vf = solve(Car(), Grid((101, 101, 72)), goal=(0.5, 0.5, 0.0))
>>> vf.time_to_go(0.0, 0.5, 0.0)  # about 0.5
"""

from .car import CONTROL_SETS, Car, running_cost
from .exact import flow_rows, free_space_path, free_space_states, free_space_time
from .geometry import CONTACT
from .goal import Goal, wrap_angle
from .grid import Grid
from .problem import Problem
from .solve_info import SolveInfo
from .solver import SCHEMES, SOLVER_VERSION, UnconvergedWarning, solve
from .value_function import Rollout, ValueFunction
from .workspace import Workspace

__all__ = [
    "CONTACT",
    "CONTROL_SETS",
    "Car",
    "Goal",
    "Grid",
    "Problem",
    "Rollout",
    "SCHEMES",
    "SOLVER_VERSION",
    "SolveInfo",
    "UnconvergedWarning",
    "ValueFunction",
    "Workspace",
    "flow_rows",
    "free_space_path",
    "free_space_states",
    "free_space_time",
    "running_cost",
    "solve",
    "wrap_angle",
]

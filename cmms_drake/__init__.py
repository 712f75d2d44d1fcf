"""cmms_drake: time-optimal trajectories for cooperative multi-manipulator systems on Drake.

An implementation of S. B. Moon and S. Ahmad, "Time-Optimal Trajectories for
Cooperative Multi-Manipulator Systems": exact path-acceleration bounds from a
linear program (LPP, Sec. 3) and the optimal load distribution (OLD, Sec. 4).
"""

from cmms_drake.bounds import AccelerationBounds, CmmsProblem, acceleration_bounds
from cmms_drake.dynamics import DynamicsCoefficients, PathDynamics
from cmms_drake.errors import (CmmsError, DiscretizationError, InfeasibleError, SwitchingError,
                               UnreachableError)
from cmms_drake.model import CmmsModel, add_cmms_model, build_plant
from cmms_drake.path import ObjectPath, PathPoint, StraightLinePath
from cmms_drake.scenario import Scenario, paper_scenario

__all__ = [
    "AccelerationBounds", "CmmsError", "CmmsModel", "CmmsProblem", "DiscretizationError",
    "DynamicsCoefficients", "InfeasibleError", "ObjectPath", "PathDynamics", "PathPoint", "Scenario",
    "StraightLinePath", "SwitchingError", "UnreachableError", "acceleration_bounds", "add_cmms_model",
    "build_plant", "paper_scenario",
]

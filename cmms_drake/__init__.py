"""cmms_drake: time-optimal trajectories for cooperative multi-manipulator systems on Drake.

An implementation of S. B. Moon and S. Ahmad, "Time-Optimal Trajectories for
Cooperative Multi-Manipulator Systems": exact path-acceleration bounds from a
linear program (LPP, Sec. 3) and the optimal load distribution (OLD, Sec. 4),
for K arms from any Drake model carrying one object along a path in SE(3).
"""

from cmms_drake.bounds import AccelerationBounds, CmmsProblem, acceleration_bounds
from cmms_drake.dynamics import DynamicsCoefficients, PathDynamics
from cmms_drake.errors import (CmmsError, DiscretizationError, InfeasibleError, SwitchingError,
                               UnreachableError)
from cmms_drake.examples import paper_pair, three_planar_arms, ur5_pair
from cmms_drake.model import CmmsModel, JointLimits, add_cmms_model, build_plant, joint_limits
from cmms_drake.path import ObjectPath, PathPoint, StraightLinePath
from cmms_drake.pose_path import LinearPosePath, PiecewisePosePath, PlanarPosePath, PosePath, PosePoint
from cmms_drake.robots import MissingExtraError
from cmms_drake.scenario import Scenario, paper_scenario
from cmms_drake.system import FROM_MODEL, Arm, CarriedObject, CooperativeSystem
from cmms_drake.planning import plan
from cmms_drake.simulation import build_simulation, simulate
from cmms_drake.systems import CmmsPlanner
from cmms_drake.trajectories import Plan
from cmms_drake.verification import PlanCheck, check_plan
from cmms_drake.sweeps import sweep
from cmms_drake import plots

__all__ = [
    "AccelerationBounds", "Arm", "CarriedObject", "CmmsError", "CmmsModel", "CmmsPlanner", "CmmsProblem",
    "CooperativeSystem", "DiscretizationError", "DynamicsCoefficients", "FROM_MODEL", "InfeasibleError",
    "JointLimits", "LinearPosePath", "MissingExtraError", "ObjectPath", "PathDynamics", "PathPoint",
    "PiecewisePosePath", "Plan", "PlanCheck", "PlanarPosePath", "PosePath", "PosePoint", "Scenario",
    "StraightLinePath", "SwitchingError", "UnreachableError", "acceleration_bounds", "add_cmms_model",
    "build_plant", "build_simulation", "check_plan", "joint_limits", "paper_pair", "paper_scenario", "plan",
    "plots", "simulate", "sweep", "three_planar_arms", "ur5_pair",
]

"""The fixed-split baseline through Drake's own ``Toppra`` (an independent route).

With alpha = 1 (arm 1 carries the whole object) or alpha = 0 (arm 2 does) the
problem is a torque-limited TOPP of a tree: the bar is welded to the carrying
arm's tip (REFERENCE.md Sec. 3) and Drake's ``Toppra`` parameterizes the joint
path of both arms. Its traversal time must match ``plan(..., "fixed", alpha=)``.
"""

import time
from typing import NamedTuple

import numpy as np
from pydrake.multibody.optimization import Toppra, ToppraDiscretization
from pydrake.trajectories import PiecewisePolynomial

from cmms_drake.bounds import CmmsProblem
from cmms_drake.errors import CmmsError, InfeasibleError
from cmms_drake.model import build_plant

#: Samples of the joint path spline handed to Toppra (exact q and q' at each).
PATH_SAMPLES = 1001


class ToppraResult(NamedTuple):
    """Drake Toppra's traversal time (s), its solve time (s) and s(t) (PiecewisePolynomial)."""

    traversal_time: float
    solve_time: float
    s_trajectory: PiecewisePolynomial


def welded_joint_path(scenario, carrier, problem=None):
    """The welded plant's model and the joint path of both arms as a CubicHermite spline in s."""
    problem = problem or CmmsProblem(scenario)
    model = build_plant(scenario, weld_object_to=carrier)
    s = np.linspace(0.0, 1.0, PATH_SAMPLES)
    joints = problem.dynamics.joint_path.evaluate_many(s)
    q, dq = np.zeros((6, s.size)), np.zeros((6, s.size))
    for arm in range(2):
        index = model.arm_velocity_indices(arm)
        q[index], dq[index] = joints.q[:, arm].T, joints.dq[:, arm].T
    return model, PiecewisePolynomial.CubicHermite(s, q, dq)


class DrakeToppraBaseline:
    """Drake's Toppra on the welded plant for alpha = 0 or 1 (built once, solved on demand).

    Args:
        scenario: a :class:`~cmms_drake.scenario.Scenario`.
        alpha: 1 (arm 1 carries the bar) or 0 (arm 2 does).
    """

    def __init__(self, scenario, alpha, problem=None):
        if alpha not in (0, 1):
            raise CmmsError(f"Drake's Toppra baseline needs alpha = 0 or 1 (one arm carries), got {alpha!r}")
        self.scenario = scenario
        self.model, self.path = welded_joint_path(scenario, 0 if alpha == 1 else 1, problem)
        self.limits = scenario.torque_limits_array.ravel()

    def solve(self, gridpoints, discretization="interpolation"):
        """:class:`ToppraResult` on ``gridpoints``; raises InfeasibleError if Toppra finds none."""
        kind = {"interpolation": ToppraDiscretization.kInterpolation,
                "collocation": ToppraDiscretization.kCollocation}[discretization]
        started = time.perf_counter()
        toppra = Toppra(self.path, self.model.plant, np.asarray(gridpoints, dtype=float))
        toppra.AddJointTorqueLimit(-self.limits, self.limits, kind)
        s_trajectory = toppra.SolvePathParameterization()
        solve_time = time.perf_counter() - started
        if s_trajectory is None:
            raise InfeasibleError("Drake's Toppra found no parameterization of the welded problem")
        return ToppraResult(float(s_trajectory.end_time()), solve_time, s_trajectory)

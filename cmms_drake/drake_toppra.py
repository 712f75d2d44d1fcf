"""The fixed-split baseline through Drake's own ``Toppra`` (an independent route).

When one arm carries the whole object (two arms: alpha = 1 for arm 1, alpha = 0
for arm 2; K arms: shares such as (0, 1, 0)) the problem is a torque-limited
TOPP of a tree: the object is welded to the carrying arm's end-effector frame
at its grasp and Drake's ``Toppra`` parameterizes the joint path of all arms.
Its traversal time must match ``plan(..., "fixed", alpha=)``.
"""

import time
from typing import NamedTuple

import numpy as np
from pydrake.multibody.optimization import Toppra, ToppraDiscretization
from pydrake.trajectories import PiecewisePolynomial

from cmms_drake.bounds import CmmsProblem, check_alpha
from cmms_drake.errors import CmmsError, InfeasibleError, plain
from cmms_drake.model import build_plant
from cmms_drake.system import as_system

#: Samples of the joint path spline handed to Toppra (exact q and q' at each).
PATH_SAMPLES = 1001


class ToppraResult(NamedTuple):
    """Drake Toppra's traversal time (s), its solve time (s) and s(t) (PiecewisePolynomial)."""

    traversal_time: float
    solve_time: float
    s_trajectory: PiecewisePolynomial


def welded_joint_path(scenario, carrier, problem=None):
    """The welded plant's model and the joint path of all arms as a CubicHermite spline in s."""
    problem = problem or CmmsProblem(scenario)
    model = build_plant(problem.system, weld_object_to=carrier)
    s = np.linspace(0.0, 1.0, PATH_SAMPLES)
    joints = problem.dynamics.joint_path.evaluate_many(s)
    n = model.plant.num_positions()
    q, dq = np.zeros((n, s.size)), np.zeros((n, s.size))
    for arm, rows in enumerate(problem.dynamics.slices):
        index = model.arm_velocity_indices(arm)
        q[index], dq[index] = joints.q[:, rows].T, joints.dq[:, rows].T
    return model, PiecewisePolynomial.CubicHermite(s, q, dq)


def carrier_arm(alpha, num_arms):
    """The arm that carries the whole object under the split ``alpha``, or the package's error."""
    try:
        shares = check_alpha(alpha, num_arms)
    except CmmsError:
        shares = ()
    if sorted(shares) != [0.0] * (num_arms - 1) + [1.0]:
        what = "alpha = 0 or 1" if num_arms == 2 else "shares with one 1 and zeros"
        raise CmmsError(f"Drake's Toppra baseline needs {what} (one arm carries), got {plain(alpha)}")
    return shares.index(1.0)


def _reordered(values, order):
    """``values`` (n,) in the planner's joint order, placed at ``order`` (n,) of the welded plant."""
    result = np.empty(len(values))
    result[order] = values
    return result


class DrakeToppraBaseline:
    """Drake's Toppra on the welded plant of a one-arm split (built once, solved on demand), with
    the system's torque limits and its joint velocity and acceleration limits where it has any.

    Args:
        scenario: a :class:`~cmms_drake.system.CooperativeSystem` or a paper Scenario.
        alpha: two arms: 1 (arm 1 carries the object) or 0 (arm 2 does); K arms: the
            shares, one 1 and zeros.
        problem: the system's :class:`~cmms_drake.bounds.CmmsProblem` to reuse.
    """

    def __init__(self, scenario, alpha, problem=None):
        problem = problem or CmmsProblem(scenario)
        self.scenario = scenario
        carrier = carrier_arm(alpha, problem.system.num_arms)
        self.model, self.path = welded_joint_path(scenario, carrier, problem)
        # The welded plant's velocity order is its own; each limit follows its arm's joints.
        order = np.concatenate([self.model.arm_velocity_indices(arm) for arm in range(len(problem.dynamics.slices))])
        self.limits, self.velocity_limits, self.acceleration_limits = (
            _reordered(values, order) for values in (problem.torque_limits, *problem.kinematic_limits))

    def solve(self, gridpoints, discretization="interpolation"):
        """:class:`ToppraResult` on ``gridpoints``; raises InfeasibleError if Toppra finds none."""
        kind = {"interpolation": ToppraDiscretization.kInterpolation,
                "collocation": ToppraDiscretization.kCollocation}[discretization]
        started = time.perf_counter()
        toppra = Toppra(self.path, self.model.plant, np.asarray(gridpoints, dtype=float))
        toppra.AddJointTorqueLimit(-self.limits, self.limits, kind)
        if np.isfinite(self.velocity_limits).any():
            toppra.AddJointVelocityLimit(-self.velocity_limits, self.velocity_limits)
        if np.isfinite(self.acceleration_limits).any():
            toppra.AddJointAccelerationLimit(-self.acceleration_limits, self.acceleration_limits, kind)
        s_trajectory = toppra.SolvePathParameterization()
        solve_time = time.perf_counter() - started
        if s_trajectory is None:
            raise InfeasibleError("Drake's Toppra found no parameterization of the welded problem")
        return ToppraResult(float(s_trajectory.end_time()), solve_time, s_trajectory)

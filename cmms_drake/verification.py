"""Independent checks of a :class:`~cmms_drake.trajectories.Plan` by Drake's inverse dynamics.

Along the plan's own s(t), sampled ``resolution`` times per stage, the joint
motion q(s(t)) gives v and vdot; ``CalcInverseDynamics`` of the plant of all
arms with the free object gives each arm's torque without the grasp and the
wrench P the object needs. The plan's wrench trajectory then gives the joint torques
tau_i = ID_i + J_i^T F_i, checked against the limits, and sum_i F_i against P.
"""

from typing import NamedTuple

import numpy as np
from pydrake.multibody.tree import MultibodyForces

from cmms_drake.errors import check_count
from cmms_drake.kinematic_limits import kinematic_ratios


class PlanCheck(NamedTuple):
    """Result of :func:`check_plan`.

    Attributes:
        times: sample times, shape (M,), s.
        torques: recomputed joint torques, shape (M, n), N m.
        torque_ratio: max over samples and joints of |tau| / limit (<= 1 within limits).
        worst_joint: (arm, joint), counted from 1, where the ratio is largest.
        worst_s: s where the ratio is largest.
        wrench_error: max |sum_i F_i - P| over samples, relative to max |P|.
    """

    times: np.ndarray
    torques: np.ndarray
    torque_ratio: float
    worst_joint: tuple
    wrench_error: float
    worst_s: float = None
    velocity_ratio: float = 0.0
    acceleration_ratio: float = 0.0
    worst_velocity_joint: tuple = None
    worst_acceleration_joint: tuple = None


def check_plan(plan, resolution=10):
    """Recompute the plan's torques by inverse dynamics at ``resolution`` samples a stage."""
    resolution = check_count(resolution, 1, "resolution must be a whole number of samples a stage >= 1")
    dynamics = plan.problem.dynamics
    plant = dynamics.plant
    times = np.linspace(0.0, plan.traversal_time, resolution * (plan.gridpoints.size - 1) + 1)
    s_traj = plan.s_trajectory
    s = plan.path_parameter(times)
    sdot = np.array([s_traj.EvalDerivative(t, 1)[0, 0] for t in times])
    sddot = np.array([s_traj.EvalDerivative(t, 2)[0, 0] for t in times])
    limits = plan.problem.torque_limits
    forces = MultibodyForces(plant)
    torques, errors, scale = [], [], 0.0
    arm_v, bar_v = dynamics.layout.velocity_indices(), dynamics.layout.object_velocities()  # (the plant's: built_plant)
    with dynamics.lock:
        coefficients = dynamics.evaluate_many(s)
        wrenches = [plan.wrenches.value(t).reshape(-1, 6) for t in times]
    context = plant.CreateDefaultContext()  # this check's own: threads may share the plan
    R, p, v, vdots = dynamics.motions(coefficients.s, coefficients.dq, coefficients.ddq, sdot, sddot)
    for k, c in enumerate(coefficients):
        dynamics._set_state(context, c.q, R[k], p[k], v[k])  # (arrays of motions(), checked there)
        plant.CalcForceElementsContribution(context, forces)
        generalized = plant.CalcInverseDynamics(context, vdots[k], forces)
        F = wrenches[k]
        torques.append(generalized[arm_v] + c.jacobian_transpose(F))
        P = generalized[bar_v]
        errors.append(np.abs(np.einsum("kij,kj->i", c.B, F) - P).max())
        scale = max(scale, np.abs(P).max())
    torques = np.array(torques)
    ratios = np.abs(torques) / limits
    sample, worst = np.unravel_index(np.argmax(ratios), ratios.shape)
    velocity, acceleration = kinematic_ratios(coefficients.dq, coefficients.ddq, sdot, sddot,
                                              plan.problem.kinematic_limits)
    joint = lambda r: _arm_joint(dynamics.slices, int(np.argmax(r.max(axis=0))))
    return PlanCheck(times, torques, float(ratios.max()), _arm_joint(dynamics.slices, worst),
                     float(max(errors) / scale), float(s[sample]), float(velocity.max()),
                     float(acceleration.max()), joint(velocity), joint(acceleration))


def _arm_joint(slices, index):
    """(arm, joint), counted from 1, of ``index`` in the stacked joint vector."""
    index = int(index)
    arm = next(k for k, part in enumerate(slices) if part.start <= index < part.stop)
    return arm + 1, index - slices[arm].start + 1

"""Drake systems: the planner as a ``LeafSystem`` that others compose into diagrams.

:class:`CmmsPlanner` plans once (at construction, or at initialization from
its optional ``object_path`` input) and plays the plan back over time on named
output ports.
"""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import EventStatus, LeafSystem

from cmms_drake.bounds import CmmsProblem
from cmms_drake.errors import CmmsError
from cmms_drake import planning
from cmms_drake.system import as_system


class HeldPlan:
    """A :class:`~cmms_drake.trajectories.Plan` with what holds the object after it ends.

    ``hold_torque`` (n,) holds the object at rest at s = 1 with the plan's last
    load split (LPP: the least-internal wrenches); ``final_q`` (n,) is the pose there.
    """

    def __init__(self, plan):
        self.plan = plan
        c = plan.problem.dynamics.evaluate(1.0)
        wrenches = plan.wrenches_at(c, 0.0, 0.0, plan.sddot.size - 1)
        self.hold_torque = c.arm_torques(0.0, 0.0, wrenches)
        self.final_q = c.q

    def __deepcopy__(self, memo):
        # Drake copies abstract state values; a plan is never mutated, so copies share it.
        return self

    def clip(self, t):
        return min(max(t, 0.0), self.plan.traversal_time)

    def after(self, t):
        return t >= self.plan.traversal_time


class CmmsPlanner(LeafSystem):
    """Plans a system's time-optimal traversal and outputs it over time.

    Sizes: n joints in all over K arms (the paper's pair: n = 6, K = 2).

    Output ports:
        desired_state (2 n): q then v of all arms' joints (arm 1's joints,
            then arm 2's, ...), rad and rad/s; the actuation order of the plant.
        feedforward_torque (n): the planned joint torques, N m (after the plan
            ends: the torques that hold the object at rest).
        load_share (K - 1): the shares alpha_1 .. alpha_{K-1} of the required wrench
            that arms 1 .. K - 1 carry (arm K carries the rest; two arms: alpha)
            (LPP: F_i . f / |f|^2 with f the required force, the share of it arm i's
            force carries; outside [0, 1] where the arms push against each other).
        path_state (2): s and sdot (1/s).
        desired_object_pose (abstract RigidTransform): the object's pose X_WO.

    Input port (optional):
        object_path (abstract ObjectPath or PosePath): if connected, the planner
            plans along it at initialization instead of the system's path.

    Args:
        scenario: a :class:`~cmms_drake.system.CooperativeSystem` or a paper
            :class:`~cmms_drake.scenario.Scenario`.
        method, integrator, num_gridpoints, options: as for :func:`cmms_drake.planning.plan`.
        plan: a ready :class:`~cmms_drake.trajectories.Plan` to play instead of planning.
    """

    def __init__(self, scenario, method="lpp", integrator="reachability", num_gridpoints=100,
                 plan=None, **options):
        super().__init__()
        self._scenario = scenario
        self._planning = dict(method=method, integrator=integrator, num_gridpoints=num_gridpoints, **options)
        if plan is not None and as_system(plan.scenario) is not as_system(scenario):
            raise CmmsError("CmmsPlanner was given a plan of another system than its own")
        held = HeldPlan(plan if plan is not None else planning.plan(scenario, **self._planning))
        n, K = held.final_q.size, held.plan.system.num_arms
        self._plan_index = self.DeclareAbstractState(AbstractValue.Make(held))
        self._path_port = self.DeclareAbstractInputPort("object_path", AbstractValue.Make(object()))
        self.DeclareInitializationUnrestrictedUpdateEvent(self._replan)
        self.DeclareVectorOutputPort("desired_state", 2 * n, self._calc_desired_state)
        self.DeclareVectorOutputPort("feedforward_torque", n, self._calc_feedforward)
        self.DeclareVectorOutputPort("load_share", max(K - 1, 1), self._calc_load_share)
        self.DeclareVectorOutputPort("path_state", 2, self._calc_path_state)
        self.DeclareAbstractOutputPort("desired_object_pose", lambda: AbstractValue.Make(RigidTransform()),
                                       self._calc_object_pose)

    def get_plan(self, context=None):
        """The :class:`~cmms_drake.trajectories.Plan` played (in ``context``, or the default one)."""
        if context is None:
            return self.CreateDefaultContext().get_abstract_state(self._plan_index).get_value().plan
        return self._held(context).plan

    def _held(self, context):
        return context.get_abstract_state(self._plan_index).get_value()

    def _replan(self, context, state):
        if not self._path_port.HasValue(context):
            return EventStatus.DidNothing()
        path = self._path_port.Eval(context)
        problem = CmmsProblem(self._scenario, path)
        plan = planning.plan(self._scenario, problem=problem, **self._planning)
        state.get_mutable_abstract_state(self._plan_index).set_value(HeldPlan(plan))
        return EventStatus.Succeeded()

    def _calc_desired_state(self, context, output):
        held = self._held(context)
        t = held.clip(context.get_time())
        if held.after(context.get_time()):
            output.SetFromVector(np.concatenate([held.final_q, np.zeros(held.final_q.size)]))
            return
        output.SetFromVector(np.concatenate([held.plan.positions.value(t).ravel(),
                                             held.plan.velocities.value(t).ravel()]))

    def _calc_feedforward(self, context, output):
        held = self._held(context)
        if held.after(context.get_time()):
            output.SetFromVector(held.hold_torque)
        else:
            output.SetFromVector(held.plan.torques.value(context.get_time()).ravel())

    def _calc_load_share(self, context, output):
        held = self._held(context)
        t = held.clip(context.get_time())
        shares = held.plan.shares_at(t)
        if shares is None:
            F = held.plan.wrenches.value(t).reshape(-1, 6)[:, 3:]
            total = F.sum(axis=0)
            shares = F @ total / (total @ total) if total @ total > 0 else np.full(len(F), 1.0 / len(F))
        output.SetFromVector(shares[:max(len(shares) - 1, 1)])

    def _calc_path_state(self, context, output):
        held = self._held(context)
        t = held.clip(context.get_time())
        s_trajectory = held.plan.s_trajectory
        output.SetFromVector([s_trajectory.value(t)[0, 0], s_trajectory.EvalDerivative(t, 1)[0, 0]])

    def _calc_object_pose(self, context, output):
        held = self._held(context)
        t = held.clip(context.get_time())
        s = float(held.plan.path_parameter(t)[0])
        output.set_value(held.plan.problem.dynamics.pose_path.pose(s))

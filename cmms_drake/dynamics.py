"""The dynamics of the arms and the object parameterized by s (paper eq. 5-6).

At a path point s with speed sdot and path acceleration u = sddot:

    tau_i = a_i u + b_i sdot^2 + g_i + J_i^T F_i                       (eq. 5)
    sum_i B_i F_i = H u + c_v sdot^2 + c_g  ( = P, the required wrench)  (eq. 6)

with a_i = D_i q_i', b_i = D_i q_i'' + q_i' C_i q_i', g_i = G_i. All come from
the Drake plant: ``CalcMassMatrix``, ``CalcBiasTerm``,
``CalcGravityGeneralizedForces`` and ``CalcJacobianSpatialVelocity``.

Wrenches are 6-vectors in Drake's SpatialForce order [moment; force],
expressed in the world frame (the paper writes [force; moment]). With rigid
contact (B_i = I) F_i is the wrench arm i applies at the object's centre of
mass and J_i is the Jacobian of the object frame rigidly attached to arm i's
tip. With soft point contact (eq. 3) F_i acts at the grasp point, J_i is the
tip's Jacobian, the moment part of F_i is zero and B_i = [[I, S_i], [0, I]]
with S_i the cross-product matrix of r_i (grasp point from the centre of mass).
"""

from typing import NamedTuple

import numpy as np
from pydrake.multibody.tree import JacobianWrtVariable

from cmms_drake.errors import CmmsError
from cmms_drake.kinematics import JointPath
from cmms_drake.model import (
    NUM_ARMS, PLANE_NORMAL, build_plant, grasp_offsets, plane_to_world, plane_vector_to_world,
    tip_to_bar)
from cmms_drake.path import ObjectPath, StraightLinePath, check_path_parameter

#: Paper's axes (x, y, z) as world vectors, rows: z is out of the paper's page.
PAPER_AXES_IN_WORLD = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], PLANE_NORMAL])


class DynamicsCoefficients(NamedTuple):
    """Coefficients of eq. (5)-(6) at one s (see the module docstring).

    Attributes:
        s: the path parameter.
        q, dq, ddq: joint path of both arms, shape (2, 3).
        a, b, g: arm terms D q', D q'' + q' C q', G, shape (2, 3), N m.
        J: end-effector Jacobians, shape (2, 6, 3) (rows [omega; v]).
        B: wrench maps of eq. (3), shape (2, 6, 6).
        H, c_v, c_g: object terms of eq. (6), each shape (6,): P = H u + c_v sdot^2 + c_g.
        path_frame: Lambda_i of eq. (8), shape (6, 6): rows (f_t, f_n, f_b,
            m_x, m_y, m_z) with forces in the path frame and moments about
            the paper's axes, acting on a wrench [m; f].
    """

    s: float
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    a: np.ndarray
    b: np.ndarray
    g: np.ndarray
    J: np.ndarray
    B: np.ndarray
    H: np.ndarray
    c_v: np.ndarray
    c_g: np.ndarray
    path_frame: np.ndarray

    def required_wrench(self, sdot, sddot):
        """P of eq. (2): the wrench the arms must apply at the centre of mass, shape (6,)."""
        return self.H * sddot + self.c_v * sdot ** 2 + self.c_g

    def arm_torques(self, sdot, sddot, wrenches):
        """tau of eq. (5) for end-effector wrenches ``wrenches`` (2, 6); shape (2, 3), N m."""
        return (self.a * sddot + self.b * sdot ** 2 + self.g
                + np.einsum("ikj,ik->ij", self.J, wrenches))


def skew(r):
    """Cross-product matrix of ``r`` (3,): skew(r) @ f = r x f."""
    return np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])


def path_frame_matrices(dp):
    """Lambda_i of eq. (8) for paper-plane tangents ``dp`` (m, 2); shape (m, 6, 6).

    Rows (f_t, f_n, f_b, m_x, m_y, m_z) act on a wrench [m; f]: the force in
    the path frame (e_t along p', e_n turned +90 deg in the plane, e_b the
    plane's normal) and the moment about the paper's axes.
    """
    norm = np.linalg.norm(dp, axis=1)
    if np.any(norm == 0.0):
        raise CmmsError("the path has no tangent where p'(s) = 0")
    e_t = dp / norm[:, None]
    matrix = np.zeros((dp.shape[0], 6, 6))
    matrix[:, 0, 3:] = np.column_stack([e_t[:, 0], np.zeros(len(e_t)), e_t[:, 1]])
    matrix[:, 1, 3:] = np.column_stack([-e_t[:, 1], np.zeros(len(e_t)), e_t[:, 0]])
    matrix[:, 2, 3:] = PLANE_NORMAL
    matrix[:, 3:, :3] = PAPER_AXES_IN_WORLD
    return matrix


class PathDynamics:
    """Evaluates :class:`DynamicsCoefficients` along a scenario's object path.

    Args:
        scenario: a :class:`~cmms_drake.scenario.Scenario`.
        path: an :class:`~cmms_drake.path.ObjectPath`; default the scenario's
            straight line.

    Raises:
        UnreachableError: the path leaves an arm's workspace (checked on a
            uniform sample of s at construction).
    """

    def __init__(self, scenario, path=None):
        self.scenario = scenario
        if path is not None and not isinstance(path, ObjectPath):
            raise CmmsError(f"path must be a cmms_drake.ObjectPath, got {type(path).__name__}")
        self.path = path or StraightLinePath(scenario.path_start, scenario.path_end)
        self.model = build_plant(scenario)
        self.plant = self.model.plant
        self.context = self.plant.CreateDefaultContext()
        geometries = [self.model.arm_geometry(i, scenario.base_positions[i]) for i in range(NUM_ARMS)]
        self.joint_path = JointPath(self.path, geometries, grasp_offsets(scenario),
                                    scenario.tip_angles, scenario.elbow_signs)
        self.joint_path.check_reachable()
        self._arm_v = [self.model.arm_velocity_indices(i) for i in range(NUM_ARMS)]
        start = self.model.bar.floating_velocities_start_in_v()
        self._bar_v = np.arange(start, start + 6)
        self._arm_index = np.array(self._arm_v)
        self._soft = scenario.contact == "soft"
        self._offsets = grasp_offsets(scenario)
        # The point of each tip frame whose Jacobian J_i is: the object's centre of
        # mass (rigid contact) or the tip itself, the grasp point (soft contact).
        self._p_TP = [np.zeros(3) if self._soft else tip_to_bar(scenario, arm).translation()
                      for arm in range(NUM_ARMS)]

    def evaluate(self, s):
        """The :class:`DynamicsCoefficients` at ``s`` in [0, 1]."""
        return self.evaluate_many([check_path_parameter(s)])[0]

    def evaluate_many(self, s):
        """A list of :class:`DynamicsCoefficients`, one per value of ``s`` (m,), in [0, 1]."""
        s = np.array([check_path_parameter(value) for value in np.atleast_1d(s)])
        points = self.path.evaluate_many(s)
        joints = self.joint_path.evaluate_many(s)
        V1, V2 = self._path_velocities(points, joints.dq, joints.ddq)
        frames = path_frame_matrices(points.dp)
        B = np.tile(np.eye(6), (NUM_ARMS, 1, 1))
        arm, bar = self._arm_index, self._bar_v
        result = []
        for k in range(s.size):
            X_WB = plane_to_world(points.p[k], points.theta[k])
            a_all, b_all, g_all, J, B_k = self._drake_terms(joints.q[k], X_WB, V1[k], V2[k], B)
            result.append(DynamicsCoefficients(
                s[k], joints.q[k], joints.dq[k], joints.ddq[k], a_all[arm], b_all[arm], g_all[arm], J, B_k,
                a_all[bar], b_all[bar], g_all[bar], frames[k]))
        return result

    def _drake_terms(self, q, X_WB, v1, v2, B):
        """M v1, M v2 + C(q, v1) v1, -tau_g (nv each), J (2, 6, 3) and B (2, 6, 6) from the plant."""
        plant, context = self.plant, self.context
        for arm in range(NUM_ARMS):
            plant.SetPositions(context, self.model.arms[arm], q[arm])
        plant.SetFloatingBaseBodyPoseInWorldFrame(context, self.model.bar, X_WB)
        plant.SetVelocities(context, v1)
        mass = plant.CalcMassMatrix(context)
        J, B = self._contact_maps(X_WB, B)
        return (mass @ v1, mass @ v2 + plant.CalcBiasTerm(context),
                -plant.CalcGravityGeneralizedForces(context), J, B)

    def set_motion(self, context, coefficients, sdot, sddot):
        """Set q and v of the motion (s, sdot, sddot) in ``context``; return vdot (nv,).

        ``coefficients`` are those of s (from :meth:`evaluate_many`); the object
        path's derivatives come from ``self.path``.
        """
        plant, c = self.plant, coefficients
        points = self.path.evaluate_many([c.s])
        V1, V2 = self._path_velocities(points, c.dq[None], c.ddq[None])
        for arm in range(NUM_ARMS):
            plant.SetPositions(context, self.model.arms[arm], c.q[arm])
        plant.SetFloatingBaseBodyPoseInWorldFrame(
            context, self.model.bar, plane_to_world(points.p[0], points.theta[0]))
        plant.SetVelocities(context, V1[0] * sdot)
        return V1[0] * sddot + V2[0] * sdot ** 2

    def _path_velocities(self, points, dq, ddq):
        """d(v)/ds and d^2(v)/ds^2 of the plant's generalized velocities, each (m, nv)."""
        m, nv = dq.shape[0], self.plant.num_velocities()
        V1, V2 = np.zeros((m, nv)), np.zeros((m, nv))
        for arm, index in enumerate(self._arm_v):
            V1[:, index], V2[:, index] = dq[:, arm], ddq[:, arm]
        for V, angle, position in ((V1, points.dtheta, points.dp), (V2, points.ddtheta, points.ddp)):
            V[:, self._bar_v[:3]] = angle[:, None] * PLANE_NORMAL
            V[:, self._bar_v[3:]] = np.column_stack([position[:, 0], np.zeros(m), position[:, 1]])
        return V1, V2

    def _contact_maps(self, X_WB, B):
        """J (2, 6, 3) and B (2, 6, 6): ``B`` itself for rigid contact, else a copy with S_i."""
        plant, context, world = self.plant, self.context, self.plant.world_frame()
        J = np.empty((NUM_ARMS, 6, 3))
        B = B.copy() if self._soft else B
        for arm, tip in enumerate(self.model.tips):
            full = plant.CalcJacobianSpatialVelocity(
                context, JacobianWrtVariable.kV, tip, self._p_TP[arm], world, world)
            J[arm] = full[:, self._arm_v[arm]]
            if self._soft:
                r = X_WB.rotation() @ plane_vector_to_world(self._offsets[arm])
                B[arm, :3, 3:] = skew(r)
        return J, B


def check_speed(sdot, s=None):
    """``sdot`` as a non-negative finite float, or the package's error."""
    try:
        value = float(sdot)
    except (TypeError, ValueError):
        raise CmmsError(f"path speed sdot must be a number, got {sdot!r}") from None
    if not np.isfinite(value) or value < 0.0:
        where = "" if s is None else f" at s = {s}"
        raise CmmsError(f"path speed sdot must be finite and >= 0{where}, got {sdot!r}")
    return value

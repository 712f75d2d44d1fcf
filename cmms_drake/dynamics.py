"""The dynamics of the arms and the object parameterized by s (paper eq. 5-6), K arms.

At a path point s with speed sdot and path acceleration u = sddot:

    tau_i = a_i u + b_i sdot^2 + g_i + J_i^T F_i                       (eq. 5)
    sum_i B_i F_i = H u + c_v sdot^2 + c_g  ( = P, the required wrench)  (eq. 6)

with a_i = D_i q_i', b_i = D_i q_i'' + q_i' C_i q_i', g_i = G_i. All come from
the Drake plant: ``CalcMassMatrix``, ``CalcBiasTerm``,
``CalcGravityGeneralizedForces`` and ``CalcJacobianSpatialVelocity``.

Joint quantities are stacked over the arms (arm 1's joints, then arm 2's, ...;
``DynamicsCoefficients.slices`` gives each arm's part). Wrenches are 6-vectors
in Drake's SpatialForce order [moment; force], expressed in the world frame
(the paper writes [force; moment]). With rigid contact (B_i = I) F_i is the
wrench arm i applies at the object's centre of mass (the origin of O) and J_i
is the Jacobian of the point of its end-effector frame E at O. With soft point
contact (eq. 3) F_i acts at E's origin, the grasp point: J_i is that point's
Jacobian, the moment part of F_i is zero and B_i = [[I, S_i], [0, I]] with S_i
the cross-product matrix of r_i (grasp point from the centre of mass).
"""

import contextlib
import threading
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from numba import njit
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.tree import JacobianWrtVariable

from cmms_drake.errors import CmmsError, check_finite, check_indices, check_shape, plain
from cmms_drake.continuation import ContinuationJointPath
from cmms_drake.kinematics import GivenArmPath, PlanarArmPath, SystemJointPath
from cmms_drake.layout import built_plant, plant_layout
from cmms_drake.path import ObjectPath, check_path_parameter, check_path_parameters
from cmms_drake.pose_path import CheckedPath, PlanarPosePath, PosePath, as_pose_path, checked_rotation
from cmms_drake.symbolic_dynamics import SymbolicCoefficients
from cmms_drake.system import as_system


class DynamicsCoefficients(NamedTuple):
    """Coefficients of eq. (5)-(6) at one s (see the module docstring); n joints in all.

    Attributes:
        s: the path parameter.
        q, dq, ddq: joint path of all arms, shape (n,).
        a, b, g: arm terms D q', D q'' + q' C q', G, shape (n,), N m.
        J: each arm's end-effector Jacobian, (K,) of shape (6, n_i) (rows [omega; v]).
        B: wrench maps of eq. (3), shape (K, 6, 6).
        H, c_v, c_g: object terms of eq. (6), each shape (6,): P = H u + c_v sdot^2 + c_g.
        path_frame: Lambda of eq. (8), shape (6, 6): rows (f_t, f_n, f_b, m_t, m_n, m_b),
            force and moment in the path frame, acting on a wrench [m; f].
        slices: each arm's slice of the joint vectors, (K,).
    """

    s: float
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    a: np.ndarray
    b: np.ndarray
    g: np.ndarray
    J: tuple
    B: np.ndarray
    H: np.ndarray
    c_v: np.ndarray
    c_g: np.ndarray
    path_frame: np.ndarray
    slices: tuple

    def required_wrench(self, sdot, sddot):
        """P of eq. (2): the wrench the arms must apply at the centre of mass, shape (6,)."""
        return required_wrench(self, sdot, sddot)

    def arm_torques(self, sdot, sddot, wrenches):
        """tau of eq. (5) for end-effector wrenches ``wrenches`` (K, 6); shape (n,), N m."""
        return arm_torques(self, sdot, sddot, wrenches)

    def jacobian_transpose(self, wrenches):
        """sum_i J_i^T F_i placed in each arm's joints: (K, 6) -> (n,)."""
        return jacobian_transpose(self, wrenches)


def required_wrench(c, sdot, sddot):
    """P of eq. (2) from coefficients ``c`` of one point (sdot, sddot numbers: shape (6,)) or
    of a :class:`CoefficientSeries` (sdot, sddot (m,): shape (m, 6))."""
    sdot, sddot = _column(sdot), _column(sddot)
    return c.H * sddot + c.c_v * sdot ** 2 + c.c_g


def arm_torques(c, sdot, sddot, wrenches):
    """tau of eq. (5), N m, for wrenches (K, 6) at one point (shape (n,)) or (m, K, 6) at the
    points of a :class:`CoefficientSeries` (shape (m, n))."""
    sdot, sddot = _column(sdot), _column(sddot)
    return c.a * sddot + c.b * sdot ** 2 + c.g + jacobian_transpose(c, wrenches)


def jacobian_transpose(c, wrenches):
    """sum_i J_i^T F_i placed in each arm's joints: (..., K, 6) -> (..., n)."""
    wrenches = np.asarray(wrenches, dtype=float)
    return np.concatenate([np.einsum("...fj,...f->...j", J, wrenches[..., arm, :]) for arm, J in enumerate(c.J)],
                          axis=-1)


def split_torque_ratios(c, index, sdot, sddot, shares, internal, limits):
    """max_j |tau_j| / limit_j of eq. (5) with the split wrenches F_i = alpha_i P + eps_i (eq. 29),
    and its joint, at M samples of the points of a :class:`CoefficientSeries` ``c``: sample k at
    point index[k] (M,), moving at sdot (1/s) and sddot (1/s^2) (M,), arm i carrying shares[k, i]
    (M, K) of P and eps_i = internal[i] (K, 6); limits (n,), N m. Each (M,); the package's error
    for indices or shapes that do not fit. One compiled pass over the samples (:func:`arm_torques`
    of :func:`required_wrench` makes a dozen arrays of the samples' wrenches and torques first)."""
    index = check_indices("index", index, len(c))
    M, K, n = index.size, len(c.J), c.a.shape[1]
    checked = [check_shape(name, values, shape) for name, values, shape in (
        ("sdot", sdot, (M,)), ("sddot", sddot, (M,)), ("shares", shares, (M, K)), ("internal", internal, (K, 6)),
        ("limits", limits, (n,)))]
    arrays = [np.ascontiguousarray(x, dtype=float)
              for x in (c.a, c.b, c.g, c.H, c.c_v, c.c_g, np.concatenate(c.J, axis=2))]
    arms = np.repeat(np.arange(K), [J_i.shape[2] for J_i in c.J])
    return _split_torque_ratios(*arrays, *checked, arms, index)


@njit(cache=True, error_model="numpy")
def _split_torque_ratios(a, b, g, H, c_v, c_g, J, sdot, sddot, shares, internal, limits, arms, index):
    """:func:`split_torque_ratios` over the series' arrays (J all arms' (m, 6, n) side by side,
    the arm of each joint ``arms`` (n,)): tau = a u + b x + g + J_i^T F_i in the order of
    :func:`arm_torques`."""
    M = sdot.size
    ratios, joints, P = np.empty(M), np.zeros(M, dtype=np.int64), np.empty(6)
    for k in range(M):
        p, u, x = index[k], sddot[k], sdot[k] * sdot[k]
        for f in range(6):
            P[f] = H[p, f] * u + c_v[p, f] * x + c_g[p, f]
        ratios[k] = -1.0
        for column in range(a.shape[1]):
            i = arms[column]
            transposed = 0.0
            for f in range(6):
                transposed += J[p, f, column] * (shares[k, i] * P[f] + internal[i, f])
            ratio = abs(a[p, column] * u + b[p, column] * x + g[p, column] + transposed) / limits[column]
            if ratio > ratios[k] or (ratio != ratio and ratios[k] == ratios[k]):  # (NaN: as np.argmax)
                ratios[k], joints[k] = ratio, column
    return ratios, joints


def _check_overflow(series):
    """Refuse a :class:`CoefficientSeries` whose terms are not finite: a path whose derivatives
    are far beyond any motion (eq. (5)-(6) square the joint rates), which would read as an
    infeasible path.

    Raises:
        CmmsError: naming the first such s and the joint rates there.
    """
    fields = ("a", "b", "g", "H", "c_v", "c_g")
    if all(np.isfinite(getattr(series, name)).all() for name in fields):
        return
    bad = np.zeros(len(series), dtype=bool)
    for name in fields:
        bad |= ~np.isfinite(getattr(series, name).reshape(len(series), -1)).all(axis=1)
    k = int(np.argmax(bad))
    largest = lambda values: f"up to {np.abs(values).max():.3g}" if np.isfinite(values).all() else "not finite"
    raise CmmsError(
        f"the dynamics of eq. (5)-(6) overflow at s = {series.s[k]:.6g}: the joint path's rates there "
        f"(|q'| {largest(series.dq[k])}, |q''| {largest(series.ddq[k])}, per unit s) are beyond floating point")


def _column(value):
    """A number, or values (m,) as a column (m, 1), to scale rows of coefficients."""
    return np.asarray(value, dtype=float)[..., None]


class CoefficientSeries(Sequence):
    """The :class:`DynamicsCoefficients` of m points, stacked: a sequence of them (built on
    indexing) whose fields are also arrays with a leading axis m, for vectorized consumers:
    ``s`` (m,); ``q``, ``dq``, ``ddq``, ``a``, ``b``, ``g`` (m, n); ``J``, each arm's (m, 6, n_i);
    ``B`` (m, K, 6, 6); ``H``, ``c_v``, ``c_g`` (m, 6); ``path_frame`` (m, 6, 6); ``slices`` as in
    DynamicsCoefficients.
    """

    _FIELDS = DynamicsCoefficients._fields[:-1]

    def __init__(self, slices, **fields):
        self.slices = slices
        for name in self._FIELDS:
            setattr(self, name, fields[name])
        self._derived = {}

    def derived(self, key, make):
        """``make()``, made once for this series and remembered under ``key`` (quantities
        derived from its points, such as a problem's circuits there; ``key`` names the problem
        too)."""
        if key not in self._derived:
            self._derived[key] = make()
        return self._derived[key]

    def made(self, key):
        """Whether :meth:`derived` has made the quantity of ``key`` for this series."""
        return key in self._derived

    def __len__(self):
        return self.s.shape[0]

    def __getitem__(self, i):
        if isinstance(i, slice):
            return self.take(np.arange(len(self))[i])
        values = {name: getattr(self, name)[i] for name in self._FIELDS if name != "J"}
        return DynamicsCoefficients(J=tuple(J[i] for J in self.J), slices=self.slices, **values)

    def take(self, index):
        """The series at the points ``index`` (k,) (repeats allowed)."""
        index = np.asarray(index, dtype=int)
        steps = np.diff(index)
        if index.size > 1 and index[0] >= 0 and steps[0] > 0 and np.all(steps == steps[0]):  # (a slice's copy is cheaper)
            rows = slice(index[0], index[-1] + 1, steps[0])
            return self._mapped(lambda values: values[rows].copy())
        return self._mapped(lambda values: values[index])

    def merged(self, others, order):
        """The points of this series, then those of each of ``others`` (a sequence of series),
        taken at ``order`` (indices into them all)."""
        return self._mapped(lambda *parts: np.concatenate(parts)[order], *others)

    def _mapped(self, function, *others):
        """The series whose every field (each arm's J too) is ``function`` of this series' and
        ``others``' fields."""
        values = {name: function(getattr(self, name), *(getattr(series, name) for series in others))
                  for name in self._FIELDS if name != "J"}
        J = tuple(function(*parts) for parts in zip(self.J, *(series.J for series in others)))
        return CoefficientSeries(self.slices, J=J, **values)

    def required_wrench(self, sdot, sddot):
        """P of eq. (2) at each point for sdot, sddot (m,): shape (m, 6)."""
        return required_wrench(self, sdot, sddot)

    def arm_torques(self, sdot, sddot, wrenches):
        """tau of eq. (5) at each point for sdot, sddot (m,) and wrenches (m, K, 6): (m, n), N m."""
        return arm_torques(self, sdot, sddot, wrenches)

    @classmethod
    def of(cls, coefficients, slices):
        """The series of a list of :class:`DynamicsCoefficients` (at least one)."""
        values = {name: np.array([getattr(c, name) for c in coefficients]) for name in cls._FIELDS if name != "J"}
        J = tuple(np.array([c.J[k] for c in coefficients]) for k in range(len(slices)))
        return cls(slices, J=J, **values)


def skew(r):
    """Cross-product matrix of ``r`` (3,): skew(r) @ f = r x f."""
    return np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])


def wrench_frames(frames):
    """Lambda of eq. (8) from path frames (m, 3, 3) (rows e_t, e_n, e_b): shape (m, 6, 6).

    Rows (f_t, f_n, f_b, m_t, m_n, m_b) act on a wrench [m; f].
    """
    return _wrench_frames(np.ascontiguousarray(frames, dtype=float))


@njit(cache=True)
def _wrench_frames(frames):
    """:func:`wrench_frames`, compiled: Lambda = [[0, E], [E, 0]] of each frame E (m, 3, 3)."""
    matrix = np.zeros((frames.shape[0], 6, 6))
    for k in range(frames.shape[0]):
        for i in range(3):
            for j in range(3):
                matrix[k, i, 3 + j] = matrix[k, 3 + i, j] = frames[k, i, j]
    return matrix


def path_frame_matrices(path, s):
    """Lambda of eq. (8) along ``path`` (a PosePath or ObjectPath) at ``s`` (m,): (m, 6, 6)."""
    path = as_pose_path(path)
    return wrench_frames(path.path_frames(path.evaluate_many(np.atleast_1d(s))))


class PathDynamics:
    """Evaluates :class:`DynamicsCoefficients` along a system's object path.

    Args:
        system: a :class:`~cmms_drake.system.CooperativeSystem` (or a paper Scenario).
        path: a :class:`~cmms_drake.pose_path.PosePath` or planar
            :class:`~cmms_drake.path.ObjectPath`; default the system's.

    Attributes:
        path: the path as given; ``pose_path`` the same as a PosePath.
        layout: the plant's :class:`~cmms_drake.layout.PlantLayout`; ``model``, ``plant`` and
            ``context`` are built on first use.

    Raises:
        UnreachableError: the path leaves an arm's workspace (checked on a
            uniform sample of s at construction).
    """

    def __init__(self, system, path=None):
        self.system = as_system(system)
        if path is not None and not isinstance(path, (ObjectPath, PosePath)):
            raise CmmsError(f"path must be a cmms_drake.ObjectPath or PosePath, got {type(path).__name__}")
        self.path = self.system.path if path is None else path
        self.pose_path = CheckedPath(as_pose_path(self.path))
        check_corners(self.pose_path)
        self.layout, self._model = plant_layout(self.system)
        self._context = None
        #: Serializes the use of ``context`` (and of a CmmsProblem's programs) across threads.
        self.lock = threading.RLock()
        self._memo, self._ahead = None, None
        self.slices = self.layout.slices
        self._soft = self.system.contact == "soft"
        # The point of each end-effector frame whose Jacobian J_i is: the object's centre
        # of mass (rigid contact) or the frame's origin, the grasp point (soft contact).
        self._p_EP = [np.zeros(3) if self._soft else arm.grasp.translation() for arm in self.system.arms]
        # The coefficients as one generated numpy function of Drake's symbolic plant (cached per
        # arm model), where its joints allow; else the plant's own calls, point by point.
        try:
            self._symbolic = SymbolicCoefficients(self.system, self.layout, self._p_EP)
        except CmmsError:
            self._symbolic = None
        self.joint_path = SystemJointPath([self._arm_path(k) for k in range(self.system.num_arms)])
        self.joint_path.check_reachable()
        self._arm_v, self._arm_q = self.layout.velocity_indices(), self.layout.position_indices()
        self._bar_v = self.layout.object_velocities()

    @property
    def model(self):
        """The system's :class:`~cmms_drake.model.CmmsModel`, built on first use (planning the
        paper's arms needs only the :attr:`layout`, a :class:`~cmms_drake.layout.PlantLayout`)."""
        if self._model is None:
            with self.lock:
                if self._model is None:
                    self._model = built_plant(self.system, self.layout)
        return self._model

    @property
    def plant(self):
        """The system's finalized MultibodyPlant (see :attr:`model`)."""
        return self.model.plant

    @property
    def context(self):
        """The plant's context this object sets its states in (hold :attr:`lock` to use it)."""
        if self._context is None:
            with self.lock:
                if self._context is None:
                    self._context = self.plant.CreateDefaultContext()
        return self._context

    def _arm_path(self, k):
        arm = self.system.arms[k]
        if arm.joint_path is not None:
            return GivenArmPath(arm.joint_path, self.plant, self.model.arms[k], self.model.tips[k], arm.grasp,
                                self.pose_path, arm.label(k))
        if arm.planar_elbow_sign is not None and isinstance(self.pose_path.path, PlanarPosePath):
            return PlanarArmPath.made(self.pose_path.path, self.layout.arm_geometry(k), arm.grasp, arm.planar_elbow_sign,
                                 arm.label(k))
        try:
            kinematics = None if self._symbolic is None else self._symbolic.arm_kinematics(k, arm.grasp)
        except CmmsError:  # (an expression without a numpy form: the plant answers, point by point)
            kinematics = None
        return ContinuationJointPath(self.plant, self.model.arms[k], self.model.tips[k], arm.grasp,
                                     self.pose_path, arm.nominal_positions, arm.label(k), kinematics=kinematics)

    def compile_generated(self):
        """Compile the generated functions of the symbolic route with numba, if it answers
        (:meth:`~cmms_drake.symbolic_dynamics.SymbolicCoefficients.compile`); see
        :meth:`~cmms_drake.bounds.CmmsProblem.compile_dynamics`."""
        if self._symbolic is not None:
            self._symbolic.compile()

    @property
    def num_joints(self):
        """n, the joints of all arms."""
        return self._arm_v.size

    def evaluate(self, s):
        """The :class:`DynamicsCoefficients` at ``s`` in [0, 1]."""
        return self.evaluate_many([check_path_parameter(s)])[0]

    def evaluate_many(self, s):
        """The :class:`CoefficientSeries` at the values of ``s`` (m,), in [0, 1]."""
        s = check_path_parameters(np.atleast_1d(s))
        with self.lock:
            if self._memo is None:
                return self._evaluate_many(s)
            known = self._known(s)
            if known is None:
                known = self._memo[s.tobytes()] = self._evaluate_many(s)
            return known

    def remembered_series(self, s):
        """The series :meth:`evaluate_many` gave for the points ``s`` (m,) themselves within
        :meth:`remembered` (with what was derived from it, as a problem's circuits there), else None."""
        s = check_path_parameters(np.atleast_1d(s))  # (as evaluate_many keys them)
        with self.lock:
            return None if self._memo is None else self._memo.get(s.tobytes())

    def evaluate_ahead(self, s):
        """Evaluate the coefficients at the values of ``s`` (m,) in one call, for the later
        :meth:`evaluate_many` of any of them within :meth:`remembered` (one call costs much less
        than two of half the points: most of it is per call)."""
        s = np.unique(check_path_parameters(np.atleast_1d(s)))
        with self.lock:
            if self._memo is not None and self._known(s) is None:
                self._ahead.append(self._evaluate_many(s))

    def _known(self, s):
        """The remembered series at ``s``: evaluated for ``s`` itself, or ahead for all its
        points; None if neither."""
        known = self._memo.get(s.tobytes())
        if known is None:
            found = self._ahead_points(s)
            if found is not None:
                known = self._memo[s.tobytes()] = found[0].take(found[1])
        return known

    def _ahead_points(self, s):
        """(a series evaluated ahead, the index (m,) of each of ``s`` in it), or None."""
        for ahead in self._ahead:
            index = np.minimum(np.searchsorted(ahead.s, s), ahead.s.size - 1)
            if np.array_equal(ahead.s[index], s):
                return ahead, index
        return None

    def joint_motion(self, s):
        """q, q' and q'' of the joint path at the values of ``s`` (m,), each (m, n): those of the
        coefficients remembered for ``s`` or evaluated ahead (:meth:`remembered`), else the joint
        path's alone (cheaper than :meth:`evaluate_many`)."""
        s = check_path_parameters(np.atleast_1d(s))
        with self.lock:
            if self._memo is not None:
                known = self._memo.get(s.tobytes())
                if known is not None:
                    return known.q, known.dq, known.ddq
                found = self._ahead_points(s)
                if found is not None:  # (three fields of the series, not a series of them all)
                    return tuple(getattr(found[0], name)[found[1]] for name in ("q", "dq", "ddq"))
            joints = self.joint_path.evaluate_many(s)
        return joints.q, joints.dq, joints.ddq

    def path_wrenches(self, s, sdot, sddot):
        """Lambda P (m, 6) of eq. (6) and (8): the wrench the object needs at the values of ``s``
        (m,) moving at ``sdot`` (1/s) and ``sddot`` (1/s^2) (each (m,)), in its path frames (rows
        f_t, f_n, f_b, m_t, m_n, m_b): what the internal-force limits bound. No joint path is
        needed where the symbolic route has the object's inertia (one compiled pass, cheaper
        than :meth:`evaluate_many`)."""
        s = check_path_parameters(np.atleast_1d(s))
        sdot, sddot = (check_finite(name, values, s.shape) for name, values in (("sdot", sdot), ("sddot", sddot)))
        if self._symbolic is None:
            c = self.evaluate_many(s)
            return np.einsum("mij,mj->mi", c.path_frame, required_wrench(c, sdot, sddot))
        points = self.pose_path.evaluate_many(s)
        return self._symbolic.path_wrenches(points.R, points.V, points.A, self.pose_path.path_frames(points),
                                            sdot, sddot)

    @contextlib.contextmanager
    def remembered(self):
        """Hold the lock, and within the block answer a repeated ``s`` of :meth:`evaluate_many`
        (or one evaluated ahead, :meth:`evaluate_ahead`) from memory (one plan's evaluations:
        its stages, its checks); forgotten after."""
        with self.lock:
            outer = self._memo, self._ahead
            if self._memo is None:
                self._memo, self._ahead = {}, []
            try:
                yield self
            finally:
                self._memo, self._ahead = outer

    def _evaluate_many(self, s):
        """The coefficients at ``s`` (m,), refused where they overflow (:func:`_check_overflow`)."""
        with np.errstate(over="ignore", invalid="ignore"):
            series = self._coefficients(s)
        _check_overflow(series)
        return series

    def _coefficients(self, s):
        points = self.pose_path.evaluate_many(s)
        joints = self.joint_path.evaluate_many(s)
        V1, V2 = self._path_velocities(points, joints.dq, joints.ddq)
        frames = wrench_frames(self.pose_path.path_frames(points))
        if self._symbolic is not None:
            c = self._symbolic.evaluate(joints.q, points.R, points.p, V1, V2)
            return CoefficientSeries(self.slices, s=s, q=joints.q, dq=joints.dq, ddq=joints.ddq, a=c.a, b=c.b,
                                     g=c.g, J=c.J, B=c.B, H=c.H, c_v=c.c_v, c_g=c.c_g, path_frame=frames)
        B = np.tile(np.eye(6), (self.system.num_arms, 1, 1))
        arm, bar = self._arm_v, self._bar_v
        result = []
        for k in range(s.size):
            X_WO = RigidTransform(RotationMatrix(points.R[k]), points.p[k])
            a_all, b_all, g_all, J, B_k = self._drake_terms(joints.q[k], X_WO, V1[k], V2[k], B)
            result.append(DynamicsCoefficients(
                s[k], joints.q[k], joints.dq[k], joints.ddq[k], a_all[arm], b_all[arm], g_all[arm], J, B_k,
                a_all[bar], b_all[bar], g_all[bar], frames[k], self.slices))
        return CoefficientSeries.of(result, self.slices)

    def _set_positions(self, context, q, X_WO):
        positions = self.plant.GetPositions(context).copy()
        positions[self._arm_q] = q
        self.plant.SetPositions(context, positions)
        self.plant.SetFloatingBaseBodyPoseInWorldFrame(context, self.model.bar, X_WO)

    def _drake_terms(self, q, X_WO, v1, v2, B):
        """M v1, M v2 + C(q, v1) v1, -tau_g (nv each), J (K of (6, n_i)) and B (K, 6, 6) from the plant."""
        plant, context = self.plant, self.context
        self._set_positions(context, q, X_WO)
        plant.SetVelocities(context, v1)
        mass = plant.CalcMassMatrix(context)
        J, B = self._contact_maps(X_WO, B)
        return (mass @ v1, mass @ v2 + plant.CalcBiasTerm(context),
                -plant.CalcGravityGeneralizedForces(context), J, B)

    def set_motion(self, context, coefficients, sdot, sddot):
        """Set q and v of the motion (s, sdot, sddot) in ``context``; return vdot (nv,).

        ``coefficients`` are those of s (from :meth:`evaluate_many`); the object
        path's derivatives come from ``self.pose_path``.
        """
        c = coefficients
        R, p, v, vdot = self.motions(np.array([c.s]), c.dq[None], c.ddq[None], np.array([sdot]), np.array([sddot]))
        self._set_state(context, c.q, R[0], p[0], v[0])
        return vdot[0]

    def motions(self, s, dq, ddq, sdot, sddot):
        """The plant's motions at m path points s (m,) with the joint path's q', q'' (m, n)
        there, moving at sdot, sddot (m,): the object's poses X_WO (R (m, 3, 3), p (m, 3), m),
        the velocities v (m, nv) and accelerations vdot (m, nv)."""
        s = check_path_parameters(np.atleast_1d(s))
        m, n = s.size, self.num_joints
        dq, ddq = (check_finite(name, value, (m, n)) for name, value in (("dq", dq), ("ddq", ddq)))
        sdot, sddot = (check_finite(name, value, (m,))[:, None] for name, value in (("sdot", sdot), ("sddot", sddot)))
        points = self.pose_path.evaluate_many(s)
        V1, V2 = self._path_velocities(points, dq, ddq)
        return points.R, points.p, V1 * sdot, V1 * sddot + V2 * sdot ** 2

    def set_state(self, context, q, R, p, v):
        """Set the arms' joints q (n,), the object's pose (R (3, 3), a rotation; p (3,), m) and
        the plant's velocities v (nv,) in ``context``."""
        q, R, p = check_finite("q", q, (self.num_joints,)), checked_rotation("R", R), check_finite("p", p, (3,))
        self._set_state(context, q, R, p, check_finite("v", v, (self.layout.num_velocities,)))

    def _set_state(self, context, q, R, p, v):
        """:meth:`set_state` of arrays known to be right (check_plan's, from :meth:`motions`)."""
        self._set_positions(context, q, RigidTransform(RotationMatrix(R), p))
        self.plant.SetVelocities(context, v)

    def _path_velocities(self, points, dq, ddq):
        """d(v)/ds and d^2(v)/ds^2 of the plant's generalized velocities, each (m, nv)."""
        m, nv = dq.shape[0], self.layout.num_velocities
        V1, V2 = np.zeros((m, nv)), np.zeros((m, nv))
        V1[:, self._arm_v], V2[:, self._arm_v] = dq, ddq
        V1[:, self._bar_v], V2[:, self._bar_v] = points.V, points.A
        return V1, V2

    def _contact_maps(self, X_WO, B):
        """J (K of (6, n_i)) and B (K, 6, 6): ``B`` itself for rigid contact, else a copy with S_i."""
        plant, context, world = self.plant, self.context, self.plant.world_frame()
        J = []
        B = B.copy() if self._soft else B
        for k, tip in enumerate(self.model.tips):
            full = plant.CalcJacobianSpatialVelocity(
                context, JacobianWrtVariable.kV, tip, self._p_EP[k], world, world)
            J.append(full[:, self._arm_v[self.slices[k]]])
            if self._soft:
                r = tip.CalcPoseInWorld(context).translation() - X_WO.translation()
                B[k, :3, 3:] = skew(r)
        return tuple(J), B


#: Samples of s on which :func:`check_corners` looks for jumps of the path's derivative.
CORNER_SAMPLES = 401


def check_corners(path, num_samples=CORNER_SAMPLES):
    """Refuse a path whose V = [w; p'] jumps (a corner): the planner would take it at full speed.

    Between samples h apart a continuous V changes by at most about h max |A|; a change of more
    than four times that (and 1e-9 of the path's own scale) is a jump, located by bisection.

    Raises:
        CmmsError: naming the s of the first corner and the size of the jump.
    """
    s = np.linspace(0.0, 1.0, num_samples)
    points = path.evaluate_many(s)
    scale = max(np.abs(points.V).max(), 1e-300)  # (V and A in units of it: their norms do not overflow)
    step = np.linalg.norm(np.diff(points.V / scale, axis=0), axis=1)
    with np.errstate(over="ignore"):  # (an A beyond floating point allows any step)
        curvature = np.linalg.norm(points.A / scale, axis=1)
    allowed = 4.0 * np.diff(s) * np.maximum(curvature[:-1], curvature[1:]) + 1e-9
    corners = np.flatnonzero(step > allowed)
    if corners.size:
        low, high = s[corners[0]], s[corners[0] + 1]
        jump = step[corners[0]]
        for _ in range(40):  # the jump stays in the half whose ends differ by most of it
            middle = 0.5 * (low + high)
            V = path.evaluate_many(np.array([low, middle, high])).V / scale
            low, high = (low, middle) if np.linalg.norm(V[1] - V[0]) > 0.5 * jump else (middle, high)
        raise CmmsError(
            f"the path's velocity V = [w; p'] jumps by {jump * scale:.3g} (of {scale:.3g}) at s = {0.5 * (low + high):.6g}: "
            "a corner, which the planner would pass at full speed; split the path there and plan "
            "each piece to rest (sdot_end=0), or smooth the corner")


def check_speed(sdot, s=None):
    """``sdot`` as a non-negative finite float, or the package's error."""
    if isinstance(sdot, bool):
        raise CmmsError(f"path speed sdot must be a number, got {plain(sdot)}")
    try:
        value = float(sdot)
    except (TypeError, ValueError):
        raise CmmsError(f"path speed sdot must be a number, got {plain(sdot)}") from None
    where = "" if s is None else f" at s = {s}"
    if not np.isfinite(value) or value < 0.0:
        raise CmmsError(f"path speed sdot must be finite and >= 0{where}, got {plain(sdot)}")
    if value > MAX_SPEED:
        raise CmmsError(f"path speed sdot must be at most {MAX_SPEED:g} 1/s{where}, got {plain(sdot)}")
    return value


#: The largest path speed the package takes, 1/s (the planners cap sdot^2 at 1e8; beyond 1e100
#: sdot^2 leaves floating point).
MAX_SPEED = 1e100

"""Joint paths q_i(s), q_i'(s), q_i''(s) of the arms from the object path: the planar closed form.

Each arm is a planar 3R chain in the paper's plane. Its tip (the end of link 3)
holds a grasp point of the object with link 3 at a fixed angle to the object,
so the tip's task (x, y, phi) follows the object path exactly; planar inverse
kinematics with the scenario's elbow sign gives q, and the task Jacobian gives
q' and q'' analytically (no finite differences).
"""

import functools
from typing import NamedTuple

import numpy as np

from numba import njit
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.trajectories import Trajectory

from cmms_drake import continuation
from cmms_drake.errors import CmmsError, UnreachableError
from cmms_drake.pose_path import PlanarPosePath

_TURN = np.array([[0.0, -1.0], [1.0, 0.0]])  # +90 deg rotation in the plane
#: |sin q2| below this is too close to a stretched or folded elbow: the joint rates would be over
#: 3e3 times the task's, and plans there pass the torque limits between any samples (a path ending
#: 1e-8 m short of full stretch, |sin q2| = 2e-4, came back 1.1 to 1e6 times over them).
SINGULAR_SIN_Q2 = 3e-4


class ArmGeometry(NamedTuple):
    """Planar geometry of one arm: base (x, y) in m, link lengths (3,) in m."""

    base: np.ndarray
    lengths: np.ndarray


class JointPathPoint(NamedTuple):
    """Joint path of all arms, stacked: q, q', q'' each shape (n,) at one s, (m, n) at m
    (rad, rad per unit s, rad per unit s^2)."""

    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray


def grasp_task(point, offset, tip_angle):
    """The tip's task (x, y, phi) and its s-derivatives for a grasp at ``offset``.

    Args:
        point: the object's :class:`~cmms_drake.path.PathPoint` at m values of
            s (p, dp, ddp of shape (m, 2); the angles of shape (m,)).
        offset: the grasp point in the object's frame, shape (2,), m.
        tip_angle: angle of link 3 relative to the object, rad.

    Returns:
        (x, dx, ddx), each shape (m, 3): position (m) and angle (rad) of the tip.
    """
    theta = np.asarray(point.theta, dtype=float)
    return _grasp_task(np.cos(theta), np.sin(theta), *(np.ascontiguousarray(x, dtype=float) for x in (
        point.p, point.dp, point.ddp, theta, point.dtheta, point.ddtheta, offset)), float(tip_angle))


@njit(cache=True, error_model="numpy")
def _grasp_task(cos, sin, p, dp, ddp, theta, dtheta, ddtheta, offset, tip_angle):
    """:func:`grasp_task` at m points from cos and sin of theta (m,): the grasp point r = R(theta)
    offset and its turn by +90 deg (what theta' moves it along), in numpy's order of operations."""
    m = cos.size
    x, dx, ddx = np.empty((m, 3)), np.empty((m, 3)), np.empty((m, 3))
    for k in range(m):
        r0 = cos[k] * offset[0] - sin[k] * offset[1]
        r1 = sin[k] * offset[0] + cos[k] * offset[1]
        r = (r0, r1)
        turned = (r0 * _TURN[0, 0] + r1 * _TURN[0, 1], r0 * _TURN[1, 0] + r1 * _TURN[1, 1])
        square = dtheta[k] * dtheta[k]
        for i in range(2):
            x[k, i] = p[k, i] + r[i]
            dx[k, i] = dp[k, i] + dtheta[k] * turned[i]
            ddx[k, i] = ddp[k, i] + ddtheta[k] * turned[i] - square * r[i]
        x[k, 2], dx[k, 2], ddx[k, 2] = tip_angle + theta[k], dtheta[k], ddtheta[k]
    return x, dx, ddx


def inverse_kinematics(geometry, elbow_sign, x, dx, ddx, s, arm):
    """Closed-form IK of a planar 3R arm with exact first and second derivatives.

    Args:
        geometry: the arm's :class:`ArmGeometry`.
        elbow_sign: +1 for q2 > 0, -1 for q2 < 0.
        x, dx, ddx: tip task (x, y, phi) and its s-derivatives, shape (m, 3).
        s: the m path parameters, for error messages; arm: the arm's name.

    Returns:
        (q, dq, ddq), each shape (m, 3).

    Raises:
        UnreachableError: a tip pose is out of reach or at a singularity (the first such s).
    """
    x, dx, ddx = (np.ascontiguousarray(values, dtype=float) for values in (x, dx, ddx))
    lengths, base = np.asarray(geometry.lengths, dtype=float), np.asarray(geometry.base, dtype=float)
    wrist, cosines = _wrist_cosines(lengths, base, x)
    q, dq, ddq, failure, k = _planar_ik(lengths, float(elbow_sign), x, dx, ddx, wrist, cosines, SINGULAR_SIN_Q2)
    if failure == _OUT_OF_REACH:
        l1, l2, _ = lengths
        raise UnreachableError(
            f"{arm} cannot reach the grasp at s = {s[k]:.6g}: its wrist at "
            f"({wrist[k, 0] + base[0]:.6g}, {wrist[k, 1] + base[1]:.6g}) m is {np.hypot(*wrist[k]):.6g} m "
            f"from the base, outside [{abs(l1 - l2):.6g}, {l1 + l2:.6g}] m")
    if failure == _SINGULAR:
        raise UnreachableError(f"{arm} is singular at s = {s[k]:.6g} (q2 = {q[k, 1]:.6g} rad)")
    return q, dq, ddq


_OUT_OF_REACH, _SINGULAR = 1, 2


@njit(cache=True, error_model="numpy")
def _wrist_cosines(lengths, base, x):
    """The wrist points relative to the base (m, 2), m, and cos q2 (m,) of a planar 3R arm
    whose tip tasks are ``x`` (m, 3); |cos q2| > 1 out of reach."""
    l1, l2, l3 = lengths[0], lengths[1], lengths[2]
    m = x.shape[0]
    wrist, cosines = np.empty((m, 2)), np.empty(m)
    for k in range(m):
        wx = x[k, 0] - l3 * np.cos(x[k, 2]) - base[0]
        wy = x[k, 1] - l3 * np.sin(x[k, 2]) - base[1]
        wrist[k, 0], wrist[k, 1] = wx, wy
        cosines[k] = (wx * wx + wy * wy - l1 ** 2 - l2 ** 2) / (2.0 * l1 * l2)
    return wrist, cosines


@njit(cache=True, error_model="numpy")
def _planar_ik(lengths, elbow_sign, x, dx, ddx, wrist, cosines, singular_sin):
    """q, q', q'' (each (m, 3)) of the tip tasks x, x', x'' (m, 3) with their wrist points and
    elbow cosines (:func:`_wrist_cosines`), and (failure, index): 0 and -1, or _OUT_OF_REACH /
    _SINGULAR at the first such sample (every sample is tested for reach before any for a
    singularity). q' = J^-1 x', q'' = J^-1 (x'' - J' q') with the task Jacobian J."""
    l1, l2, l3 = lengths[0], lengths[1], lengths[2]
    m = x.shape[0]
    q, dq, ddq = np.zeros((m, 3)), np.zeros((m, 3)), np.zeros((m, 3))
    for k in range(m):
        if not abs(cosines[k]) <= 1.0:
            return q, dq, ddq, _OUT_OF_REACH, k
    J, rhs, M = np.empty((3, 3)), np.empty(3), np.empty((3, 4))
    for k in range(m):
        q2 = elbow_sign * np.arccos(cosines[k])
        q[k, 1] = q2
        if abs(np.sin(q2)) < singular_sin:
            return q, dq, ddq, _SINGULAR, k
        q[k, 0] = np.arctan2(wrist[k, 1], wrist[k, 0]) - np.arctan2(l2 * np.sin(q2), l1 + l2 * np.cos(q2))
        q[k, 2] = x[k, 2] - q[k, 0] - q2
        a1, a2, a3 = q[k, 0], q[k, 0] + q2, q[k, 0] + q2 + q[k, 2]
        s1, s2, s3 = l1 * np.sin(a1), l2 * np.sin(a2), l3 * np.sin(a3)
        c1, c2, c3 = l1 * np.cos(a1), l2 * np.cos(a2), l3 * np.cos(a3)
        J[0, 0], J[0, 1], J[0, 2] = -(s3 + s2 + s1), -(s3 + s2), -s3  # column j sums the links >= j
        J[1, 0], J[1, 1], J[1, 2] = c3 + c2 + c1, c3 + c2, c3
        J[2, 0], J[2, 1], J[2, 2] = 1.0, 1.0, 1.0
        _solve3(J, dx[k], M, dq[k])
        r1, r2, r3 = dq[k, 0] ** 2, (dq[k, 0] + dq[k, 1]) ** 2, (dq[k, 0] + dq[k, 1] + dq[k, 2]) ** 2
        rhs[0] = ddx[k, 0] + (c1 * r1 + c2 * r2 + c3 * r3)  # x'' - J' q'
        rhs[1] = ddx[k, 1] + (s1 * r1 + s2 * r2 + s3 * r3)
        rhs[2] = ddx[k, 2]
        _solve3(J, rhs, M, ddq[k])
    return q, dq, ddq, 0, -1


@njit(cache=True, error_model="numpy")
def _solve3(A, b, M, y):
    """y (3,) := the solution of A y = b for a 3 x 3 A: Gaussian elimination with partial pivoting
    (as LAPACK's gesv), in the work array M (3, 4) (np.linalg.solve inside a compiled loop, or
    any array made per call, allocates per point)."""
    for row in range(3):
        for j in range(3):
            M[row, j] = A[row, j]
        M[row, 3] = b[row]
    for col in range(3):
        pivot = col  # the first of the largest |M[row, col]|, as np.argmax
        for row in range(col + 1, 3):
            if abs(M[row, col]) > abs(M[pivot, col]):
                pivot = row
        if pivot != col:
            for j in range(4):
                M[col, j], M[pivot, j] = M[pivot, j], M[col, j]
        for row in range(col + 1, 3):
            factor = M[row, col] / M[col, col]
            for j in range(col, 4):
                M[row, j] -= factor * M[col, j]
    for row in range(2, -1, -1):
        total = M[row, 3]
        for j in range(row + 1, 3):
            total -= M[row, j] * y[j]
        y[row] = total / M[row, row]


class PlanarArmPath:
    """q(s), q'(s), q''(s) of one planar 3R arm along a planar path, by closed-form IK.

    The arm's end-effector frame holds the object at a grasp that lies in the paper's
    plane: the grasp point ``offset`` in the object's frame and link 3's angle
    ``tip_angle`` relative to the object.

    The angles are continuous in s: the closed form's atan2 branch is unwrapped against
    a reference of ``REFERENCE_SAMPLES`` samples (the branch at s = 0 is atan2's). The
    elbow branch is fixed, so a fold or full stretch of the arm (sin q2 = 0) anywhere on
    the path, between the samples too, is an :class:`~cmms_drake.errors.UnreachableError`.

    Args:
        path: a :class:`~cmms_drake.pose_path.PlanarPosePath`.
        geometry: the arm's :class:`ArmGeometry`.
        grasp: X_EO, the object's pose in the arm's end-effector frame (``RigidTransform``).
        elbow_sign: +1 for q2 > 0, -1 for q2 < 0.
        arm: the arm's name, for messages.
    """

    REFERENCE_SAMPLES = 401
    #: Its whole path is checked when it is made (reach and singularities, between samples too).
    CHECKED_WHEN_MADE = True

    @staticmethod
    def made(path, geometry, grasp, elbow_sign, arm):
        """The arm path of these arguments, made once for the same planar path object
        (``path.planar``) and equal others (the last 64): its checks are most of its cost, and
        a sweep over payloads or limits asks for the same one each time. Arm paths are immutable."""
        if type(path) is not PlanarPosePath:  # (a subclass may answer otherwise than its planar path)
            return PlanarArmPath(path, geometry, grasp, elbow_sign, arm)
        return _planar_arm_path(path.planar, tuple(np.asarray(geometry.base, dtype=float)),
                                tuple(np.asarray(geometry.lengths, dtype=float)), tuple(grasp.GetAsMatrix4().ravel()),
                                float(elbow_sign), arm)

    def __init__(self, path, geometry, grasp, elbow_sign, arm):
        self.path, self.geometry, self.elbow_sign, self.arm = path, geometry, elbow_sign, arm
        self.offset, self.tip_angle = planar_grasp(grasp, arm)
        self._s = np.linspace(0.0, 1.0, self.REFERENCE_SAMPLES)
        margin = self._stretch(self._s)
        if np.any(margin < 0.0):
            self._raw(self._s)  # raises, naming the first unreachable sample
        self._check_singularities(margin)
        self._reference = np.unwrap(self._raw(self._s)[0], axis=0)

    def _task(self, s):
        with np.errstate(over="ignore", invalid="ignore"):  # (beyond floating point: the dynamics refuse it, naming s)
            return grasp_task(self.path.planar_points(s), self.offset, self.tip_angle)

    def _raw(self, s):
        return inverse_kinematics(self.geometry, self.elbow_sign, *self._task(s), s=s, arm=self.arm)

    def evaluate_many(self, s):
        """(q, q', q''), each shape (m, 3), at the path parameters ``s`` (m,)."""
        s = np.asarray(s, dtype=float)
        q, dq, ddq = self._raw(s)
        return _unwrapped(s, self._reference, q), dq, ddq

    def _stretch(self, s):
        """sin^2 q2 at ``s`` (m,): 0 where the arm folds or stretches, < 0 out of reach."""
        x = self._task(np.atleast_1d(s))[0]
        return 1.0 - elbow_cosine(self.geometry, x) ** 2

    def _check_singularities(self, margin):
        """The least sin^2 q2 near every local minimum of the samples' ``margin``, by grid
        refinement (:func:`_grid_minima`): below :data:`SINGULAR_SIN_Q2` squared it is an UnreachableError."""
        minima = np.flatnonzero((margin[1:-1] <= margin[:-2]) & (margin[1:-1] <= margin[2:])) + 1
        k = np.concatenate([[0, len(margin) - 1], minima])
        found = _grid_minima(self._stretch, self._s[np.maximum(k - 1, 0)], self._s[np.minimum(k + 1, len(margin) - 1)])
        for s, value in zip(*found):
            if value < SINGULAR_SIN_Q2 ** 2:
                why = ("leaves its reach" if value < 0 else "folds or stretches (sin q2 = 0)" if value < 1e-18
                       else f"comes within |sin q2| = {np.sqrt(value):.3g} of a fold or full stretch")
                raise UnreachableError(
                    f"{self.arm} {why} at s = {s:.6g} (sin^2 q2 = {value:.3g}; the planner needs |sin q2| >= "
                    f"{SINGULAR_SIN_Q2:g}; its elbow branch is fixed by planar_elbow_sign)")


@njit(cache=True, error_model="numpy")
def _unwrapped(s, reference, q):
    """The angles q (m, n) at s (m,) in [0, 1], each moved by whole turns to the nearest of the
    ``reference`` (R, n) on R uniform samples of s, interpolated linearly."""
    last = reference.shape[0] - 1
    out = np.empty_like(q)
    for k in range(s.size):
        t = min(max(s[k], 0.0), 1.0) * last
        i = min(int(t), last - 1)
        w = t - i
        for j in range(q.shape[1]):
            near = reference[i, j] + w * (reference[i + 1, j] - reference[i, j])
            out[k, j] = q[k, j] + 2.0 * np.pi * np.rint((near - q[k, j]) / (2.0 * np.pi))
    return out


@functools.lru_cache(maxsize=64)
def _planar_arm_path(planar, base, lengths, grasp, elbow_sign, arm):
    """:meth:`PlanarArmPath.made` of its arguments made hashable (X_EO as its 4 x 4 entries)."""
    return PlanarArmPath(PlanarPosePath(planar), ArmGeometry(np.array(base), np.array(lengths)),
                         RigidTransform(np.reshape(grasp, (4, 4))), elbow_sign, arm)


def elbow_cosine(geometry, x):
    """cos q2 of a planar 3R arm whose tip task is ``x`` (m, 3); |cos q2| > 1 out of reach."""
    return _wrist_cosines(np.asarray(geometry.lengths, dtype=float), np.asarray(geometry.base, dtype=float),
                          np.ascontiguousarray(x, dtype=float))[1]


def _grid_minima(f, low, high, tolerance=1e-10, points=33):
    """(x, f(x)), each (k,), at the least value of ``f`` on each [low_i, high_i] (k,), the ends
    included: each round samples every interval at ``points`` points in one call of ``f`` and
    keeps one spacing either side of its least sample, until the intervals are ``tolerance``
    wide (exact for one local minimum in each interval; 8 rounds from the reference samples'
    spacing). ``f`` maps an array of x to an array of values."""
    low, high = np.asarray(low, dtype=float), np.asarray(high, dtype=float)
    a, b = low.copy(), high.copy()
    fractions = np.linspace(0.0, 1.0, points)
    columns = np.arange(a.size)
    while np.any(b - a > tolerance):
        x = a[:, None] + (b - a)[:, None] * fractions
        best = x[columns, np.argmin(f(x.ravel()).reshape(x.shape), axis=1)]
        spacing = (b - a) / (points - 1)
        a, b = np.maximum(low, best - spacing), np.minimum(high, best + spacing)
    x = np.stack([low, high, 0.5 * (a + b)])
    values = f(x.ravel()).reshape(x.shape)
    best = np.argmin(values, axis=0)
    return x[best, columns], values[best, columns]


def planar_grasp(grasp, arm):
    """(offset (2,), tip angle) of a grasp X_EO that lies in the paper's plane, or the package's error."""
    X_OE = grasp.inverse()
    R, p = X_OE.rotation().matrix(), X_OE.translation()
    angle = float(np.arctan2(R[2, 0], R[0, 0]))
    expected = RotationMatrix.MakeYRotation(-angle).matrix()
    if abs(p[1]) > 1e-12 or not np.allclose(R, expected, atol=1e-12):
        raise CmmsError(f"{arm}: the closed-form planar IK needs a grasp in the paper's plane "
                        "(Drake's x-z plane, turned about y); give planar_elbow_sign=None to use Drake's IK")
    return np.array([p[0], p[2]]), angle


class SystemJointPath:
    """The joint paths of all arms, stacked (arm 1's joints, then arm 2's, ...), paper Sec. 2.2.

    Args:
        arm_paths: one per arm, each with ``evaluate_many(s) -> (q, q', q'')`` of shape (m, n_i).
    """

    def __init__(self, arm_paths):
        self.arm_paths = tuple(arm_paths)

    def evaluate_many(self, s):
        """q, q', q'' of all arms at the path parameters ``s`` (m,): each shape (m, n).

        Raises:
            UnreachableError: naming the first unreachable s and the arm.
        """
        s = np.atleast_1d(np.asarray(s, dtype=float))
        parts = continuation.evaluate_together(self.arm_paths, s)
        return JointPathPoint(*(np.concatenate(kind, axis=1) for kind in zip(*parts)))

    def evaluate(self, s):
        """The :class:`JointPathPoint` at one ``s``: q, q', q'' each shape (n,)."""
        return JointPathPoint(*(part[0] for part in self.evaluate_many([s])))

    def check_reachable(self, num_samples=201):
        """Raise UnreachableError at the first unreachable s of a uniform sample (ends included),
        for each arm whose path was not checked whole when it was made (``CHECKED_WHEN_MADE``)."""
        s = np.linspace(0.0, 1.0, num_samples)
        for arm in self.arm_paths:
            if not getattr(arm, "CHECKED_WHEN_MADE", False):
                arm.evaluate_many(s)


class GivenArmPath:
    """A joint path the user gives for one arm: a Drake ``Trajectory`` q(s) over s in [0, 1].

    q' and q'' are the trajectory's own derivatives. The grasp must close along it: at
    ``num_samples`` values of s the end-effector frame E must hold the object's pose,
    X_WE(q(s)) X_EO = X_WO(s), to ``CLOSURE_TOLERANCE`` (m, and rad of rotation).

    Args:
        trajectory: a ``pydrake.trajectories.Trajectory`` with n rows (the arm's joints in
            velocity order), defined at least on [0, 1], twice differentiable.
        plant, instance, frame: the finalized plant, the arm's model instance and its
            end-effector Frame E.
        grasp: X_EO (``RigidTransform``).
        path: the object's :class:`~cmms_drake.pose_path.PosePath`.
        arm: the arm's name, for messages.
    """

    CLOSURE_TOLERANCE = 1e-6

    def __init__(self, trajectory, plant, instance, frame, grasp, path, arm, num_samples=201):
        self.arm, n = arm, len(plant.GetPositionsFromArray(instance, np.zeros(plant.num_positions())))
        if not isinstance(trajectory, Trajectory) or trajectory.rows() != n or trajectory.cols() != 1:
            raise CmmsError(f"{arm}: joint_path must be a Drake Trajectory of {n} rows (its joints) in s")
        if trajectory.start_time() > 0.0 or trajectory.end_time() < 1.0:
            raise CmmsError(f"{arm}: joint_path covers s in [{trajectory.start_time():g}, "
                            f"{trajectory.end_time():g}], not [0, 1]")
        self.trajectory = trajectory
        self._derivatives = (trajectory.MakeDerivative(1), trajectory.MakeDerivative(2))
        self._check_closure(plant, instance, frame, grasp, path, np.linspace(0.0, 1.0, num_samples))

    def evaluate_many(self, s):
        """(q, q', q''), each shape (m, n), at the path parameters ``s`` (m,)."""
        s = np.asarray(s, dtype=float)
        return tuple(np.column_stack([part.value(value).ravel() for value in s]).T
                     for part in (self.trajectory, *self._derivatives))

    def _check_closure(self, plant, instance, frame, grasp, path, s):
        context = plant.CreateDefaultContext()
        points, (q, _, _) = path.evaluate_many(s), self.evaluate_many(s)
        for k, value in enumerate(s):
            plant.SetPositions(context, instance, q[k])
            held = frame.CalcPoseInWorld(context) @ grasp
            position = np.linalg.norm(held.translation() - points.p[k])
            rotation = RotationMatrix(points.R[k]).InvertAndCompose(held.rotation()).ToAngleAxis().angle()
            if not (position <= self.CLOSURE_TOLERANCE and abs(rotation) <= self.CLOSURE_TOLERANCE):
                raise UnreachableError(
                    f"{self.arm}'s joint_path does not hold the object at s = {value:.6g}: the grasp is "
                    f"{position:.3g} m and {abs(rotation):.3g} rad off (tolerance {self.CLOSURE_TOLERANCE:g})")

"""Object paths in SE(3): the pose X_WO(s) of the object frame O, s in [0, 1], with exact
first and second s-derivatives (the p'(s), p''(s) of the paper's eq. 2, generalized).

The object's spatial velocity and acceleration along a path traversed at (sdot, sddot) are

    V_WO = V(s) sdot,        A_WO = V(s) sddot + A(s) sdot^2,

with V = [w; p'] (world frame: w the angular velocity per unit s, rad; p' in m) and
A = [w'; p''] (rad and m per unit s^2). That is Drake's order for a free body's
generalized velocity [w_WB; v_WBo] expressed in the world.

:class:`LinearPosePath` is a straight line with a rotation about a constant world axis;
:class:`PlanarPosePath` embeds a paper-plane :class:`~cmms_drake.path.ObjectPath`;
:class:`PiecewisePosePath` adapts Drake's ``PiecewisePose``; a user subclasses
:class:`PosePath` and implements :meth:`PosePath.evaluate_many`, whose output
:func:`checked_points` validates.
"""

from typing import NamedTuple

import numpy as np
from numba import njit
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.trajectories import PiecewisePolynomial, PiecewisePose, PiecewiseQuaternionSlerp

from cmms_drake.errors import CmmsError, plain, real_array
from cmms_drake.path import ObjectPath, check_path_parameter, check_path_parameters, checked_path_points
from cmms_drake.plane import PLANE_NORMAL

#: How far R R^T may be from I and det R from 1 (max abs) for R to count as a rotation.
ROTATION_TOLERANCE = 1e-9


class PosePoint(NamedTuple):
    """The object's pose and its s-derivatives at m values of s (world frame).

    Attributes:
        R: rotation matrices R_WO, shape (m, 3, 3).
        p: position of O, shape (m, 3), m.
        V: [w; p'] per unit s, shape (m, 6) (rad, m).
        A: [w'; p''] per unit s^2, shape (m, 6) (rad, m).
    """

    R: np.ndarray
    p: np.ndarray
    V: np.ndarray
    A: np.ndarray


_FIELD_SHAPES = {"R": (3, 3), "p": (3,), "V": (6,), "A": (6,)}


class PosePath:
    """Base class of object paths in SE(3), s in [0, 1]; subclasses implement
    :meth:`evaluate_many`, and may override :meth:`path_frames` (eq. 8)."""

    def evaluate_many(self, s):
        """The :class:`PosePoint` at the m values ``s`` (m,)."""
        raise NotImplementedError

    def evaluate(self, s):
        """The :class:`PosePoint` at one ``s``: R (3, 3), p (3,), V (6,), A (6,)."""
        point = self.evaluate_many(np.array([check_path_parameter(s)]))
        return PosePoint(*(part[0] for part in point))

    def pose(self, s):
        """X_WO at one ``s`` as a ``RigidTransform``."""
        point = self.evaluate(s)
        return RigidTransform(RotationMatrix(point.R), point.p)

    def path_frames(self, points):
        """The path frame (e_t, e_n, e_b) of eq. (8) at ``points``: rows, shape (m, 3, 3).

        e_t is the unit tangent p'/|p'|; e_n is "up" (world +z) made orthogonal to e_t
        (world +x where the path is vertical); e_b = e_t x e_n. Where the object does not
        translate (p' = 0) the frame is the world's.
        """
        dp = points.V[:, 3:]
        norm = np.linalg.norm(dp, axis=1)
        moving = norm > 0.0
        e_t = np.where(moving[:, None], dp / np.where(moving, norm, 1.0)[:, None], [1.0, 0.0, 0.0])
        up = np.where((np.abs(e_t[:, 2]) > 1.0 - 1e-9)[:, None], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0])
        e_n = up - np.einsum("ij,ij->i", up, e_t)[:, None] * e_t
        e_n /= np.linalg.norm(e_n, axis=1)[:, None]
        frames = np.stack([e_t, e_n, np.cross(e_t, e_n)], axis=1)
        frames[~moving] = np.eye(3)
        return frames


def _axis_rotations(axis, angles):
    """The rotations by ``angles`` (m,), rad, about the unit ``axis`` (3,): shape (m, 3, 3)
    (Rodrigues' formula, in the order of Eigen's AngleAxis::toRotationMatrix)."""
    sine, cosine = np.sin(angles)[:, None] * axis, np.cos(angles)
    turned = (1.0 - cosine)[:, None] * axis
    R = np.empty((angles.size, 3, 3))
    for i in range(3):
        R[:, i, i] = turned[:, i] * axis[i] + cosine
    for i, j, k in ((0, 1, 2), (0, 2, 1), (1, 2, 0)):
        sign = 1.0 if (j - i) % 3 == 1 else -1.0  # R_ij = (1 - c) a_i a_j - sign s a_k
        product = turned[:, i] * axis[j]
        R[:, i, j], R[:, j, i] = product - sign * sine[:, k], product + sign * sine[:, k]
    return R


class LinearPosePath(PosePath):
    """p(s) = start + s (end - start) and R_WO(s) = R(axis, angle s) R_start (world axis).

    Args:
        start, end: position of O at s = 0 and s = 1, shape (3,), m.
        rotation_start: R_WO(0) (``RotationMatrix`` or (3, 3)); default identity.
        axis: the rotation axis in the world, shape (3,) (normalized here).
        angle: the rotation from s = 0 to s = 1 about ``axis``, rad.
    """

    def __init__(self, start, end, rotation_start=None, axis=(0.0, 0.0, 1.0), angle=0.0):
        self.start = _vector("start", start)
        self.end = _vector("end", end)
        self.rotation_start = checked_rotation("rotation_start",
                                               np.eye(3) if rotation_start is None else rotation_start)
        axis = _vector("axis", axis)
        if not np.linalg.norm(axis) > 0.0:
            raise CmmsError("the rotation axis of a LinearPosePath must be a non-zero vector")
        self.axis = axis / np.linalg.norm(axis)
        self.angle = float(angle)
        if not np.isfinite(self.angle):
            raise CmmsError(f"the rotation angle must be finite, got {plain(angle)}")

    def evaluate_many(self, s):
        s = np.asarray(s, dtype=float)
        m = s.size
        R = _axis_rotations(self.axis, self.angle * s.reshape(m)) @ self.rotation_start
        V = np.tile(np.concatenate([self.angle * self.axis, self.end - self.start]), (m, 1))
        return PosePoint(R, self.start + s[:, None] * (self.end - self.start), V, np.zeros((m, 6)))


class PlanarPosePath(PosePath):
    """A paper-plane :class:`~cmms_drake.path.ObjectPath` in the world (paper (x, y) is world
    (x, z), the angle turns about the plane's normal (0, -1, 0)).

    Its path frame is the paper's (eq. 8): e_t along p', e_n turned +90 degrees in the
    plane, e_b the plane's normal.
    """

    def __init__(self, planar_path):
        if not isinstance(planar_path, ObjectPath):
            raise CmmsError(f"PlanarPosePath needs a cmms_drake.ObjectPath, got {type(planar_path).__name__}")
        self.planar = planar_path
        self._last = None

    def planar_points(self, s):
        """The planar path's checked points at ``s`` (m,) (:func:`~cmms_drake.path.checked_path_points`),
        remembered for the last ``s``: the object and each arm's joint path ask for the same s in turn."""
        key = np.asarray(s, dtype=float).tobytes()
        last = self._last
        if last is not None and last[0] == key:
            return last[1]
        points = checked_path_points(self.planar, s)
        self._last = (key, points)
        return points

    def evaluate_many(self, s):
        point = self.planar_points(s)
        theta = np.asarray(point.theta, dtype=float)
        return PosePoint(*_planar_poses(np.cos(theta), np.sin(theta), *(np.ascontiguousarray(x, dtype=float) for x in (
            point.p, point.dp, point.ddp, point.dtheta, point.ddtheta))))

    def path_frames(self, points):
        frames = _planar_frames(np.ascontiguousarray(points.V))
        if frames is None:
            raise CmmsError("the path has no tangent where p'(s) = 0")
        return frames


@njit(cache=True)
def _planar_poses(cos, sin, p, dp, ddp, dtheta, ddtheta):
    """R (m, 3, 3), p, V, A (m, 3), (m, 6), (m, 6) in the world of m paper-plane points: R =
    MakeYRotation(-theta) = [[c, 0, -n], [0, 1, 0], [n, 0, c]] from cos and sin of theta (m,),
    the plane's vectors (x, y) at world (x, 0, y), the angles' rates about its normal (0, -1, 0)."""
    m = cos.size
    R, world, V, A = np.zeros((m, 3, 3)), np.empty((m, 3)), np.empty((m, 6)), np.empty((m, 6))
    normal_x, normal_y, normal_z = PLANE_NORMAL[0], PLANE_NORMAL[1], PLANE_NORMAL[2]
    for k in range(m):
        R[k, 0, 0], R[k, 0, 2], R[k, 1, 1], R[k, 2, 0], R[k, 2, 2] = cos[k], -sin[k], 1.0, sin[k], cos[k]
        V[k, 0], V[k, 1], V[k, 2] = dtheta[k] * normal_x, dtheta[k] * normal_y, dtheta[k] * normal_z
        V[k, 3], V[k, 4], V[k, 5] = dp[k, 0], 0.0, dp[k, 1]
        A[k, 0], A[k, 1], A[k, 2] = ddtheta[k] * normal_x, ddtheta[k] * normal_y, ddtheta[k] * normal_z
        A[k, 3], A[k, 4], A[k, 5] = ddp[k, 0], 0.0, ddp[k, 1]
        world[k, 0], world[k, 1], world[k, 2] = p[k, 0], 0.0, p[k, 1]
    return R, world, V, A


@njit(cache=True)
def _planar_frames(V):
    """The path frames (m, 3, 3) of a paper-plane path from its V (m, 6): rows e_t = p' / |p'|,
    e_n = (-e_t,z, 0, e_t,x) and the plane's normal; None where p' = 0 (no tangent)."""
    frames = np.zeros((V.shape[0], 3, 3))
    for k in range(V.shape[0]):
        norm = np.sqrt(V[k, 3] * V[k, 3] + V[k, 4] * V[k, 4] + V[k, 5] * V[k, 5])
        if norm == 0.0:
            return None
        for i in range(3):
            frames[k, 0, i] = V[k, 3 + i] / norm
            frames[k, 2, i] = PLANE_NORMAL[i]
        frames[k, 1, 0], frames[k, 1, 2] = -frames[k, 0, 2], frames[k, 0, 0]
    return frames


class PiecewisePosePath(PosePath):
    """Drake's ``PiecewisePose`` X_WO(t) as a path: s in [0, 1] maps onto t = t0 + s T, with
    t0 = start_time() and T = end_time() - start_time(), s.

    V(s) = T [w; v](t) and A(s) = T^2 [alpha; a](t): v, a are the position trajectory's
    derivatives (m/s, m/s^2); w, alpha are the orientation slerp's world angular velocity and
    acceleration (rad/s, rad/s^2). Slerp turns at a constant rate in each segment, so w is
    piecewise constant and alpha = 0, both exact. At a break, V and A are those of the
    segment that starts there (of the last segment at s = 1).

    Args:
        trajectory: a ``pydrake.trajectories.PiecewisePose`` with at least one segment.

    Attributes:
        position: the position trajectory, 3 x 1, m.
        orientation: the ``PiecewiseQuaternionSlerp`` of R_WO.
        start_time, duration: t0 and T, s.
    """

    def __init__(self, trajectory):
        if not isinstance(trajectory, PiecewisePose):
            raise CmmsError(f"PiecewisePosePath needs a pydrake PiecewisePose, got {type(trajectory).__name__}")
        self._adopt(trajectory.get_position_trajectory(), trajectory.get_orientation_trajectory())

    @classmethod
    def from_trajectories(cls, position, orientation):
        """The path of a 3 x 1 ``PiecewisePolynomial`` ``position`` (m) and a
        ``PiecewiseQuaternionSlerp`` ``orientation`` over the same time interval (their
        breaks may differ)."""
        path = cls.__new__(cls)
        path._adopt(position, orientation)
        return path

    def _adopt(self, position, orientation):
        interval = _interval("position", position, PiecewisePolynomial)
        if (position.rows(), position.cols()) != (3, 1):
            raise CmmsError(f"the position trajectory must be 3 x 1, got {position.rows()} x {position.cols()}")
        other = _interval("orientation", orientation, PiecewiseQuaternionSlerp)
        if interval != other:
            raise CmmsError(f"the position trajectory spans [{interval[0]!r}, {interval[1]!r}] s but the "
                            f"orientation trajectory spans [{other[0]!r}, {other[1]!r}] s; they must be equal")
        self.position, self.orientation = position.Clone(), orientation.Clone()
        self.start_time, self.duration = interval[0], interval[1] - interval[0]
        # w, v, alpha, a as trajectories in t.
        self._derivatives = [self.orientation.MakeDerivative(1), self.position.MakeDerivative(1),
                             self.orientation.MakeDerivative(2), self.position.MakeDerivative(2)]

    def evaluate_many(self, s):
        t = np.clip(self.start_time + np.asarray(s, dtype=float) * self.duration,
                    self.start_time, self.start_time + self.duration)
        R = np.array([RotationMatrix(self.orientation.orientation(time)).matrix() for time in t])
        w, v, alpha, a = (derivative.vector_values(t).T for derivative in self._derivatives)
        return PosePoint(R.reshape(t.size, 3, 3), self.position.vector_values(t).T.reshape(t.size, 3),
                         self.duration * np.column_stack([w, v]),
                         self.duration ** 2 * np.column_stack([alpha, a]))


def checked_points(path, s):
    """``path.evaluate_many(s)`` for the m values ``s`` (m,) in [0, 1], validated.

    Returns:
        a :class:`PosePoint` of float arrays R (m, 3, 3), p (m, 3), V (m, 6), A (m, 6).

    Raises:
        CmmsError: if ``evaluate_many`` raises (naming the path's class), or returns anything
            but four finite arrays of those shapes with rotation matrices R (orthonormal,
            det +1, to 1e-9); the message names the field and the first bad s.
    """
    s = check_path_parameters(s)
    name = type(path).__name__
    try:
        point = path.evaluate_many(s)
    except (CmmsError, KeyboardInterrupt):
        raise
    except BaseException as error:  # pydrake reports some failures as SystemExit.
        raise CmmsError(f"{name}.evaluate_many failed: {type(error).__name__}: {error}") from error
    if not isinstance(point, tuple) or len(point) != 4:
        raise CmmsError(f"{name}.evaluate_many must return a PosePoint (R, p, V, A), got {type(point).__name__}")
    point = PosePoint(*(_field(name, field, value, s) for field, value in zip(PosePoint._fields, point)))
    bad = _not_rotations(point.R)
    if bad.any():
        raise CmmsError(f"{name}.evaluate_many: R is not a rotation matrix (orthonormal, det +1, to "
                        f"{ROTATION_TOLERANCE:g}) at s = {s[bad.argmax()]:.6g}")
    return point


class CheckedPath(PosePath):
    """A user's :class:`PosePath` whose every evaluation is validated (:func:`checked_points`);
    a :class:`PlanarPosePath` validates its planar path's values itself and builds its rotations,
    and a :class:`LinearPosePath` builds them from its validated ends and axis (finite, rotations
    to rounding), so those two (not their subclasses, which may evaluate otherwise) are evaluated
    as they are.

    Attributes:
        path: the path it checks.
    """

    def __init__(self, path):
        self.path = path
        self._evaluate = path.evaluate_many if type(path) in (PlanarPosePath, LinearPosePath) else (
            lambda s: checked_points(path, s))

    def evaluate_many(self, s):
        return self._evaluate(s)

    def path_frames(self, points):
        return self.path.path_frames(points)


def as_pose_path(path):
    """``path`` as a :class:`PosePath` (a planar ObjectPath is embedded), or the package's error."""
    if isinstance(path, PosePath):
        return path
    if isinstance(path, ObjectPath):
        return PlanarPosePath(path)
    raise CmmsError(f"path must be a cmms_drake.PosePath or ObjectPath, got {type(path).__name__}")


def _interval(name, trajectory, kind):
    """[start, end] of a non-empty trajectory of type ``kind`` with a finite span, s."""
    if not isinstance(trajectory, kind):
        raise CmmsError(f"the {name} trajectory must be a pydrake {kind.__name__}, got {type(trajectory).__name__}")
    if trajectory.get_number_of_segments() == 0:
        raise CmmsError(f"the {name} trajectory has no segments")
    interval = (float(trajectory.start_time()), float(trajectory.end_time()))
    if not np.all(np.isfinite(interval)):
        raise CmmsError(f"the {name} trajectory must span a finite interval, got [{interval[0]!r}, {interval[1]!r}] s")
    return interval


def _field(name, field, value, s):
    """One field of ``name``'s evaluate_many output as a finite float array of its shape."""
    shape = (s.size,) + _FIELD_SHAPES[field]
    try:
        array = real_array(value)
    except (TypeError, ValueError):
        raise CmmsError(f"{name}.evaluate_many: {field} must be an array of real numbers, got "
                        f"{type(value).__name__}") from None
    if array.shape != shape:
        raise CmmsError(f"{name}.evaluate_many: {field} has shape {array.shape}, expected {shape}")
    finite = np.isfinite(array).reshape(s.size, -1).all(axis=1)
    if not finite.all():
        raise CmmsError(f"{name}.evaluate_many: {field} is not finite at s = {s[finite.argmin()]:.6g}")
    return array


def _not_rotations(R):
    """Which of the matrices ``R`` (m, 3, 3) are not rotations to ROTATION_TOLERANCE: (m,) bool."""
    orthonormal = np.abs(R @ np.swapaxes(R, 1, 2) - np.eye(3)).max(axis=(1, 2)) <= ROTATION_TOLERANCE
    return ~(orthonormal & (np.abs(np.linalg.det(R) - 1.0) <= ROTATION_TOLERANCE))


def checked_rotation(name, value):
    """A rotation (``RotationMatrix`` or (3, 3)) as a (3, 3) array, or the package's error."""
    try:
        array = np.array(value.matrix() if isinstance(value, RotationMatrix) else value, dtype=float)
    except (TypeError, ValueError):
        raise CmmsError(f"{name} must be a 3 x 3 rotation matrix, got {type(value).__name__}") from None
    if array.shape != (3, 3):
        raise CmmsError(f"{name} must be a 3 x 3 rotation matrix, got shape {array.shape}")
    if not np.all(np.isfinite(array)) or _not_rotations(array[None])[0]:
        raise CmmsError(f"{name} is not a rotation matrix (orthonormal, det +1, to {ROTATION_TOLERANCE:g})")
    return array


def _vector(name, value):
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise CmmsError(f"{name} must be 3 numbers, got {plain(value)}") from None
    if array.shape != (3,) or not np.all(np.isfinite(array)):
        raise CmmsError(f"{name} must be 3 finite numbers, got {plain(value)}")
    return array

"""Pose paths in SE(3): V and A against finite differences of the pose, R is R_WO, path
frames, and checked_points' refusals of bad user paths."""

import re

import numpy as np
import pytest
from pydrake.common.eigen_geometry import AngleAxis, Quaternion
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.trajectories import PiecewisePolynomial, PiecewisePose, PiecewiseQuaternionSlerp

from cmms_drake.errors import CmmsError
from cmms_drake.path import ObjectPath, PathPoint, StraightLinePath, check_path_parameters
from cmms_drake.plane import plane_to_world
from cmms_drake.pose_path import (LinearPosePath, PiecewisePosePath, PlanarPosePath, PosePath, PosePoint,
                                  checked_points)
from paths import TurningArc

H = 1e-5
# Interior values of s, away from the breaks of the piecewise paths below.
S = np.array([0.05, 0.2, 0.33, 0.61, 0.9])


POSES = [RigidTransform(RollPitchYaw(0.1, 0.2, 0.3), [0.0, 0.0, 0.0]),
         RigidTransform(RollPitchYaw(0.5, -0.2, 1.3), [1.0, 0.5, 0.2]),
         RigidTransform(RollPitchYaw(-0.4, 0.6, 0.1), [0.3, 1.0, 1.0])]
TIMES = [0.5, 1.5, 3.0]  # breaks at s = 0, 0.4, 1


def cubic_pose():
    return PiecewisePose.MakeCubicLinearWithEndLinearVelocity(TIMES, POSES, [0.1, 0.0, 0.0], [0.0, 0.2, 0.0])


def split_trajectories():
    """A cubic position with breaks [0, 1, 2, 3] s and a slerp with breaks [0, 2.5, 3] s
    whose second quaternion lies in the other hemisphere."""
    position = PiecewisePolynomial.CubicShapePreserving(
        [0.0, 1.0, 2.0, 3.0], np.array([[0.0, 0.3, 0.8, 1.0], [0.0, 0.4, 0.1, 0.2], [1.0, 1.2, 1.1, 0.9]]))
    q1 = RotationMatrix.MakeZRotation(2.8).ToQuaternion()
    orientation = PiecewiseQuaternionSlerp(
        [0.0, 2.5, 3.0], [Quaternion(), Quaternion(-q1.wxyz()), RollPitchYaw(0.3, 0.2, 0.1).ToQuaternion()])
    return position, orientation


PATHS = {
    "linear": lambda: LinearPosePath([0.1, 0.2, 0.3], [0.6, -0.1, 0.9], RollPitchYaw(0.2, 0.1, 0.4).ToRotationMatrix(),
                                     axis=[1.0, 2.0, 0.5], angle=1.2),
    "planar-straight": lambda: PlanarPosePath(StraightLinePath([0.2, 0.9], [0.7, 1.4], theta=0.3)),
    "planar-arc": lambda: PlanarPosePath(TurningArc(theta0=0.1)),
    "piecewise-cubic": lambda: PiecewisePosePath(cubic_pose()),
    "piecewise-linear": lambda: PiecewisePosePath(PiecewisePose.MakeLinear(TIMES, POSES)),
    "piecewise-split": lambda: PiecewisePosePath.from_trajectories(*split_trajectories()),
}


@pytest.fixture(params=sorted(PATHS))
def any_path(request):
    return PATHS[request.param]()


def angular_difference(R_plus, R_minus, h):
    """World angular velocity from central differences: log(R(s+h) R(s-h)^T) / 2h."""
    angle_axis = RotationMatrix(R_plus @ R_minus.T).ToAngleAxis()
    return angle_axis.axis() * angle_axis.angle() / (2 * h)


def velocity_difference(path, s):
    """[w; p'] at ``s`` from central differences of R(s) and p(s): shape (m, 6)."""
    plus, minus = path.evaluate_many(s + H), path.evaluate_many(s - H)
    w = [angular_difference(Rp, Rm, H) for Rp, Rm in zip(plus.R, minus.R)]
    return np.column_stack([w, (plus.p - minus.p) / (2 * H)])


def test_velocity_matches_finite_differences_of_pose(any_path):
    np.testing.assert_allclose(any_path.evaluate_many(S).V, velocity_difference(any_path, S), atol=1e-6)


def test_acceleration_matches_finite_differences_of_velocity(any_path):
    plus, minus = any_path.evaluate_many(S + H), any_path.evaluate_many(S - H)
    np.testing.assert_allclose(any_path.evaluate_many(S).A, (plus.V - minus.V) / (2 * H), atol=1e-6)


def test_evaluate_equals_row_of_evaluate_many(any_path):
    many = any_path.evaluate_many(S)
    for field, value in zip(PosePoint._fields, any_path.evaluate(S[2])):
        np.testing.assert_array_equal(value, getattr(many, field)[2], err_msg=field)


def test_path_frames_are_right_handed_with_tangent_along_dp(any_path):
    points = any_path.evaluate_many(S)
    frames = any_path.path_frames(points)
    for frame, dp in zip(frames, points.V[:, 3:]):
        np.testing.assert_allclose(frame @ frame.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(frame) == pytest.approx(1.0, abs=1e-12)
        np.testing.assert_allclose(frame[0], dp / np.linalg.norm(dp), atol=1e-12)


def test_linear_path_turns_rotation_start_about_world_axis():
    R0 = RollPitchYaw(0.2, 0.1, 0.4).ToRotationMatrix()
    path = LinearPosePath([0, 0, 0], [1, 0, 0], R0, axis=[0.0, 3.0, 4.0], angle=0.9)
    expected = AngleAxis(0.9 * 0.5, [0.0, 0.6, 0.8]).rotation() @ R0.matrix()
    np.testing.assert_allclose(path.pose(0.5).rotation().matrix(), expected, atol=1e-15)
    np.testing.assert_allclose(path.evaluate(0.0).R, R0.matrix(), atol=1e-15)
    s = np.linspace(0.0, 1.0, 7)
    expected = [AngleAxis(0.9 * value, [0.0, 0.6, 0.8]).rotation() @ R0.matrix() for value in s]
    np.testing.assert_allclose(path.evaluate_many(s).R, expected, atol=1e-15)


@pytest.mark.parametrize("R0", [2 * np.eye(3), np.diag([1.0, 1.0, -1.0]), np.full((3, 3), np.nan), np.eye(2)])
def test_linear_path_refuses_non_rotation_start(R0):
    with pytest.raises(CmmsError, match="rotation_start"):
        LinearPosePath([0, 0, 0], [1, 0, 0], R0)


@pytest.mark.parametrize("planar", [StraightLinePath([0.2, 0.9], [0.7, 1.4], theta=0.3), TurningArc(theta0=0.1)])
def test_planar_pose_is_plane_to_world(planar):
    path = PlanarPosePath(planar)
    for s in S:
        point = planar.evaluate(s)
        assert path.pose(s).IsNearlyEqualTo(plane_to_world(point.p, point.theta), 1e-15)


class _Stopping(ObjectPath):
    """A paper-plane path whose centre of mass stops at s = 0.5 and comes back: p' = 0 there."""

    def evaluate_many(self, s):
        s = np.asarray(s, dtype=float)
        zero = np.zeros(s.size)
        return PathPoint(np.stack([0.5 + s * (1.0 - s), zero + 1.0], axis=1), np.stack([1.0 - 2.0 * s, zero], axis=1),
                         np.stack([zero - 2.0, zero], axis=1), zero, zero, zero)


def test_planar_path_frames_are_refused_where_the_path_stops():
    path = PlanarPosePath(_Stopping())
    frames = path.path_frames(path.evaluate_many(np.array([0.2, 0.7])))
    np.testing.assert_array_equal(frames[:, 0], [[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]])  # e_t along p'
    np.testing.assert_array_equal(frames[:, 1], [[0.0, 0.0, 1.0], [0.0, 0.0, -1.0]])  # e_n, turned in the plane
    with pytest.raises(CmmsError, match="no tangent where p'"):
        path.path_frames(path.evaluate_many(np.array([0.2, 0.5, 0.7])))


def test_base_path_frame_uses_x_when_vertical_and_world_when_still():
    vertical = LinearPosePath([0, 0, 0], [0, 0, -2])
    np.testing.assert_array_equal(vertical.path_frames(vertical.evaluate_many(S[:1]))[0],
                                  [[0, 0, -1], [1, 0, 0], [0, -1, 0]])
    still = LinearPosePath([0, 0, 0], [0, 0, 0], angle=1.0)
    np.testing.assert_array_equal(still.path_frames(still.evaluate_many(S[:1]))[0], np.eye(3))


@pytest.mark.parametrize("s", [0.0, 0.25, 0.4, 0.7, 1.0])
def test_piecewise_pose_is_trajectory_pose_at_mapped_time(s):
    trajectory = cubic_pose()
    t = 0.5 + 2.5 * s
    assert PiecewisePosePath(trajectory).pose(s).IsNearlyEqualTo(trajectory.GetPose(t), 1e-14)


@pytest.mark.parametrize("s", [0.0, 0.25, 0.4, 0.7, 1.0])
def test_piecewise_derivatives_are_scaled_drake_derivatives(s):
    trajectory = cubic_pose()
    point = PiecewisePosePath(trajectory).evaluate(s)
    t = 0.5 + 2.5 * s
    np.testing.assert_allclose(point.V, 2.5 * trajectory.GetVelocity(t), rtol=1e-14)
    np.testing.assert_allclose(point.A, 2.5 ** 2 * trajectory.GetAcceleration(t), rtol=1e-14)


def test_piecewise_slerp_has_zero_angular_acceleration_and_jumps_at_break():
    path = PiecewisePosePath(cubic_pose())
    np.testing.assert_array_equal(path.evaluate_many(S).A[:, :3], 0.0)
    before, after = path.evaluate(0.4 - 1e-9).V[:3], path.evaluate(0.4).V[:3]
    assert np.linalg.norm(after - before) > 1.0
    np.testing.assert_allclose(path.evaluate(0.4 + 1e-9).V[:3], after, atol=1e-12)


def test_from_trajectories_pose_follows_both_trajectories():
    position, orientation = split_trajectories()
    path = PiecewisePosePath.from_trajectories(position, orientation)
    for s in [0.0, 0.5, 2.5 / 3, 1.0]:
        np.testing.assert_allclose(path.evaluate(s).p, position.value(3.0 * s).ravel(), atol=1e-15)
        np.testing.assert_allclose(path.evaluate(s).R, RotationMatrix(orientation.orientation(3.0 * s)).matrix(),
                                   atol=1e-15)


def test_from_trajectories_copies_its_inputs():
    position, orientation = split_trajectories()
    path = PiecewisePosePath.from_trajectories(position, orientation)
    before = path.evaluate(0.5).p
    position.shiftRight(1.0)
    np.testing.assert_array_equal(path.evaluate(0.5).p, before)


def test_from_trajectories_refuses_different_intervals_naming_both():
    position, _ = split_trajectories()
    orientation = PiecewiseQuaternionSlerp([0.0, 2.0], [Quaternion(), Quaternion()])
    with pytest.raises(CmmsError, match=r"position .*\[0\.0, 3\.0\] s .*orientation .*\[0\.0, 2\.0\] s"):
        PiecewisePosePath.from_trajectories(position, orientation)


def test_from_trajectories_refuses_position_of_wrong_size():
    _, orientation = split_trajectories()
    position = PiecewisePolynomial.FirstOrderHold([0.0, 3.0], np.ones((2, 2)))
    with pytest.raises(CmmsError, match="position trajectory must be 3 x 1, got 2 x 1"):
        PiecewisePosePath.from_trajectories(position, orientation)


def test_from_trajectories_refuses_wrong_types():
    position, orientation = split_trajectories()
    with pytest.raises(CmmsError, match="orientation trajectory must be a pydrake PiecewiseQuaternionSlerp"):
        PiecewisePosePath.from_trajectories(position, position)
    with pytest.raises(CmmsError, match="position trajectory must be a pydrake PiecewisePolynomial"):
        PiecewisePosePath.from_trajectories(orientation, orientation)


def test_from_trajectories_refuses_unbounded_position():
    _, orientation = split_trajectories()
    with pytest.raises(CmmsError, match="finite interval, got \\[-inf, inf\\]"):
        PiecewisePosePath.from_trajectories(PiecewisePolynomial(np.ones((3, 1))), orientation)


def test_piecewise_pose_path_refuses_empty_and_foreign_trajectories():
    with pytest.raises(CmmsError, match="no segments"):
        PiecewisePosePath(PiecewisePose())
    with pytest.raises(CmmsError, match="needs a pydrake PiecewisePose, got RigidTransform"):
        PiecewisePosePath(RigidTransform())


class Spoiled(PosePath):
    """A valid LinearPosePath's points, changed by ``spoil(point, s)`` before returning."""

    def __init__(self, spoil):
        self.good = PATHS["linear"]()
        self.spoil = spoil

    def evaluate_many(self, s):
        return self.spoil(self.good.evaluate_many(s), s)


def with_row(field, row, value):
    """A spoiler setting row ``row`` of ``field`` to ``value``."""
    def spoil(point, s):
        array = getattr(point, field).copy()
        array[row] = value
        return point._replace(**{field: array})
    return spoil


def test_checked_points_returns_the_points_of_a_good_path():
    path = PATHS["piecewise-split"]()
    point = checked_points(path, S)
    assert isinstance(point, PosePoint)
    for field, value in zip(PosePoint._fields, path.evaluate_many(S)):
        np.testing.assert_array_equal(getattr(point, field), value, err_msg=field)


def test_checked_points_converts_integer_arrays_to_float():
    def integers(point, s):
        return point._replace(V=np.ones((s.size, 6), dtype=int), A=[[0] * 6] * s.size)
    point = checked_points(Spoiled(integers), S)
    assert point.V.dtype == point.A.dtype == np.float64


@pytest.mark.parametrize("field, row", [("R", (1, 0, 2)), ("p", (2, 1)), ("V", (3, 0)), ("A", (4, 5))])
def test_checked_points_refuses_nan_naming_field_and_s(field, row):
    with pytest.raises(CmmsError, match=rf"Spoiled\.evaluate_many: {field} is not finite at s = {S[row[0]]:.6g}$"):
        checked_points(Spoiled(with_row(field, row, np.nan)), S)


@pytest.mark.parametrize("field, shape", [("R", (5, 9)), ("p", (5, 2)), ("V", (6, 6)), ("A", (5,))])
def test_checked_points_refuses_wrong_shapes(field, shape):
    def reshaped(point, s):
        return point._replace(**{field: np.zeros(shape)})
    with pytest.raises(CmmsError, match=re.escape(f"{field} has shape {shape}, expected (5, ")):
        checked_points(Spoiled(reshaped), S)


@pytest.mark.parametrize("bad", [np.diag([1.0, 1.0 + 1e-6, 1.0]), np.diag([1.0, 1.0, -1.0])])
def test_checked_points_refuses_non_rotations_naming_s(bad):
    with pytest.raises(CmmsError, match=r"R is not a rotation matrix .* at s = 0\.61$"):
        checked_points(Spoiled(with_row("R", 3, bad)), S)


def test_checked_points_accepts_rotation_within_tolerance():
    nearly = RotationMatrix.MakeXRotation(0.3).matrix() * (1.0 + 1e-11)
    checked_points(Spoiled(with_row("R", 0, nearly)), S)


def test_checked_points_wraps_user_errors_naming_class():
    def divide(point, s):
        return 1 / 0
    with pytest.raises(CmmsError, match="Spoiled.evaluate_many failed: ZeroDivisionError") as info:
        checked_points(Spoiled(divide), S)
    assert isinstance(info.value.__cause__, ZeroDivisionError)


def test_checked_points_wraps_drake_aborts():
    def outside(point, s):
        return PiecewisePolynomial.FirstOrderHold([0.0, 1.0], np.zeros((3, 2))).vector_values([np.nan])
    with pytest.raises(CmmsError, match="Spoiled.evaluate_many failed: SystemExit") as info:
        checked_points(Spoiled(outside), S)
    assert isinstance(info.value.__cause__, SystemExit)


def test_checked_points_passes_cmms_errors_and_interrupts_through():
    error = CmmsError("unreachable")

    def raising(exception):
        def spoil(point, s):
            raise exception
        return spoil
    with pytest.raises(CmmsError) as info:
        checked_points(Spoiled(raising(error)), S)
    assert info.value is error
    with pytest.raises(KeyboardInterrupt):
        checked_points(Spoiled(raising(KeyboardInterrupt())), S)


def test_checked_points_refuses_non_tuple_result():
    with pytest.raises(CmmsError, match="must return a PosePoint .*, got ndarray"):
        checked_points(Spoiled(lambda point, s: point.R), S)


@pytest.mark.parametrize("s, message", [([0.5, 1.5], "must lie in [0, 1], got 1.5"), ([0.2, np.nan], "got nan"),
                                        ([[0.5]], "must be a 1-D array, got shape (1, 1)")])
def test_checked_points_refuses_bad_path_parameters(s, message):
    with pytest.raises(CmmsError, match=re.escape(message)):
        checked_points(PATHS["linear"](), s)


@pytest.mark.parametrize("s, message", [([0.5, True], "not bools or strings"), (["0.5"], "not bools or strings"),
                                        ([0.5, object()], "must be numbers"), ([[0.5]], "must be a 1-D array"),
                                        ([-0.1], "must lie in [0, 1], got -0.1")])
def test_path_parameters_are_numbers_in_the_unit_interval(s, message):
    with pytest.raises(CmmsError, match=re.escape(message)):
        check_path_parameters(s)


def test_path_parameters_come_back_as_a_float_copy():
    given = np.array([0.0, 0.5, 1.0])
    checked = check_path_parameters(given)
    assert checked.dtype == float and checked is not given
    np.testing.assert_array_equal(checked, given)
    np.testing.assert_array_equal(check_path_parameters([0, 1]), [0.0, 1.0])

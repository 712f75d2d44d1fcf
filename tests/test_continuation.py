import re
import time

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import JacobianWrtVariable, SpatialInertia

from cmms_drake import continuation
from cmms_drake.continuation import ContinuationJointPath, clear_marches
from cmms_drake.errors import CmmsError, UnreachableError
from cmms_drake.model import ARM_URL, add_package_path
from cmms_drake.path import ObjectPath, PathPoint, StraightLinePath
from cmms_drake.pose_path import LinearPosePath, PlanarPosePath, PosePath, PosePoint
from threads import assert_threads_agree

PLANAR_BASE = np.array([0.1, -0.2])  # paper (x, y) of the planar arm's base, m
LINK = 1.0
TIP = 0.1


def _link(name):
    return (f'<link name="{name}"><inertial><mass value="1"/>'
            '<inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>')


def _joint(name, parent, child, xyz, axis, rpy="0 0 0", kind="revolute"):
    limit = '<limit lower="-6.2832" upper="6.2832" effort="100" velocity="3"/>' if kind == "revolute" else ""
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="{xyz}" rpy="{rpy}"/><axis xyz="{axis}"/>{limit}</joint>')


def _urdf(name, joints):
    links = {"base_link"} | {joint[2] for joint in joints}
    return (f'<?xml version="1.0"?><robot name="{name}">' + "".join(_link(link) for link in sorted(links))
            + "".join(_joint(*joint) for joint in joints) + "</robot>")


#: A UR5-like arm (UR5 link offsets): 6 revolute joints, non-degenerate away from its singularities.
UR5_LIKE = _urdf("ur5_like", [
    ("shoulder_pan", "base_link", "shoulder", "0 0 0.089159", "0 0 1"),
    ("shoulder_lift", "shoulder", "upper_arm", "0 0.13585 0", "0 1 0", "0 1.570796 0"),
    ("elbow", "upper_arm", "forearm", "0 -0.1197 0.425", "0 1 0"),
    ("wrist_1", "forearm", "wrist_1", "0 0 0.39225", "0 1 0", "0 1.570796 0"),
    ("wrist_2", "wrist_1", "wrist_2", "0 0.093 0", "0 0 1"),
    ("wrist_3", "wrist_2", "wrist_3", "0 0 0.09465", "0 1 0"),
    ("ee_fixed", "wrist_3", "ee_link", "0 0.0823 0", "0 0 1", "0 0 1.570796", "fixed"),
])
UR5_NOMINAL = np.array([0.3, -1.0, 1.4, -1.9, -1.4, 0.4])

#: An iiwa-like arm: 7 revolute joints about z, y, z, y, z, y, z.
SEVEN_DOF = _urdf("seven_dof", [
    ("a1", "base_link", "l1", "0 0 0.34", "0 0 1"),
    ("a2", "l1", "l2", "0 0 0", "0 1 0"),
    ("a3", "l2", "l3", "0 0 0.4", "0 0 1"),
    ("a4", "l3", "l4", "0 0 0", "0 -1 0"),
    ("a5", "l4", "l5", "0 0 0.4", "0 0 1"),
    ("a6", "l5", "l6", "0 0 0", "0 1 0"),
    ("a7", "l6", "l7", "0 0 0", "0 0 1"),
    ("ee_fixed", "l7", "ee_link", "0 0 0.126", "0 0 1", "0 0 0", "fixed"),
])
SEVEN_NOMINAL = np.array([0.2, 0.5, 0.1, 1.3, 0.2, 0.9, 0.3])

X_EO_SPATIAL = RigidTransform(RollPitchYaw(0.2, -0.1, 0.3), [0.02, 0.0, 0.08])


def plane_pose(xy, theta=0.0):
    return RigidTransform(RotationMatrix.MakeYRotation(-theta), [xy[0], 0.0, xy[1]])


def planar_plant(limits=None, other_limits=None):
    """Two planar 3R arms (the second is tested, its base at PLANAR_BASE; ``limits`` and
    ``other_limits``: {joint: (lower, upper)} of it and of the first) and a free box."""
    plant = MultibodyPlant(0.0)
    parser = Parser(plant)
    parser.SetAutoRenaming(True)
    add_package_path(parser)
    instances = []
    for base in ((-1.5, 0.0), PLANAR_BASE):
        (instance,) = parser.AddModels(url=ARM_URL)
        plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("base", instance), plane_pose(base))
        instances.append(instance)
    for instance, given in ((instances[1], limits), (instances[0], other_limits)):
        for name, (lower, upper) in (given or {}).items():
            plant.GetJointByName(name, instance).set_position_limits([lower], [upper])
    box = SpatialInertia.SolidBoxWithMass(1.0, 0.1, 0.1, 0.1)
    plant.AddRigidBody("box", plant.AddModelInstance("box"), box)
    plant.Finalize()
    return plant, instances[1], plant.GetFrameByName("tip", instances[1])


def spatial_plant(urdf):
    plant = MultibodyPlant(0.0)
    (instance,) = Parser(plant).AddModelsFromString(urdf, "urdf")
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("base_link", instance))
    plant.Finalize()
    return plant, instance, plant.GetFrameByName("ee_link", instance)


def pose_at(plant, instance, frame, q):
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, instance, q)
    return frame.CalcPoseInWorld(context)


def spatial_path(plant, instance, frame, nominal):
    X_WO = pose_at(plant, instance, frame, nominal) @ X_EO_SPATIAL
    start = X_WO.translation()
    return LinearPosePath(start, start + [0.08, -0.1, 0.06], X_WO.rotation(), axis=(1.0, 0.5, 0.2), angle=0.4)


PLANAR_PATH = PlanarPosePath(StraightLinePath((0.35, 1.0), (0.65, 1.4)))


def planar_joint_path(nominal, path=PLANAR_PATH, limits=None, num_samples=201):
    plant, instance, tip = planar_plant(limits)
    return ContinuationJointPath(plant, instance, tip, RigidTransform(), path, nominal, "arm 2", num_samples)


_CASES = {}


def case(kind):
    """(plant, instance, frame, X_EO, path, joint path) of the "planar", "spatial" or "redundant" arm."""
    if kind not in _CASES:
        if kind == "planar":
            plant, instance, frame = planar_plant()
            X_EO, path, nominal = RigidTransform(), PLANAR_PATH, np.array([0.5, 1.5, -2.0])
        else:
            urdf, nominal = (UR5_LIKE, UR5_NOMINAL) if kind == "spatial" else (SEVEN_DOF, SEVEN_NOMINAL)
            plant, instance, frame = spatial_plant(urdf)
            X_EO, path = X_EO_SPATIAL, spatial_path(plant, instance, frame, nominal)
        joint_path = ContinuationJointPath(plant, instance, frame, X_EO, path, nominal, "arm 1")
        _CASES[kind] = (plant, instance, frame, X_EO, path, joint_path)
    return _CASES[kind]


def closed_form(s, elbow_sign):
    """Planar IK of the tested arm along PLANAR_PATH: q (m, 3)."""
    point = PLANAR_PATH.planar.evaluate_many(s)
    phi = point.theta
    wrist = point.p - TIP * np.column_stack([np.cos(phi), np.sin(phi)]) - PLANAR_BASE
    c2 = (np.sum(wrist ** 2, axis=1) - 2 * LINK ** 2) / (2 * LINK ** 2)
    q2 = elbow_sign * np.arccos(c2)
    q1 = np.arctan2(wrist[:, 1], wrist[:, 0]) - np.arctan2(LINK * np.sin(q2), LINK + LINK * np.cos(q2))
    return np.column_stack([q1, q2, phi - q1 - q2])


def reported_s(error):
    return float(re.search(r"s = ([-+0-9.e]+)", str(error)).group(1))


@pytest.mark.parametrize("nominal, elbow_sign", [([0.5, 1.5, -2.0], 1.0), ([2.0, -1.5, -0.5], -1.0)])
def test_planar_arm_matches_the_closed_form_on_the_nominal_branch(nominal, elbow_sign):
    joint_path = planar_joint_path(np.array(nominal))
    s = np.concatenate([joint_path.sample_parameters, np.random.default_rng(1).uniform(0, 1, 50)])
    q, _, _ = joint_path.evaluate_many(s)
    np.testing.assert_allclose(q, closed_form(s, elbow_sign), atol=1e-10)
    assert joint_path.task_rank == 3 and not joint_path.redundant and joint_path.num_positions == 3


@pytest.mark.parametrize("kind", ["planar", "spatial", "redundant"])
def test_pose_closes_and_rates_are_exact(kind):
    plant, instance, frame, X_EO, path, joint_path = case(kind)
    s = np.random.default_rng(2).uniform(0.01, 0.99, 12)
    q, dq, ddq = joint_path.evaluate_many(s)
    point = path.evaluate_many(s)
    context = plant.CreateDefaultContext()
    world = plant.world_frame()
    columns = plant.GetVelocitiesFromArray(instance, np.arange(plant.num_velocities())).astype(int)
    for i in range(len(s)):
        plant.SetPositions(context, instance, q[i])
        X_WE_expected = RigidTransform(RotationMatrix(point.R[i]), point.p[i]) @ X_EO.inverse()
        np.testing.assert_allclose(frame.CalcPoseInWorld(context).GetAsMatrix4(),
                                   X_WE_expected.GetAsMatrix4(), atol=1e-10)
        J = plant.CalcJacobianSpatialVelocity(context, JacobianWrtVariable.kV, frame, X_EO.translation(),
                                              world, world)[:, columns]
        np.testing.assert_allclose(J @ dq[i], point.V[i], atol=1e-10)
    h = 1e-5
    q_plus, dq_plus, _ = joint_path.evaluate_many(s + h)
    q_minus, dq_minus, _ = joint_path.evaluate_many(s - h)
    np.testing.assert_allclose(dq, (q_plus - q_minus) / (2 * h), atol=1e-6)
    np.testing.assert_allclose(ddq, (dq_plus - dq_minus) / (2 * h), atol=1e-4)


@pytest.mark.parametrize("kind", ["planar", "spatial", "redundant"])
def test_samples_are_reproduced_and_the_path_is_continuous(kind):
    joint_path = case(kind)[-1]
    q, _, _ = joint_path.evaluate_many(joint_path.sample_parameters)
    np.testing.assert_allclose(q, joint_path.sample_positions, atol=1e-12)
    dense = np.linspace(0.0, 1.0, 4001)
    q, dq, _ = joint_path.evaluate_many(dense)
    steps = np.abs(np.diff(q, axis=0))
    assert np.all(steps <= 1.01 * np.abs(dq[1:]).max() * (dense[1] - dense[0]) + 1e-9)
    margin = joint_path.singularity_margin
    assert margin.shape == (201,) and np.all(margin > 1e-3)
    np.testing.assert_allclose(joint_path.singularity_margin_at(joint_path.sample_parameters[:3]), margin[:3])


def test_redundant_arm_follows_the_minimum_norm_rates():
    plant, instance, frame, X_EO, path, joint_path = case("redundant")
    assert joint_path.redundant and joint_path.task_rank == 6 and joint_path.num_positions == 7
    s = np.linspace(0.02, 0.98, 9)
    q, dq, _ = joint_path.evaluate_many(s)
    context = plant.CreateDefaultContext()
    world = plant.world_frame()
    for q_i, dq_i, V in zip(q, dq, path.evaluate_many(s).V):
        plant.SetPositions(context, instance, q_i)
        J = plant.CalcJacobianSpatialVelocity(context, JacobianWrtVariable.kV, frame, X_EO.translation(),
                                              world, world)
        np.testing.assert_allclose(dq_i, np.linalg.pinv(J) @ V, atol=1e-10)


def test_redundant_arm_needs_a_nominal_configuration():
    plant, instance, frame, X_EO, path, _ = case("redundant")
    with pytest.raises(CmmsError, match="arm 7 is redundant"):
        ContinuationJointPath(plant, instance, frame, X_EO, path, None, "arm 7")


def test_spatial_arm_without_nominal_starts_from_the_defaults():
    plant, instance, frame, X_EO, path, joint_path = case("spatial")
    # The default configuration (all zeros) reaches the path start on some branch.
    other = ContinuationJointPath(plant, instance, frame, X_EO, path, None, "arm 1", num_samples=21)
    q, _, _ = other.evaluate_many(np.array([0.0, 1.0]))
    for q_i, s in zip(q, (0.0, 1.0)):
        X_WE = pose_at(plant, instance, frame, q_i)
        np.testing.assert_allclose(X_WE.GetAsMatrix4(), (path.pose(s) @ X_EO.inverse()).GetAsMatrix4(),
                                   atol=1e-10)


def test_path_leaving_the_reach_is_located():
    # Tip along y = 0.5 (base at PLANAR_BASE): the wrist leaves the 2 m reach at s_edge.
    start, end = np.array([1.0, 0.5]), np.array([2.6, 0.5])
    wrist_y = start[1] - PLANAR_BASE[1]
    x_edge = PLANAR_BASE[0] + np.sqrt(4.0 - wrist_y ** 2) + TIP
    s_edge = (x_edge - start[0]) / (end[0] - start[0])
    with pytest.raises(UnreachableError, match="arm 2 cannot follow the path beyond") as error:
        planar_joint_path(np.array([0.0, 1.0, -1.0]), PlanarPosePath(StraightLinePath(start, end)))
    assert abs(reported_s(error.value) - s_edge) < 1e-6


class WristArc(ObjectPath):
    """Tip path (angle 0) whose wrist runs on a circle of radius ``rho`` inside the 2 m reach,
    touching it (the arm stretched, q2 = 0) at s = ``s_touch``; the elbow flips there."""

    def __init__(self, s_touch, rho=0.5, direction=0.9):
        self.s_touch, self.rho, self.direction = s_touch, rho, direction
        self.centre = PLANAR_BASE + (2.0 * LINK - rho) * np.array([np.cos(direction), np.sin(direction)])

    def evaluate_many(self, s):
        alpha = self.direction + (np.asarray(s, dtype=float) - self.s_touch)
        radial = np.column_stack([np.cos(alpha), np.sin(alpha)])
        tangent = np.column_stack([-np.sin(alpha), np.cos(alpha)])
        zero = np.zeros(len(alpha))
        return PathPoint(self.centre + self.rho * radial + [TIP, 0.0], self.rho * tangent,
                         -self.rho * radial, zero, zero, zero)


@pytest.mark.parametrize("s_touch", [0.4321234, 0.6050001])
def test_singularity_between_samples_is_located(s_touch):
    with pytest.raises(UnreachableError, match="arm 2 passes a singularity") as error:
        planar_joint_path(np.array([0.0, 1.0, -1.0]), PlanarPosePath(WristArc(s_touch)))
    assert abs(reported_s(error.value) - s_touch) < 1e-6


class JointLinePath(PosePath):
    """The object's pose when the arm moves along the joint-space line q(s) = q_a + s (q_b - q_a)."""

    def __init__(self, plant, instance, frame, X_EO, q_a, q_b):
        self.plant, self.instance, self.frame, self.X_EO = plant, instance, frame, X_EO
        self.q_a, self.dq = q_a, q_b - q_a
        self.context = plant.CreateDefaultContext()

    def evaluate_many(self, s):
        plant, world, context = self.plant, self.plant.world_frame(), self.context
        R, p, V, A = [], [], [], []
        for value in np.asarray(s, dtype=float):
            plant.SetPositions(context, self.instance, self.q_a + value * self.dq)
            plant.SetVelocities(context, self.instance, self.dq)
            X_WO = self.frame.CalcPoseInWorld(context) @ self.X_EO
            J = plant.CalcJacobianSpatialVelocity(context, JacobianWrtVariable.kV, self.frame,
                                                  self.X_EO.translation(), world, world)
            R.append(X_WO.rotation().matrix())
            p.append(X_WO.translation())
            V.append(J @ self.dq)
            A.append(plant.CalcBiasSpatialAcceleration(context, JacobianWrtVariable.kV, self.frame,
                                                       self.X_EO.translation(), world, world).get_coeffs())
        return PosePoint(np.array(R), np.array(p), np.array(V), np.array(A))


def test_wrist_singularity_of_the_spatial_arm_is_located():
    # The wrist joint 5 passes 0 (joints 4 and 6 aligned) at s_cross; det J changes sign there.
    plant, instance, frame, X_EO, _, _ = case("spatial")
    s_cross = 0.3712345
    q_a = UR5_NOMINAL.copy()
    q_b = UR5_NOMINAL + [0.2, 0.1, -0.1, 0.3, -q_a[4] / s_cross, 0.2]
    path = JointLinePath(plant, instance, frame, X_EO, q_a, q_b)
    with pytest.raises(UnreachableError, match="arm 1 passes a singularity") as error:
        ContinuationJointPath(plant, instance, frame, X_EO, path, UR5_NOMINAL, "arm 1")
    assert abs(reported_s(error.value) - s_cross) < 1e-6


def test_redundant_arm_leaving_the_reach_is_located():
    # Constant orientation: the wrist centre (joints 6 and 7) moves on a line and leaves the
    # 0.8 m sphere about the shoulder (joints 1 and 2) at s_edge.
    plant, instance, frame, X_EO, _, _ = case("redundant")
    X_WO = pose_at(plant, instance, frame, SEVEN_NOMINAL) @ X_EO
    shoulder = np.array([0.0, 0.0, 0.34])
    step = np.array([0.6, 0.5, 0.4])
    path = LinearPosePath(X_WO.translation(), X_WO.translation() + step, X_WO.rotation())
    X_WE = X_WO @ X_EO.inverse()
    wrist = X_WE.translation() - X_WE.rotation().matrix() @ [0.0, 0.0, 0.126] - shoulder
    # |wrist + s step| = 0.8
    a, b, c = step @ step, 2 * wrist @ step, wrist @ wrist - 0.8 ** 2
    s_edge = (-b + np.sqrt(b * b - 4 * a * c)) / (2 * a)
    with pytest.raises(UnreachableError, match="arm 1 cannot follow the path beyond") as error:
        ContinuationJointPath(plant, instance, frame, X_EO, path, SEVEN_NOMINAL, "arm 1")
    assert abs(reported_s(error.value) - s_edge) < 1e-6


def test_redundant_samples_converge_to_the_minimum_norm_solution():
    plant, instance, frame, X_EO, path, joint_path = case("redundant")
    finer = ContinuationJointPath(plant, instance, frame, X_EO, path, SEVEN_NOMINAL, "arm 1", num_samples=401)
    np.testing.assert_allclose(finer.sample_positions[::2], joint_path.sample_positions, atol=1e-9)


def test_unreachable_start_names_the_arm():
    path = PlanarPosePath(StraightLinePath((2.5, 1.0), (2.6, 1.0)))
    with pytest.raises(UnreachableError, match=r"arm 2 cannot reach the object's pose at s = 0"):
        planar_joint_path(np.array([0.0, 1.0, -1.0]), path)


def test_planar_arm_refuses_motion_out_of_its_plane():
    start = np.array([0.35 + PLANAR_BASE[0], 0.0, 1.0 + PLANAR_BASE[1]])
    path = LinearPosePath(start, start + [0.1, 0.2, 0.1])
    with pytest.raises(UnreachableError, match=r"arm 2 cannot make the path's motion at s = 0"):
        planar_joint_path(np.array([0.5, 1.5, -2.0]), path)


def test_joint_limits_choose_the_branch_and_are_checked_along_the_path():
    elbow_up = planar_joint_path(np.array([2.0, -1.5, -0.5]), limits={"joint2": (0.0, 3.0)})
    assert np.all(elbow_up.sample_positions[:, 1] > 0.0)
    message = r"arm 2 leaves the limits \[1.7, 3\] of joint2_q at s = 0\.\d+"
    with pytest.raises(UnreachableError, match=message):
        planar_joint_path(np.array([0.5, 1.5, -2.0]), limits={"joint2": (1.7, 3.0)})


def test_inputs_are_validated():
    plant, instance, tip = planar_plant()
    other_tip = plant.GetFrameByName("tip", plant.GetModelInstanceByName("planar_3r_arm"))
    nominal = np.array([0.5, 1.5, -2.0])
    arguments = dict(plant=plant, instance=instance, end_effector_frame=tip, X_EO=RigidTransform(),
                     path=PLANAR_PATH, nominal_positions=nominal, name="arm 2")
    for key, value, message in [
            ("end_effector_frame", other_tip, "end_effector_frame must be a Frame of model instance"),
            ("nominal_positions", nominal[:2], "nominal_positions must be 3 finite numbers"),
            ("nominal_positions", np.array([0.5, np.nan, -2.0]), "nominal_positions must be 3 finite"),
            ("nominal_positions", ["a", "b", "c"], "nominal_positions must be 3 finite"),
            ("nominal_positions", [True, False, True], "nominal_positions must be 3 finite"),
            ("X_EO", np.eye(4), "X_EO must be a RigidTransform"),
            ("instance", 2, "instance must be a ModelInstanceIndex"),
            ("num_samples", 1, "num_samples must be a whole number >= 2"),
            ("path", "line", "path must be a cmms_drake.PosePath")]:
        with pytest.raises(CmmsError, match=message):
            ContinuationJointPath(**{**arguments, key: value})
    joint_path = ContinuationJointPath(**arguments)
    for s in ([1.5], [[0.5]], ["x"]):
        with pytest.raises(CmmsError, match="path parameters s"):
            joint_path.evaluate_many(s)


def test_evaluate_many_is_fast_and_thread_safe():
    joint_path = case("spatial")[-1]
    s = np.random.default_rng(3).uniform(0.0, 1.0, 400)
    start = time.perf_counter()
    expected = joint_path.evaluate_many(s)
    assert time.perf_counter() - start < 0.5
    assert_threads_agree(lambda: joint_path.evaluate_many(s), expected)


def test_newton_steps_solve_square_jacobians_and_fall_back_to_the_svd():
    from cmms_drake.continuation import _newton_steps, _Task
    rng = np.random.default_rng(4)
    J, error = rng.normal(size=(5, 6, 6)), rng.normal(size=(5, 6))
    np.testing.assert_allclose(_newton_steps(J, error, 6), _Task.of(J, 6).solve(error), rtol=1e-9, atol=1e-12)
    J[2, :, 5] = 0.0  # singular: no LU, the truncated SVD's steps for all (inf at the singular one)
    with np.errstate(divide="ignore", invalid="ignore"):
        steps, expected = _newton_steps(J, error, 6), _Task.of(J, 6).solve(error)
    assert np.all(np.isfinite(steps[[0, 1, 3, 4]]))
    np.testing.assert_array_equal(steps, expected)
    planar = rng.normal(size=(4, 6, 3))  # not square: the SVD's minimum-norm steps
    np.testing.assert_array_equal(_newton_steps(planar, error[:4], 3), _Task.of(planar, 3).solve(error[:4]))


class Marched(Exception):
    """A march was asked for."""



def test_square_jacobians_take_lu_solves_that_equal_the_svds_route(monkeypatch):
    joint_path = case("spatial")[-1]
    s = np.random.default_rng(5).uniform(0.0, 1.0, 40)
    by_lu = joint_path.evaluate_many(s), joint_path.singularity_margin_at(s)

    monkeypatch.setattr(continuation, "_square_factors", lambda J, rank: None)  # every J: the SVD's route
    by_svd = joint_path.evaluate_many(s), joint_path.singularity_margin_at(s)
    for lu, svd in zip((*by_lu[0], by_lu[1]), (*by_svd[0], by_svd[1])):
        np.testing.assert_allclose(lu, svd, rtol=1e-12, atol=1e-12)
    assert not np.array_equal(by_lu[0][1], by_svd[0][1])  # two routes, not one asked twice

def test_a_march_is_remembered_for_the_same_arm_grasp_and_path(monkeypatch):
    clear_marches()
    first = planar_joint_path(np.array([0.5, 1.5, -2.0]))  # marches, in a plant of its own
    marched = []

    def refused(self, start):
        marched.append(start)
        raise Marched

    monkeypatch.setattr(ContinuationJointPath, "_march", refused)
    again = planar_joint_path(np.array([0.5, 1.5, -2.0]))  # another plant of the same arms
    assert marched == []
    np.testing.assert_array_equal(again.sample_positions, first.sample_positions)
    s = np.linspace(0.0, 1.0, 37)
    for mine, theirs in zip(again.evaluate_many(s), first.evaluate_many(s)):
        np.testing.assert_array_equal(mine, theirs)
    with pytest.raises(ValueError, match="read-only"):
        again._samples.q[0, 0] = 0.0
    # what tells marches apart: the path (by its values), the nominal, the grasp, the name
    shifted = PlanarPosePath(StraightLinePath((0.35, 1.0), (0.65, 1.41)))
    for variant in (lambda: planar_joint_path(np.array([0.5, 1.5, -2.0]), shifted),
                    lambda: planar_joint_path(np.array([0.5, 1.5, -1.9])),
                    lambda: ContinuationJointPath(*planar_plant(), RigidTransform([0.0, 0.0, 0.01]), PLANAR_PATH,
                                                  np.array([0.5, 1.5, -2.0]), "arm 2"),
                    lambda: ContinuationJointPath(*planar_plant(), RigidTransform(), PLANAR_PATH,
                                                  np.array([0.5, 1.5, -2.0]), "left arm")):
        with pytest.raises(Marched):
            variant()
    assert len(marched) == 4
    # an equal path of its own values, and a fresh march, give the very same samples
    equal = PlanarPosePath(StraightLinePath((0.35, 1.0), (0.65, 1.4)))
    np.testing.assert_array_equal(planar_joint_path(np.array([0.5, 1.5, -2.0]), equal).sample_positions,
                                  first.sample_positions)
    monkeypatch.undo()
    clear_marches()
    np.testing.assert_array_equal(planar_joint_path(np.array([0.5, 1.5, -2.0])).sample_positions,
                                  first.sample_positions)


def test_a_march_that_fails_is_remembered_with_its_reason(monkeypatch):
    clear_marches()
    path = PlanarPosePath(StraightLinePath((2.5, 1.0), (2.6, 1.0)))
    with pytest.raises(UnreachableError) as first:
        planar_joint_path(np.array([0.0, 1.0, -1.0]), path)
    monkeypatch.setattr(ContinuationJointPath, "_start", lambda self, nominal: pytest.fail("marched again"))
    with pytest.raises(UnreachableError) as again:
        planar_joint_path(np.array([0.0, 1.0, -1.0]), path)
    assert str(again.value) == str(first.value)


class NearMiss(WristArc):
    """A WristArc whose wrist circle stays 1e-9 m inside the reach: no singularity, but the march
    searches the near miss between its samples."""

    def __init__(self, s_touch):
        super().__init__(s_touch)
        self.centre = PLANAR_BASE + (2.0 * LINK - self.rho - 1e-9) * np.array([np.cos(self.direction),
                                                                               np.sin(self.direction)])


class Bumped(ObjectPath):
    """``path`` moved by a smooth 2 cm bump towards its wrist circle's outside inside each
    interval between the first key's 401 points (zero at them)."""

    def __init__(self, path):
        self.path = path

    def evaluate_many(self, s):
        t = 400.0 * np.asarray(s, dtype=float)
        t -= np.floor(t)
        inside = (t > 0.1) & (t < 0.9)
        g, dg = np.where(inside, (t - 0.1) * (0.9 - t), 0.0), np.where(inside, 1.0 - 2.0 * t, 0.0)
        scale = 0.02 / 0.4 ** 6
        bump = [scale * g ** 3, scale * 3 * g ** 2 * dg * 400.0,
                scale * (6 * g * dg ** 2 - 6 * g ** 2) * 400.0 ** 2]
        u = np.array([np.cos(self.path.direction), np.sin(self.path.direction)])
        point = self.path.evaluate_many(s)
        return PathPoint(*(part + b[:, None] * u for part, b in zip(point[:3], bump)), *point[3:])


def test_a_path_equal_at_the_samples_but_not_where_the_march_looked_is_marched_again():
    near = NearMiss(0.4321234)
    bumped = Bumped(near)
    grid = np.linspace(0.0, 1.0, 401)
    assert all(np.array_equal(a, b) for a, b in zip(PlanarPosePath(near).evaluate_many(grid),
                                                    PlanarPosePath(bumped).evaluate_many(grid)))
    nominal = np.array([0.0, 1.0, -1.0])
    clear_marches()
    with pytest.raises(UnreachableError, match="passes a singularity") as fresh:
        planar_joint_path(nominal, PlanarPosePath(bumped))
    clear_marches()
    planar_joint_path(nominal, PlanarPosePath(near))
    with pytest.raises(UnreachableError, match="passes a singularity") as after:
        planar_joint_path(nominal, PlanarPosePath(bumped))
    assert str(after.value) == str(fresh.value)
    planar_joint_path(nominal, PlanarPosePath(near))  # and back


def test_the_start_ik_ignores_the_other_arms_limits():
    clear_marches()
    plant, instance, tip = planar_plant(other_limits={"joint1": (0.5, 1.0)})  # its default 0 outside them
    joint_path = ContinuationJointPath(plant, instance, tip, RigidTransform(), PLANAR_PATH,
                                       np.array([0.5, 1.5, -2.0]), "arm 2")
    np.testing.assert_allclose(joint_path.sample_positions, closed_form(joint_path.sample_parameters, 1.0),
                               atol=1e-9)


def ur5_arm_paths():
    """The UR5 pair's two continuations (one generated kinematics function for both)."""
    import cmms_drake
    try:
        system = cmms_drake.ur5_pair(velocity_limits=None)
    except cmms_drake.MissingExtraError as error:
        pytest.skip(str(error))
    return cmms_drake.CmmsProblem(system).dynamics.joint_path.arm_paths


class Failing:
    """An arm path whose evaluation fails with ``message``."""

    def __init__(self, message):
        self.message = message

    def evaluate_many(self, s):
        raise UnreachableError(self.message)


def test_arms_stepped_together_equal_one_by_one(monkeypatch):
    """evaluate_together asks the UR5s' generated kinematics in one call a step for all arms (three
    here, the first twice) and gives what each arm gives alone, bit for bit, at a plan's points
    and at random ones, and with an arm of another kind between them."""
    arms = ur5_arm_paths()
    function = arms[0]._kinematics._generated.function
    assert arms[1]._kinematics._generated.function is function
    calls = []

    def counted(call):
        def counting(*arguments):
            calls.append(call)
            return call(*arguments)
        return counting

    for name in ("pose", "bias"):
        monkeypatch.setattr(function, name, counted(getattr(function, name)))
    for s in (np.linspace(0.0, 1.0, 199), np.random.default_rng(8).uniform(0.0, 1.0, 40)):
        calls.clear()
        alone = [arm.evaluate_many(s) for arm in arms]
        asked_alone = len(calls)
        calls.clear()
        together = continuation.evaluate_together([arms[0], *arms], s)
        assert asked_alone >= 6 and len(calls) == asked_alone // 2  # three arms in the calls of one
        for one, other in zip([alone[0], *alone], together):
            for part, value in zip(one, other):
                np.testing.assert_array_equal(part, value)
    planar = planar_joint_path(np.array([0.6, 1.2, -0.4]))
    s = np.linspace(0.0, 1.0, 30)
    mixed = continuation.evaluate_together([arms[0], planar, arms[1]], s)
    for arm, value in zip([arms[0], planar, arms[1]], mixed):
        for part, expected in zip(value, arm.evaluate_many(s)):
            np.testing.assert_array_equal(part, expected)


def test_placed_arms_answer_only_their_questions_together():
    """PlacedArmKinematics.together names what it answers where asked anything else."""
    arms = ur5_arm_paths()
    placed = [arm._kinematics._generated for arm in arms]
    q = np.zeros((20, 6))
    with pytest.raises(CmmsError, match="together answers pose_and_jacobian or bias, not 'jacobian_rate'"):
        type(placed[0]).together("jacobian_rate", placed, [(q, q), (q, q)])
    for value, alone in zip(type(placed[0]).together("bias", placed, [(q, q), (q + 0.1, q)]),
                            (placed[0].bias(q, q), placed[1].bias(q + 0.1, q))):
        np.testing.assert_array_equal(value, alone)


def test_arms_stepped_together_raise_the_first_arms_error():
    """The error of the first arm that fails, in order, as one arm after the other would raise."""
    arms = ur5_arm_paths()
    s = np.linspace(0.0, 1.0, 20)
    with pytest.raises(UnreachableError, match="second"):
        continuation.evaluate_together([arms[0], Failing("second"), arms[1], Failing("fourth")], s)
    with pytest.raises(UnreachableError, match="first"):
        continuation.evaluate_together([Failing("first"), arms[0]], np.array([0.5, 2.0]))
    with pytest.raises(CmmsError, match=r"values in \[0, 1\]"):
        continuation.evaluate_together([arms[0], Failing("second")], np.array([0.5, 2.0]))

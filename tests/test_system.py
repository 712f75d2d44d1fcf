"""The general system description: validation at the boundary, limits from the models, overrides."""

import dataclasses

import numpy as np
import pytest
from pydrake.geometry import Box
from pydrake.math import RigidTransform

import cmms_drake
from cmms_drake import Arm, CarriedObject, CmmsError, CooperativeSystem, UnreachableError
from cmms_drake.planning import plan

# One revolute link with no effort limit in its model.
BARE_ARM = """<?xml version="1.0"?>
<sdf version="1.9"><model name="bare">
  <link name="base"/>
  <link name="link"><inertial><mass>1</mass><inertia><ixx>0.01</ixx><iyy>0.01</iyy><izz>0.01</izz>
    <ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia></inertial></link>
  <frame name="tip" attached_to="link"><pose>0.5 0 0 0 0 0</pose></frame>
  <joint name="hinge" type="revolute"><parent>base</parent><child>link</child>
    <axis><xyz>0 -1 0</xyz></axis></joint>
</model></sdf>
"""


def bar_system(**changes):
    return dataclasses.replace(cmms_drake.paper_scenario("5.1").to_system(), **changes)


def test_paper_scenario_is_a_preset_of_the_general_system():
    system = cmms_drake.paper_scenario("5.3").to_system()
    assert isinstance(system, CooperativeSystem) and system.num_arms == 2
    assert system.arms[1].effort_limits == (70.0, 50.0, 30.0)
    assert cmms_drake.paper_scenario("5.3").to_system() is system  # cached: one prepared problem
    assert cmms_drake.paper_pair("5.3") == cmms_drake.paper_scenario("5.3")
    lower, upper = cmms_drake.paper_scenario("5.2").to_system().internal_force_limits
    np.testing.assert_array_equal(upper[:, [1, 5]], 10.0)
    assert np.isinf(upper[:, [0, 2, 3, 4]]).all()


def test_limits_come_from_the_model_unless_overridden():
    base = cmms_drake.paper_scenario("5.1").to_system()
    arms = tuple(dataclasses.replace(arm, effort_limits=cmms_drake.FROM_MODEL) for arm in base.arms)
    problem = cmms_drake.CmmsProblem(base.replace(arms=arms))
    np.testing.assert_array_equal(problem.torque_limits, [100.0, 80.0, 50.0] * 2)  # the SDF's
    assert np.isinf(problem.limits.velocity).all()  # the SDF gives none
    assert problem.limits.names[4] == "arm 2 joint 2"


def test_a_model_without_effort_limits_needs_an_override(tmp_path):
    model = tmp_path / "bare.sdf"
    model.write_text(BARE_ARM)
    arm = Arm(model=str(model), grasp=RigidTransform(), base_frame="base", name="bare arm")
    one_arm = bar_system(arms=(arm,), internal_wrenches=None)
    with pytest.raises(CmmsError, match="bare arm joint 1 .*hinge.*effort_limits="):
        cmms_drake.joint_limits(cmms_drake.build_plant(one_arm), one_arm)
    system = one_arm.replace(arms=(dataclasses.replace(arm, effort_limits=None),))
    limits = cmms_drake.joint_limits(cmms_drake.build_plant(system), system)
    assert np.isinf(limits.effort).all()


def test_an_unknown_end_effector_frame_names_the_arm():
    arm = dataclasses.replace(bar_system().arms[1], end_effector_frame="hand")
    with pytest.raises(CmmsError, match="arm 2 has no frame named 'hand'"):
        cmms_drake.CmmsProblem(bar_system(arms=(bar_system().arms[0], arm)))


def test_an_unreachable_grasp_names_the_arm_and_s():
    far = cmms_drake.StraightLinePath((2.5, 1.0), (2.6, 1.2))
    with pytest.raises(UnreachableError, match="arm 1 cannot reach the grasp at s = 0"):
        cmms_drake.CmmsProblem(bar_system(path=far))


@pytest.mark.parametrize("make, message", [
    (lambda: bar_system(arms=()), "non-empty sequence"),
    (lambda: bar_system(internal_wrenches=np.ones((2, 6))), "sum to zero"),
    (lambda: bar_system(internal_wrenches=np.zeros((3, 6))), "shape"),
    (lambda: bar_system(internal_force_limits=(np.zeros((3, 6)), np.ones((3, 6)))), "shape \\(2, 6\\)"),
    (lambda: bar_system(contact="glued"), "contact"),
    (lambda: bar_system(path="line"), "path must be"),
    (lambda: bar_system(gravity=(0, 0, "down")), "gravity"),
    (lambda: CarriedObject(mass=True, inertia=np.eye(3)), "object mass must be a number"),
    (lambda: CarriedObject(mass=-1.0, inertia=np.eye(3)), "positive"),
    (lambda: CarriedObject(mass=1.0, inertia=-np.eye(3)), "positive semi-definite"),
    (lambda: CarriedObject(mass=1.0, inertia=np.eye(3), geometry="box"), "Shape"),
    (lambda: Arm(model="a.sdf", grasp=np.eye(4)), "RigidTransform"),
    (lambda: Arm(model="a.sdf", grasp=RigidTransform(), effort_limits=(1.0, "x")), "entry 2 must be a number"),
    (lambda: Arm(model="a.sdf", grasp=RigidTransform(), velocity_limits=(1.0, -2.0)), "must be positive"),
    (lambda: Arm(model="a.sdf", grasp=RigidTransform(), nominal_positions=(0.0, np.nan)), "finite"),
    (lambda: Arm(model="a.sdf", grasp=RigidTransform(), planar_elbow_sign=2), "planar_elbow_sign"),
])
def test_bad_descriptions_are_the_package_error(make, message):
    with pytest.raises(CmmsError, match=message):
        make()


def test_limit_counts_must_match_the_joints():
    arm = dataclasses.replace(bar_system().arms[0], effort_limits=(100.0, 80.0))
    with pytest.raises(CmmsError, match="arm 1 has 3 joints but 2 effort_limits"):
        cmms_drake.CmmsProblem(bar_system(arms=(arm, bar_system().arms[1])))


def test_object_geometry_and_inertia_reach_the_plant():
    carried = CarriedObject(2.5, np.diag([0.01, 0.02, 0.03]), geometry=Box(0.2, 0.05, 0.05), name="plate")
    model = cmms_drake.build_plant(bar_system(object=carried))
    assert model.bar.name() == "plate" and model.bar.default_mass() == 2.5
    np.testing.assert_allclose(model.bar.default_rotational_inertia().CopyToFullMatrix3(),
                               np.diag([0.01, 0.02, 0.03]))


def given_joint_paths(system, samples=401):
    """Each arm's closed-form joint path as a Drake spline of s (q and q' exact at the samples)."""
    from pydrake.trajectories import PiecewisePolynomial
    dynamics = cmms_drake.CmmsProblem(system).dynamics
    s = np.linspace(0.0, 1.0, samples)
    joints = dynamics.joint_path.evaluate_many(s)
    return [PiecewisePolynomial.CubicHermite(s, joints.q[:, part].T, joints.dq[:, part].T)
            for part in dynamics.slices]


def test_joint_paths_given_directly_plan_like_the_closed_form():
    system = cmms_drake.paper_scenario("5.1").to_system()
    arms = tuple(dataclasses.replace(arm, joint_path=path)
                 for arm, path in zip(system.arms, given_joint_paths(system)))
    given = plan(system.replace(arms=arms), "old", num_gridpoints=50)
    closed_form = plan(system, "old", num_gridpoints=50)
    assert given.traversal_time == pytest.approx(closed_form.traversal_time, rel=1e-4)


def test_a_given_joint_path_must_hold_the_grasp():
    system = cmms_drake.paper_scenario("5.1").to_system()
    paths = given_joint_paths(system)
    from pydrake.trajectories import PiecewisePolynomial
    shifted = PiecewisePolynomial.FirstOrderHold([0.0, 1.0], np.column_stack([paths[1].value(0.0)] * 2) + 1e-3)
    arms = (dataclasses.replace(system.arms[0], joint_path=paths[0]),
            dataclasses.replace(system.arms[1], joint_path=shifted))
    with pytest.raises(UnreachableError, match="arm 2's joint_path does not hold the object at s = 0"):
        cmms_drake.CmmsProblem(system.replace(arms=arms))
    wrong_rows = dataclasses.replace(system.arms[0], joint_path=PiecewisePolynomial(np.zeros((2, 1))))
    with pytest.raises(CmmsError, match="arm 1: joint_path must be a Drake Trajectory of 3 rows"):
        cmms_drake.CmmsProblem(system.replace(arms=(wrong_rows, system.arms[1])))


def test_an_arm_may_come_from_a_function_that_adds_it():
    from pydrake.multibody.parsing import Parser
    from cmms_drake.model import ARM_URL, add_package_path

    def add(plant):
        parser = Parser(plant, "built")
        add_package_path(parser)
        (instance,) = parser.AddModels(url=ARM_URL)
        return instance

    system = cmms_drake.paper_scenario("5.1").to_system()
    arms = (dataclasses.replace(system.arms[0], model=add), system.arms[1])
    built = plan(system.replace(arms=arms), "old", num_gridpoints=40)
    assert built.traversal_time == pytest.approx(plan(system, "old", num_gridpoints=40).traversal_time, rel=1e-12)
    broken = (dataclasses.replace(system.arms[0], model=lambda plant: 3), system.arms[1])
    with pytest.raises(CmmsError, match="must return the ModelInstanceIndex"):
        cmms_drake.CmmsProblem(system.replace(arms=broken))

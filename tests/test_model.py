import numpy as np
import pytest
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant

from cmms_drake import build_plant, paper_scenario
from cmms_drake.model import ARM_JOINTS, ARM_URL, add_package_path, plane_to_world
from cmms_drake.scenario import REFERENCE_ARM_TORQUE_LIMITS

LENGTHS, MASSES, RADIUS = (1.0, 1.0, 0.1), (5.0, 4.0, 0.5), 0.1


def test_arm_model_matches_paper_eq_37():
    plant = MultibodyPlant(0.0)
    parser = Parser(plant)
    add_package_path(parser)
    (arm,) = parser.AddModels(url=ARM_URL)
    plant.Finalize()
    for j, (length, mass) in enumerate(zip(LENGTHS, MASSES)):
        body = plant.GetBodyByName(f"link{j + 1}", arm)
        M = body.default_spatial_inertia()
        assert M.get_mass() == pytest.approx(mass)
        np.testing.assert_allclose(M.get_com(), [length / 2, 0, 0], atol=1e-12)
        I_com = M.Shift(M.get_com()).CalcRotationalInertia().CopyToFullMatrix3()
        # Eq. (37): about the plane's normal (y) and the other transverse axis.
        expected = mass * (3 * RADIUS ** 2 + length ** 2) / 12
        assert I_com[1, 1] == pytest.approx(expected, rel=1e-12)
        assert I_com[2, 2] == pytest.approx(expected, rel=1e-12)
        assert I_com[0, 0] == pytest.approx(mass * RADIUS ** 2 / 2, rel=1e-12)
    limits = [plant.GetJointActuatorByName(name, arm).effort_limit() for name in ARM_JOINTS]
    assert tuple(limits) == REFERENCE_ARM_TORQUE_LIMITS
    for name in ARM_JOINTS:
        np.testing.assert_array_equal(plant.GetJointByName(name, arm).revolute_axis(), [0, -1, 0])


def test_two_arm_plant_places_arms_and_limits():
    scenario = paper_scenario("5.3")
    model = build_plant(scenario)
    plant = model.plant
    assert plant.num_actuators() == 6
    assert plant.num_velocities() == 12  # 2 x 3 joints + the free bar
    context = plant.CreateDefaultContext()
    for arm, base in enumerate(scenario.base_positions):
        X = plant.GetFrameByName("base", model.arms[arm]).CalcPoseInWorld(context)
        np.testing.assert_allclose(X.translation(), [base[0], 0, base[1]])
        limits = [plant.get_joint_actuator(i).effort_limit() for i in
                  [plant.GetJointActuatorByName(n, model.arms[arm]).index() for n in ARM_JOINTS]]
        assert tuple(limits) == scenario.torque_limits[arm]
    assert model.bar.default_mass() == scenario.object_mass
    X_WB = plant.EvalBodyPoseInWorld(context, model.bar)
    np.testing.assert_allclose(X_WB.translation(), [0.35, 0, 1.0])


def test_plane_angles_turn_counter_clockwise_about_joint_axis():
    X = plane_to_world((1.0, 2.0), np.pi / 2)
    np.testing.assert_allclose(X.rotation().matrix() @ [1, 0, 0], [0, 0, 1], atol=1e-15)
    np.testing.assert_allclose(X.translation(), [1, 0, 2])


def test_welded_plant_has_no_free_body():
    model = build_plant(paper_scenario("5.1"), weld_object_to=1)
    assert model.plant.num_velocities() == 6
    assert model.welded_to == 1

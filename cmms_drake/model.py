"""The Drake model: both arms at the scenario's bases and the bar, in the world x-z plane.

The paper's plane (x right, y up) is Drake's world x-z plane: a point (x, y)
is the world point (x, 0, y), and an angle theta (counter-clockwise in the
paper) is a rotation by -theta about world y, which is a rotation by +theta
about the joints' axis (0, -1, 0). Gravity is Drake's default (0, 0, -9.81),
the paper's (0, -9.81).

The arm comes from ``models/planar_3r_arm.sdf`` (``package://cmms_drake/``);
the bar is made from the scenario (its mass and grasp separation can be
overridden) with frames ``grasp_1`` and ``grasp_2`` at the grasp points.
"""

from importlib import resources
from typing import NamedTuple

import numpy as np
from pydrake.geometry import Box
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import FixedOffsetFrame, SpatialInertia

from cmms_drake.kinematics import ArmGeometry

ARM_URL = "package://cmms_drake/planar_3r_arm.sdf"
ARM_JOINTS = ("joint1", "joint2", "joint3")
NUM_ARMS = 2
BAR_COLOR = np.array([0.85, 0.2, 0.2, 1.0])


def models_directory():
    """The folder of the shipped models (holds ``package.xml``)."""
    return str(resources.files("cmms_drake.models"))


def add_package_path(parser):
    """Let ``parser`` resolve ``package://cmms_drake/...`` to the shipped models."""
    if not parser.package_map().Contains("cmms_drake"):
        parser.package_map().Add("cmms_drake", models_directory())


def plane_to_world(xy, theta=0.0):
    """Pose in the world of a frame at paper-plane point ``xy`` (m) turned by ``theta`` (rad)."""
    return RigidTransform(RotationMatrix.MakeYRotation(-theta), [xy[0], 0.0, xy[1]])


def plane_vector_to_world(v):
    """A paper-plane vector (2,) as a world vector (3,)."""
    return np.array([v[0], 0.0, v[1]])


#: The plane's normal (the paper's z axis, out of the page) as a world vector.
PLANE_NORMAL = np.array([0.0, -1.0, 0.0])


def grasp_offsets(scenario):
    """Grasp point of each arm in the bar's frame, shape (2, 2), m: (-d/2, 0) and (+d/2, 0)."""
    half = 0.5 * scenario.grasp_separation
    return np.array([[-half, 0.0], [half, 0.0]])


class CmmsModel(NamedTuple):
    """Handles into a plant made by :func:`add_cmms_model`.

    Attributes:
        plant: the MultibodyPlant.
        arms: the two arms' ModelInstanceIndex.
        bar: the bar's RigidBody.
        tips: each arm's "tip" Frame.
        grasps: the bar's "grasp_1" and "grasp_2" Frames.
        welded_to: None, or the arm index (0 or 1) the bar is welded to.
    """

    plant: MultibodyPlant
    arms: tuple
    bar: object
    tips: tuple
    grasps: tuple
    welded_to: object

    def arm_velocity_indices(self, arm):
        """Indices of arm ``arm``'s joints in the plant's generalized velocities, shape (3,)."""
        return np.array([self.plant.GetJointByName(name, self.arms[arm]).velocity_start()
                         for name in ARM_JOINTS])

    def actuation_indices(self, arm):
        """Indices of arm ``arm``'s actuators in the plant's actuation vector, shape (3,)."""
        return np.array([self.plant.GetJointActuatorByName(name, self.arms[arm]).input_start()
                         for name in ARM_JOINTS])

    def arm_geometry(self, arm, base):
        """The :class:`~cmms_drake.kinematics.ArmGeometry` of arm ``arm`` read from the model."""
        plant, instance = self.plant, self.arms[arm]
        offsets = [plant.GetJointByName(name, instance).frame_on_parent()
                   .GetFixedPoseInBodyFrame().translation()[0] for name in ARM_JOINTS[1:]]
        tip = plant.GetFrameByName("tip", instance).GetFixedPoseInBodyFrame().translation()[0]
        return ArmGeometry(np.array(base, dtype=float), np.array(offsets + [tip]))


def add_cmms_model(plant, scenario, weld_object_to=None):
    """Add both arms and the bar of ``scenario`` to a plant that is not yet finalized.

    Args:
        plant: a MultibodyPlant (with or without a SceneGraph).
        scenario: a :class:`~cmms_drake.scenario.Scenario`.
        weld_object_to: None (the bar is a free body) or 0 / 1: the bar is
            welded to that arm's tip at its grasp (a fixed load split).

    Returns:
        A :class:`CmmsModel`. The arms' actuators get the scenario's torque
        limits as effort limits; the bar's default pose is the path start.
    """
    parser = Parser(plant)
    parser.SetAutoRenaming(True)
    add_package_path(parser)
    arms, tips = [], []
    for arm in range(NUM_ARMS):
        (instance,) = parser.AddModels(url=ARM_URL)
        plant.RenameModelInstance(instance, f"arm{arm + 1}")
        plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("base", instance),
                         plane_to_world(scenario.base_positions[arm]))
        for name, limit in zip(ARM_JOINTS, scenario.torque_limits[arm]):
            plant.GetJointActuatorByName(name, instance).set_effort_limit(limit)
        arms.append(instance)
        tips.append(plant.GetFrameByName("tip", instance))
    bar, grasps = _add_bar(plant, scenario)
    if weld_object_to is None:
        plant.SetDefaultFloatingBaseBodyPose(bar, plane_to_world(scenario.path_start))
    else:
        plant.WeldFrames(tips[weld_object_to], bar.body_frame(),
                         tip_to_bar(scenario, weld_object_to))
    return CmmsModel(plant, tuple(arms), bar, tuple(tips), tuple(grasps), weld_object_to)


def tip_to_bar(scenario, arm):
    """X_TB: the bar's frame in arm ``arm``'s tip frame for the scenario's rigid grasp."""
    X_BT = plane_to_world(grasp_offsets(scenario)[arm], scenario.tip_angles[arm])
    return X_BT.inverse()


def _add_bar(plant, scenario):
    instance = plant.AddModelInstance("bar")
    d, t = scenario.grasp_separation, scenario.object_thickness
    bar = plant.AddRigidBody(
        "bar", instance, SpatialInertia.SolidBoxWithMass(scenario.object_mass, d, t, t))
    if plant.geometry_source_is_registered():
        plant.RegisterVisualGeometry(bar, RigidTransform(), Box(d, t, t), "bar_visual", BAR_COLOR)
    grasps = [plant.AddFrame(_fixed_frame(f"grasp_{arm + 1}", bar, offset))
              for arm, offset in enumerate(grasp_offsets(scenario))]
    return bar, grasps


def _fixed_frame(name, body, offset):
    return FixedOffsetFrame(name, body.body_frame(), plane_to_world(offset))


def build_plant(scenario, time_step=0.0, weld_object_to=None):
    """A finalized MultibodyPlant of ``scenario`` (no SceneGraph) and its :class:`CmmsModel`."""
    plant = MultibodyPlant(time_step)
    model = add_cmms_model(plant, scenario, weld_object_to)
    plant.Finalize()
    return model

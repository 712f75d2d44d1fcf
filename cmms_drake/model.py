"""The Drake model of a cooperative system: its arms welded at their bases and the object.

:func:`add_cmms_model` adds a :class:`~cmms_drake.system.CooperativeSystem`
(or a paper :class:`~cmms_drake.scenario.Scenario`) to a plant: each arm parsed
from its model file (:func:`cmms_drake.robots.load_arm`), the object as a free
body whose frame O is at its centre of mass, or welded to one arm's
end-effector frame (a fixed load split). :func:`joint_limits` resolves each
joint's effort, velocity and acceleration limits (the model's unless overridden).

The shipped models live in ``models/`` (``package://cmms_drake/...``); the
paper's arm is ``planar_3r_arm.sdf``. The paper's plane is Drake's x-z plane
(:mod:`cmms_drake.plane`).
"""

from importlib import resources
from pathlib import Path
from typing import NamedTuple

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import FixedOffsetFrame

from cmms_drake.errors import CmmsError, check_count
from cmms_drake.kinematics import ArmGeometry
from cmms_drake.plane import (PAPER_AXES_IN_WORLD, PLANE_NORMAL, plane_to_world,  # noqa: F401 (re-exported)
                              plane_vector_to_world)
from cmms_drake.robots import arm_joints, load_arm
from cmms_drake.system import as_system

ARM_URL = "package://cmms_drake/planar_3r_arm.sdf"
ARM_JOINTS = ("joint1", "joint2", "joint3")


def models_directory():
    """The folder of the shipped models (holds ``package.xml``).

    Installed, it is the ``cmms_drake.models`` package; run from a source tree (whose
    ``cmms_drake`` folder shadows the installed package) it is the tree's ``models/``.
    """
    try:
        return str(resources.files("cmms_drake.models"))
    except ModuleNotFoundError:
        source = Path(__file__).resolve().parent.parent / "models"
        if not (source / "package.xml").is_file():
            raise CmmsError(f"cmms_drake's models are missing: neither the installed cmms_drake.models "
                            f"nor {source} exists; reinstall the package") from None
        return str(source)


def arm_instance_name(arm, k):
    """The model instance name of arm ``k`` (an :class:`~cmms_drake.system.Arm`) in the plant,
    and its name in the parser's errors: its label without spaces ("arm1")."""
    return arm.label(k).replace(" ", "")


def arm_package_paths(arm):
    """{package name: directory} that an :class:`~cmms_drake.system.Arm`'s model is parsed with:
    the shipped models' (``cmms_drake``) and the arm's own ``package_paths``."""
    return {"cmms_drake": models_directory(), **dict(arm.package_paths)}


def add_package_path(parser):
    """Let ``parser`` resolve ``package://cmms_drake/...`` to the shipped models."""
    if not parser.package_map().Contains("cmms_drake"):
        parser.package_map().Add("cmms_drake", models_directory())


class CmmsModel(NamedTuple):
    """Handles into a plant made by :func:`add_cmms_model`.

    Attributes:
        plant: the MultibodyPlant.
        arms: each arm's ModelInstanceIndex, (K,).
        bar: the object's RigidBody (its frame is O, at the centre of mass).
        tips: each arm's end-effector Frame E, (K,).
        grasps: frames on the object at each arm's grasp, X_OE, (K,).
        welded_to: None, or the arm index the object is welded to.
    """

    plant: MultibodyPlant
    arms: tuple
    bar: object
    tips: tuple
    grasps: tuple
    welded_to: object

    def arm_joints(self, arm):
        """The joints of arm ``arm`` that move (one or more DoF), in velocity order."""
        return arm_joints(self.plant, self.arms[arm])

    def arm_velocity_indices(self, arm):
        """Indices of arm ``arm``'s joints in the plant's generalized velocities, shape (n_i,)."""
        return np.array([j.velocity_start() for j in self.arm_joints(arm)], dtype=int)

    def arm_position_indices(self, arm):
        """Indices of arm ``arm``'s joints in the plant's generalized positions, shape (n_i,)."""
        return np.array([j.position_start() for j in self.arm_joints(arm)], dtype=int)

    def actuation_indices(self, arm):
        """Indices of arm ``arm``'s actuators in the plant's actuation vector, shape (n_i,)."""
        by_joint = actuators_by_joint(self.plant)
        return np.array([by_joint[j.index()].input_start() for j in self.arm_joints(arm)], dtype=int)

    def joint_slices(self):
        """Each arm's slice of the stacked joint vector (arm 1's joints, then arm 2's, ...)."""
        counts = [len(self.arm_joints(arm)) for arm in range(len(self.arms))]
        ends = np.cumsum(counts)
        return tuple(slice(int(end - n), int(end)) for n, end in zip(counts, ends))

    def arm_geometry(self, arm):
        """The :class:`~cmms_drake.kinematics.ArmGeometry` of a planar 3R arm ``arm``: its base
        in the paper's plane and link lengths read from the model's joint offsets and tip."""
        plant, joints = self.plant, self.arm_joints(arm)
        X_WB = joints[0].frame_on_parent().CalcPoseInWorld(plant.CreateDefaultContext())
        offsets = [j.frame_on_parent().GetFixedPoseInBodyFrame().translation()[0] for j in joints[1:]]
        tip = self.tips[arm].GetFixedPoseInBodyFrame().translation()[0]
        return ArmGeometry(np.array([X_WB.translation()[0], X_WB.translation()[2]]),
                           np.array(offsets + [tip]))


def add_cmms_model(plant, system, weld_object_to=None):
    """Add the arms and the object of ``system`` to a plant that is not yet finalized.

    Args:
        plant: a MultibodyPlant (with or without a SceneGraph).
        system: a :class:`~cmms_drake.system.CooperativeSystem` or a paper Scenario.
        weld_object_to: None (the object is a free body) or an arm index: the object
            is welded to that arm's end-effector frame at its grasp (a fixed load split).

    Returns:
        A :class:`CmmsModel`. Effort limits given in the system are set on the arms'
        actuators; the object's default pose is the path's start; gravity is the system's.
    """
    system = as_system(system)
    arms, tips = [], []
    for k, arm in enumerate(system.arms):
        instance = load_arm(plant, arm.model, arm_instance_name(arm, k), arm.base_pose,
                            package_paths=arm_package_paths(arm),
                            base_frame=arm.base_frame, trial=False)
        if not plant.HasFrameNamed(arm.end_effector_frame, instance):
            raise CmmsError(f"{arm.label(k)} has no frame named {arm.end_effector_frame!r} "
                            f"(its model {arm.model})")
        arms.append(instance)
        tips.append(plant.GetFrameByName(arm.end_effector_frame, instance))
    bar = _add_object(plant, system.object, len(system.arms))
    grasps = [plant.AddFrame(FixedOffsetFrame(f"grasp_{k + 1}", bar.body_frame(), arm.grasp.inverse()))
              for k, arm in enumerate(system.arms)]
    if weld_object_to is None:
        plant.SetDefaultFloatingBaseBodyPose(bar, system.pose_path.pose(0.0))
    else:
        plant.WeldFrames(tips[weld_object_to], bar.body_frame(), system.arms[weld_object_to].grasp)
    plant.mutable_gravity_field().set_gravity_vector(np.array(system.gravity))
    model = CmmsModel(plant, tuple(arms), bar, tuple(tips), tuple(grasps), weld_object_to)
    _set_effort_limits(model, system)
    return model


def _add_object(plant, carried, num_arms):
    if plant.HasModelInstanceNamed(carried.name):
        raise CmmsError(f"the object's name {carried.name!r} is taken by another model instance of the "
                        "plant (an arm's): name the object otherwise")
    if carried.name in {f"grasp_{k + 1}" for k in range(num_arms)}:
        raise CmmsError(f"the object's name {carried.name!r} is the name of one of its grasp frames: "
                        "name the object otherwise")
    instance = plant.AddModelInstance(carried.name)
    body = plant.AddRigidBody(carried.name, instance, carried.spatial_inertia())
    if carried.geometry is not None and plant.geometry_source_is_registered():
        plant.RegisterVisualGeometry(body, RigidTransform(), carried.geometry, f"{carried.name}_visual",
                                     np.array(carried.color, dtype=float))
    return body


def effort_override(arm, label, n):
    """The effort limits (n,) that ``arm`` (named ``label``, with n joints) sets instead of its
    model's, N m (inf: unbounded), or None if it takes its model's.

    Raises:
        CmmsError: it gives other than n of them.
    """
    return None if isinstance(arm.effort_limits, str) else _override(arm.effort_limits, n, label, "effort_limits")


def _set_effort_limits(model, system):
    for k, arm in enumerate(system.arms):
        joints = model.arm_joints(k)
        limits = effort_override(arm, arm.label(k), len(joints))
        if limits is None:
            continue
        by_joint = actuators_by_joint(model.plant)
        for joint, limit in zip(joints, limits):
            if joint.index() in by_joint:
                by_joint[joint.index()].set_effort_limit(limit)


def actuators_by_joint(plant):
    """{JointIndex: JointActuator} of every actuator in ``plant`` (finalized or not)."""
    actuators = (plant.get_joint_actuator(i) for i in plant.GetJointActuatorIndices())
    return {actuator.joint().index(): actuator for actuator in actuators}


def _check_count(arm, kind, limits, n):
    if len(limits) != n:
        raise CmmsError(f"{arm} has {n} joints but {len(limits)} {kind}")


class JointLimits(NamedTuple):
    """Each joint's symmetric limits, stacked over the arms (arm 1's joints first), shape (n,).

    Attributes:
        effort: N m (or N), inf where unbounded.
        velocity: rad/s (or m/s), inf where unbounded.
        acceleration: rad/s^2 (or m/s^2), inf where unbounded.
        names: "arm k joint j" labels, (n,).
    """

    effort: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    names: tuple


class ModelLimits(NamedTuple):
    """One arm's joints and their limits as its model gives them, each a tuple over the arm's
    moving joints (n_i,).

    Attributes:
        joints: the joints' names.
        effort: each actuator's effort limit, N m (or N), None where the joint has no actuator;
            None as a whole where the system overrides them (its plant holds the overrides).
        velocity: rad/s (or m/s); acceleration: rad/s^2 (or m/s^2); inf where unbounded.
    """

    joints: tuple
    effort: tuple
    velocity: tuple
    acceleration: tuple


def model_limits(model, arm, overridden=False):
    """The :class:`ModelLimits` of arm ``arm`` of a finalized ``model`` (a :class:`CmmsModel`);
    ``overridden``: its system sets the effort limits (then not read: the plant holds those).

    Raises:
        CmmsError: ``arm`` is not the index of one of the model's arms.
    """
    arm = check_count(arm, 0, f"arm must be an arm index in [0, {len(model.arms)})")
    if arm >= len(model.arms):
        raise CmmsError(f"arm must be an arm index in [0, {len(model.arms)}), got {arm}")
    joints, by_joint = model.arm_joints(arm), actuators_by_joint(model.plant)
    return ModelLimits(tuple(joint.name() for joint in joints),
                       None if overridden else
                       tuple(None if joint.index() not in by_joint else float(by_joint[joint.index()].effort_limit())
                             for joint in joints),
                       tuple(abs(float(joint.velocity_upper_limits()[0])) for joint in joints),
                       tuple(abs(float(joint.acceleration_upper_limits()[0])) for joint in joints))


def joint_limits(model, system):
    """The :class:`JointLimits` of ``system`` on its finalized ``model``.

    Raises:
        CmmsError: a joint whose model has no actuator or effort limit and no override
            (names the arm and the joint), or an override of the wrong length.
    """
    system = as_system(system)
    return system_joint_limits(system, arms_model_limits(model, system))


def arms_model_limits(model, system):
    """Each arm's :class:`ModelLimits` (K,) of ``system`` on its finalized ``model``, without the
    effort limits of the arms whose system overrides them."""
    return [model_limits(model, k, not isinstance(arm.effort_limits, str)) for k, arm in enumerate(system.arms)]


def system_joint_limits(system, arm_limits):
    """The :class:`JointLimits` of ``system`` whose arms' models give ``arm_limits`` (K
    :class:`ModelLimits`): each arm's own limits where it asks for its model's, else its
    overrides. Raises as :func:`joint_limits`, and if ``arm_limits`` are not K."""
    system = as_system(system)
    if len(arm_limits) != system.num_arms:
        raise CmmsError(f"{system.name!r} has {system.num_arms} arms but {len(arm_limits)} arms' model limits were given")
    effort, velocity, acceleration, names = [], [], [], []
    for k, (arm, limits) in enumerate(zip(system.arms, arm_limits)):
        label, n = arm.label(k), len(limits.joints)
        names += [f"{label} joint {j + 1}" for j in range(n)]
        override = effort_override(arm, label, n)
        effort.append(_model_effort(limits, label) if override is None else override)
        for stacked, kind, own in ((velocity, "velocity_limits", limits.velocity),
                                   (acceleration, "acceleration_limits", limits.acceleration)):
            value = getattr(arm, kind)
            stacked.append(np.array(own) if isinstance(value, str) else _override(value, n, label, kind))
    limits = JointLimits(np.concatenate(effort), np.concatenate(velocity), np.concatenate(acceleration),
                         tuple(names))
    _check_resolvable(limits)
    return limits


#: The least torque limit the planner keeps, as a share of the system's largest finite one: a
#: plan's torques are resolved relative to the largest ones (its wrench trajectory is linear
#: between samples; its stages and checks have tolerances of their terms' size), so a joint
#: limited far below the others is passed by far between samples (measured on the paper's
#: pair: by 0.4% at a share of 3e-7, 26 times at 1e-7, 38 times at 1e-8; at 1e-5 and above as by
#: any joint, at most 1e-3 on ten gridpoints).
MIN_TORQUE_SHARE = 1e-5


def _check_resolvable(limits):
    """Refuse a finite torque limit below :data:`MIN_TORQUE_SHARE` of the largest, naming the joint."""
    effort = np.where(np.isfinite(limits.effort), limits.effort, np.nan)
    if np.all(np.isnan(effort)):
        return
    j, largest = int(np.nanargmin(effort)), float(np.nanmax(effort))
    if effort[j] < MIN_TORQUE_SHARE * largest:
        raise CmmsError(f"the torque limit of {limits.names[j]} is {effort[j]:.3g} N m, less than "
                        f"{MIN_TORQUE_SHARE:g} of the largest ({largest:.6g} N m): plans resolve torques relative "
                        "to the largest limit, and would pass this one between their samples; give that joint a "
                        f"limit of at least {MIN_TORQUE_SHARE * largest:.3g} N m (or None: unbounded)")


def _override(value, n, label, kind):
    limits = np.full(n, np.inf) if value is None else np.array(value, dtype=float)
    _check_count(label, kind, limits, n)
    return limits


def _model_effort(limits, label):
    for j, (joint, limit) in enumerate(zip(limits.joints, limits.effort)):
        if limit is None or not np.isfinite(limit) or limit <= 0:
            why = "no actuator" if limit is None else "no effort limit"
            raise CmmsError(f"{label} joint {j + 1} ({joint}): its model gives {why}; "
                            f"give the arm effort_limits= (None for unbounded torques)")
    return np.array(limits.effort, dtype=float)


def build_plant(system, time_step=0.0, weld_object_to=None):
    """A finalized MultibodyPlant of ``system`` (no SceneGraph) and its :class:`CmmsModel`."""
    plant = MultibodyPlant(time_step)
    model = add_cmms_model(plant, system, weld_object_to)
    plant.Finalize()
    return model


def tip_to_bar(system, arm):
    """X_EO: the object's frame in arm ``arm``'s end-effector frame (its rigid grasp)."""
    return as_system(system).arms[arm].grasp

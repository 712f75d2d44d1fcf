"""What planning needs of a system's plant, remembered without the plant: its layout.

Building a system's MultibodyPlant (parsing each arm's model, welding it, finalizing) costs
milliseconds, more than a cached plan of the paper's arms. A sweep over payloads, torque
limits or paths builds the same arms again and again, yet the planners need of the plant
only where each arm's joints sit in its state, the limits its model gives, its base pose,
its planar geometry and what its dynamics depend on (the key of its generated functions,
:mod:`cmms_drake.symbolic_dynamics`). That is a :class:`PlantLayout`, read once from a
built plant and remembered per :func:`layout_key`: the arms' model files (their versions:
path, modification time and size), names, frames, base poses and packages, and the object's
name. The object's mass and inertia, the grasps, gravity, the path and the overridden limits
are not part of it: the planners take those from the system. Systems with an arm made by a
model function are not remembered (the function may add another arm at its next call).

:class:`~cmms_drake.dynamics.PathDynamics` asks :func:`plant_layout` and builds its plant only
on first use (the continuation IK of spatial arms, a given joint path, the plant's own
coefficients, checks and simulations need it); that plant is then checked to have the
remembered layout.
"""

import threading
from typing import NamedTuple

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.tree import PrismaticJoint, RevoluteJoint, WeldJoint

from cmms_drake.errors import CmmsError
from cmms_drake.kinematics import ArmGeometry
from cmms_drake.model import (ModelLimits, arm_instance_name, arm_package_paths, arms_model_limits, build_plant,
                              effort_override, system_joint_limits)
from cmms_drake.robots import arm_joints, model_version
from cmms_drake.system import as_system

#: Joint types the generated functions support (others raise CmmsError).
SUPPORTED_JOINTS = (RevoluteJoint.kTypeName, PrismaticJoint.kTypeName, WeldJoint.kTypeName)

#: How many layouts are remembered (the oldest are forgotten first).
MAX_LAYOUTS = 256


class ArmLayout(NamedTuple):
    """One arm in its system's plant (plain tuples, so that layouts compare).

    Attributes:
        velocities, positions: its moving joints' indices in the plant's generalized
            velocities and positions, (n_i,).
        limits: its model's :class:`~cmms_drake.model.ModelLimits` (without effort limits where
            its system overrides them).
        base_pose: X_WB of the frame welded to the world, its 3 x 4 matrix by rows (12,), m.
        geometry: its planar (base (x, y), link lengths) as :meth:`CmmsModel.arm_geometry
            <cmms_drake.model.CmmsModel.arm_geometry>` reads them, m.
        structure: (:func:`arm_structure_key`, joint names, end-effector frame name), or the
            message of why its coefficients cannot be generated (an unsupported joint).
    """

    velocities: tuple
    positions: tuple
    limits: ModelLimits
    base_pose: tuple
    geometry: tuple
    structure: object


class PlantLayout(NamedTuple):
    """The layout of a system's plant (see the module's docstring).

    Attributes:
        arms: each arm's :class:`ArmLayout`, (K,).
        num_velocities: the plant's generalized velocities, nv.
        object_velocity_start: the object's first generalized velocity (None if welded).
        welded_to: None, or the arm the object is welded to.
    """

    arms: tuple
    num_velocities: int
    object_velocity_start: object
    welded_to: object

    @classmethod
    def of(cls, model, system):
        """The layout of ``system``'s finalized :class:`~cmms_drake.model.CmmsModel` ``model``.

        Raises:
            CmmsError: the model is not one of ``system`` (another number of arms).
        """
        system = as_system(system)
        if len(model.arms) != system.num_arms:
            raise CmmsError(f"the model has {len(model.arms)} arms, {system.name!r} {system.num_arms}")
        plant = model.plant
        context = plant.CreateDefaultContext()
        arms, limits = [], arms_model_limits(model, system)
        for k, (instance, tip) in enumerate(zip(model.arms, model.tips)):
            joints = model.arm_joints(k)
            geometry = model.arm_geometry(k) if joints else None
            try:
                structure = (arm_structure_key(plant, instance, tip), tuple(joint.name() for joint in joints),
                             tip.name())
            except CmmsError as error:
                structure = str(error)
            arms.append(ArmLayout(
                tuple(int(joint.velocity_start()) for joint in joints),
                tuple(int(joint.position_start()) for joint in joints),
                limits[k],
                tuple(world_weld_frame(plant, instance).CalcPoseInWorld(context).GetAsMatrix34().ravel()),
                None if geometry is None else (tuple(geometry.base), tuple(geometry.lengths)), structure))
        start = None if model.welded_to is not None else int(model.bar.floating_velocities_start_in_v())
        return cls(tuple(arms), int(plant.num_velocities()), start, model.welded_to)

    @property
    def slices(self):
        """Each arm's slice of the stacked joint vector (arm 1's joints, then arm 2's, ...)."""
        ends = np.cumsum([len(arm.velocities) for arm in self.arms])
        return tuple(slice(int(end - len(arm.velocities)), int(end)) for arm, end in zip(self.arms, ends))

    def velocity_indices(self):
        """The arms' joints in the plant's generalized velocities, stacked, (n,)."""
        return np.array([i for arm in self.arms for i in arm.velocities], dtype=int)

    def position_indices(self):
        """The arms' joints in the plant's generalized positions, stacked, (n,)."""
        return np.array([i for arm in self.arms for i in arm.positions], dtype=int)

    def object_velocities(self):
        """The object's six generalized velocities [w; v] in the plant's, (6,)."""
        if self.object_velocity_start is None:
            raise CmmsError("the object is welded to an arm: it has no velocities of its own")
        return np.arange(self.object_velocity_start, self.object_velocity_start + 6)

    def base_pose(self, arm):
        """X_WB of arm ``arm``'s frame welded to the world."""
        return RigidTransform(np.array(self.arms[arm].base_pose).reshape(3, 4))

    def arm_geometry(self, arm):
        """The :class:`~cmms_drake.kinematics.ArmGeometry` of arm ``arm`` (a planar 3R arm's)."""
        base, lengths = self.arms[arm].geometry
        return ArmGeometry(np.array(base), np.array(lengths))

    def structure(self, arm):
        """(structure key, joint names, end-effector frame name) of arm ``arm``.

        Raises:
            CmmsError: its coefficients cannot be generated (a joint type other than
                :data:`SUPPORTED_JOINTS`).
        """
        structure = self.arms[arm].structure
        if isinstance(structure, str):
            raise CmmsError(structure)
        return structure

    def joint_limits(self, system):
        """The :class:`~cmms_drake.model.JointLimits` of ``system`` (whose plant this is the
        layout of), as :func:`~cmms_drake.model.joint_limits` reads them from its plant."""
        return system_joint_limits(system, [arm.limits for arm in self.arms])


def layout_key(system):
    """What a free object's system's :class:`PlantLayout` depends on, as a hashable tuple (see
    the module's docstring); None if an arm's model is a function.

    Raises:
        CmmsError: an arm's model file or package is missing.
    """
    system = as_system(system)
    arms = []
    for k, arm in enumerate(system.arms):
        if callable(arm.model):
            return None
        arms.append((model_version(arm.model, arm_instance_name(arm, k), arm_package_paths(arm)), arm.label(k),
                     arm.end_effector_frame, arm.base_frame, tuple(arm.base_pose.GetAsMatrix34().ravel()),
                     arm.package_paths, isinstance(arm.effort_limits, str)))
    return tuple(arms), system.object.name


_LAYOUTS, _LOCK = {}, threading.Lock()


def plant_layout(system):
    """(layout, model): the :class:`PlantLayout` of ``system``'s plant with a free object, and
    the :class:`~cmms_drake.model.CmmsModel` built to read it, None if it was remembered
    (thread-safe; threads asking at once may each build one).

    Raises:
        CmmsError: as :func:`~cmms_drake.model.build_plant` (a remembered layout is checked
            for what that checks beyond the key: the effort overrides' lengths).
    """
    system = as_system(system)
    key = layout_key(system)
    with _LOCK:
        layout = _LAYOUTS.get(key)
    if layout is not None:
        for k, (arm, placed) in enumerate(zip(system.arms, layout.arms)):
            effort_override(arm, arm.label(k), len(placed.velocities))
        return layout, None
    model = build_plant(system)
    layout = PlantLayout.of(model, system)
    if key is not None:
        with _LOCK:
            if key not in _LAYOUTS and len(_LAYOUTS) >= MAX_LAYOUTS:
                del _LAYOUTS[next(iter(_LAYOUTS))]
            _LAYOUTS[key] = layout
    return layout, model


def built_plant(system, layout):
    """``build_plant(system)``, checked to have the remembered ``layout`` (the one planned with).

    Raises:
        CmmsError: the plant's layout differs (an arm's model file changed in place?).
    """
    model = build_plant(system)
    if PlantLayout.of(model, system) != layout:
        raise CmmsError(f"the plant of {as_system(system).name!r} built now differs from the one planned with "
                        "(an arm's model file changed in place since?): prepare the problem again")
    return model


def clear_layouts():
    """Forget every remembered layout."""
    with _LOCK:
        _LAYOUTS.clear()


def arm_structure_key(plant, instance, tip):
    """What the dynamics of an arm in its base frame depend on, as a hashable tuple.

    The bodies (name, spatial inertia), the joints (type, bodies, frame poses, axis, rotor
    inertia and gear ratio, except the base's weld pose in the world), the moving joints'
    order and the end-effector frame ``tip``'s pose in its body.

    Raises:
        CmmsError: a joint type other than :data:`SUPPORTED_JOINTS`.
    """
    def pose(frame):
        X = frame.GetFixedPoseInBodyFrame()
        return frame.body().name(), tuple(X.GetAsMatrix34().ravel())

    actuators = {plant.get_joint_actuator(i).joint().index(): plant.get_joint_actuator(i)
                 for i in plant.GetJointActuatorIndices(instance)}
    bodies = tuple((plant.get_body(i).name(), tuple(plant.get_body(i).default_spatial_inertia()
                                                    .CopyToFullMatrix6().ravel()))
                   for i in plant.GetBodyIndices(instance))
    joints = []
    for joint in (plant.get_joint(i) for i in plant.GetJointIndices(instance)):
        if joint.type_name() not in SUPPORTED_JOINTS:
            raise CmmsError(f"symbolic coefficients support {SUPPORTED_JOINTS} joints; "
                            f"{joint.name()!r} is a {joint.type_name()} joint")
        to_world = joint.parent_body().index() == plant.world_body().index()
        parent = None if to_world else pose(joint.frame_on_parent())  # the base's pose is not structure
        parameters = (joint.revolute_axis() if isinstance(joint, RevoluteJoint) else
                      joint.translation_axis() if isinstance(joint, PrismaticJoint) else
                      () if to_world else joint.X_FM().GetAsMatrix34().ravel())
        actuator = actuators.get(joint.index())
        rotor = () if actuator is None else (actuator.default_rotor_inertia(), actuator.default_gear_ratio())
        joints.append((joint.name(), joint.type_name(), parent, pose(joint.frame_on_child()),
                       tuple(parameters), rotor))
    order = tuple(joint.name() for joint in arm_joints(plant, instance))
    return bodies, tuple(joints), order, pose(tip)


def world_weld_frame(plant, instance):
    """The frame of arm ``instance`` welded to the world."""
    world = plant.world_body().index()
    for joint in (plant.get_joint(i) for i in plant.GetJointIndices(instance)):
        if joint.parent_body().index() == world:
            return joint.frame_on_child()
    raise CmmsError(f"{plant.GetModelInstanceName(instance)} is not welded to the world")

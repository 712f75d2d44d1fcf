"""Built-in cooperative systems: the paper's pair, three planar arms and two UR5 arms.

* :func:`paper_pair` is the paper's Sec. 5 example (= :func:`cmms_drake.paper_scenario`);
* :func:`three_planar_arms`: the paper's arm three times under one bar;
* :func:`ur5_pair`: two real UR5 arms (the PyPI package ``example-robot-data``,
  ``pip install 'cmms_drake[robots]'``) carrying a box along a spatial path.

Each takes overrides: any field of :class:`~cmms_drake.system.CooperativeSystem`
(``path``, ``internal_force_limits``, ``contact``, ...), ``object_mass`` (kg), and
``effort_limits``, ``velocity_limits``, ``acceleration_limits`` for every arm
(one sequence per joint for all arms, a sequence of them per arm, or None).
"""

import dataclasses

import numpy as np
from pydrake.geometry import Box
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.tree import SpatialInertia

from cmms_drake.errors import CmmsError, plain
from cmms_drake.model import ARM_URL
from cmms_drake.path import StraightLinePath
from cmms_drake.plane import plane_to_world
from cmms_drake.pose_path import LinearPosePath
from cmms_drake.robots import ur5_package_paths, ur5_urdf
from cmms_drake.scenario import REFERENCE_ARM_TORQUE_LIMITS, paper_scenario
from cmms_drake.system import FROM_MODEL, Arm, CarriedObject, CooperativeSystem

_ARM_LIMITS = ("effort_limits", "velocity_limits", "acceleration_limits")


def paper_pair(case="5.1", **overrides):
    """The paper's two planar 3R arms of Sec. ``case`` (the same as :func:`~cmms_drake.paper_scenario`)."""
    return paper_scenario(case, **overrides)


def three_planar_arms(**overrides):
    """The paper's arm three times under one 3 kg bar in the paper's plane.

    Bases at (0, 0), (0.7, 0) and (1.4, 0); the bar (0.7 m, inertia m L^2 / 12 about the
    plane's normal) is held at its centre of mass + (-0.35, 0), (0, 0) and (+0.35, 0), with
    link 3 at the absolute angles 0, pi/2 (the middle arm from below) and pi, elbow signs
    (-1, +1, +1); its centre of mass moves on a line from (0.7, 1.0) to (0.85, 1.35)
    without turning. Torque limits 100, 80, 50 N m per arm; no velocity limits.
    """
    mass, length, radius = 3.0, 0.7, 0.025
    grasps = ((-0.35, 0.0, 0.0, -1), (0.0, 0.0, np.pi / 2, 1), (0.35, 0.0, np.pi, 1))
    arms = tuple(
        Arm(model=ARM_URL, end_effector_frame="tip", base_frame="base",
            base_pose=plane_to_world((0.7 * k, 0.0)), grasp=plane_to_world((x, y), angle).inverse(),
            planar_elbow_sign=sign, effort_limits=REFERENCE_ARM_TORQUE_LIMITS,
            velocity_limits=None, acceleration_limits=None)
        for k, (x, y, angle, sign) in enumerate(grasps))
    bar = CarriedObject(mass, _rod_inertia(mass, length, radius), geometry=Box(length, 0.05, 0.05),
                        name="bar")
    system = CooperativeSystem(arms, bar, StraightLinePath((0.7, 1.0), (0.85, 1.35)),
                               name="three planar arms")
    return _overridden(system, overrides)


def _rod_inertia(mass, length, radius):
    """A solid rod along x: m L^2 / 12 about y and z (the plane's normal is y), m r^2 / 2 about x."""
    transverse = mass * length ** 2 / 12.0
    return np.diag([0.5 * mass * radius ** 2, transverse, transverse])


def ur5_pair(**overrides):
    """Two UR5 arms (``example-robot-data``) carrying a 4 kg box along a spatial path.

    World z up; arm A's ``base_link`` at (-0.7, 0, 0), arm B's at (0.7, 0, 0) turned pi
    about z. The box (0.5 x 0.1 x 0.1 m, frame O at its centre of mass, long axis O's x)
    is held by each ``tool0`` at X_EO: A [[0, 0, 1], [0, -1, 0], [1, 0, 0]], B
    [[0, 0, 1], [0, 1, 0], [-1, 0, 0]], both translated (0, 0, 0.25) m, so that A holds
    the end at O's x = -0.25 and B the end at +0.25. O moves on a line from
    (0.05, -0.15, 0.2) to (-0.05, 0.15, 0.45) m and turns by -0.4 s rad about
    (1, 0, 1)/sqrt(2). IK branch at s = 0 from q = (0, -1.2, 1.8, -0.6, 1.5708, 0).
    Effort limits 150, 150, 150, 28, 28, 28 N m and velocity limits from the URDF
    (``velocity_limits=None`` drops them).

    Raises:
        MissingExtraError: the ``robots`` extra is not installed.
    """
    urdf, packages = ur5_urdf(), ur5_package_paths()
    nominal = (0.0, -1.2, 1.8, -0.6, 1.5708, 0.0)
    grasp_A = RigidTransform(RotationMatrix(np.array([[0.0, 0, 1], [0, -1, 0], [1, 0, 0]])), [0, 0, 0.25])
    grasp_B = RigidTransform(RotationMatrix(np.array([[0.0, 0, 1], [0, 1, 0], [-1, 0, 0]])), [0, 0, 0.25])
    bases = (RigidTransform([-0.7, 0.0, 0.0]), RigidTransform(RotationMatrix.MakeZRotation(np.pi), [0.7, 0.0, 0.0]))
    arms = tuple(Arm(model=urdf, package_paths=packages, base_frame="base_link", end_effector_frame="tool0",
                     base_pose=base, grasp=grasp, nominal_positions=nominal, name=name,
                     effort_limits=(150.0, 150.0, 150.0, 28.0, 28.0, 28.0), velocity_limits=FROM_MODEL,
                     acceleration_limits=None)
                 for name, base, grasp in (("arm A", bases[0], grasp_A), ("arm B", bases[1], grasp_B)))
    box = CarriedObject(4.0, SpatialInertia.SolidBoxWithMass(4.0, 0.5, 0.1, 0.1), geometry=Box(0.5, 0.1, 0.1),
                        name="box")
    path = LinearPosePath((0.05, -0.15, 0.2), (-0.05, 0.15, 0.45), axis=(1.0, 0.0, 1.0), angle=-0.4)
    return _overridden(CooperativeSystem(arms, box, path, name="UR5 pair"), overrides)


def _overridden(system, overrides):
    """``system`` with ``overrides`` (system fields, ``object_mass``, every arm's limits)."""
    overrides = dict(overrides)
    fields = {f.name for f in dataclasses.fields(CooperativeSystem)} - {"arms", "object"}
    accepted = sorted(fields | {"object_mass"} | set(_ARM_LIMITS))
    unknown = sorted(set(overrides) - set(accepted))
    if unknown:
        raise CmmsError(f"unknown override(s) {unknown}; accepted: {accepted}")
    arms = system.arms
    for kind in _ARM_LIMITS:
        if kind in overrides:
            values = _per_arm(overrides.pop(kind), len(arms), kind)
            arms = tuple(dataclasses.replace(arm, **{kind: value}) for arm, value in zip(arms, values))
    carried = system.object
    if "object_mass" in overrides:
        mass = overrides.pop("object_mass")
        carried = dataclasses.replace(carried, mass=mass, inertia=_scaled(carried, mass))
    return system.replace(arms=arms, object=carried, **overrides)


def _per_arm(value, num_arms, kind):
    """An arm-limit override for every arm: None, one sequence for all, or one per arm."""
    if value is None or isinstance(value, str) or not any(v is None or np.ndim(v) > 0 for v in value):
        return [value] * num_arms
    if len(value) != num_arms:
        raise CmmsError(f"{kind} override has {len(value)} rows for {num_arms} arms")
    return list(value)


def _scaled(carried, mass):
    """The object's inertia for a new mass (the same shape: scaled by the mass ratio)."""
    try:
        ratio = float(mass) / carried.mass
    except (TypeError, ValueError):
        raise CmmsError(f"object_mass must be a number, got {plain(mass)}") from None
    return carried.inertia * ratio

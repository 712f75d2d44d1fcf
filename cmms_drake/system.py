"""A cooperative multi-manipulator system: K arms from Drake models holding one object.

The centre of the package: :class:`CooperativeSystem` is what ``plan()``,
``acceleration_bounds()``, :class:`~cmms_drake.systems.CmmsPlanner`,
``build_simulation()`` and the plots take. It is immutable; make variants with
:meth:`CooperativeSystem.replace` (or ``dataclasses.replace``).

Each :class:`Arm` is a model file (SDF or URDF path, or a ``package://`` URL),
welded to the world at its base pose; its end-effector frame E holds the
object frame O rigidly at ``grasp`` = X_EO. The object's frame O is at its
centre of mass. Joint limits default to the model's (actuator effort limits,
``Joint.velocity_upper_limits()``, ``Joint.acceleration_upper_limits()``); each
may be overridden per arm, and None means unbounded.

The paper's example (Moon and Ahmad, Sec. 5) is one preset of this:
:func:`cmms_drake.paper_scenario` (see :mod:`cmms_drake.examples`).
"""

import dataclasses
from dataclasses import dataclass, field
import numbers

import numpy as np
from pydrake.geometry import Shape
from pydrake.math import RigidTransform
from pydrake.multibody.tree import SpatialInertia, UnitInertia

from cmms_drake.errors import CmmsError, plain
from cmms_drake.pose_path import PosePath, as_pose_path
from cmms_drake.path import ObjectPath

#: A limit read from the arm's model (the default of every :class:`Arm` limit).
FROM_MODEL = "model"
CONTACT_TYPES = ("rigid", "soft")
#: Rows of an internal-force bound (eq. 8): forces and moments in the path frame.
INTERNAL_ROWS = ("f_t", "f_n", "f_b", "m_t", "m_n", "m_b")


@dataclass(frozen=True, eq=False)
class Arm:
    """One arm of a cooperative system.

    Attributes:
        model: the arm's model: an SDF or URDF file path or a ``package://`` URL, or a
            function ``add(plant) -> ModelInstanceIndex`` that adds the arm to a plant not yet
            finalized (for arms built in code; it is called for every plant the package builds:
            planning, welded baselines, simulation).
        grasp: X_EO, the object frame's pose in the end-effector frame at the grasp
            (``RigidTransform``).
        end_effector_frame: name of the frame E in the model that holds the object.
        base_pose: X_WB, where the model's base frame is welded in the world.
        base_frame: the model's frame welded at ``base_pose`` (default: the body the
            model welds to the world itself, else its root body). A weld to the world
            inside the model (URDF ``world`` links) is replaced.
        nominal_positions: joint positions (n,), rad or m, near which the inverse
            kinematics chooses its branch at s = 0 (required for arms without a closed form).
        name: a name for messages and the model instance (default "arm k").
        package_paths: {package name: directory} the model's ``package://`` URIs need.
        planar_elbow_sign: +1 or -1 marks a planar 3R arm in the paper's plane
            (Drake's x-z plane) whose closed-form inverse kinematics takes this elbow
            branch along planar paths; None uses Drake's IK and continuation.
        effort_limits, velocity_limits, acceleration_limits: per joint (n,), in N m
            (or N), rad/s and rad/s^2; :data:`FROM_MODEL` reads them from the model;
            None (or inf entries) is unbounded. Bounds are symmetric.
        joint_path: optionally the arm's joint path given directly: a Drake ``Trajectory``
            q(s) of n rows over s in [0, 1] (its derivatives are q', q''); the grasp must
            close along it to 1e-6 m and 1e-6 rad. None: found by inverse kinematics.
    """

    model: str
    grasp: RigidTransform
    end_effector_frame: str = "tip"
    base_pose: RigidTransform = field(default_factory=RigidTransform)
    base_frame: str = None
    nominal_positions: tuple = None
    name: str = None
    package_paths: tuple = ()
    planar_elbow_sign: int = None
    effort_limits: object = FROM_MODEL
    velocity_limits: object = FROM_MODEL
    acceleration_limits: object = FROM_MODEL
    joint_path: object = None

    def __post_init__(self):
        if not (isinstance(self.model, str) and self.model) and not callable(self.model):
            raise CmmsError("Arm model must be a file path or package:// URL string, or a function "
                            f"add(plant) -> ModelInstanceIndex, got {plain(self.model)}")
        for name in ("grasp", "base_pose"):
            if not isinstance(getattr(self, name), RigidTransform):
                raise CmmsError(f"Arm {name} must be a pydrake RigidTransform, got "
                                f"{type(getattr(self, name)).__name__}")
        if not isinstance(self.end_effector_frame, str):
            raise CmmsError(f"Arm end_effector_frame must be a frame name, got {plain(self.end_effector_frame)}")
        if self.planar_elbow_sign not in (None, 1, -1) or isinstance(self.planar_elbow_sign, bool):
            raise CmmsError(f"Arm planar_elbow_sign must be +1, -1 or None, got {plain(self.planar_elbow_sign)}")
        paths = dict(self.package_paths)
        object.__setattr__(self, "package_paths", tuple(sorted(paths.items())))
        if self.nominal_positions is not None:
            object.__setattr__(self, "nominal_positions",
                               tuple(_numbers(f"nominal_positions of {self.label(None)}", self.nominal_positions)))
        for kind in ("effort", "velocity", "acceleration"):
            value = getattr(self, f"{kind}_limits")
            if value is not None and not (isinstance(value, str) and value == FROM_MODEL):
                limits = _numbers(f"{kind}_limits of {self.label(None)}", value, allow_inf=True, allow_none=True)
                for j, limit in enumerate(limits):
                    if not limit > 0:
                        raise CmmsError(f"{kind} limit of {self.label(None)} joint {j + 1} is {limit}; "
                                        "limits must be positive (None or inf: unbounded)")
                object.__setattr__(self, f"{kind}_limits", tuple(limits))

    def label(self, index):
        """The arm's name for messages: its ``name``, else "arm {index + 1}"."""
        if self.name is not None:
            return self.name
        return "the arm" if index is None else f"arm {index + 1}"


@dataclass(frozen=True, eq=False)
class CarriedObject:
    """The object the arms carry; its frame O is at its centre of mass.

    Attributes:
        mass: kg.
        inertia: rotational inertia about the centre of mass in O, shape (3, 3), kg m^2
            (or a Drake ``SpatialInertia`` about O with its centre of mass at O).
        geometry: a Drake ``Shape`` (e.g. ``Box``) drawn in Meshcat at O, or None.
        color: RGBA for the geometry.
        name: the body's name in the plant.
    """

    mass: float
    inertia: object
    geometry: Shape = None
    color: tuple = (0.85, 0.2, 0.2, 1.0)
    name: str = "object"

    def __post_init__(self):
        mass = _number("object mass", self.mass)
        if not mass > 0:
            raise CmmsError(f"object mass must be positive, got {mass} kg")
        object.__setattr__(self, "mass", mass)
        if isinstance(self.inertia, SpatialInertia):
            if not np.allclose(self.inertia.get_com(), 0.0):
                raise CmmsError("the object's SpatialInertia must have its centre of mass at O")
            inertia = self.inertia.CalcRotationalInertia().CopyToFullMatrix3()
        else:
            inertia = np.array(_numbers("object inertia", np.ravel(self.inertia))).reshape(-1)
            if inertia.size != 9:
                raise CmmsError(f"object inertia must be a 3 x 3 matrix, got {inertia.size} numbers")
            inertia = inertia.reshape(3, 3)
        if not np.all(np.isfinite(inertia)):
            raise CmmsError(f"object inertia must be finite, got {inertia.tolist()}")
        if not np.allclose(inertia, inertia.T) or np.any(np.linalg.eigvalsh(0.5 * (inertia + inertia.T)) < 0):
            raise CmmsError("object inertia must be symmetric positive semi-definite")
        object.__setattr__(self, "inertia", inertia)
        try:
            self.spatial_inertia()
        except RuntimeError as error:  # Drake's own test: the triangle inequality of the moments
            raise CmmsError(f"object inertia is not physically valid: {str(error).splitlines()[0]}") from None
        if self.geometry is not None and not isinstance(self.geometry, Shape):
            raise CmmsError(f"object geometry must be a pydrake Shape or None, got {type(self.geometry).__name__}")

    def spatial_inertia(self):
        """The object's ``SpatialInertia`` about O (its centre of mass), expressed in O."""
        return SpatialInertia(self.mass, np.zeros(3),
                              UnitInertia(*np.diag(self.inertia / self.mass),
                                          *(self.inertia[[0, 0, 1], [1, 2, 2]] / self.mass)))


@dataclass(frozen=True, eq=False)
class CooperativeSystem:
    """K arms holding one object along a path (immutable).

    Attributes:
        arms: the :class:`Arm` of each, K >= 1.
        object: the :class:`CarriedObject`.
        path: the object's path X_WO(s) (a :class:`~cmms_drake.pose_path.PosePath`, or a
            paper-plane :class:`~cmms_drake.path.ObjectPath`); ``plan(path=...)`` overrides it.
        internal_force_limits: None (unbounded) or (lower, upper), each shape (K, 6)
            or (6,): bounds on each arm's wrench in the path frame of eq. (8), rows
            (f_t, f_n, f_b, m_t, m_n, m_b) in N and N m, +-inf where free (LPP).
        internal_wrenches: the specified internal wrenches eps_i of OLD and the fixed
            splits (eq. 29), shape (K, 6), [m; f] in the world, N m and N; they must sum to 0.
        contact: "rigid" (B_i = I) or "soft" (point contact at the end-effector
            frame's origin, eq. 3).
        gravity: the world's gravity, shape (3,), m/s^2.
        name: a label for tables and figures.
    """

    arms: tuple
    object: CarriedObject
    path: object
    internal_force_limits: object = None
    internal_wrenches: object = None
    contact: str = "rigid"
    gravity: tuple = (0.0, 0.0, -9.81)
    name: str = "system"

    def __post_init__(self):
        arms = tuple(self.arms) if isinstance(self.arms, (list, tuple)) else None
        if not arms or not all(isinstance(arm, Arm) for arm in arms):
            raise CmmsError("CooperativeSystem arms must be a non-empty sequence of cmms_drake.Arm")
        object.__setattr__(self, "arms", arms)
        if not isinstance(self.object, CarriedObject):
            raise CmmsError(f"CooperativeSystem object must be a CarriedObject, got {type(self.object).__name__}")
        if not isinstance(self.path, (PosePath, ObjectPath)):
            raise CmmsError(f"CooperativeSystem path must be a PosePath or ObjectPath, got "
                            f"{type(self.path).__name__}")
        names = [arm.label(i) for i, arm in enumerate(arms)]
        if len(set(names)) != len(names):
            raise CmmsError(f"arm names must differ, got {names}")
        K = len(arms)
        eps = np.zeros((K, 6)) if self.internal_wrenches is None else _array(
            "internal_wrenches", self.internal_wrenches, (K, 6))
        if not np.allclose(eps.sum(axis=0), 0.0, atol=1e-9 * max(1.0, np.abs(eps).max())):
            raise CmmsError(f"internal_wrenches must sum to zero over the arms, got {eps.sum(axis=0).tolist()}")
        object.__setattr__(self, "internal_wrenches", eps)
        if self.internal_force_limits is not None:
            object.__setattr__(self, "internal_force_limits", check_internal_bounds(self.internal_force_limits, K))
        if self.contact not in CONTACT_TYPES:
            raise CmmsError(f"contact must be one of {CONTACT_TYPES}, got {plain(self.contact)}")
        object.__setattr__(self, "gravity", tuple(_array("gravity", self.gravity, (3,))))

    @property
    def num_arms(self):
        """K."""
        return len(self.arms)

    @property
    def pose_path(self):
        """The path as a :class:`~cmms_drake.pose_path.PosePath`."""
        return as_pose_path(self.path)

    def arm_names(self):
        """Each arm's name for messages, (K,)."""
        return tuple(arm.label(i) for i, arm in enumerate(self.arms))

    def replace(self, **changes):
        """A copy with ``changes`` (fields of this class)."""
        return dataclasses.replace(self, **changes)


def check_internal_bounds(bounds, num_arms):
    """(lower, upper) internal-force bounds as arrays of shape (K, 6), or the package's error."""
    try:
        lower, upper = bounds
        lower, upper = (np.broadcast_to(np.asarray(b, dtype=float), (num_arms, 6)).copy()
                        for b in (lower, upper))
    except (TypeError, ValueError):
        raise CmmsError(f"internal-force bounds must be (lower, upper), each of shape ({num_arms}, 6) or (6,) "
                        f"(rows {', '.join(INTERNAL_ROWS)})") from None
    if np.isnan(lower).any() or np.isnan(upper).any():
        raise CmmsError("internal-force bounds contain NaN")
    for arm, row in np.argwhere(lower > upper):
        raise CmmsError(f"internal-force bounds of arm {arm + 1} row {INTERNAL_ROWS[row]}: lower "
                        f"{float(lower[arm, row])} > upper {float(upper[arm, row])}")
    return lower, upper


def as_system(system):
    """``system`` as a :class:`CooperativeSystem`: a paper :class:`~cmms_drake.scenario.Scenario`
    becomes its preset (cached); anything else is the package's error."""
    if isinstance(system, CooperativeSystem):
        return system
    to_system = getattr(system, "to_system", None)
    if to_system is None:
        raise CmmsError(f"expected a CooperativeSystem (or a paper Scenario), got {type(system).__name__}")
    return to_system()


def _number(name, value):
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise CmmsError(f"{name} must be a number, got {plain(value)}")
    value = float(value)
    if not np.isfinite(value):
        raise CmmsError(f"{name} must be finite, got {value}")
    return value


def _numbers(name, values, allow_inf=False, allow_none=False):
    """``values`` as a list of floats: no bools, strings or NaN (inf and None only where allowed)."""
    if isinstance(values, (str, bytes)) or not np.iterable(values):
        raise CmmsError(f"{name} must be a sequence of numbers, got {plain(values)}")
    result = []
    for k, value in enumerate(values):
        if value is None and allow_none:
            result.append(np.inf)
            continue
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            raise CmmsError(f"{name} entry {k + 1} must be a number, got {plain(value)}")
        value = float(value)
        if np.isnan(value) or (np.isinf(value) and not allow_inf):
            raise CmmsError(f"{name} entry {k + 1} must be finite, got {value}")
        result.append(value)
    return result


def _array(name, value, shape):
    array = np.array(value, dtype=object)
    flat = _numbers(name, array.ravel()) if array.ndim else [_number(name, value)]
    array = np.array(flat, dtype=float)
    if array.size != int(np.prod(shape)):
        raise CmmsError(f"{name} must have shape {shape}, got {np.shape(value)}")
    return array.reshape(shape)

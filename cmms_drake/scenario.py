"""The reference scenario: Moon and Ahmad, Sec. 5, with its lost Figure 4 reconstructed.

Two planar 3R arms in the paper's vertical x-y plane (Drake's world x-z plane)
carry a bar whose centre of mass moves on a straight line. Everything a case
changes lives in one immutable :class:`Scenario`; the arm's link data live in
``models/planar_3r_arm.sdf`` (read through :mod:`cmms_drake.model`).
"""

from dataclasses import dataclass, fields, replace
import functools
import math

import numpy as np
from pydrake.geometry import Box
from pydrake.multibody.tree import SpatialInertia

from cmms_drake.errors import CmmsError, plain
from cmms_drake.model import ARM_URL
from cmms_drake.path import StraightLinePath
from cmms_drake.plane import PLANE_NORMAL, plane_to_world, plane_vector_to_world
from cmms_drake.system import Arm, CarriedObject, CooperativeSystem

#: Torque limits of the Sec. 5.1 arm (Nm), joints 1..3; the model's effort limits.
REFERENCE_ARM_TORQUE_LIMITS = (100.0, 80.0, 50.0)
#: The weaker arm 2 of Sec. 5.3 (Nm).
WEAK_ARM_TORQUE_LIMITS = (70.0, 50.0, 30.0)

CONTACT_TYPES = ("rigid", "soft")


@dataclass(frozen=True)
class Scenario:
    """One cooperative two-arm problem (immutable; make variants with :func:`paper_scenario`).

    Coordinates are the paper's plane (x right, y up), metres; Drake's world
    x-z plane (see :mod:`cmms_drake.model`).

    Attributes:
        case: a label, "5.1", "5.2", "5.3" for the paper's cases.
        base_positions: ((x, y), (x, y)) of each arm's joint 1, m.
        torque_limits: ((tau_11, tau_12, tau_13), (tau_21, ...)), Nm; the
            bounds are symmetric, -tau <= tau_ij <= tau (eq. 4).
        object_mass: mass of the bar, kg.
        object_thickness: thickness of the bar (its inertia and visual), m.
        grasp_separation: distance between the two grasp points, m; arm 1
            holds (-d/2, 0) and arm 2 (+d/2, 0) of the bar's frame.
        path_start, path_end: (x, y) of the bar's centre of mass at s = 0 and
            s = 1, m; the bar does not rotate.
        tip_angles: absolute angle of link 3 of each arm, rad (0: along +x).
        elbow_signs: sign of q2 of each arm (+1: elbow bent counter-clockwise).
        internal_force_limits: None (LPP: internal forces unbounded) or
            (normal_N, moment_Nm): per arm |f_n| <= normal_N along the path
            normal in the plane and |m_z| <= moment_Nm about the plane's
            normal, in the path frame of eq. (8); the tangential force is free.
        internal_forces: the specified internal wrench eps_1 of OLD (eq. 29),
            in the paper's plane as (f_x N, f_y N, m_z Nm); eps_2 = -eps_1.
        contact: "rigid" (B_i = I) or "soft" (point contact, eq. 3).
        velocity_limits, acceleration_limits: None (the paper's: unbounded) or
            ((v_11, v_12, v_13), (v_21, ...)): joint speed limits in rad/s and joint
            acceleration limits in rad/s^2, symmetric.
    """

    case: str = "5.1"
    base_positions: tuple = ((0.0, 0.0), (0.7, 0.0))
    torque_limits: tuple = (REFERENCE_ARM_TORQUE_LIMITS, REFERENCE_ARM_TORQUE_LIMITS)
    object_mass: float = 2.0
    object_thickness: float = 0.05
    grasp_separation: float = 0.2
    path_start: tuple = (0.35, 1.0)
    path_end: tuple = (0.65, 1.4)
    tip_angles: tuple = (0.0, math.pi)
    elbow_signs: tuple = (1, 1)
    internal_force_limits: tuple = None
    internal_forces: tuple = (0.0, 0.0, 0.0)
    contact: str = "rigid"
    velocity_limits: tuple = None
    acceleration_limits: tuple = None

    def __post_init__(self):
        _validate(self)

    @property
    def torque_limits_array(self):
        """Torque limits as an array, shape (2, 3), Nm."""
        return np.array(self.torque_limits, dtype=float)

    def to_system(self):
        """The :class:`~cmms_drake.system.CooperativeSystem` of this scenario (cached)."""
        return _system(self)


BAR_COLOR = (0.85, 0.2, 0.2, 1.0)


@functools.lru_cache(maxsize=64)
def _straight_line(start, end):
    """The StraightLinePath of the paper's bar, one object for equal ends (paths are immutable:
    the arms' joint paths along it are then made once, see PlanarArmPath.made)."""
    return StraightLinePath(start, end)


@functools.lru_cache(maxsize=64)
def _system(scenario):
    """Two planar 3R arms at the scenario's bases, their tips holding the bar's ends."""
    half = 0.5 * scenario.grasp_separation
    arms = tuple(
        Arm(model=ARM_URL, end_effector_frame="tip", base_frame="base",
            base_pose=plane_to_world(scenario.base_positions[k]),
            grasp=plane_to_world(offset, scenario.tip_angles[k]).inverse(),
            planar_elbow_sign=int(scenario.elbow_signs[k]), effort_limits=tuple(scenario.torque_limits[k]),
            velocity_limits=None if scenario.velocity_limits is None else tuple(scenario.velocity_limits[k]),
            acceleration_limits=(None if scenario.acceleration_limits is None
                                 else tuple(scenario.acceleration_limits[k])))
        for k, offset in enumerate(((-half, 0.0), (half, 0.0))))
    d, t = scenario.grasp_separation, scenario.object_thickness
    try:
        inertia = SpatialInertia.SolidBoxWithMass(scenario.object_mass, d, t, t)
    except RuntimeError:  # an overflowing size or mass
        raise CmmsError(f"the bar of {scenario.object_mass:g} kg, {d:g} x {t:g} x {t:g} m has no finite, "
                        "valid inertia: check object_mass, grasp_separation and object_thickness") from None
    bar = CarriedObject(scenario.object_mass, inertia, geometry=Box(d, t, t), color=BAR_COLOR, name="bar")
    return CooperativeSystem(arms, bar, _straight_line(scenario.path_start, scenario.path_end),
                             internal_force_limits=scenario_internal_bounds(scenario),
                             internal_wrenches=_internal_wrenches(scenario), contact=scenario.contact,
                             name=f"case {scenario.case}")


def scenario_internal_bounds(scenario):
    """Bounds on Lambda_i F_i of eq. (8) from ``scenario.internal_force_limits``.

    Returns:
        None (unbounded) or (lower, upper), each shape (2, 6): rows (f_t, f_n,
        f_b, m_t, m_n, m_b); only f_n and m_b (about the plane's normal) are bounded.
    """
    if scenario.internal_force_limits is None:
        return None
    normal, moment = scenario.internal_force_limits
    upper = np.full(6, np.inf)
    upper[1], upper[5] = normal, moment
    return np.tile(-upper, (2, 1)), np.tile(upper, (2, 1))


def _internal_wrenches(scenario):
    """eps_1 and eps_2 = -eps_1 of eq. (29) from ``internal_forces`` (f_x, f_y, m_z): (2, 6)."""
    fx, fy, mz = scenario.internal_forces
    eps = np.concatenate([mz * PLANE_NORMAL, plane_vector_to_world((fx, fy))])
    return np.array([eps, -eps])


_PAPER_CASES = {
    "5.1": dict(),
    "5.2": dict(internal_force_limits=(10.0, 10.0)),
    "5.3": dict(torque_limits=(REFERENCE_ARM_TORQUE_LIMITS, WEAK_ARM_TORQUE_LIMITS)),
}

_OVERRIDABLE = tuple(f.name for f in fields(Scenario) if f.name != "case")


def paper_scenario(case="5.1", **overrides):
    """The scenario of the paper's Sec. ``case`` ("5.1", "5.2" or "5.3"), with overrides.

    5.1: equal arms (100, 80, 50 Nm), zero internal forces; 5.2: as 5.1 with
    |f_n| <= 10 N and |m_z| <= 10 Nm per arm; 5.3: arm 2 weaker (70, 50, 30 Nm).

    Args:
        case: the section of the paper.
        overrides: any field of :class:`Scenario` except ``case``, e.g.
            ``torque_limits``, ``object_mass``, ``path_start``, ``path_end``,
            ``internal_force_limits``, ``grasp_separation``.

    Raises:
        CmmsError: an unknown case or override, or a bad value.
    """
    if case not in _PAPER_CASES:
        raise CmmsError(f"unknown paper case {case!r}; expected one of {sorted(_PAPER_CASES)}")
    unknown = sorted(set(overrides) - set(_OVERRIDABLE))
    if unknown:
        raise CmmsError(f"unknown scenario override(s) {unknown}; accepted: {list(_OVERRIDABLE)}")
    values = dict(_PAPER_CASES[case], **overrides)
    return replace(Scenario(case=case), **{k: _freeze(v) for k, v in values.items()})


def _freeze(value):
    """Nested lists and arrays become nested tuples of floats, so a Scenario stays immutable."""
    if isinstance(value, (list, tuple, np.ndarray)):
        return tuple(_freeze(v) for v in value)
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    return value


def _finite_array(name, value, shape):
    try:
        entries = np.array(value, dtype=object).ravel() if np.ndim(value) else [value]
    except ValueError:  # ragged nesting
        raise CmmsError(f"scenario {name} must be numbers of shape {shape}, got {plain(value)}") from None
    if any(isinstance(v, (bool, np.bool_, str, bytes)) for v in entries):
        raise CmmsError(f"scenario {name} must be numbers of shape {shape} (not bools or strings), got {plain(value)}")
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise CmmsError(f"scenario {name} must be numbers of shape {shape}, got {plain(value)}") from None
    if array.shape != shape:
        raise CmmsError(f"scenario {name} must have shape {shape}, got {array.shape}")
    if not np.all(np.isfinite(array)):
        bad = np.argwhere(~np.isfinite(array))
        where = f" at index {tuple(int(i) for i in bad[0])}" if array.ndim else ""
        raise CmmsError(f"scenario {name} has a non-finite entry{where}: {value!r}")
    return array


def _validate(scenario):
    tau = _finite_array("torque_limits", scenario.torque_limits, (2, 3))
    for arm, joint in np.argwhere(tau <= 0):
        raise CmmsError(
            f"torque limit of arm {arm + 1} joint {joint + 1} is {tau[arm, joint]} Nm; "
            "limits must be positive (the bounds are -limit..+limit)")
    _finite_array("base_positions", scenario.base_positions, (2, 2))
    _finite_array("path_start", scenario.path_start, (2,))
    _finite_array("path_end", scenario.path_end, (2,))
    _finite_array("tip_angles", scenario.tip_angles, (2,))
    _finite_array("internal_forces", scenario.internal_forces, (3,))
    for name in ("object_mass", "grasp_separation", "object_thickness"):
        value = _finite_array(name, getattr(scenario, name), ())
        if value <= 0:
            raise CmmsError(f"scenario {name} must be positive, got {float(value)}")
    signs = scenario.elbow_signs
    if not isinstance(signs, tuple) or len(signs) != 2 or any(isinstance(v, (bool, np.bool_)) for v in signs) \
            or signs not in ((1, 1), (1, -1), (-1, 1), (-1, -1)):
        raise CmmsError(f"scenario elbow_signs must be two of +1/-1, got {plain(scenario.elbow_signs)}")
    if scenario.internal_force_limits is not None:
        limits = _finite_array("internal_force_limits", scenario.internal_force_limits, (2,))
        if np.any(limits < 0):
            raise CmmsError(
                f"internal_force_limits (normal_N, moment_Nm) must be non-negative, got {limits.tolist()}")
    for name in ("velocity_limits", "acceleration_limits"):
        if getattr(scenario, name) is not None:
            limits = _finite_array(name, getattr(scenario, name), (2, 3))
            for arm, joint in np.argwhere(limits <= 0):
                raise CmmsError(f"{name} of arm {arm + 1} joint {joint + 1} is {limits[arm, joint]}; "
                                "limits must be positive (None: unbounded)")
    if scenario.contact not in CONTACT_TYPES:
        raise CmmsError(f"scenario contact must be one of {CONTACT_TYPES}, got {plain(scenario.contact)}")
    if np.allclose(scenario.path_start, scenario.path_end):
        raise CmmsError(f"path_start and path_end coincide at {scenario.path_start}: the path has no length")

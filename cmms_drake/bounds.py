"""The admissible path acceleration at a phase-plane point: LPP, OLD and a fixed split.

``acceleration_bounds(scenario, s, sdot, method)`` is the public entry point;
:class:`CmmsProblem` holds what a scenario's queries share (the Drake plant,
the joint path, the LP) so that planners reuse it.
"""

import functools
from typing import NamedTuple, Optional

import numpy as np

from cmms_drake.dynamics import PathDynamics, check_speed
from cmms_drake.errors import CmmsError, InfeasibleError
from cmms_drake.lpp import LppProblem, TorqueRatioProgram
from cmms_drake.model import PLANE_NORMAL, plane_vector_to_world
from cmms_drake.old import binding_rows, fixed_split_interval, load_split_rows, optimal_load_distribution
from cmms_drake.path import check_path_parameter

METHODS = ("lpp", "old", "fixed")
_JOINT_NAMES = [f"arm {arm} joint {joint}" for arm in (1, 2) for joint in (1, 2, 3)]


class AccelerationBounds(NamedTuple):
    """Admissible path acceleration at (s, sdot), 1/s^2.

    Attributes:
        sddot_min, sddot_max: the extreme path accelerations.
        alpha_min, alpha_max: the load share of arm 1 that attains each
            (OLD: the optimal alpha*, eq. 32; fixed: the given alpha; LPP: None).
    """

    sddot_min: float
    sddot_max: float
    alpha_min: Optional[float] = None
    alpha_max: Optional[float] = None


def internal_wrench(scenario):
    """eps_1 of eq. (29) from ``scenario.internal_forces`` (f_x, f_y, m_z): shape (6,) [m; f] world."""
    fx, fy, mz = scenario.internal_forces
    return np.concatenate([mz * PLANE_NORMAL, plane_vector_to_world((fx, fy))])


def scenario_internal_bounds(scenario):
    """Bounds on Lambda_i F_i of eq. (8) from ``scenario.internal_force_limits``.

    Returns:
        None (unbounded) or (lower, upper), each shape (2, 6): rows (f_t, f_n,
        f_b, m_x, m_y, m_z); only f_n and m_z are bounded, the rest are free.
    """
    if scenario.internal_force_limits is None:
        return None
    normal, moment = scenario.internal_force_limits
    upper = np.full(6, np.inf)
    upper[1], upper[5] = normal, moment
    return np.tile(-upper, (2, 1)), np.tile(upper, (2, 1))


def check_internal_bounds(bounds):
    """Validate user-given (lower, upper) internal-force bounds, each (2, 6) or (6,)."""
    try:
        lower, upper = (np.broadcast_to(np.asarray(b, dtype=float), (2, 6)) for b in bounds)
    except (TypeError, ValueError):
        raise CmmsError("internal_force_bounds must be (lower, upper), each of shape (2, 6) or (6,)") from None
    if np.isnan(lower).any() or np.isnan(upper).any():
        raise CmmsError("internal_force_bounds contain NaN")
    for arm, row in np.argwhere(lower > upper):
        raise CmmsError(f"internal_force_bounds of arm {arm + 1} row {row}: lower {lower[arm, row]} "
                        f"> upper {upper[arm, row]}")
    return lower, upper


class CmmsProblem:
    """A scenario's path dynamics with its LPP and OLD oracles (reused across queries).

    Args:
        scenario: a :class:`~cmms_drake.scenario.Scenario`.
        path: an optional :class:`~cmms_drake.path.ObjectPath` (default: the
            scenario's straight line).
        internal_force_bounds: optional (lower, upper) on Lambda_i F_i for LPP,
            each shape (2, 6) or (6,) (rows f_t, f_n, f_b, m_x, m_y, m_z);
            default from ``scenario.internal_force_limits``.
    """

    def __init__(self, scenario, path=None, internal_force_bounds=None):
        self.scenario = scenario
        self.dynamics = PathDynamics(scenario, path)
        self._internal_bounds = (check_internal_bounds(internal_force_bounds)
                                 if internal_force_bounds is not None
                                 else scenario_internal_bounds(scenario))
        self._programs = {}
        self.internal_wrench = internal_wrench(scenario)

    def lpp(self, load_split=None, interpolation=False, regularized=False):
        """The :class:`~cmms_drake.lpp.LppProblem` for a load split (None: free),
        discretization and regularization, built on first use."""
        return self._program((load_split, interpolation, regularized), LppProblem, load_split,
                             interpolation=interpolation, regularized=regularized)

    def torque_ratio_program(self, load_split=None):
        """The :class:`~cmms_drake.lpp.TorqueRatioProgram` for a load split, built on first use."""
        return self._program(("ratio", load_split), TorqueRatioProgram, load_split)

    def _program(self, key, kind, load_split, **options):
        if key not in self._programs:
            split = None if load_split is None else (load_split, self.internal_wrench)
            self._programs[key] = kind(self.scenario.torque_limits, self._internal_bounds,
                                       soft_contact=self.scenario.contact == "soft",
                                       load_split=split, **options)
        return self._programs[key]

    def acceleration_bounds(self, s, sdot, method="lpp", alpha=None, coefficients=None):
        """The :class:`AccelerationBounds` at (s, sdot); see :func:`acceleration_bounds`."""
        s = check_path_parameter(s)
        sdot = check_speed(sdot, s)
        if method not in METHODS:
            raise CmmsError(f"unknown method {method!r}; expected one of {METHODS}")
        if method == "fixed" and alpha is None:
            raise CmmsError("method 'fixed' needs alpha= (the load share of arm 1 in [0, 1])")
        if alpha is not None:
            alpha = check_alpha(alpha)
        c = coefficients if coefficients is not None else self.dynamics.evaluate(s)
        if method == "lpp":
            status = self.lpp(alpha).solve(c, sdot)
            if not status.feasible:
                raise InfeasibleError(f"no admissible path acceleration at s = {s:.6g}, "
                                      f"sdot = {sdot:.6g} 1/s (LPP): {status.reason}", s, sdot)
            return AccelerationBounds(status.minimum.sddot, status.maximum.sddot, alpha, alpha)
        if self.scenario.contact != "rigid":
            raise CmmsError(f"method {method!r} (the load split of eq. 29) needs rigid contact")
        rows = load_split_rows(c, sdot, self.internal_wrench, self.scenario.torque_limits)
        if method == "fixed":
            low, high = fixed_split_interval(rows, alpha)
            if low > high:
                raise self._split_infeasible(rows, s, sdot, [alpha])
            return AccelerationBounds(low, high, alpha, alpha)
        result = optimal_load_distribution(rows)
        if result is None:
            raise self._split_infeasible(rows, s, sdot)
        return AccelerationBounds(*result)

    @staticmethod
    def _split_infeasible(rows, s, sdot, alphas=None):
        upper, lower, alpha = binding_rows(rows, alphas)
        return InfeasibleError(
            f"no admissible path acceleration at s = {s:.6g}, sdot = {sdot:.6g} 1/s for any load "
            f"split (closest at alpha = {alpha:.4g}: {_JOINT_NAMES[upper]} and {_JOINT_NAMES[lower]} "
            "torque limits conflict)", s, sdot)


def check_alpha(alpha):
    """``alpha`` as a float in [0, 1] (the load share of arm 1), or the package's error."""
    try:
        value = float(alpha)
    except (TypeError, ValueError):
        raise CmmsError(f"alpha must be a number in [0, 1], got {alpha!r}") from None
    if not 0.0 <= value <= 1.0:
        raise CmmsError(f"alpha (the load share of arm 1) must lie in [0, 1], got {alpha!r}")
    return value


@functools.lru_cache(maxsize=8)
def cmms_problem(scenario):
    """The :class:`CmmsProblem` of ``scenario`` (cached: scenarios are immutable)."""
    return CmmsProblem(scenario)


def acceleration_bounds(scenario, s, sdot, method="lpp", **options):
    """The admissible path acceleration at the phase-plane point (s, sdot).

    Args:
        scenario: a :class:`~cmms_drake.scenario.Scenario`.
        s: path parameter in [0, 1].
        sdot: path speed >= 0, 1/s.
        method: "lpp" (the LP of Sec. 3.3, the true optimum), "old" (optimal
            load distribution, Sec. 4) or "fixed" (a given load split, eq. 24).
        options: ``alpha`` (the load share of arm 1 in [0, 1]) for "fixed";
            with "lpp" it adds the split F_1 = alpha P + eps_1 to the LP.

    Returns:
        :class:`AccelerationBounds`.

    Raises:
        InfeasibleError: no admissible acceleration exists (names s and sdot).
        CmmsError: bad input (names what is wrong).
    """
    unknown = sorted(set(options) - {"alpha"})
    if unknown:
        raise CmmsError(f"unknown option(s) {unknown} for acceleration_bounds; accepted: ['alpha']")
    return cmms_problem(scenario).acceleration_bounds(s, sdot, method, options.get("alpha"))

"""The admissible path acceleration at a phase-plane point: LPP, OLD and a fixed split.

``acceleration_bounds(system, s, sdot, method)`` is the public entry point;
:class:`CmmsProblem` holds what a system's queries share (the Drake plant,
the joint path, the LP) so that planners reuse it.
"""

import functools
from typing import NamedTuple, Optional

import numpy as np

from cmms_drake.dynamics import PathDynamics, check_speed
from cmms_drake.errors import CmmsError, InfeasibleError, check_finite, check_indices, plain
from cmms_drake.lpp import LeastInternalProgram, LppProblem, TorqueRatioProgram
from cmms_drake import circuits, old, simplex
from cmms_drake.kinematic_limits import KinematicLimits, kinematic_rows
from cmms_drake.old import TWO_ARMS, binding_rows, fixed_shares, fixed_split_interval, optimal_load_distribution
from cmms_drake.path import check_path_parameter
from cmms_drake.scenario import scenario_internal_bounds  # noqa: F401 (re-exported)
from cmms_drake.system import as_system, check_internal_bounds

METHODS = ("lpp", "old", "fixed")

#: Samples a pass of :meth:`CmmsProblem.wrenches_exist` takes at a time: a plan of 100
#: gridpoints (about 1900 samples) in one pass, as each pass costs about 0.1 ms besides its
#: samples; its arrays (the path's poses, frames and wrenches, 48 to 72 bytes a sample) stay
#: within what glibc's heap keeps after a plan, where 8192 samples at once fault fresh pages in
#: every plan (case 5.2, 7700 samples: 1.0 ms in passes of 4096, 1.5 in one pass, 1.2 in 1024).
_CHUNK = 4096


class AccelerationBounds(NamedTuple):
    """Admissible path acceleration at (s, sdot), 1/s^2.

    Attributes:
        sddot_min, sddot_max: the extreme path accelerations.
        alpha_min, alpha_max: the load split that attains each: two arms, arm 1's share
            (OLD: the optimal alpha*, eq. 32; fixed: the given alpha); a fixed split of
            K > 2 arms, its K shares; LPP: None.
    """

    sddot_min: float
    sddot_max: float
    alpha_min: Optional[object] = None
    alpha_max: Optional[object] = None


class CmmsProblem:
    """A system's path dynamics with its LPP and OLD oracles (reused across queries).

    Args:
        system: a :class:`~cmms_drake.system.CooperativeSystem` or a paper
            :class:`~cmms_drake.scenario.Scenario`.
        path: an optional :class:`~cmms_drake.pose_path.PosePath` or planar
            :class:`~cmms_drake.path.ObjectPath` (default: the system's path).
        internal_force_bounds: optional (lower, upper) on Lambda_i F_i for LPP,
            each shape (K, 6) or (6,) (rows f_t, f_n, f_b, m_t, m_n, m_b, path frame);
            default the system's ``internal_force_limits``.

    Attributes:
        scenario: what was given (the Scenario or the system); ``system`` the system.
        limits: the :class:`~cmms_drake.model.JointLimits` of all joints.
        internal_wrench: eps_i of eq. (29) per arm, shape (K, 6).
    """

    def __init__(self, system, path=None, internal_force_bounds=None):
        self.scenario = system
        self.system = as_system(system)
        self.dynamics = PathDynamics(self.system, path)
        self.limits = self.dynamics.layout.joint_limits(self.system)
        self._internal_bounds = (check_internal_bounds(internal_force_bounds, self.system.num_arms)
                                 if internal_force_bounds is not None else self.system.internal_force_limits)
        self._programs = {}
        self._internal_circuits = (None if self._internal_bounds is None else
                                   circuits.internal_circuits(self.system.num_arms, self._internal_bounds))
        self.internal_wrench = self.system.internal_wrenches
        self.kinematic_limits = KinematicLimits(self.limits.velocity, self.limits.acceleration)
        #: One lock for the problem's programs and its dynamics' context: a CmmsProblem may be
        #: shared between threads, which then take turns.
        self.lock = self.dynamics.lock

    @property
    def internal_bounded(self):
        """Whether the LP bounds the internal forces (eq. 8)."""
        return self._internal_bounds is not None

    @property
    def torque_limits(self):
        """Each joint's torque limit, shape (n,), N m (inf where unbounded)."""
        return self.limits.effort

    def compile_dynamics(self):
        """Compile the functions generated from Drake's symbolic plant for this problem's arms
        (their dynamics, and the kinematics a continuation IK follows) with numba now, instead of
        on their second call (:data:`~cmms_drake.symbolic_dynamics.COMPILED_FROM_CALL`).
        Compiling takes seconds (about 3.4 s for a UR5's terms and kinematics, 0.5 s for the
        paper's arm, more for arms of skew axes and full inertias) the first time on a machine
        for arms of one structure (masses and inertias included: they are constants of the
        code), which share the compiled functions; numba keeps their code in a cache directory
        (:mod:`~cmms_drake.generated_cache`, ``CMMS_DRAKE_CACHE_DIR``), from which later
        processes load it in a fraction of a second. Plans equal those of the numpy code to
        rounding (each compiled function is checked against it). Nothing to do where the plant
        answers point by point."""
        self.dynamics.compile_generated()

    def lpp(self, load_split=None, interpolation=False):
        """The :class:`~cmms_drake.lpp.LppProblem` for a load split (None: free; else the
        shares of :meth:`shares`) and discretization, built on first use."""
        shares = None if load_split is None else self.shares(load_split)
        return self._program((shares, interpolation), LppProblem, shares, interpolation=interpolation,
                             kinematic_limits=self.kinematic_limits)

    def lpp_rows(self, coefficients):
        """LPP's :class:`~cmms_drake.circuits.SlabRows` at the points of ``coefficients`` (a
        :class:`~cmms_drake.dynamics.CoefficientSeries`), or None where the LP itself must
        answer: soft contact, or more than :data:`~cmms_drake.circuits.MAX_CIRCUITS` circuits."""
        if self.system.contact != "rigid":
            return None
        rows = circuits.slab_rows(coefficients, self.torque_limits, self._internal_bounds)
        return None if circuits.circuit_count(rows) > circuits.MAX_CIRCUITS else rows

    def lpp_wrench_rows(self, coefficients):
        """LPP's rows at the points of ``coefficients`` with G in the internal wrenches
        (:func:`~cmms_drake.circuits.wrench_rows`: the plans' wrench choice), None for soft contact."""
        if self.system.contact != "rigid":
            return None
        return circuits.wrench_rows(coefficients, self.torque_limits, self._internal_bounds)

    def lpp_circuits(self, coefficients):
        """(rows, their :class:`~cmms_drake.circuits.Circuits`), or None (see :meth:`lpp_rows`; also
        where the wrench rows lose rank at some point, whose circuits are then smaller sets).
        Made once per series: a plan's stages and its checks at the gridpoints share them."""
        return coefficients.derived((self, "lpp circuits"), lambda: self._lpp_circuits(coefficients))

    def _lpp_circuits(self, coefficients):
        rows = self.lpp_rows(coefficients)
        if rows is None:
            return None
        found = circuits.circuits(rows)
        return (rows, found) if found.complete.all() else None

    def lpp_torque_ratios(self, coefficients, index, x, u):
        """LPP's least torque ratios and the joints at their bounds (each (k,)) at k samples of
        the points of ``coefficients``: sample j at point ``index[j]``, moving at x = sdot^2 and
        u = sddot (each (k,)). From the circuits made for those points where they were (the
        stages' gridpoints), else each circuit asked as its sums are made
        (:func:`~cmms_drake.circuits.torque_ratios_at`: nothing is kept); None where the LP must
        answer (see :meth:`lpp_circuits`)."""
        index = check_indices("index", index, len(coefficients))
        if coefficients.made((self, "lpp circuits")):
            found = self.lpp_circuits(coefficients)
            return None if found is None else circuits.torque_ratios(*found, x, u, index)
        rows = self.lpp_rows(coefficients)
        return None if rows is None else circuits.torque_ratios_at(circuits.take_rows(rows, index), x, u)

    def wrenches_exist(self, s, sdot, u):
        """Whether wrenches within the internal-force limits supply the object's motion at s,
        sdot (1/s), sddot = u (1/s^2) (each (m,); torques free): (m,) bool, from the circuits of
        the internal-force rows alone (:func:`~cmms_drake.circuits.wrenches_exist`), or None
        where the LP must tell (soft contact, too many circuits)."""
        if self.system.contact != "rigid" or self._internal_circuits is None:
            return None
        s = np.atleast_1d(s)
        m = s.shape[0]
        sdot, u = check_finite("sdot", sdot, (m,)), check_finite("u", u, (m,))
        return np.concatenate([np.zeros(0, dtype=bool)] + [circuits.wrenches_exist(
            self._internal_circuits, self.dynamics.path_wrenches(*(x[k:k + _CHUNK] for x in (s, sdot, u))))
            for k in range(0, m, _CHUNK)])

    def lpp_half_planes(self, coefficients):
        """LPP's admissible set at each point of ``coefficients`` as half-planes (m, H, 3) in
        (sddot, sdot^2), or None where the LP must answer (see :meth:`lpp_rows`)."""
        found = self.lpp_circuits(coefficients)
        if found is None:
            return None
        return circuits.half_planes(*found, circuits.kinematic_planes(coefficients, self.kinematic_limits))

    def least_internal_program(self):
        """The :class:`~cmms_drake.lpp.LeastInternalProgram` (the plans' wrench choice), built on first use."""
        if "least internal" not in self._programs:
            self._programs["least internal"] = LeastInternalProgram(
                self.torque_limits, self.dynamics.slices, self._internal_bounds,
                soft_contact=self.system.contact == "soft")
        return self._programs["least internal"]

    def torque_ratio_program(self, load_split=None):
        """The :class:`~cmms_drake.lpp.TorqueRatioProgram` for a load split, built on first use."""
        shares = None if load_split is None else self.shares(load_split)
        return self._program(("ratio", shares), TorqueRatioProgram, shares)

    def _program(self, key, kind, shares, **options):
        with self.lock:  # (built on first use, which may come from any thread)
            if key not in self._programs:
                split = None if shares is None else (np.array(shares), self.internal_wrench)
                self._programs[key] = kind(self.torque_limits, self.dynamics.slices, self._internal_bounds,
                                           soft_contact=self.system.contact == "soft",
                                           load_split=split, **options)
            return self._programs[key]

    def shares(self, alpha):
        """The K load shares of ``alpha`` (see :func:`check_alpha`) as a tuple."""
        return check_alpha(alpha, self.system.num_arms)

    def share_line(self, method, alpha=None):
        """The :class:`~cmms_drake.old.ShareLine` and alpha range of a split method."""
        if method == "old":
            if self.system.num_arms != 2:
                raise CmmsError(f"the closed form of OLD (Sec. 4) is for two arms; this system has "
                                f"{self.system.num_arms} (OLD over the simplex takes their rows per arm)")
            return TWO_ARMS, (0.0, 1.0)
        shares = self.shares(alpha)
        if self.system.num_arms == 2:
            return TWO_ARMS, (shares[0], shares[0])
        return fixed_shares(shares), (0.0, 0.0)

    def acceleration_bounds(self, s, sdot, method="lpp", alpha=None, coefficients=None):
        """The :class:`AccelerationBounds` at (s, sdot); see :func:`acceleration_bounds`."""
        with self.lock:
            return self._acceleration_bounds(s, sdot, method, alpha, coefficients)

    def _acceleration_bounds(self, s, sdot, method, alpha, coefficients):
        s = check_path_parameter(s)
        sdot = check_speed(sdot, s)
        if method not in METHODS:
            raise CmmsError(f"unknown method {method!r}; expected one of {METHODS}")
        if method == "fixed" and alpha is None:
            raise CmmsError("method 'fixed' needs alpha= (the load share of arm 1 in [0, 1], or K shares)")
        reported = None if alpha is None else self._reported(alpha)
        c = coefficients if coefficients is not None else self.dynamics.evaluate(s)
        if method == "lpp":
            status = self.lpp(alpha).solve(c, sdot)
            if not status.feasible:
                raise InfeasibleError(f"no admissible path acceleration at s = {s:.6g}, "
                                      f"sdot = {sdot:.6g} 1/s (LPP): {status.reason}", s, sdot)
            return AccelerationBounds(status.minimum.sddot, status.maximum.sddot, reported, reported)
        if self.system.contact != "rigid":
            raise CmmsError(f"method {method!r} (the load split of eq. 29) needs rigid contact: point "
                            "contacts (contact = 'soft') carry no moments to split; use method 'lpp'")
        if method == "old" and self.system.num_arms > 2:
            result = simplex.simplex_load_distribution(simplex.at_speed(self.simplex_rows(c), sdot ** 2))
            if result is None:
                raise InfeasibleError(f"no admissible path acceleration at s = {s:.6g}, sdot = {sdot:.6g} 1/s "
                                      "for any load split over the simplex", s, sdot)
            return AccelerationBounds(result.y_min, result.y_max, tuple(map(float, result.alpha_min)),
                                      tuple(map(float, result.alpha_max)))
        line, alpha_range = self.share_line(method, alpha)
        rows = old.at_speed(self.split_rows(c, line), sdot ** 2)
        if method == "fixed":
            low, high = fixed_split_interval(rows, alpha_range[0])
            if low > high:
                raise self._split_infeasible(rows, s, sdot, [alpha_range[0]])
            return AccelerationBounds(low, high, reported, reported)
        result = optimal_load_distribution(rows)
        if result is None:
            raise self._split_infeasible(rows, s, sdot)
        return AccelerationBounds(*result)

    def split_rows(self, coefficients, line):
        """The rows of a split method at one path point (or at each of a CoefficientSeries):
        torques (eq. 21) and the joints' velocity and acceleration limits, in (alpha, sddot, sdot^2)."""
        rows = old.stage_rows(coefficients, self.internal_wrench, self.torque_limits, line)
        if not self.kinematic_limits.bounded:
            return rows
        return old.stacked(rows, kinematic_rows(coefficients, self.kinematic_limits))

    def simplex_rows(self, coefficients):
        """Each arm's rows in (alpha_i, sddot, sdot^2) for OLD over the simplex; the joints'
        velocity and acceleration rows (free of alpha) go with arm 1's."""
        rows = list(simplex.simplex_rows(coefficients, self.internal_wrench, self.torque_limits))
        if self.kinematic_limits.bounded:
            rows[0] = old.stacked(rows[0], kinematic_rows(coefficients, self.kinematic_limits))
        return tuple(rows)

    def _reported(self, alpha):
        """How bounds report a split: arm 1's share for two arms, else the K shares."""
        shares = self.shares(alpha)
        return shares[0] if self.system.num_arms == 2 else shares

    def _split_infeasible(self, rows, s, sdot, alphas=None):
        upper, lower, alpha = binding_rows(rows, alphas)
        labels = [(name, "torque") for name in self.limits.names] + self._kinematic_labels()
        (a, kind_a), (b, kind_b) = labels[upper], labels[lower]
        conflict = (f"{a} and {b} {kind_a} limits" if kind_a == kind_b
                    else f"{a} {kind_a} and {b} {kind_b} limits")
        return InfeasibleError(
            f"no admissible path acceleration at s = {s:.6g}, sdot = {sdot:.6g} 1/s for any load "
            f"split (closest at alpha = {alpha:.4g}: {conflict} conflict)", s, sdot)

    def _kinematic_labels(self):
        """(joint, kind) of the rows that :func:`~cmms_drake.kinematic_limits.kinematic_rows` adds."""
        names, limits = self.limits.names, self.kinematic_limits
        return [(names[j], "velocity") for j in np.flatnonzero(np.isfinite(limits.velocity))] + \
            [(names[j], "acceleration") for j in np.flatnonzero(np.isfinite(limits.acceleration))]


def check_alpha(alpha, num_arms=2):
    """The K load shares of ``alpha`` as a tuple, or the package's error.

    Two arms: ``alpha`` is arm 1's share in [0, 1] (arm 2 carries 1 - alpha), or two
    shares. K arms: K shares, each >= 0, summing to 1 (to 1e-9).
    """
    if isinstance(alpha, bool) or isinstance(alpha, (str, bytes)):
        raise CmmsError(f"alpha must be a number in [0, 1] or {num_arms} shares, got {plain(alpha)}")
    if np.ndim(alpha) == 0 and num_arms == 2:
        try:
            value = float(alpha)
        except (TypeError, ValueError):
            raise CmmsError(f"alpha must be a number in [0, 1], got {plain(alpha)}") from None
        if not 0.0 <= value <= 1.0:
            raise CmmsError(f"alpha (the load share of arm 1) must lie in [0, 1], got {plain(alpha)}")
        return (value, 1.0 - value)
    if np.ndim(alpha) != 1 or len(alpha) != num_arms or any(isinstance(a, (bool, str)) for a in alpha):
        raise CmmsError(f"alpha must be {num_arms} load shares (one per arm), got {plain(alpha)}")
    try:
        shares = np.array(alpha, dtype=float)
    except (TypeError, ValueError):
        raise CmmsError(f"alpha must be {num_arms} numbers, got {plain(alpha)}") from None
    if not np.all(shares >= 0.0) or not abs(shares.sum() - 1.0) <= 1e-9:
        raise CmmsError(f"the load shares alpha must be >= 0 and sum to 1, got {plain(alpha)}")
    return tuple(float(a) for a in shares)


@functools.lru_cache(maxsize=8)
def cmms_problem(system):
    """The :class:`CmmsProblem` of ``system`` (cached: systems and scenarios are immutable)."""
    return CmmsProblem(system)


def acceleration_bounds(scenario, s, sdot, method="lpp", **options):
    """The admissible path acceleration at the phase-plane point (s, sdot).

    Args:
        scenario: a :class:`~cmms_drake.system.CooperativeSystem` or a paper
            :class:`~cmms_drake.scenario.Scenario`.
        s: path parameter in [0, 1].
        sdot: path speed >= 0, 1/s.
        method: "lpp" (the LP of Sec. 3.3, the true optimum), "old" (optimal
            load distribution, Sec. 4) or "fixed" (a given load split, eq. 24).
        options: ``alpha`` for "fixed": the load share of arm 1 in [0, 1] (two
            arms) or K shares summing to 1; with "lpp" it adds the split
            F_i = alpha_i P + eps_i to the LP.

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

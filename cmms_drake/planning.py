"""Time-optimal planning along the path: ``plan(scenario, method, integrator)`` -> :class:`Plan`.

Both integrators work on the same stages (:mod:`cmms_drake.stages`):
reachability (TOPP-RA, the default) and the paper's switching-point
integration (:mod:`cmms_drake.switching`).
"""

import time

import numpy as np

from cmms_drake import simplex, split_passes
from cmms_drake.bounds import METHODS, CmmsProblem, check_alpha, cmms_problem
from cmms_drake.system import as_system
from cmms_drake.dynamics import check_speed
from cmms_drake.errors import (CmmsError, DiscretizationError, InfeasibleError, SwitchingError, check_count,
                               plain)
from cmms_drake.kinematic_limits import kinematic_rows
from cmms_drake.reachability import reachability
from cmms_drake.stages import MAX_X, LppStage, SimplexStage, SplitStages, polygon_stages
from cmms_drake.switching import switching_integration
from cmms_drake.trajectories import Plan

INTEGRATORS = ("reachability", "switching")
DISCRETIZATIONS = ("collocation", "interpolation")
#: Where in each stage (fractions of its length in s) plan() checks the torques: interpolation
#: holds the limits at both ends of a stage, so its middle bulges most (within a stage sdot^2 is
#: linear in s, so the torques are a function of s alone); collocation holds them at its start,
#: so its end drifts most; the switching integrator's Heun steps average the bounds of both
#: ends, so neither end is held exactly: its stages are checked at both ends and the middle, the
#: middle raised to the top of the parabola through the three (:func:`_peaks`), which a peak
#: next to an end needs (the second look :func:`_excess_between` gives the middles of stages near
#: the tolerance, which the other checks reach only then, is done for all stages at once: a call
#: of the check costs more than its samples).
_ENDS_AND_MIDDLE = (0.0, 0.5, 1.0)
_CHECKED = {("reachability", "interpolation"): (0.5,), ("reachability", "collocation"): (1.0,),
            ("switching", "collocation"): _ENDS_AND_MIDDLE}


def _checked_samples(result, fractions):
    """:meth:`Plan.limit_ratios` of every stage at ``fractions`` along s (:data:`_CHECKED`); at a
    stage's ends and middle, the middle raised to the peak between them (:func:`_peak_samples`)."""
    if fractions == _ENDS_AND_MIDDLE:
        return _peak_samples(result, np.arange(result.sddot.size), 2, "path")
    return result.limit_ratios(fractions, along="path")


def check_gridpoints(num_gridpoints=None, gridpoints=None):
    """The gridpoints as a strictly increasing array from 0 to 1, or the package's error."""
    if gridpoints is None:
        return np.linspace(0.0, 1.0, check_count(num_gridpoints, 2, "num_gridpoints must be an integer >= 2"))
    try:
        grid = np.asarray(gridpoints, dtype=float)
    except (TypeError, ValueError):
        raise CmmsError("gridpoints must be a sequence of numbers") from None
    if grid.ndim != 1 or grid.size < 2 or not np.all(np.isfinite(grid)):
        raise CmmsError(f"gridpoints must be a 1-D sequence of at least 2 finite numbers, got {plain(gridpoints)}")
    if grid[0] != 0.0 or grid[-1] != 1.0:
        raise CmmsError(f"gridpoints must run from s = 0 to s = 1, got {grid[0]} .. {grid[-1]}")
    bad = np.flatnonzero(np.diff(grid) <= 0)
    if bad.size:
        raise CmmsError(f"gridpoints must increase strictly: s = {grid[bad[0]]} is followed by {grid[bad[0] + 1]}")
    return grid


def build_stages(problem, method, gridpoints, discretization="interpolation", alpha=None):
    """One stage per gridpoint for ``method`` ("lpp", "old", "fixed"); see :mod:`cmms_drake.stages`."""
    coefficients = problem.dynamics.evaluate_many(gridpoints)
    deltas = np.append(np.diff(gridpoints), 0.0)
    interpolation = discretization == "interpolation"
    N = len(gridpoints) - 1
    if method == "lpp":
        def lp_stage(i):  # (the LPs are built on first use: polygon stages ask only to explain)
            program = problem.lpp(alpha, interpolation=interpolation) if i < N else problem.lpp(alpha)
            return LppStage(program, coefficients[i], coefficients[i + 1] if interpolation and i < N else None,
                            deltas[i], alpha)
        planes = problem.lpp_half_planes(coefficients) if alpha is None else None
        if planes is not None:
            return polygon_stages(planes, deltas, interpolation, lp_stage)
        return [lp_stage(i) for i in range(N + 1)]
    if method == "old" and problem.system.num_arms > 2:
        rows = [problem.simplex_rows(c) for c in coefficients]
        if interpolation:
            rows = [simplex.stacked(rows[i], simplex.sheared(rows[i + 1], deltas[i])) for i in range(N)] + rows[N:]
        return [SimplexStage(rows[i], deltas[i]) for i in range(N + 1)]
    line, alpha_range = problem.share_line(method, alpha)
    kinematic = kinematic_rows(coefficients, problem.kinematic_limits) if problem.kinematic_limits.bounded else None
    return SplitStages(*split_passes.stage_arrays(coefficients, problem.internal_wrench, problem.torque_limits, line,
                                                  deltas, interpolation, kinematic), deltas, alpha_range)


def plan(scenario, method="lpp", integrator="reachability", num_gridpoints=100, **options):
    """The time-optimal trajectory of ``scenario`` along its path.

    Args:
        scenario: a :class:`~cmms_drake.system.CooperativeSystem` or a paper
            :class:`~cmms_drake.scenario.Scenario`.
        method: "lpp" (exact, Sec. 3.3), "old" (optimal load distribution,
            Sec. 4; over the simplex of K shares for K > 2 arms) or "fixed" (a
            given load split, needs ``alpha``).
        integrator: "reachability" (TOPP-RA, default) or "switching"
            (the paper's switching-point integration).
        num_gridpoints: number of uniform gridpoints in s (>= 3 to start and end at rest).

    Keyword Args:
        alpha: for "fixed": the load share of arm 1 in [0, 1] (two arms), or
            K shares (each >= 0, summing to 1).
        gridpoints: user-given gridpoints (strictly increasing, 0 to 1).
        discretization: "interpolation" (default for reachability, as in
            Drake's Toppra: the constraints hold at both ends of each
            stage) or "collocation" (only at its start: faster per stage,
            but the torques pass the limits by O(1/N) between gridpoints,
            so ``torque_tolerance`` refines it more; the switching integrator
            always works this way).
        sdot_start: path speed at s = 0 (default 0: rest), 1/s.
        sdot_end: path speed at s = 1 (default 0: rest), 1/s.
        path: a :class:`~cmms_drake.pose_path.PosePath` or planar
            :class:`~cmms_drake.path.ObjectPath` (default: the system's path).
        problem: a :class:`~cmms_drake.bounds.CmmsProblem` to reuse (its system
            must be ``scenario``'s). Default: the problem prepared for ``scenario``
            by an earlier call (the last 8 systems' are kept), or a new one.
        torque_tolerance: how far (relative, default 1e-2) the torques, joint
            speeds and joint accelerations of the planned motion may pass their
            limits between gridpoints, where the stages do not constrain them.
            After planning, the least ratios are checked in every stage
            (interpolation: its middle in s; collocation: its end; switching:
            both ends; densely in stages whose joint path bends within them,
            and at both ends and the middle of those whose samples come within
            half the tolerance of it, or 3e-3 where that is wider, where a peak
            between them could pass it; the joint speeds and accelerations so in
            every stage);
            stages beyond the tolerance are halved and the path is planned
            again. None skips the check. The plan's wrench trajectory is linear
            between its samples (ten a stage, more where the torques turn fast or
            would pass the limits between two), so :func:`check_plan` can find it
            past the limits by its interpolation error whatever the tolerance: up
            to about 3e-4 on grids of ten gridpoints, less on finer ones.
        max_refinements: how many times at most (default 4) the stages are halved.

    Returns:
        :class:`~cmms_drake.trajectories.Plan` (its ``refinements``,
        ``torque_ratio``, ``velocity_ratio`` and ``acceleration_ratio`` say what
        the check did and found).

    Raises:
        InfeasibleError: the path cannot be traversed within the limits.
        DiscretizationError: the motion still passes a limit by more than
            ``torque_tolerance`` after ``max_refinements`` refinements.
        SwitchingError: the switching integrator cannot join its curves (where
            reachability finds the problem infeasible, InfeasibleError instead).
        CmmsError: bad input.
    """
    accepted = {"alpha", "gridpoints", "discretization", "sdot_start", "sdot_end", "path", "problem",
                "torque_tolerance", "max_refinements"}
    unknown = sorted(set(options) - accepted)
    if unknown:
        raise CmmsError(f"unknown plan option(s) {unknown}; accepted: {sorted(accepted)}")
    if method not in METHODS:
        raise CmmsError(f"unknown method {method!r}; expected one of {METHODS}")
    if integrator not in INTEGRATORS:
        raise CmmsError(f"unknown integrator {integrator!r}; expected one of {INTEGRATORS}")
    discretization = options.get(
        "discretization", "interpolation" if integrator == "reachability" else "collocation")
    if discretization not in DISCRETIZATIONS:
        raise CmmsError(f"unknown discretization {discretization!r}; expected one of {DISCRETIZATIONS}")
    system = as_system(scenario)
    alpha = options.get("alpha")
    if method == "fixed" and alpha is None:
        raise CmmsError("method 'fixed' needs alpha= (the load share of arm 1 in [0, 1], or K shares)")
    alpha = None if alpha is None else _reported_alpha(check_alpha(alpha, system.num_arms))
    if method == "old" and alpha is not None:
        raise CmmsError("method 'old' chooses alpha itself; use method 'fixed' for a given alpha")
    if system.contact != "rigid" and method != "lpp":
        raise CmmsError(f"method {method!r} splits the required wrench as F_i = alpha_i P + eps_i (eq. 29), "
                        "moments included, which point contacts cannot carry (contact = 'soft'): plan "
                        "soft contact with method 'lpp'")
    x_start = check_speed(options.get("sdot_start", 0.0)) ** 2
    x_end = check_speed(options.get("sdot_end", 0.0)) ** 2
    gridpoints = check_gridpoints(num_gridpoints, options.get("gridpoints"))
    tolerance = _check_tolerance(options.get("torque_tolerance", 1e-2))
    max_refinements = check_count(options.get("max_refinements", 4), 0,
                                  "max_refinements must be a whole number >= 0")
    started = time.perf_counter()
    problem = _problem(scenario, system, options)
    with problem.lock, problem.dynamics.remembered():
        result = _plan(problem, method, integrator, gridpoints, discretization, alpha, x_start, x_end,
                       tolerance, max_refinements)
    result.compute_time = time.perf_counter() - started
    return result


def _plan(problem, method, integrator, gridpoints, discretization, alpha, x_start, x_end, tolerance,
          max_refinements):
    """plan()'s loop: plan, check between gridpoints, halve the stages past the tolerance."""
    for refinement in range(max_refinements + 1):
        if tolerance is not None:  # the stages' gridpoints and the checked samples, in one evaluation
            problem.dynamics.evaluate_ahead(np.concatenate([gridpoints, _checked_points(gridpoints)]))
        try:
            profile, switching_points, steps = _profile(
                problem, method, integrator, gridpoints, discretization, alpha, x_start, x_end)
        except InfeasibleError as error:
            _check_verdict(problem, method, gridpoints, alpha, x_start, x_end, error)
            raise first_infeasible(problem, method, gridpoints, alpha) or error
        except SwitchingError:
            _raise_if_infeasible(problem, method, gridpoints, alpha, x_start, x_end)
            raise
        _check_speeds(profile)
        result = Plan(problem, method, integrator, profile, switching_points, steps, 0.0, alpha)
        if tolerance is None:
            break
        fractions = _CHECKED[integrator, discretization]
        excess = _Excess(*_checked_samples(result, fractions), problem.limits.names)
        result.refinements = refinement
        result.torque_ratio, result.velocity_ratio, result.acceleration_ratio = excess.kind_ratios
        over = excess.stages_over(tolerance)
        if not over.size:
            near = None if fractions == _ENDS_AND_MIDDLE else \
                excess.stages_over(tolerance - max(NEAR_SHARE * tolerance, NEAR_BAND))
            between = _excess_between(result, near, problem.limits.names)
            if between is not None:
                excess, over = between, between.stages_over(tolerance)
                result.torque_ratio, result.velocity_ratio, result.acceleration_ratio = np.maximum(
                    [result.torque_ratio, result.velocity_ratio, result.acceleration_ratio], excess.kind_ratios)
        if not over.size and method == "lpp" and problem.system.contact == "rigid" and problem.internal_bounded:
            over = result.unreadable_stages()  # the plan's own samples need admissible wrenches
        if not over.size:
            break
        if refinement == max_refinements:
            raise excess.error(tolerance, max_refinements)
        gridpoints = _halved(gridpoints, over)
    return result


def _problem(scenario, system, options):
    """The given ``problem`` (for ``scenario``'s system, without ``path``); with ``path``, a new
    one; else the one prepared for ``scenario`` before (:func:`~cmms_drake.bounds.cmms_problem`:
    systems and scenarios are immutable)."""
    problem = options.get("problem")
    if problem is None:
        path = options.get("path")
        return cmms_problem(scenario) if path is None else CmmsProblem(scenario, path)
    if not isinstance(problem, CmmsProblem):
        raise CmmsError(f"problem must be a cmms_drake.CmmsProblem, got {type(problem).__name__}")
    if problem.system is not system and problem.scenario != scenario:
        raise CmmsError("problem= was prepared for another system than the one given to plan()")
    if options.get("path") is not None:
        raise CmmsError("give either path= or problem= (a problem holds its own path), not both")
    return problem


#: The longest traversal plan() returns, s: beyond it the limits are taken for a mistake.
MAX_TRAVERSAL_TIME = 1e6


def _check_speeds(profile):
    """Refuse profiles that reach the stages' cap on sdot^2 (:data:`~cmms_drake.stages.MAX_X`),
    limits so loose that the path speed is unbounded for any practical purpose, and profiles so
    slow that the traversal takes longer than :data:`MAX_TRAVERSAL_TIME`."""
    sdot = np.sqrt(np.maximum(profile.x, 0.0))
    speeds = sdot[:-1] + sdot[1:]  # a stage at rest at both ends is the Plan's own error to report
    with np.errstate(over="ignore"):
        duration = np.sum(2.0 * np.diff(profile.gridpoints)[speeds > 0] / speeds[speeds > 0])
    if not duration <= MAX_TRAVERSAL_TIME:
        raise CmmsError(f"the traversal would take {duration:.3g} s (more than {MAX_TRAVERSAL_TIME:g} s): "
                        "are the limits meant to be that small?")
    top = float(np.max(profile.x))
    if top >= 0.999 * MAX_X:
        i = int(np.argmax(profile.x))
        raise CmmsError(f"the limits allow path speeds of {np.sqrt(top):.3g} 1/s and more at s = "
                        f"{profile.gridpoints[i]:.6g} (the planner caps sdot at {np.sqrt(MAX_X):g} 1/s): "
                        "are the torque limits meant to be that large?")


def _reported_alpha(shares):
    """A split as the planner passes it on: arm 1's share for two arms, else the K shares."""
    return shares[0] if len(shares) == 2 else shares


def _check_verdict(problem, method, gridpoints, alpha, x_start, x_end, error):
    """Where LPP finds a path infeasible, OLD (a restriction of LPP's wrenches, without
    internal-force bounds) must too: if it plans the path, the LPs lost precision (near a
    singularity, for one), and LPP's verdict is not given as the path's."""
    if method != "lpp" or alpha is not None or problem.internal_bounded or problem.system.contact != "rigid":
        return
    try:
        _profile(problem, "old", "reachability", gridpoints, "interpolation", None, x_start, x_end)
    except CmmsError:
        return
    raise CmmsError(f"LPP's linear programs find no traversal ({error}), but OLD, which restricts LPP's "
                    "wrenches, finds one: the LPs lost precision (are the arms near a singularity?); plan "
                    "with method='old', or keep the path farther from the singular configuration") from error


def _raise_if_infeasible(problem, method, gridpoints, alpha, x_start, x_end):
    """Where the switching integrator fails, reachability tells whether the problem is infeasible."""
    try:
        _profile(problem, method, "reachability", gridpoints, "collocation", alpha, x_start, x_end)
    except InfeasibleError as error:
        raise first_infeasible(problem, method, gridpoints, alpha) or error from None


def _check_tolerance(tolerance):
    if tolerance is None:
        return None
    if isinstance(tolerance, bool) or not isinstance(tolerance, (int, float, np.floating, np.integer)) \
            or not 0.0 <= tolerance < np.inf:
        raise CmmsError(f"torque_tolerance must be a finite number >= 0 (relative) or None, got {plain(tolerance)}")
    return float(tolerance)


class _Excess:
    """The least limit ratios at the checked samples of a plan (see :meth:`Plan.limit_ratios`)."""

    KINDS = ("torque", "velocity", "acceleration")

    def __init__(self, s, ratios, joints, stages, names):
        self.s, self.stages, self.names = s, stages, names
        self.kinds = np.argmax(ratios, axis=1)
        rows = np.arange(s.size)
        self.ratios, self.joints = ratios[rows, self.kinds], joints[rows, self.kinds]
        self.kind_ratios = tuple(float(r) for r in ratios.max(axis=0))

    def stages_over(self, tolerance):
        """The stages (sorted, unique) with a sample past 1 + ``tolerance``."""
        return np.unique(self.stages[self.ratios > 1.0 + tolerance])

    def error(self, tolerance, refinements):
        k = int(np.argmax(self.ratios))
        kind, name = self.KINDS[self.kinds[k]], self.names[self.joints[k]]
        needs = (f"needs {self.ratios[k]:.7g} times the {kind} limit of {name}"
                 if np.isfinite(self.ratios[k]) else "needs wrenches beyond the internal-force limits")
        return DiscretizationError(
            f"after {refinements} refinement(s) the planned motion still {needs} at s = {self.s[k]:.6g}, "
            f"between gridpoints (torque_tolerance {tolerance:g}): use more gridpoints, the interpolation "
            "discretization, or a larger max_refinements or torque_tolerance", float(self.s[k]),
            float(self.ratios[k]))


#: How densely plan() checks the stages whose joint path bends within them (:func:`_bent_stages`):
#: intervals a stage, times its duration in median stage durations (rounded up), so that the long
#: stages at rest's side, where s(t) is far from linear, are sampled as densely in time.
DENSE_INTERVALS = 8
#: A stage bends where q' or q'' at its middle leaves the mean of its ends by this share of their
#: largest value along the path (near a fold of an arm, or in the long stages of a coarse grid:
#: there the limit ratio's peak within the stage can sit far from the sample checked).
BEND_TOLERANCE = 1e-3
#: A stage whose checked samples come within NEAR_SHARE of ``torque_tolerance``, or NEAR_BAND
#: where that is wider, of 1 + ``torque_tolerance`` is also checked at its middle in s
#: (:func:`_excess_between`): the ratio's rise within a stage above its checked samples does not
#: shrink with the tolerance. The largest rise seen, in switching stages of the paper's cases,
#: their random variants and 60 random polynomial paths at 10 to 100 gridpoints, was 1.5e-3.
NEAR_SHARE, NEAR_BAND = 0.5, 3e-3


def _checked_points(gridpoints):
    """The middles in s of the stages (N,), where the reachability check samples them and
    :func:`_bent_stages` tests them."""
    return gridpoints[:-1] + 0.5 * np.diff(gridpoints)  # as Plan.limit_ratios(along="path") places them


def _bent_stages(result):
    """The stages whose q' or q'' is far from linear in s within them: there one checked sample
    a stage cannot vouch for the motion, so plan() checks more (:data:`DENSE_INTERVALS`). Tested
    at each stage's middle in s (:func:`_checked_points`)."""
    grid = result.gridpoints
    _, dq_ends, ddq_ends = result.problem.dynamics.joint_motion(grid)
    _, dq_middles, ddq_middles = result.problem.dynamics.joint_motion(_checked_points(grid))
    bent = np.zeros(grid.size - 1, dtype=bool)
    for at_ends, at_middles in ((dq_ends, dq_middles), (ddq_ends, ddq_middles)):
        scale = max(np.abs(at_ends).max(), 1e-12)
        bent |= np.abs(at_middles - 0.5 * (at_ends[:-1] + at_ends[1:])).max(axis=1) > BEND_TOLERANCE * scale
    return np.flatnonzero(bent)


def _excess_between(result, near, names):
    """The :class:`_Excess` between a plan's checked samples, or None where nothing needs a
    look: the stages that bend (:func:`_bent_stages`) at :data:`DENSE_INTERVALS` samples a median
    stage duration, those of ``near`` (whose checked samples came near the tolerance:
    :data:`NEAR_SHARE`, :data:`NEAR_BAND`) at their ends and middle in s, the middle raised to
    the parabola's top: a peak off the samples, as next to the end of a stage; and, where joints
    have speed or acceleration limits, every other stage's joint speeds and accelerations the same
    way (cheap, without the wrenches: a profile that follows a speed limit's MVC meets it at both
    ends of a stage and passes it between them, by 2% on a coarse grid). ``near`` None: the first
    check saw every stage so, at its ends and middle (the switching integrator's), and only the
    bending stages need more."""
    bent, parts = _bent_stages(result), []
    if bent.size:
        durations = np.diff(result.times)
        counts = DENSE_INTERVALS * np.maximum(1, np.ceil(durations[bent] / np.median(durations))).astype(int)
        parts = [_peak_samples(result, bent[counts == count], count, "time") for count in np.unique(counts)]
    if near is not None:
        near = np.setdiff1d(near, bent)
        if near.size:
            parts.append(_peak_samples(result, near, 2, "path"))
        if result.problem.kinematic_limits.bounded:
            rest = np.setdiff1d(np.arange(result.sddot.size), np.concatenate([bent, near]))
            parts.append(_peak_samples(result, rest, 2, "path", torques=False))
    return _Excess(*(np.concatenate(values) for values in zip(*parts)), names) if parts else None


def _peak_samples(result, stages, count, along, torques=True):
    """:meth:`Plan.limit_ratios` of ``stages`` at ``count`` uniform intervals each (ends
    included; along "time" or "path"; ``torques`` as there), each local maximum raised to the
    peak between its neighbours (:func:`_peaks`)."""
    s, ratios, joints, stage = result.limit_ratios(np.linspace(0.0, 1.0, count + 1), stages, along, torques)
    return s, _peaks(ratios.reshape(stages.size, count + 1, 3)).reshape(-1, 3), joints, stage


def _peaks(ratios):
    """The ratios (stages, F, kinds) at F uniform samples of each stage, each sample raised to
    the vertex of the parabola through it and its two neighbours where that vertex lies between
    the neighbours (a peak between samples, or next to a stage's end, which the samples alone
    would miss by O(h^2))."""
    left, middle, right = ratios[:, :-2], ratios[:, 1:-1], ratios[:, 2:]
    with np.errstate(invalid="ignore", over="ignore"):  # (ratios past floating point: no summit)
        curvature = 2.0 * middle - left - right
        summit = np.isfinite(curvature) & (curvature > 0.0) & (np.abs(right - left) <= 2.0 * curvature)
        slope = right - left  # (|slope| <= 2 curvature at a summit: the rise, at most curvature / 2, is finite)
        rise = slope / (8.0 * np.where(summit, curvature, 1.0)) * slope
    peaks = ratios.copy()
    peaks[:, 1:-1] = np.where(summit, middle + rise, middle)
    return peaks


def _halved(gridpoints, stages):
    """``gridpoints`` with the midpoint of each of ``stages`` (unique) inserted."""
    return np.sort(np.concatenate([gridpoints, 0.5 * (gridpoints[stages] + gridpoints[stages + 1])]))


def _profile(problem, method, integrator, gridpoints, discretization, alpha, x_start, x_end):
    if integrator == "reachability":
        stages = build_stages(problem, method, gridpoints, discretization, alpha)
        profile = reachability(stages, gridpoints, x_start, x_end)
        steps = len(gridpoints) - 1
        switching_points = _switches(profile)
    else:
        if discretization != "collocation":
            raise CmmsError("the switching integrator evaluates the bounds at gridpoints: "
                            "discretization 'interpolation' is for reachability")
        stages = build_stages(problem, method, gridpoints, "collocation", alpha)
        profile, switching_points, steps = switching_integration(stages, gridpoints, x_start, x_end)
    return profile, switching_points, steps


def first_infeasible(problem, method, gridpoints, alpha=None):
    """InfeasibleError at the first gridpoint whose admissible set is empty at every speed, or None."""
    for s, stage in zip(gridpoints, build_stages(problem, method, gridpoints, "collocation", alpha)):
        if stage.max_x() is None:
            why = stage.reason() if hasattr(stage, "reason") else (
                "no joint torques within the limits hold the object there for any load split")
            return InfeasibleError(f"the path is infeasible at s = {s:.6g}: no admissible path "
                                   f"acceleration at any speed ({why})", float(s), None)
    return None


def _switches(profile):
    """s where the profile turns from accelerating to braking (sddot from > 0 to < 0)."""
    u = profile.u
    turns = np.flatnonzero((u[:-1] > 0) & (u[1:] < 0)) + 1
    return profile.gridpoints[turns]


def maximum_velocity_curve(plan, gridpoints=None):
    """The MVC of ``plan``'s method: the largest admissible sdot at each gridpoint, shape (m,), 1/s.

    Computed point-wise (collocation) on ``gridpoints`` (default: the plan's); where no speed is
    admissible the value is 0, and it is capped at sqrt(MAX_X).
    """
    grid = plan.gridpoints if gridpoints is None else check_gridpoints(gridpoints=gridpoints)
    alpha = None if plan.method != "fixed" else plan.fixed_alpha
    stages = build_stages(plan.problem, plan.method, grid, "collocation", alpha)
    return np.sqrt([max(stage.max_x() or 0.0, 0.0) for stage in stages])

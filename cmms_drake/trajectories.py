"""The :class:`Plan` a planner returns, with its Drake trajectories over time.

A profile gives sdot at each gridpoint and a constant sddot per stage, so s(t)
is exactly quadratic on each stage and the times follow from
t_{i+1} - t_i = 2 (s_{i+1} - s_i) / (sdot_i + sdot_{i+1}). The joint, torque
and wrench trajectories are sampled ``SAMPLES_PER_STAGE`` times a stage from
the exact joint path and dynamics, and more where the wrenches, linear between
two samples, would pass the torque limits between them (``SAMPLE_TOLERANCE``)
or where two samples' torques differ by more than ``TORQUE_RESOLUTION`` of a
limit; they are built on first use.
"""

import functools

import numpy as np
from numba import njit
from pydrake.trajectories import PiecewisePolynomial

from cmms_drake.dynamics import CoefficientSeries, split_torque_ratios
from cmms_drake.errors import CmmsError, check_finite, plain
from cmms_drake.kinematic_limits import kinematic_ratios
from cmms_drake.least_internal import least_internal_wrenches

SAMPLES_PER_STAGE = 10
#: How far (relative to the limits) the torques of a plan's wrench trajectory, which is linear
#: between its samples, may pass the larger of the two neighbouring samples' own ratios (and 1)
#: at the middle between them: where they pass it further, a sample is added there, at most
#: MAX_SAMPLE_HALVINGS times (near a singularity the dynamics curve within a few milliseconds).
SAMPLE_TOLERANCE = 1e-4
MAX_SAMPLE_HALVINGS = 8
#: How far apart (relative to the limits) the torques of two neighbouring samples of a stage
#: may be: where they are further apart, a sample is added between them (also at most
#: MAX_SAMPLE_HALVINGS times), so the torque trajectory resolves where the wrenches turn fast.
TORQUE_RESOLUTION = 1e-2
#: Where a sample needs more than the torque limits, the LPP wrenches are chosen among those
#: within its least torque ratio times 1 + RATIO_SLACK (the set at the ratio itself is a face,
#: of no thickness for the interior-point QP).
RATIO_SLACK = 1e-6


def _checked_fractions(fractions):
    """``fractions`` (F,; or one number) as floats (F,) in [0, 1], or the package's error."""
    values = np.atleast_1d(check_finite("fractions", fractions, np.shape(fractions)))
    if values.ndim != 1 or np.any((values < 0.0) | (values > 1.0)):
        raise CmmsError(f"fractions must be a 1-D array of numbers in [0, 1], got {plain(fractions)}")
    return values


def _points(s):
    """(points, index): the distinct values of the samples s (M,) and each sample's among them,
    as np.unique's (without its sort where s increases, as a plan's middles do; a stage's end is
    the next one's start)."""
    if s.size > 1 and np.all(s[1:] > s[:-1]):
        return s, np.arange(s.size)
    return np.unique(s, return_inverse=True)


def stage_times(gridpoints, x):
    """Times t_i (N + 1,) at the gridpoints of a profile with sdot^2 = x (N + 1,)."""
    sdot = np.sqrt(np.maximum(x, 0.0))
    speeds = sdot[:-1] + sdot[1:]
    if np.any(speeds <= 0.0):
        i = int(np.argmax(speeds <= 0.0))
        why = (": use at least 3 gridpoints to start and end at rest" if speeds.size == 1 else
               " (sdot = 0 at both its ends, or below what the planner resolves): the traversal would not end; "
               "are the limits meant to be that small?")
        raise CmmsError(f"the profile rests on the whole stage [{gridpoints[i]:.6g}, {gridpoints[i + 1]:.6g}]{why}")
    return np.concatenate([[0.0], np.cumsum(2.0 * np.diff(gridpoints) / speeds)])


class Plan:
    """A planned traversal of the path (start and end speeds as requested).

    Attributes:
        scenario, method, integrator: what was planned and how.
        traversal_time: total time, s.
        gridpoints: s_i, shape (N + 1,).
        sdot: path speed at each gridpoint, shape (N + 1,), 1/s.
        sddot: path acceleration per stage, shape (N,), 1/s^2.
        alpha: load share of arm 1 per stage, shape (N,) ("old", "fixed" of two arms), else None.
        load_shares: each arm's load share per stage, shape (N, K) ("old", "fixed"), else None.
        fixed_alpha: the ``alpha`` of a "fixed" plan (arm 1's share, or K shares), else None.
        switching_points: s where the profile switches from acceleration to braking.
        steps: phase-plane steps (stages for reachability, integration steps for switching).
        compute_time: wall time of the planning (with its refinements), s.
        refinements: how many times the planner halved stages whose torques passed
            the limits between gridpoints (see ``torque_tolerance`` of :func:`~cmms_drake.planning.plan`).
        torque_ratio: the largest least |tau| / limit at the samples it checked
            (None if unchecked).
        velocity_ratio, acceleration_ratio: the largest |qdot| / v and |qddot| / a there
            (0 without such limits; None if unchecked).
        times: t_i at the gridpoints, shape (N + 1,), s.
        profile: the integrator's :class:`~cmms_drake.reachability.Profile`
            (sdot^2 per gridpoint, and reachability's controllable sets).
        s_trajectory, positions, velocities, torques, wrenches: Drake
            ``PiecewisePolynomial`` over [0, traversal_time] of s(t), the joint
            positions and velocities of both arms (6 rows, arm 1 then arm 2),
            the joint torques (6 rows, N m) and the end-effector wrenches
            (12 rows: [m; f] of arm 1 then arm 2, world frame, at the object's
            centre of mass).
    """

    def __init__(self, problem, method, integrator, profile, switching_points, steps, compute_time,
                 fixed_alpha=None):
        self.problem = problem
        self.scenario, self.system = problem.scenario, problem.system
        self.method, self.integrator = method, integrator
        self.gridpoints = profile.gridpoints
        self.sdot = np.sqrt(np.maximum(profile.x, 0.0))
        self.sddot = profile.u
        self.fixed_alpha = fixed_alpha
        if method == "lpp":
            self.load_shares = None
        elif profile.alpha is not None and np.ndim(profile.alpha) == 2:  # OLD over the simplex
            self.load_shares = np.asarray(profile.alpha, dtype=float)
        else:
            line, _ = problem.share_line(method, fixed_alpha)
            self.load_shares = line.at(profile.alpha if profile.alpha is not None else np.zeros(profile.u.size))
        self.alpha = None if self.load_shares is None or self.system.num_arms != 2 else self.load_shares[:, 0]
        self.switching_points = np.asarray(switching_points, dtype=float)
        self.steps = int(steps)
        self.compute_time = float(compute_time)
        self.times = stage_times(profile.gridpoints, profile.x)
        self.traversal_time = float(self.times[-1])
        self.profile = profile
        self.refinements = 0
        self.torque_ratio = self.velocity_ratio = self.acceleration_ratio = None

    def __repr__(self):
        return (f"Plan(system={self.system.name!r}, method={self.method!r}, integrator={self.integrator!r}, "
                f"traversal_time={self.traversal_time:.6g} s, gridpoints={self.gridpoints.size})")

    @functools.cached_property
    def s_trajectory(self):
        return PiecewisePolynomial.CubicHermite(self.times, self.gridpoints[None, :], self.sdot[None, :])

    def path_parameter(self, times):
        """s at ``times`` (M,), s; times are clipped to [0, traversal_time] and s to [0, 1]."""
        times = np.atleast_1d(np.asarray(times, dtype=float))
        if not np.all(np.isfinite(times)):
            raise CmmsError(f"times must be finite seconds, got {times[~np.isfinite(times)][0]}")
        times = np.clip(times, 0.0, self.traversal_time)
        return np.clip([self.s_trajectory.value(t)[0, 0] for t in times], 0.0, 1.0)

    @functools.cached_property
    def _samples(self):
        """Samples of every stage, ends included (the stage's sddot holds up to its end):
        times, s, sdot, sddot and the stage of each, each (M,).

        A stage gets SAMPLES_PER_STAGE intervals, more if it lasts longer than the median
        stage (the slow stages at rest's side), so that samples are never far apart in time.
        """
        dt = np.diff(self.times)
        counts = SAMPLES_PER_STAGE * np.maximum(1, np.ceil(dt / np.median(dt))).astype(int)
        stage = np.repeat(np.arange(dt.size), counts + 1)
        starts = np.repeat(np.cumsum(counts + 1) - (counts + 1), counts + 1)
        fraction = (np.arange(stage.size) - starts) / counts[stage]  # 0, 1/n, ..., 1 in each stage
        return self._stage_samples(stage, fraction)

    def _stage_samples(self, stage, fraction):
        """times, s, sdot, sddot and stage (each (M,)) at ``fraction`` (M,) of the duration of ``stage`` (M,)."""
        stage = np.asarray(stage, dtype=np.int64)
        return _stage_samples(*(np.asarray(values, dtype=float) for values in (
            self.times, self.gridpoints, self.sdot, self.sddot, fraction)), stage) + (stage,)

    def _path_samples(self, stage, fraction):
        """s, sdot, sddot and stage (each (M,)) at ``fraction`` (M,) of the length in s of ``stage``
        (M,): within a stage sdot^2 = sdot_i^2 + 2 sddot (s - s_i)."""
        stage = np.asarray(stage, dtype=np.int64)
        return _path_samples(*(np.asarray(values, dtype=float) for values in (
            self.gridpoints, self.sdot, self.sddot, fraction)), stage) + (stage,)

    def limit_ratios(self, fractions, stages=None, along="time", torques=True):
        """The least ratios to each kind of limit at ``fractions`` (F,) of every stage's duration
        (``along="path"``: of its length in s).

        Kinds (columns): torque (max_j |tau_j| / limit_j; split methods: the torques of the
        stage's alpha; LPP: the least over the wrenches by
        :class:`~cmms_drake.lpp.TorqueRatioProgram`, inf where none exist), joint velocity
        (|q_j' sdot| / v_j) and joint acceleration (|q_j' sddot + q_j'' sdot^2| / a_j); 0 where
        a joint is unbounded.

        Args:
            fractions: where in each stage, (F,), 0 its start and 1 its end.
            stages: which stages (default: all N).
            torques: False leaves the torque column 0 (the joint speeds and accelerations
                alone, without a search over the wrenches: much cheaper).

        Returns:
            s (M,), ratios (M, 3), the worst joint of each (M, 3: its index in the stacked
            joint vector), the stage of each sample (M,); M = N F.
        """
        if along not in ("time", "path"):
            raise CmmsError(f"along must be 'time' or 'path', got {along!r}")
        if not isinstance(torques, (bool, np.bool_)):
            raise CmmsError(f"torques must be True or False, got {plain(torques)}")
        fractions, stages = _checked_fractions(fractions), self._checked_stages(stages)
        if not fractions.size or not stages.size:
            return np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3), dtype=int), np.zeros(0, dtype=int)
        with self.problem.lock:
            return self._limit_ratios(fractions, stages, along, bool(torques))

    def _checked_stages(self, stages):
        """``stages`` as stage indices (k,) of this plan (default: all N), or the package's error."""
        if stages is None:
            return np.arange(self.sddot.size)
        values = np.asarray(stages)
        if values.size == 0 and values.ndim == 1:
            return values.astype(int)
        if values.dtype.kind not in "iu" or values.ndim != 1 or np.any((values < 0) | (values >= self.sddot.size)):
            raise CmmsError(f"stages must be a 1-D array of stage indices in [0, {self.sddot.size}), "
                            f"got {plain(stages)}")
        return values.astype(int)

    def _limit_ratios(self, fractions, stages, along, torques):
        stage, fraction = np.repeat(stages, fractions.size), np.tile(fractions, stages.size)
        s, sdot, u, stage = self._path_samples(stage, fraction) if along == "path" else \
            self._stage_samples(stage, fraction)[1:]
        ratios, joints = np.zeros((s.size, 3)), np.zeros((s.size, 3), dtype=int)
        if torques:
            ratios[:, 0], joints[:, 0] = self._sample_torque_ratios(s, sdot, u, stage)
        if self.problem.kinematic_limits.bounded:
            limits = self.problem.kinematic_limits
            points, index = _points(s)
            dq, ddq = self.problem.dynamics.joint_motion(points)[1:]
            for kind, excess in enumerate(kinematic_ratios(dq[index], ddq[index], sdot, u, limits), 1):
                joints[:, kind] = np.argmax(excess, axis=1)
                ratios[:, kind] = excess[np.arange(s.size), joints[:, kind]]
        return s, ratios, joints, stage

    def _sample_torque_ratios(self, s, sdot, u, stage):
        """:meth:`_torque_ratios` at samples s (M,): those at gridpoints from the coefficients the
        stages were built on where they are remembered (within plan(); LPP reads the circuits
        the stages made there in place), the others from their points' own."""
        grid = self.problem.dynamics.remembered_series(self.gridpoints)
        if grid is not None:
            at = np.minimum(np.searchsorted(self.gridpoints, s), self.gridpoints.size - 1)
            at_grid = self.gridpoints[at] == s
        if grid is None or not at_grid.any():
            points, index = _points(s)
            return self._torque_ratios(self.problem.dynamics.evaluate_many(points), index, sdot, u, stage)
        ratios, joints = np.empty(s.size), np.empty(s.size, dtype=int)
        ratios[at_grid], joints[at_grid] = self._torque_ratios(grid, at[at_grid], sdot[at_grid], u[at_grid],
                                                               stage[at_grid])
        rest = ~at_grid
        if rest.any():
            points, index = _points(s[rest])
            ratios[rest], joints[rest] = self._torque_ratios(self.problem.dynamics.evaluate_many(points), index,
                                                             sdot[rest], u[rest], stage[rest])
        return ratios, joints

    def _torque_ratios(self, unique, index, sdot, u, stage):
        """max_j |tau_j| / limit_j and its joint at m samples (the CoefficientSeries of their
        points and the point of each sample, (m,); sdot, u and stage, each (m,)); LPP: the least
        over the admissible wrenches, inf where none exist."""
        if self.load_shares is not None:
            return split_torque_ratios(unique, index, sdot, u, self.load_shares[stage], self.problem.internal_wrench,
                                       self.problem.torque_limits)
        found = self.problem.lpp_torque_ratios(unique, index, sdot ** 2, u)
        if found is not None:
            return found[0], np.maximum(found[1], 0)
        program = self.problem.torque_ratio_program()
        ratios, joints = np.full(sdot.size, np.inf), np.zeros(sdot.size, dtype=int)
        for k, c in enumerate(unique.take(index)):
            found = program.ratio(c, sdot[k] ** 2, u[k])
            if found is not None:
                excess = np.abs(found[1]) / self.problem.torque_limits
                joints[k] = np.argmax(excess)
                ratios[k] = excess[joints[k]]
        return ratios, joints

    def _split_wrenches(self, P, stage):
        """F_i = alpha_i P + eps_i (eq. 29) for P (6,) in ``stage``, (K, 6), or P (m, 6) in the
        stages (m,), (m, K, 6)."""
        return self.load_shares[stage][..., :, None] * P[..., None, :] + self.problem.internal_wrench

    @functools.cached_property
    def _sampled_dynamics(self):
        with self.problem.lock:
            return self._sample_dynamics()

    @functools.cached_property
    def _sample_wrenches(self):
        """The samples the trajectories interpolate (times, s, sdot, sddot and stage, each (M,)),
        the coefficients there, the wrenches (K, 6) at each, None at samples where no wrenches
        within the force constraints move the object as planned, and the torques (M, n; NaN rows
        where None): :attr:`_samples`, and more
        between two of them where the linear wrenches pass their torques (SAMPLE_TOLERANCE) or
        where their torques differ by more than TORQUE_RESOLUTION (where the middle has
        wrenches within the force constraints: plan() checks :attr:`_samples` for them)."""
        samples = self._samples
        with self.problem.lock:
            coefficients = self.problem.dynamics.evaluate_many(samples[1])
            wrenches = self._wrenches_at_samples(coefficients, samples)
            torques = self._torques_with(coefficients, samples, wrenches)
            # the added samples' coefficients are joined once, at the end: pieces[0], then those
            # added in each round, in the order ``source`` (indices into them all)
            pieces, source = [coefficients], np.arange(samples[0].size)
            fresh = np.ones(samples[0].size, dtype=bool)
            for _ in range(MAX_SAMPLE_HALVINGS):
                after, added, added_coefficients = self._halvings(samples, torques, wrenches, fresh)
                added_wrenches = self._wrenches_at_samples(added_coefficients, added) if after.size else []
                keep = np.flatnonzero([F is not None for F in added_wrenches])  # (none: the neighbours' line)
                if not keep.size:
                    break
                after, added, added_coefficients = after[keep], tuple(part[keep] for part in added), \
                    added_coefficients.take(keep)
                added_wrenches = [added_wrenches[k] for k in keep]
                order = np.argsort(np.concatenate([np.arange(samples[0].size), after + 0.5]), kind="stable")
                joined = wrenches + added_wrenches
                wrenches = [joined[k] for k in order]
                added_torques = self._torques_with(added_coefficients, added, added_wrenches)
                torques = np.concatenate([torques, added_torques])[order]
                fresh = np.concatenate([np.zeros(samples[0].size, dtype=bool), np.ones(after.size, dtype=bool)])[order]
                samples = tuple(np.concatenate(parts)[order] for parts in zip(samples, added))
                source = np.concatenate([source, sum(len(piece) for piece in pieces) + np.arange(keep.size)])[order]
                pieces.append(added_coefficients)
            coefficients = pieces[0].merged(pieces[1:], source) if len(pieces) > 1 else coefficients
        return samples, coefficients, wrenches, torques

    def _torques_with(self, coefficients, samples, wrenches):
        """The joint torques tau (M, n), N m, at the samples (their coefficients; ``wrenches``
        (K, 6) at each, NaN rows where None)."""
        sdot, u = samples[2], samples[3]
        missing = np.array([F is None for F in wrenches], dtype=bool)
        shape = (len(wrenches), len(self.problem.dynamics.slices), 6)
        W = np.array([np.zeros(shape[1:]) if F is None else F for F in wrenches]).reshape(shape)
        torques = coefficients.arm_torques(sdot, u, W)
        torques[missing] = np.nan
        return torques

    def _wrenches_at_samples(self, coefficients, samples):
        """The wrenches (K, 6) at each sample (None where there are none), a list: see :meth:`wrenches_at`."""
        sdot, u, stage = samples[2:]
        if self.load_shares is not None:
            return list(self._split_wrenches(coefficients.required_wrench(sdot, u), stage))
        rows = self.problem.lpp_wrench_rows(coefficients)
        if rows is None:
            return [self._lpp_wrenches(c, sdot[k], u[k]) for k, c in enumerate(coefficients)]
        z, found = least_internal_wrenches(rows, sdot ** 2, u, np.ones(sdot.size))
        internal = np.concatenate([z, -z.sum(axis=1, keepdims=True)], axis=1)
        F = coefficients.required_wrench(sdot, u)[:, None, :] / internal.shape[1] + internal
        return [F[k] if found[k] else self._lpp_wrenches(coefficients[k], sdot[k], u[k]) for k in range(sdot.size)]

    def _halvings(self, samples, torques, wrenches, fresh):
        """Where the wrench trajectory needs a sample between two neighbours of one stage, one of
        them ``fresh`` (M,) (the others were seen before; ``torques`` (M, n) theirs): the first
        sample's index (k,), the samples at the middles in time (times, s, sdot, sddot, stage,
        each (k,)) and their coefficients."""
        times, _, sdot, u, stage = samples
        pairs = np.flatnonzero((stage[1:] == stage[:-1]) & (np.diff(times) > 1e-12) & (fresh[1:] | fresh[:-1]))
        pairs = pairs[[wrenches[k] is not None and wrenches[k + 1] is not None for k in pairs]]
        if not pairs.size:
            return pairs, None, None
        middle = 0.5 * (times[pairs] + times[pairs + 1]) - self.times[stage[pairs]]
        added = self._stage_samples(stage[pairs], middle / np.diff(self.times)[stage[pairs]])
        added_coefficients = self.problem.dynamics.evaluate_many(added[1])
        F = np.array([wrenches[k] for k in pairs]).reshape(pairs.size, -1, 6)
        F_next = np.array([wrenches[k + 1] for k in pairs]).reshape(F.shape)
        limits = self.problem.torque_limits
        scaled = lambda c, sd, uu, W: c.arm_torques(sd, uu, W) / limits
        start, end = torques[pairs] / limits, torques[pairs + 1] / limits
        largest = lambda values: np.abs(values).max(axis=1, initial=0.0)
        passing = largest(scaled(added_coefficients, added[2], added[3], 0.5 * (F + F_next))) > \
            np.maximum(np.maximum(largest(start), largest(end)), 1.0) + SAMPLE_TOLERANCE
        steep = largest(end - start) > TORQUE_RESOLUTION
        needed = passing | steep
        return pairs[needed], tuple(part[needed] for part in added), added_coefficients.take(np.flatnonzero(needed))

    def unreadable_stages(self):
        """The stages (N,) at whose samples no wrenches within the force constraints move the
        object as planned (between gridpoints, where the stages hold nothing): plan() halves them."""
        _, s, sdot, u, stage = self._samples
        with self.problem.lock:
            exist = self.problem.wrenches_exist(s, sdot, u)
        if exist is not None:
            return np.unique(stage[~exist])
        samples, _, wrenches, _ = self._sample_wrenches
        return np.unique(samples[4][[k for k, F in enumerate(wrenches) if F is None]])

    def _sample_dynamics(self):
        (times, s, sdot, u, stage), coefficients, wrenches, torques = self._sample_wrenches
        missing = [k for k, F in enumerate(wrenches) if F is None]
        if missing:
            raise NoWrenchesError.at(s[missing[0]])
        wrenches = np.array(wrenches)
        return (times, coefficients.q, coefficients.dq * sdot[:, None], torques, wrenches.reshape(len(times), -1),
                stage)

    def wrenches_at(self, coefficients, sdot, sddot, stage):
        """End-effector wrenches (K, 6) of the plan at a sample of ``stage`` (one point's
        coefficients, sdot and sddot in 1/s and 1/s^2).

        Split methods: F_i = alpha_i P + eps_i (eq. 29).
        LPP: F_i = P / K + W_i, with W_i = F_i - mean_j F_j of the admissible wrenches at
        the sample of least sum_i |W_i|^2: unique, so torques and wrenches are continuous
        where sddot is, and the object is not squeezed harder than the limits require
        (rigid contact: :mod:`~cmms_drake.least_internal`, compiled; soft contact, or where
        it finds none: the same QP, :class:`~cmms_drake.lpp.LeastInternalProgram`). Where
        the sample needs more than the limits (between gridpoints, within the planner's
        ``torque_tolerance``), the same choice among the wrenches that pass them
        least: within their least ratio (:class:`~cmms_drake.lpp.TorqueRatioProgram`)
        times 1 + RATIO_SLACK (an LP's vertex would jump between samples).

        Raises:
            NoWrenchesError: no wrenches within the force constraints move the object so.
        """
        one = CoefficientSeries.of([coefficients], coefficients.slices)
        with self.problem.lock:
            F = self._wrenches_at_samples(one, (None, None, np.array([sdot]), np.array([sddot]), np.array([stage])))[0]
        if F is None:
            raise NoWrenchesError.at(coefficients.s)
        return F

    def _lpp_wrenches(self, coefficients, sdot, sddot):
        """:meth:`wrenches_at` for LPP through the QP and LP of :mod:`~cmms_drake.lpp`, None where
        there are none."""
        least_internal = self.problem.least_internal_program()
        F = least_internal.wrenches(coefficients, sdot ** 2, sddot)
        if F is None:
            found = self.problem.torque_ratio_program().ratio(coefficients, sdot ** 2, sddot)
            if found is None:
                return None
            F = least_internal.wrenches(coefficients, sdot ** 2, sddot, max(found[0], 1.0) * (1.0 + RATIO_SLACK))
            F = found[2] if F is None else F
        if self.system.contact != "rigid":
            return F  # point contacts: forces at the grasps, held to B F = P by the LP itself
        return coefficients.required_wrench(sdot, sddot) / len(F) + (F - F.mean(axis=0))

    @property
    def torque_samples(self):
        """The plan's own torque samples, which its torque trajectory interpolates: times (M,),
        torques (M, n) and the stage of each (M,); every stage's samples include both its ends."""
        times, _, _, torques, _, stage = self._sampled_dynamics
        return times, torques, stage

    @functools.cached_property
    def positions(self):
        times, q, v, _, _, _ = self._sampled_dynamics
        return _hermite(times, q, v)

    @functools.cached_property
    def velocities(self):
        return self.positions.derivative(1)

    @functools.cached_property
    def torques(self):
        times, _, _, torques, _, stage = self._sampled_dynamics
        return _piecewise_linear(times, torques, stage)

    @functools.cached_property
    def wrenches(self):
        times, _, _, _, wrenches, stage = self._sampled_dynamics
        return _piecewise_linear(times, wrenches, stage)

    def alpha_at(self, t):
        """Load share of arm 1 at time ``t`` (s), None for LPP."""
        shares = self.shares_at(t)
        return None if shares is None else float(shares[0])

    def shares_at(self, t):
        """Each arm's load share (K,) at time ``t`` (s), None for LPP."""
        if self.load_shares is None:
            return None
        stage = int(np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, self.sddot.size - 1))
        return self.load_shares[stage]


class NoWrenchesError(CmmsError):
    """No wrenches within the force constraints move the object as a plan has it (names s)."""

    @classmethod
    def at(cls, s):
        """The error at path parameter ``s``."""
        return cls(f"no wrenches within the force limits move the object as planned at s = {s:.6g}")


@njit(cache=True)
def _path_samples(gridpoints, sdot, sddot, fraction, stage):
    """Plan._path_samples' s, sdot, sddot (each (M,)) in one pass: s = s_i + fraction (s_{i+1} -
    s_i) in stage i, where sdot^2 = sdot_i^2 + 2 sddot_i (s - s_i) (at least 0); a fraction of 1
    is the next gridpoint exactly."""
    M = stage.size
    s, rate, u = np.empty(M), np.empty(M), np.empty(M)
    for k in range(M):
        i = stage[k]
        start = gridpoints[i]
        u[k] = sddot[i]
        if fraction[k] == 1.0:
            s[k], rate[k] = gridpoints[i + 1], sdot[i + 1]
        else:
            s[k] = start + fraction[k] * (gridpoints[i + 1] - gridpoints[i])
            square = sdot[i] * sdot[i] + 2.0 * u[k] * (s[k] - start)
            rate[k] = np.sqrt(square if square > 0.0 or square != square else 0.0)  # (np.maximum: +0 of -0)
    return s, rate, u


@njit(cache=True)
def _stage_samples(times, gridpoints, sdot, sddot, fraction, stage):
    """Plan._stage_samples' times, s, sdot, sddot (each (M,)) in one pass: within stage i,
    s = s_i + sdot_i t + sddot_i t^2 / 2 (in [0, 1]) and sdot_i + sddot_i t (at least 0) at
    t = fraction (t_{i+1} - t_i); a fraction of 1 is the next gridpoint exactly."""
    M = stage.size
    t, s, rate, u = np.empty(M), np.empty(M), np.empty(M), np.empty(M)
    for k in range(M):
        i = stage[k]
        local = fraction[k] * (times[i + 1] - times[i])
        u[k] = sddot[i]
        if fraction[k] == 1.0:
            s[k], rate[k] = gridpoints[i + 1], sdot[i + 1]
        else:
            value = gridpoints[i] + sdot[i] * local + 0.5 * u[k] * (local * local)
            value = value if value >= 0.0 or value != value else 0.0  # (np.clip: -0 stays)
            s[k] = value if value <= 1.0 or value != value else 1.0
            speed = sdot[i] + u[k] * local
            rate[k] = speed if speed > 0.0 or speed != speed else 0.0  # (np.maximum: +0 of -0 and 0)
        t[k] = times[i] + local
    return t, s, rate, u


def _hermite(times, values, rates):
    """CubicHermite through samples whose repeated times (stage ends) are dropped."""
    keep = np.append(np.diff(times) > 1e-12, True)
    return PiecewisePolynomial.CubicHermite(times[keep], values[keep].T, rates[keep].T)


def _piecewise_linear(times, values, stage):
    """Linear between consecutive samples of a stage, with a jump where a stage ends.

    ``times`` (M,) holds each stage's samples, ends included, ``stage`` (M,) the
    stage of each; ``values`` (M, n). Each stage is one ``FirstOrderHold``, joined in time.
    """
    result = None
    for piece in np.split(np.arange(times.size), np.flatnonzero(np.diff(stage)) + 1):
        part = PiecewisePolynomial.FirstOrderHold(times[piece], values[piece].T)
        if result is None:
            result = part
        else:
            result.ConcatenateInTime(part)
    return result

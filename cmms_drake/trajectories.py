"""The :class:`Plan` a planner returns, with its Drake trajectories over time.

A profile gives sdot at each gridpoint and a constant sddot per stage, so s(t)
is exactly quadratic on each stage and the times follow from
t_{i+1} - t_i = 2 (s_{i+1} - s_i) / (sdot_i + sdot_{i+1}). The joint, torque
and wrench trajectories are sampled ``SAMPLES_PER_STAGE`` times a stage from
the exact joint path and dynamics; they are built on first use.
"""

import functools

import numpy as np
from pydrake.trajectories import PiecewisePolynomial

from cmms_drake.errors import CmmsError
from cmms_drake.model import NUM_ARMS

SAMPLES_PER_STAGE = 10


def stage_times(gridpoints, x):
    """Times t_i (N + 1,) at the gridpoints of a profile with sdot^2 = x (N + 1,)."""
    sdot = np.sqrt(np.maximum(x, 0.0))
    speeds = sdot[:-1] + sdot[1:]
    if np.any(speeds <= 0.0):
        i = int(np.argmax(speeds <= 0.0))
        raise CmmsError(f"the profile rests on the whole stage [{gridpoints[i]:.6g}, {gridpoints[i + 1]:.6g}]: "
                        "use at least 3 gridpoints to start and end at rest")
    return np.concatenate([[0.0], np.cumsum(2.0 * np.diff(gridpoints) / speeds)])


class Plan:
    """A planned traversal of the path (start and end speeds as requested).

    Attributes:
        scenario, method, integrator: what was planned and how.
        traversal_time: total time, s.
        gridpoints: s_i, shape (N + 1,).
        sdot: path speed at each gridpoint, shape (N + 1,), 1/s.
        sddot: path acceleration per stage, shape (N,), 1/s^2.
        alpha: load share of arm 1 per stage, shape (N,) ("old", "fixed"), else None.
        switching_points: s where the profile switches from acceleration to braking.
        steps: phase-plane steps (stages for reachability, integration steps for switching).
        compute_time: wall time of the planning, s.
        times: t_i at the gridpoints, shape (N + 1,), s.
        s_trajectory, positions, velocities, torques, wrenches: Drake
            ``PiecewisePolynomial`` over [0, traversal_time] of s(t), the joint
            positions and velocities of both arms (6 rows, arm 1 then arm 2),
            the joint torques (6 rows, N m) and the end-effector wrenches
            (12 rows: [m; f] of arm 1 then arm 2, world frame, at the object's
            centre of mass).
    """

    def __init__(self, problem, method, integrator, profile, switching_points, steps, compute_time):
        self.problem = problem
        self.scenario = problem.scenario
        self.method, self.integrator = method, integrator
        self.gridpoints = profile.gridpoints
        self.sdot = np.sqrt(np.maximum(profile.x, 0.0))
        self.sddot = profile.u
        self.alpha = profile.alpha
        self.switching_points = np.asarray(switching_points, dtype=float)
        self.steps = int(steps)
        self.compute_time = float(compute_time)
        self.times = stage_times(profile.gridpoints, profile.x)
        self.traversal_time = float(self.times[-1])
        self._profile = profile

    def __repr__(self):
        return (f"Plan(case={self.scenario.case!r}, method={self.method!r}, integrator={self.integrator!r}, "
                f"traversal_time={self.traversal_time:.6g} s, gridpoints={self.gridpoints.size})")

    @functools.cached_property
    def s_trajectory(self):
        return PiecewisePolynomial.CubicHermite(self.times, self.gridpoints[None, :], self.sdot[None, :])

    @functools.cached_property
    def _samples(self):
        """Dense samples: times (M,), s, sdot, sddot (M,), the stage of each (M,)."""
        N = self.gridpoints.size - 1
        fractions = np.arange(SAMPLES_PER_STAGE) / SAMPLES_PER_STAGE
        stage = np.append(np.repeat(np.arange(N), SAMPLES_PER_STAGE), N - 1)
        dt = np.diff(self.times)
        local = np.append(np.tile(fractions, N) * dt[stage[:-1]], dt[-1])
        u = self.sddot[stage]
        sdot0 = self.sdot[stage]
        s = np.minimum(self.gridpoints[stage] + sdot0 * local + 0.5 * u * local ** 2, 1.0)
        return self.times[stage] + local, np.maximum(s, 0.0), sdot0 + u * local, u, stage

    @functools.cached_property
    def _sampled_dynamics(self):
        times, s, sdot, u, stage = self._samples
        coefficients = self.problem.dynamics.evaluate_many(s)
        wrenches = np.array([self.wrench_split(c, sd, uu, k) for c, sd, uu, k in
                             zip(coefficients, sdot, u, stage)])
        torques = np.array([c.arm_torques(sd, uu, w) for c, sd, uu, w in
                            zip(coefficients, sdot, u, wrenches)])
        q = np.array([c.q.ravel() for c in coefficients])
        v = np.array([c.dq.ravel() for c in coefficients]) * sdot[:, None]
        return times, q, v, torques.reshape(len(times), -1), wrenches.reshape(len(times), -1)

    def wrench_split(self, coefficients, sdot, sddot, stage):
        """End-effector wrenches (2, 6) of the plan at a point of ``stage``.

        Split methods: F_1 = alpha P + eps_1, F_2 = (1 - alpha) P - eps_1 (eq. 29).
        LPP: F_1 = P / 2 + W, F_2 = P / 2 - W with the internal wrench W of the
        LP solution at the stage's gridpoint.
        """
        P = coefficients.required_wrench(sdot, sddot)
        if self.alpha is not None:
            eps = self.problem.internal_wrench
            alpha = self.alpha[stage]
            return np.array([alpha * P + eps, (1.0 - alpha) * P - eps])
        W = self._internal_wrenches[stage]
        return np.array([0.5 * P + W, 0.5 * P - W])

    @functools.cached_property
    def _internal_wrenches(self):
        """W per stage (N, 6) from the LP wrenches at each stage's gridpoint."""
        profile = self._profile
        coefficients = self.problem.dynamics.evaluate_many(self.gridpoints[:-1])
        P = np.array([c.required_wrench(np.sqrt(max(x, 0.0)), u)
                      for c, x, u in zip(coefficients, profile.x[:-1], profile.u)])
        return profile.wrenches[:, 0] - 0.5 * P

    @functools.cached_property
    def positions(self):
        times, q, v, _, _ = self._sampled_dynamics
        return _hermite(times, q, v)

    @functools.cached_property
    def velocities(self):
        return self.positions.derivative(1)

    @functools.cached_property
    def torques(self):
        times, _, _, torques, _ = self._sampled_dynamics
        return _first_order_hold(times, torques)

    @functools.cached_property
    def wrenches(self):
        times, _, _, _, wrenches = self._sampled_dynamics
        return _first_order_hold(times, wrenches)

    def alpha_at(self, t):
        """Load share of arm 1 at time ``t`` (s), None for LPP."""
        if self.alpha is None:
            return None
        stage = int(np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, self.alpha.size - 1))
        return float(self.alpha[stage])


def _unique(times, values):
    keep = np.append(np.diff(times) > 1e-12, True)
    return times[keep], values[keep]


def _hermite(times, values, rates):
    keep = np.append(np.diff(times) > 1e-12, True)
    return PiecewisePolynomial.CubicHermite(times[keep], values[keep].T, rates[keep].T)


def _first_order_hold(times, values):
    times, values = _unique(times, values)
    return PiecewisePolynomial.FirstOrderHold(times, values.T)


def make_plan(problem, method, integrator, profile, switching_points, steps, compute_time):
    """A :class:`Plan` from a profile."""
    return Plan(problem, method, integrator, profile, switching_points, steps, compute_time)

"""The linear program of paper Sec. 3.3 (eq. 10-13): exact extreme path accelerations.

At a phase-plane point (s, sdot) the decision variables are
x = [tau (6), F (12), sddot] (two arms, 3 joints each, a 6-D wrench per arm):

    min / max  sddot                                                  (10)
    tau - J^T F - a sddot = b sdot^2 + g                              (11, arms)
    sum_i B_i F_i - H sddot = c_v sdot^2 + c_g                        (11, object)
    F_I^- <= Lambda F <= F_I^+                                        (12, eq. 8)
    tau^- <= tau <= tau^+                                             (13)

The program is built once (Drake ``MathematicalProgram``) and updated in
place for every (s, sdot); it is solved with ``ClpSolver``.
"""

from typing import NamedTuple

import numpy as np
from pydrake.solvers import ClpSolver, MathematicalProgram, SolutionResult

from cmms_drake.model import NUM_ARMS

NUM_JOINTS = 3
#: Torque bound used to tell torque infeasibility from internal-force infeasibility.
_RELAXED_TORQUE = 1e9


class LppSolution(NamedTuple):
    """One solve of the LP: the extreme sddot (1/s^2), torques (2, 3) N m and wrenches (2, 6).

    Where sddot is unbounded (+-inf) the torques and wrenches are None.
    """

    sddot: float
    torques: np.ndarray
    wrenches: np.ndarray


class LppStatus(NamedTuple):
    """Outcome of :meth:`LppProblem.solve`: ``feasible``, ``reason`` (text when not), the solutions."""

    feasible: bool
    reason: str
    minimum: LppSolution
    maximum: LppSolution


class LppProblem:
    """The LP of eq. (10)-(13) for two arms, built once and updated for each (s, sdot).

    Args:
        torque_limits: shape (2, 3), N m (symmetric bounds).
        internal_bounds: None, or (lower, upper), each shape (2, 6): bounds on
            Lambda_i F_i (f_t, f_n, f_b, m_x, m_y, m_z), N and N m; +-inf
            where free. Only rows with a finite bound enter the program.
        soft_contact: if True the moment part of each F_i is zero (point contact).
        load_split: None, or (alpha, eps_1 (6,)): adds F_1 = alpha P + eps_1,
            the OLD model of eq. (29) as an LP (a cross-check of "fixed").
    """

    def __init__(self, torque_limits, internal_bounds=None, soft_contact=False, load_split=None):
        self._limits = np.asarray(torque_limits, dtype=float).ravel()
        prog = MathematicalProgram()
        self.tau = prog.NewContinuousVariables(NUM_ARMS * NUM_JOINTS, "tau")
        self.F = prog.NewContinuousVariables(NUM_ARMS * 6, "F")
        self.sddot = prog.NewContinuousVariables(1, "sddot")
        self.x = np.concatenate([self.tau, self.F, self.sddot])
        n = self.x.size
        self._dynamics = prog.AddLinearEqualityConstraint(np.zeros((12, n)), np.zeros(12), self.x)
        self._torque_box = prog.AddBoundingBoxConstraint(-self._limits, self._limits, self.tau)
        if soft_contact:
            for arm in range(NUM_ARMS):
                prog.AddBoundingBoxConstraint(0.0, 0.0, self.F[6 * arm:6 * arm + 3])
        self._internal = None
        if internal_bounds is not None:
            lower, upper = (np.asarray(b, dtype=float).ravel() for b in internal_bounds)
            self._internal_rows = np.flatnonzero(np.isfinite(lower) | np.isfinite(upper))
            self._internal_lower, self._internal_upper = lower, upper
            if self._internal_rows.size:
                rows = self._internal_rows.size
                self._internal = prog.AddLinearConstraint(
                    np.zeros((rows, n)), lower[self._internal_rows], upper[self._internal_rows], self.x)
        self._split = None
        if load_split is not None:
            self._alpha, self._eps = float(load_split[0]), np.asarray(load_split[1], dtype=float)
            self._split = prog.AddLinearEqualityConstraint(np.zeros((6, n)), np.zeros(6), self.x)
        self._cost = prog.AddLinearCost(np.zeros(n), 0.0, self.x)
        self.prog = prog
        self._solver = ClpSolver()

    def update(self, coefficients, sdot):
        """Load the coefficients of eq. (11)-(12) at (s, sdot) into the program."""
        c = coefficients
        x2 = sdot ** 2
        n = self.x.size
        A = np.zeros((12, n))
        A[:6, :6] = np.eye(6)
        for arm in range(NUM_ARMS):
            rows, cols = slice(3 * arm, 3 * arm + 3), slice(6 + 6 * arm, 12 + 6 * arm)
            A[rows, cols] = -c.J[arm].T
            A[6:, cols] = c.B[arm]
        A[:6, -1] = -c.a.ravel()
        A[6:, -1] = -c.H
        rhs = np.concatenate([(c.b * x2 + c.g).ravel(), c.c_v * x2 + c.c_g])
        self._dynamics.evaluator().UpdateCoefficients(A, rhs)
        if self._internal is not None:
            block = np.zeros((12, n))
            for arm in range(NUM_ARMS):
                block[6 * arm:6 * arm + 6, 6 + 6 * arm:12 + 6 * arm] = c.path_frame
            rows = self._internal_rows
            self._internal.evaluator().UpdateCoefficients(
                block[rows], self._internal_lower[rows], self._internal_upper[rows])
        if self._split is not None:
            S = np.zeros((6, n))
            S[:, 6:12] = np.eye(6)
            S[:, -1] = -self._alpha * c.H
            self._split.evaluator().UpdateCoefficients(
                S, self._alpha * (c.c_v * x2 + c.c_g) + self._eps)

    def solve(self, coefficients, sdot):
        """Minimum and maximum sddot at (s, sdot) (eq. 10), as an :class:`LppStatus`."""
        self.update(coefficients, sdot)
        maximum, status = self._extreme(-1.0)
        if status != SolutionResult.kSolutionFound:
            return LppStatus(False, self._reason(status), None, None)
        minimum, status = self._extreme(1.0)
        return LppStatus(True, "", minimum, maximum)

    def _extreme(self, sign):
        cost = np.zeros(self.x.size)
        cost[-1] = sign
        self._cost.evaluator().UpdateCoefficients(cost, 0.0)
        result = self._solver.Solve(self.prog)
        status = result.get_solution_result()
        if status == SolutionResult.kUnbounded or status == SolutionResult.kDualInfeasible:
            unbounded = -sign * np.inf
            return LppSolution(unbounded, None, None), SolutionResult.kSolutionFound
        if status != SolutionResult.kSolutionFound:
            return None, status
        values = result.GetSolution(self.x)
        return LppSolution(float(values[-1]), values[:6].reshape(2, 3),
                           values[6:18].reshape(2, 6)), status

    def _reason(self, status):
        """Why the program has no solution: torque limits, or the force constraints alone."""
        self._torque_box.evaluator().set_bounds(
            -np.full(self._limits.size, _RELAXED_TORQUE), np.full(self._limits.size, _RELAXED_TORQUE))
        _, relaxed = self._extreme(-1.0)
        self._torque_box.evaluator().set_bounds(-self._limits, self._limits)
        if relaxed == SolutionResult.kSolutionFound:
            return "the joint torque limits admit no path acceleration"
        if self._internal is not None:
            return ("the internal-force limits cannot hold the object: no end-effector wrenches "
                    "within them supply the required wrench P")
        return f"the object's equation (6) has no solution ({status})"

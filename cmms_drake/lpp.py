"""The linear program of paper Sec. 3.3 (eq. 10-13): exact extreme path accelerations.

At a path point s the decision variables are x = [tau (6), F (12), sddot, sdot^2]
(two arms, 3 joints each, a 6-D wrench per arm; sdot^2 is a variable so that
the same program serves a phase-plane point and a planning stage):

    min / max  sddot  (or sdot^2)                                     (10)
    tau - J^T F - a sddot - b sdot^2 = g                              (11, arms)
    sum_i B_i F_i - H sddot - c_v sdot^2 = c_g                        (11, object)
    F_I^- <= Lambda F <= F_I^+                                        (12, eq. 8)
    tau^- <= tau <= tau^+                                             (13)

For a planning stage of length delta, an optional row bounds
sdot^2 + 2 delta sddot (the next gridpoint's sdot^2), and the interpolation
discretization adds a copy of (11)-(13) at the next gridpoint with the same
sddot and sdot^2 + 2 delta sddot there. The program is built once (Drake
``MathematicalProgram``), updated in place, and solved with ``ClpSolver``.
"""

from typing import NamedTuple

import numpy as np
from pydrake.solvers import ClpSolver, MathematicalProgram, SolutionResult

from cmms_drake.model import NUM_ARMS

NUM_JOINTS = 3
_TAU, _F = NUM_ARMS * NUM_JOINTS, NUM_ARMS * 6
#: Torque bound used to tell torque infeasibility from internal-force infeasibility.
_RELAXED_TORQUE = 1e9


class LppSolution(NamedTuple):
    """One solve: the optimal sddot (1/s^2) and sdot^2 (1/s^2), torques (2, 3) N m, wrenches (2, 6).

    Where the objective is unbounded (+-inf) the other fields are None.
    """

    sddot: float
    x: float
    torques: np.ndarray
    wrenches: np.ndarray


class _LazySolution:
    """An :class:`LppSolution` read from the solver's result only as far as it is used."""

    def __init__(self, result, u, x, tau, F):
        self._result, self._variables = result, (u, x, tau, F)

    @property
    def sddot(self):
        return float(self._result.GetSolution(self._variables[0])[0])

    @property
    def x(self):
        return float(self._result.GetSolution(self._variables[1])[0])

    @property
    def torques(self):
        return self._result.GetSolution(self._variables[2]).reshape(NUM_ARMS, NUM_JOINTS)

    @property
    def wrenches(self):
        return self._result.GetSolution(self._variables[3]).reshape(NUM_ARMS, 6)


class LppStatus(NamedTuple):
    """Outcome of :meth:`LppProblem.solve`: ``feasible``, ``reason`` (text when not), the solutions."""

    feasible: bool
    reason: str
    minimum: LppSolution
    maximum: LppSolution


class _PointBlock:
    """Variables and rows (11)-(13) of one path point inside the program."""

    def __init__(self, prog, ux, limits, internal_bounds, soft_contact, load_split, name):
        self.tau = prog.NewContinuousVariables(_TAU, f"tau{name}")
        self.F = prog.NewContinuousVariables(_F, f"F{name}")
        self.torque_box = prog.AddBoundingBoxConstraint(-limits, limits, self.tau)
        if soft_contact:
            for arm in range(NUM_ARMS):
                prog.AddBoundingBoxConstraint(0.0, 0.0, self.F[6 * arm:6 * arm + 3])
        self.internal = None
        if internal_bounds is not None:
            lower, upper = (np.asarray(b, dtype=float).ravel() for b in internal_bounds)
            self.rows = np.flatnonzero(np.isfinite(lower) | np.isfinite(upper))
            self.lower, self.upper = lower[self.rows], upper[self.rows]
            if self.rows.size:
                self.internal = prog.AddLinearConstraint(
                    np.zeros((self.rows.size, _F)), self.lower, self.upper, self.F)
        self.split = None if load_split is None else (float(load_split[0]),
                                                      np.asarray(load_split[1], dtype=float))
        self.dynamics = prog.AddLinearEqualityConstraint(
            np.zeros((12, _TAU + _F + 2)), np.zeros(12), np.concatenate([self.tau, self.F, ux]))
        self.split_rows = None if load_split is None else prog.AddLinearEqualityConstraint(
            np.zeros((6, 8)), np.zeros(6), np.concatenate([self.F[:6], ux]))

    def load(self, c, u_shift):
        """Rows (11)-(12) for coefficients ``c`` at a point whose sddot is u and sdot^2 is x + u_shift u."""
        A = np.zeros((12, _TAU + _F + 2))
        A[:6, :_TAU] = np.eye(_TAU)
        for arm in range(NUM_ARMS):
            rows, cols = slice(3 * arm, 3 * arm + 3), slice(_TAU + 6 * arm, _TAU + 6 * arm + 6)
            A[rows, cols] = -c.J[arm].T
            A[6:, cols] = c.B[arm]
        # The point's sdot^2 is x + u_shift u; its sddot is u.
        A[:6, -2] = -(c.a.ravel() + u_shift * c.b.ravel())
        A[:6, -1] = -c.b.ravel()
        A[6:, -2] = -(c.H + u_shift * c.c_v)
        A[6:, -1] = -c.c_v
        self.dynamics.evaluator().UpdateCoefficients(A, np.concatenate([c.g.ravel(), c.c_g]))
        if self.internal is not None:
            block = np.zeros((12, _F))
            for arm in range(NUM_ARMS):
                block[6 * arm:6 * arm + 6, 6 * arm:6 * arm + 6] = c.path_frame
            self.internal.evaluator().UpdateCoefficients(block[self.rows], self.lower, self.upper)
        if self.split is not None:
            alpha, eps = self.split
            S = np.zeros((6, 8))  # [F_1, sddot, sdot^2]
            S[:, :6] = np.eye(6)
            S[:, -2] = -alpha * (c.H + u_shift * c.c_v)
            S[:, -1] = -alpha * c.c_v
            self.split_rows.evaluator().UpdateCoefficients(S, alpha * c.c_g + eps)


class LppProblem:
    """The LP of eq. (10)-(13) for two arms, built once and updated in place.

    Args:
        torque_limits: shape (2, 3), N m (symmetric bounds).
        internal_bounds: None, or (lower, upper), each shape (2, 6): bounds on
            Lambda_i F_i (f_t, f_n, f_b, m_x, m_y, m_z), N and N m; +-inf
            where free. Only rows with a finite bound enter the program.
        soft_contact: if True the moment part of each F_i is zero (point contact).
        load_split: None, or (alpha, eps_1 (6,)): adds F_1 = alpha P + eps_1,
            the OLD model of eq. (29) as an LP (a cross-check of "fixed").
        interpolation: add the constraints of the next gridpoint (planning stages).
        regularized: add slacks w >= |F_1 - F_2| so that :meth:`least_internal_wrenches`
            can pick, among the wrenches of a given (sddot, sdot^2), those with the
            least internal wrench (the LP's vertex solutions may squeeze the object hard).
    """

    def __init__(self, torque_limits, internal_bounds=None, soft_contact=False, load_split=None,
                 interpolation=False, regularized=False):
        self._limits = np.asarray(torque_limits, dtype=float).ravel()
        prog = MathematicalProgram()
        self.u = prog.NewContinuousVariables(1, "sddot")
        self.x = prog.NewContinuousVariables(1, "sdot2")
        ux = np.concatenate([self.u, self.x])
        self._x_box = prog.AddBoundingBoxConstraint(0.0, np.inf, self.x)
        self._u_box = prog.AddBoundingBoxConstraint(-np.inf, np.inf, self.u)
        self._line = prog.AddLinearConstraint(np.array([[0.0, 1.0]]), [-np.inf], [np.inf], ux)
        self._blocks = []
        for name in ("", "_next")[:1 + bool(interpolation)]:
            self._blocks.append(_PointBlock(prog, ux, self._limits, internal_bounds, soft_contact,
                                            load_split, name))
        self.interpolation = bool(interpolation)
        cost_variables = ux
        if regularized:
            F = self._blocks[0].F
            self._w = prog.NewContinuousVariables(6, "w")
            I = np.eye(6)
            for sign in (1.0, -1.0):  # +-(F_1 - F_2) - w <= 0
                prog.AddLinearConstraint(np.hstack([sign * I, -sign * I, -I]), np.full(6, -np.inf),
                                         np.zeros(6), np.concatenate([F[:6], F[6:], self._w]))
            cost_variables = np.concatenate([ux, self._w])
        self._cost = prog.AddLinearCost(np.zeros(cost_variables.size), 0.0, cost_variables)
        self.prog = prog
        self._solver = ClpSolver()
        #: Whatever last loaded its coefficients (planning stages share one program).
        self.loaded = None

    def set_stage(self, coefficients, next_coefficients=None, delta=0.0):
        """Load the point's coefficients (and, with interpolation, the next gridpoint's at s + delta)."""
        self.loaded = None
        self._blocks[0].load(coefficients, 0.0)
        if self.interpolation:
            self._blocks[1].load(next_coefficients, 2.0 * delta)
        self._line.evaluator().UpdateCoefficients(np.array([[2.0 * delta, 1.0]]), [-np.inf], [np.inf])

    def set_x(self, lower, upper=None):
        """Bounds on sdot^2 (1/s^2); ``upper`` defaults to ``lower`` (a fixed speed)."""
        self._x_box.evaluator().set_bounds([lower], [lower if upper is None else upper])

    def set_next_x(self, lower, upper):
        """Bounds on sdot^2 + 2 delta sddot, the next gridpoint's sdot^2."""
        self._line.evaluator().set_bounds([lower], [upper])

    def extreme(self, variable, sign):
        """Optimize ``variable`` ("u" or "x"): sign +1 maximizes, -1 minimizes.

        Returns:
            (SolutionResult, LppSolution or None).
        """
        cost = np.zeros(self._cost.variables().size)
        cost[0 if variable == "u" else 1] = -float(sign)
        self._cost.evaluator().UpdateCoefficients(cost, 0.0)
        result = self._solver.Solve(self.prog)
        status = result.get_solution_result()
        if status in (SolutionResult.kUnbounded, SolutionResult.kDualInfeasible):
            value = sign * np.inf
            return SolutionResult.kSolutionFound, LppSolution(
                value if variable == "u" else np.nan, value if variable == "x" else np.nan, None, None)
        if status != SolutionResult.kSolutionFound:
            return status, None
        block = self._blocks[0]
        return status, _LazySolution(result, self.u, self.x, block.tau, block.F)

    def _load_point(self, coefficients, x):
        """A phase-plane point: coefficients at s, sdot^2 = x, no next-gridpoint row."""
        self.set_stage(coefficients, coefficients)
        self.set_x(x)
        self.set_next_x(-np.inf, np.inf)

    def least_internal_wrenches(self, coefficients, x, u):
        """Wrenches (2, 6) at (sdot^2, sddot) = (x, u) minimizing sum |F_1 - F_2|, or None
        if (x, u) is not admissible."""
        self._load_point(coefficients, x)
        return self._least_internal_at(u)

    def _least_internal_at(self, u):
        self._u_box.evaluator().set_bounds([u], [u])
        cost = np.zeros(self._cost.variables().size)
        cost[2:] = 1.0
        self._cost.evaluator().UpdateCoefficients(cost, 0.0)
        result = self._solver.Solve(self.prog)
        self._u_box.evaluator().set_bounds([-np.inf], [np.inf])
        if result.get_solution_result() != SolutionResult.kSolutionFound:
            return None
        return result.GetSolution(self._blocks[0].F).reshape(NUM_ARMS, 6)

    def solve(self, coefficients, sdot):
        """Minimum and maximum sddot at the phase-plane point (s, sdot) (eq. 10)."""
        self._load_point(coefficients, sdot ** 2)
        status, maximum = self.extreme("u", +1)
        if status != SolutionResult.kSolutionFound:
            return LppStatus(False, self.reason(), None, None)
        _, minimum = self.extreme("u", -1)
        return LppStatus(True, "", minimum, maximum)

    def reason(self):
        """Why the program, as loaded, has no solution: torque limits, or the force constraints."""
        relaxed = np.full(self._limits.size, _RELAXED_TORQUE)
        for block in self._blocks:
            block.torque_box.evaluator().set_bounds(-relaxed, relaxed)
        status, _ = self.extreme("u", +1)
        for block in self._blocks:
            block.torque_box.evaluator().set_bounds(-self._limits, self._limits)
        if status == SolutionResult.kSolutionFound:
            return "the joint torque limits admit no path acceleration"
        if self._blocks[0].internal is not None:
            return ("the internal-force limits cannot hold the object: no end-effector wrenches "
                    "within them supply the required wrench P")
        return "the object's equation (6) has no solution"


class TorqueRatioProgram:
    """The least torque ratio at a point of a planned motion: an LP over the wrenches.

    At s with sdot^2 = x and sddot = u given, it finds the torques and wrenches
    of (11)-(12) (internal-force bounds and a load split as in
    :class:`LppProblem`) that minimize r = max_j |tau_j| / tau_j^+; r <= 1
    exactly where (x, u) is admissible (13).

    Args:
        torque_limits: shape (2, 3), N m; the other arguments as for :class:`LppProblem`.
    """

    def __init__(self, torque_limits, internal_bounds=None, soft_contact=False, load_split=None):
        limits = np.asarray(torque_limits, dtype=float).ravel()
        prog = MathematicalProgram()
        ux = prog.NewContinuousVariables(2, "ux")
        self._ux = prog.AddBoundingBoxConstraint(np.zeros(2), np.zeros(2), ux)
        self._block = _PointBlock(prog, ux, np.full(_TAU, np.inf), internal_bounds, soft_contact,
                                  load_split, "")
        self._r = prog.NewContinuousVariables(1, "r")
        scaled = np.hstack([np.eye(_TAU), -limits[:, None]])
        for sign in (1.0, -1.0):  # +-tau_j - r tau_j^+ <= 0
            prog.AddLinearConstraint(scaled * [[sign] * _TAU + [1.0]], np.full(_TAU, -np.inf),
                                     np.zeros(_TAU), np.concatenate([self._block.tau, self._r]))
        prog.AddLinearCost(np.ones(1), 0.0, self._r)
        self.prog, self._solver = prog, ClpSolver()

    def ratio(self, coefficients, x, u):
        """(r, torques (2, 3) N m, wrenches (2, 6)) at sdot^2 = x (1/s^2), sddot = u (1/s^2);
        None if no wrenches within the force constraints supply the object's motion."""
        self._block.load(coefficients, 0.0)
        self._ux.evaluator().set_bounds([u, x], [u, x])
        result = self._solver.Solve(self.prog)
        if result.get_solution_result() != SolutionResult.kSolutionFound:
            return None
        return (float(result.GetSolution(self._r)[0]),
                result.GetSolution(self._block.tau).reshape(NUM_ARMS, NUM_JOINTS),
                result.GetSolution(self._block.F).reshape(NUM_ARMS, 6))

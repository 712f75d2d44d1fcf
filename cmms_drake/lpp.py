"""The linear program of paper Sec. 3.3 (eq. 10-13): exact extreme path accelerations.

At a path point s the decision variables are x = [tau (n), F (6 K), sddot, sdot^2]
(K arms with n joints in all, a 6-D wrench per arm; sdot^2 is a variable so
that the same program serves a phase-plane point and a planning stage):

    min / max  sddot  (or sdot^2)                                     (10)
    tau - J^T F - a sddot - b sdot^2 = g                              (11, arms)
    sum_i B_i F_i - H sddot - c_v sdot^2 = c_g                        (11, object)
    F_I^- <= Lambda F <= F_I^+                                        (12, eq. 8)
    tau^- <= tau <= tau^+                                             (13)
    |q' sddot + q'' sdot^2| <= a,  q'^2 sdot^2 <= v^2                  (joint limits)

For a planning stage of length delta, an optional row bounds
sdot^2 + 2 delta sddot (the next gridpoint's sdot^2), and the interpolation
discretization adds a copy of (11)-(13) at the next gridpoint with the same
sddot and sdot^2 + 2 delta sddot there. The program is built once (Drake
``MathematicalProgram``), updated in place, and solved with ``ClpSolver``.
"""

from typing import NamedTuple

import numpy as np
from pydrake.solvers import ClarabelSolver, ClpSolver, MathematicalProgram, SolutionResult

from cmms_drake.kinematic_limits import kinematic_rows

#: Torque bound used to tell torque infeasibility from internal-force infeasibility.
_RELAXED_TORQUE = 1e9


class LpShape(NamedTuple):
    """The sizes of the program: each arm's slice of the joint vector, (K,)."""

    slices: tuple

    @property
    def num_arms(self):
        return len(self.slices)

    @property
    def num_joints(self):
        return self.slices[-1].stop

    @property
    def num_wrench(self):
        return 6 * len(self.slices)


class LppSolution(NamedTuple):
    """One solve: the optimal sddot (1/s^2) and sdot^2 (1/s^2), torques (n,) N m, wrenches (K, 6).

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
        return self._result.GetSolution(self._variables[2])

    @property
    def wrenches(self):
        return self._result.GetSolution(self._variables[3]).reshape(-1, 6)


class LppStatus(NamedTuple):
    """Outcome of :meth:`LppProblem.solve`: ``feasible``, ``reason`` (text when not), the solutions."""

    feasible: bool
    reason: str
    minimum: LppSolution
    maximum: LppSolution


class _PointBlock:
    """Variables and rows (11)-(13) of one path point inside the program."""

    def __init__(self, prog, ux, shape, limits, internal_bounds, soft_contact, load_split, name,
                 kinematic_limits=None):
        self.shape = shape
        self.kinematic_limits = kinematic_limits
        self.kinematic = None
        if kinematic_limits is not None and kinematic_limits.bounded:
            rows = np.isfinite(kinematic_limits.velocity).sum() + np.isfinite(kinematic_limits.acceleration).sum()
            self.kinematic = prog.AddLinearConstraint(np.zeros((rows, 2)), np.full(rows, -np.inf),
                                                      np.full(rows, np.inf), ux)
        n, nF = shape.num_joints, shape.num_wrench
        self.tau = prog.NewContinuousVariables(n, f"tau{name}")
        self.F = prog.NewContinuousVariables(nF, f"F{name}")
        self.torque_box = prog.AddBoundingBoxConstraint(-limits, limits, self.tau)
        if soft_contact:
            for arm in range(shape.num_arms):
                prog.AddBoundingBoxConstraint(0.0, 0.0, self.F[6 * arm:6 * arm + 3])
        self.internal = None
        if internal_bounds is not None:
            lower, upper = (np.asarray(b, dtype=float).ravel() for b in internal_bounds)
            self.rows = np.flatnonzero(np.isfinite(lower) | np.isfinite(upper))
            self.lower, self.upper = lower[self.rows], upper[self.rows]
            if self.rows.size:
                self.internal = prog.AddLinearConstraint(
                    np.zeros((self.rows.size, nF)), self.lower, self.upper, self.F)
        self.split = None if load_split is None else (np.asarray(load_split[0], dtype=float),
                                                      np.asarray(load_split[1], dtype=float))
        self.dynamics = prog.AddLinearEqualityConstraint(
            np.zeros((n + 6, n + nF + 2)), np.zeros(n + 6), np.concatenate([self.tau, self.F, ux]))
        # The split fixes all wrenches but the last arm's, which eq. (6) then gives.
        split_size = 6 * (shape.num_arms - 1)
        self.split_rows = None if load_split is None or not split_size else prog.AddLinearEqualityConstraint(
            np.zeros((split_size, split_size + 2)), np.zeros(split_size),
            np.concatenate([self.F[:split_size], ux]))

    def load(self, c, u_shift):
        """Rows (11)-(12) for coefficients ``c`` at a point whose sddot is u and sdot^2 is x + u_shift u."""
        shape = self.shape
        n, nF = shape.num_joints, shape.num_wrench
        A = np.zeros((n + 6, n + nF + 2))
        A[:n, :n] = np.eye(n)
        for arm, rows in enumerate(shape.slices):
            cols = slice(n + 6 * arm, n + 6 * arm + 6)
            A[rows, cols] = -c.J[arm].T
            A[n:, cols] = c.B[arm]
        # The point's sdot^2 is x + u_shift u; its sddot is u.
        A[:n, -2] = -(c.a + u_shift * c.b)
        A[:n, -1] = -c.b
        A[n:, -2] = -(c.H + u_shift * c.c_v)
        A[n:, -1] = -c.c_v
        self.dynamics.evaluator().UpdateCoefficients(A, np.concatenate([c.g, c.c_g]))
        if self.kinematic is not None:
            rows = kinematic_rows(c, self.kinematic_limits)
            self.kinematic.evaluator().UpdateCoefficients(
                np.column_stack([rows.a0 + u_shift * rows.p0, rows.p0]), rows.lower, rows.upper)
        if self.internal is not None:
            block = np.zeros((nF, nF))
            for arm in range(shape.num_arms):
                block[6 * arm:6 * arm + 6, 6 * arm:6 * arm + 6] = c.path_frame
            self.internal.evaluator().UpdateCoefficients(block[self.rows], self.lower, self.upper)
        if self.split_rows is not None:
            shares, eps = self.split
            size = 6 * (shape.num_arms - 1)
            S = np.zeros((size, size + 2))  # [F_1 .. F_{K-1}, sddot, sdot^2]: F_i = alpha_i P + eps_i
            S[:, :size] = np.eye(size)
            S[:, -2] = -np.kron(shares[:-1], c.H + u_shift * c.c_v)
            S[:, -1] = -np.kron(shares[:-1], c.c_v)
            self.split_rows.evaluator().UpdateCoefficients(
                S, np.kron(shares[:-1], c.c_g) + eps[:-1].ravel())


class LppProblem:
    """The LP of eq. (10)-(13) for K arms, built once and updated in place.

    Args:
        torque_limits: shape (n,), N m (symmetric bounds; inf where unbounded).
        slices: each arm's slice of the joint vector, (K,).
        internal_bounds: None, or (lower, upper), each shape (K, 6): bounds on
            Lambda_i F_i (f_t, f_n, f_b, m_t, m_n, m_b), N and N m; +-inf
            where free. Only rows with a finite bound enter the program.
        soft_contact: if True the moment part of each F_i is zero (point contact).
        load_split: None, or (alpha (K,), eps (K, 6)): adds F_i = alpha_i P + eps_i,
            the OLD model of eq. (29) as an LP (a cross-check of "fixed").
        interpolation: add the constraints of the next gridpoint (planning stages).
        kinematic_limits: :class:`~cmms_drake.kinematic_limits.KinematicLimits` of the
            joints (velocity and acceleration rows in (sddot, sdot^2)), or None.
    """

    def __init__(self, torque_limits, slices, internal_bounds=None, soft_contact=False, load_split=None,
                 interpolation=False, kinematic_limits=None):
        self._limits = np.asarray(torque_limits, dtype=float).ravel()
        shape = LpShape(tuple(slices))
        prog = MathematicalProgram()
        self.u = prog.NewContinuousVariables(1, "sddot")
        self.x = prog.NewContinuousVariables(1, "sdot2")
        ux = np.concatenate([self.u, self.x])
        self._x_box = prog.AddBoundingBoxConstraint(0.0, np.inf, self.x)
        self._u_box = prog.AddBoundingBoxConstraint(-np.inf, np.inf, self.u)
        self._line = prog.AddLinearConstraint(np.array([[0.0, 1.0]]), [-np.inf], [np.inf], ux)
        self._blocks = []
        for name in ("", "_next")[:1 + bool(interpolation)]:
            self._blocks.append(_PointBlock(prog, ux, shape, self._limits, internal_bounds, soft_contact,
                                            load_split, name, kinematic_limits))
        self.interpolation = bool(interpolation)
        cost_variables = ux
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

    def solve(self, coefficients, sdot):
        """Minimum and maximum sddot at the phase-plane point (s, sdot) (eq. 10)."""
        self._load_point(coefficients, sdot ** 2)
        status, maximum = self.extreme("u", +1)
        if status == SolutionResult.kSolutionFound:
            status, minimum = self.extreme("u", -1)
        if status != SolutionResult.kSolutionFound:  # either side: at the exact edge Clp may say so once
            return LppStatus(False, self.reason(), None, None)
        return LppStatus(True, "", minimum, maximum)

    def reason(self):
        """Why the program, as loaded, has no solution: torque limits, or the force constraints."""
        relaxed = np.full(self._limits.size, _RELAXED_TORQUE)
        for block in self._blocks:
            block.torque_box.evaluator().set_bounds(-relaxed, relaxed)
        try:
            status, _ = self.extreme("u", +1)
        finally:  # (a problem is kept for later plans: its limits must come back whatever happens)
            for block in self._blocks:
                block.torque_box.evaluator().set_bounds(-self._limits, self._limits)
        if status == SolutionResult.kSolutionFound:
            return "the joint torque limits admit no path acceleration"
        if self._blocks[0].kinematic is not None:
            return ("no path acceleration within the joint velocity and acceleration limits (or the "
                    "force constraints) exists")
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
        torque_limits: shape (n,), N m (unbounded joints, inf, do not count); the other
            arguments as for :class:`LppProblem`.
    """

    def __init__(self, torque_limits, slices, internal_bounds=None, soft_contact=False, load_split=None):
        limits = np.asarray(torque_limits, dtype=float).ravel()
        shape = LpShape(tuple(slices))
        prog = MathematicalProgram()
        ux = prog.NewContinuousVariables(2, "ux")
        self._ux = prog.AddBoundingBoxConstraint(np.zeros(2), np.zeros(2), ux)
        self._block = _PointBlock(prog, ux, shape, np.full(limits.size, np.inf), internal_bounds,
                                  soft_contact, load_split, "")
        self._r = prog.NewContinuousVariables(1, "r")
        prog.AddBoundingBoxConstraint(0.0, np.inf, self._r)
        bounded = np.flatnonzero(np.isfinite(limits))
        scaled = np.hstack([np.eye(limits.size)[bounded], -limits[bounded, None]])
        for sign in (1.0, -1.0):  # +-tau_j - r tau_j^+ <= 0
            prog.AddLinearConstraint(scaled * np.append(np.full(limits.size, sign), 1.0),
                                     np.full(bounded.size, -np.inf), np.zeros(bounded.size),
                                     np.concatenate([self._block.tau, self._r]))
        prog.AddLinearCost(np.ones(1), 0.0, self._r)
        self.prog, self._solver = prog, ClpSolver()

    def ratio(self, coefficients, x, u):
        """(r, torques (n,) N m, wrenches (K, 6)) at sdot^2 = x (1/s^2), sddot = u (1/s^2);
        None if no wrenches within the force constraints supply the object's motion."""
        self._block.load(coefficients, 0.0)
        self._ux.evaluator().set_bounds([u, x], [u, x])
        result = self._solver.Solve(self.prog)
        if result.get_solution_result() != SolutionResult.kSolutionFound:
            return None
        return (float(result.GetSolution(self._r)[0]),
                result.GetSolution(self._block.tau),
                result.GetSolution(self._block.F).reshape(-1, 6))


class LeastInternalProgram:
    """The wrenches a planned motion uses: a QP over the wrenches at one point of the motion.

    At s with sdot^2 = x and sddot = u given, among the torques and wrenches of (11)-(13)
    (internal-force bounds and contact as in :class:`LppProblem`) it finds those of least
    internal wrench sum_i |F_i - mean_j F_j|^2. The minimizer is unique and continuous in
    (s, x, u) where the admissible set is, so the planned torques and wrenches are continuous
    wherever the plan's sddot is (an LP's vertex solutions jump between samples). Solved with
    Drake's ``ClarabelSolver`` (an interior-point method, to about 1e-8).

    Args:
        torque_limits, slices, internal_bounds, soft_contact: as for :class:`LppProblem`.
    """

    def __init__(self, torque_limits, slices, internal_bounds=None, soft_contact=False):
        limits = np.asarray(torque_limits, dtype=float).ravel()
        shape = LpShape(tuple(slices))
        prog = MathematicalProgram()
        ux = prog.NewContinuousVariables(2, "ux")
        self._ux = prog.AddBoundingBoxConstraint(np.zeros(2), np.zeros(2), ux)
        self._block = _PointBlock(prog, ux, shape, limits, internal_bounds, soft_contact, None, "")
        internal = np.kron(np.eye(shape.num_arms) - 1.0 / shape.num_arms, np.eye(6))
        prog.AddQuadraticCost(2.0 * internal.T @ internal, np.zeros(shape.num_wrench), self._block.F,
                              is_convex=True)
        self.prog, self._solver, self._limits = prog, ClarabelSolver(), limits

    def wrenches(self, coefficients, x, u, ratio=1.0):
        """The wrenches (K, 6) of least internal wrench at sdot^2 = x, sddot = u (1/s^2), or None if
        no torques within ``ratio`` (>= 1) times the limits and wrenches within the force
        constraints move the object so."""
        self._block.torque_box.evaluator().set_bounds(-ratio * self._limits, ratio * self._limits)
        self._block.load(coefficients, 0.0)
        self._ux.evaluator().set_bounds([u, x], [u, x])
        result = self._solver.Solve(self.prog)
        if result.get_solution_result() != SolutionResult.kSolutionFound:
            return None
        return result.GetSolution(self._block.F).reshape(-1, 6)

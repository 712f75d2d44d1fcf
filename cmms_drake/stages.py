"""The admissible set of one planning stage in (sddot, sdot^2): the layer planners talk to.

A planner sees each gridpoint s_i as a stage with three questions (toppra's
split: constraints, solver wrappers, algorithms; each layer knows only the one
below):

* ``u_bounds(x, next_range)``: the extreme sddot at sdot^2 = x such that the
  next gridpoint's sdot^2 = x + 2 delta sddot lies in ``next_range``;
* ``x_range(next_range)``: the sdot^2 from which ``next_range`` is reachable
  in one stage (a controllable-set step of TOPP-RA);
* ``max_x()``: the maximum-velocity curve (MVC) at s_i, as sdot^2.

A sequence of stages may also answer TOPP-RA's two passes over all its stages at once
(``backward_pass``, ``forward_pass``) and the switching integrator's first curves
(``switching_meet``): :class:`PolygonStages` and :class:`SplitStages`, compiled; the integrators
use them where they exist.

:class:`LppStage` answers with the linear program of Sec. 3.3 (torques and
wrenches stay decision variables); :class:`PolygonStage` gives the same answers from the
stage's exact admissible polygon (:mod:`cmms_drake.circuits`), without a solver. :class:`SplitStage` answers for OLD
(alpha free in [0, 1]) and a fixed split (alpha given) with the closed form of
Sec. 4: its admissible set is a union over alpha of convex polygons, and each
question reduces exactly to a one-variable OLD problem (see the methods).
With the interpolation discretization a stage also holds the constraints of
the next gridpoint at (sddot, sdot^2 + 2 delta sddot), with the same alpha.
"""

import functools
from collections.abc import Sequence
from typing import NamedTuple, Optional

import numpy as np
from pydrake.solvers import SolutionResult

from cmms_drake import old, old_kernels, polygons, simplex, split_passes

#: sdot^2 above this (1/s^2) is treated as unbounded by the MVC search.
MAX_X = 1e8
_BISECTIONS = 60


class StageStep(NamedTuple):
    """A stage's answer to ``u_bounds``: extreme sddot (1/s^2) and the alphas (None for LPP)."""

    u_min: float
    u_max: float
    alpha_min: Optional[float]
    alpha_max: Optional[float]


class _StageSequence(Sequence):
    """Stages held as arrays, each stage object made when it is first asked for (``_stage(i)``)."""

    def __init__(self, count):
        self._stages = [None] * count

    def __len__(self):
        return len(self._stages)

    def u_bounds(self, i, x, sides=(-1, +1)):
        """Stage i's ``u_bounds`` at sdot^2 = x, any next range (a sequence may answer it faster)."""
        return self[i].u_bounds(x, sides=sides)

    def __getitem__(self, i):
        if isinstance(i, slice):
            return [self[k] for k in range(*i.indices(len(self)))]
        stage = self._stages[i]
        if stage is None:
            i = range(len(self))[i]
            stage = self._stages[i] = self._stage(i)
        return stage


def _next_u_interval(x, delta, next_range):
    """sddot that takes x into next_range over a stage of length delta (all of R if no range)."""
    if next_range is None or delta == 0.0:
        return -np.inf, np.inf
    return (next_range[0] - x) / (2.0 * delta), (next_range[1] - x) / (2.0 * delta)


def _bounds(result):
    """A kernel's (found, y_min, y_max, alpha_min, alpha_max) as LoadSplitBounds, or None."""
    found, *values = result
    return old.LoadSplitBounds(*values) if found else None


class SplitStage:
    """A stage of OLD (``alpha_range`` = (0, 1)) or of a fixed split (alpha, alpha).

    Args:
        rows: :class:`~cmms_drake.old.StageRows` of the gridpoint (and, with
            interpolation, the sheared rows of the next one).
        delta: s_{i+1} - s_i (0 at the last gridpoint).
        alpha_range: (low, high) of the load share of arm 1.
    """

    def __init__(self, rows, delta, alpha_range):
        self.rows, self.delta, self.alpha_range = rows, float(delta), tuple(float(a) for a in alpha_range)
        self._mvc = None

    @functools.cached_property
    def _rows(self):
        """The rows stacked, (8, n): the compiled kernels' argument."""
        return np.array(self.rows, dtype=float)

    def _work(self):
        """A new :func:`~cmms_drake.old_kernels.workspace` for one search over these rows (one a
        search: a stage may be asked from several threads)."""
        return old_kernels.workspace(self._rows.shape[1] + 1)

    def _extremes_at_speed(self, x, low=-np.inf, high=np.inf):
        """OLD's extreme sddot within [low, high] at sdot^2 = x (:class:`~cmms_drake.old.LoadSplitBounds`), or None."""
        return _bounds(old_kernels.extremes_at_speed(self._rows, x, low, high, *self.alpha_range, self._work()))

    def _extremes_on_line(self, k, low=-np.inf, high=np.inf):
        """OLD's extreme sdot^2 within [low, high] on the line x + 2 delta u = k, or None."""
        return _bounds(old_kernels.extremes_on_line(self._rows, self.delta, k, low, high, *self.alpha_range,
                                                    self._work()))

    def _split_near(self, x, u, side):
        """The admissible split for sddot u at sdot^2 x nearest ``side``, or ``side``."""
        found, low, high = old_kernels.alphas_at_speed(self._rows, x, u, *self.alpha_range)
        return float(np.clip(side, low, high)) if found else side

    def u_bounds(self, x, next_range=None, sides=(-1, +1)):
        """Exact OLD at sdot^2 = x with the extra row u in the interval reaching ``next_range``
        (both sides come from one search; ``sides`` is accepted for the planners' sake)."""
        result = self._extremes_at_speed(float(x), *_next_u_interval(x, self.delta, next_range))
        return None if result is None else StageStep(*result)

    def feasible(self, x, next_range=None):
        """Whether some (alpha, u) is admissible at sdot^2 = x (reaching ``next_range`` if given)."""
        return x >= 0.0 and self.u_bounds(x, next_range) is not None

    def x_range(self, next_range):
        """[min, max] sdot^2 from which ``next_range`` is reachable, or None.

        On the faces x + 2 delta u = k (k an end of ``next_range``) u is
        eliminated and OLD in x gives the extremes exactly (:func:`old.on_line`).
        If the set's top or bottom lies inside the band instead, it is the
        stage's own top (the MVC) or bottom, found by bisection on the exact
        feasibility test.
        """
        faces = []
        for k in sorted(set(next_range)):
            result = self._extremes_on_line(float(k), 0.0, np.inf)
            if result is not None:
                faces.append((result.sddot_min, result.sddot_max))
        if faces:
            low, high = min(f[0] for f in faces), max(f[1] for f in faces)
        else:
            top = self.max_x()
            if top is None or not self.feasible(top, next_range):
                return None
            low = high = top
        step = lambda x: 1e-9 * max(1.0, x)
        if self.feasible(high + step(high), next_range):
            high = self._boundary(high, self._upper_bracket(high), next_range)
        if low > 0.0 and self.feasible(max(0.0, low - step(low)), next_range):
            low = 0.0 if self.feasible(0.0, next_range) else self._boundary(low, 0.0, next_range)
        return low, high

    def split_at(self, x, u):
        """The admissible alpha for sddot u at sdot^2 x nearest the one OLD picks at its
        bound on u's side (that alpha itself if u is numerically outside)."""
        step = self.u_bounds(x)
        if step is None:
            return None
        side = step.alpha_max if u >= 0.5 * (step.u_min + step.u_max) else step.alpha_min
        return self._split_near(x, u, side)

    def max_x(self):
        """The MVC: the largest admissible sdot^2 (bisection on the exact test), None if empty."""
        if self._mvc is None:
            start = self._some_feasible_x()
            self._mvc = (None if start is None
                         else self._boundary(start, self._upper_bracket(start), None))
        return self._mvc

    def _some_feasible_x(self):
        if self.feasible(0.0):
            return 0.0
        for x in np.geomspace(1e-4, MAX_X, 97):
            if self.feasible(x):
                return x
        return None

    def _row_sets(self):
        return (self.rows,)

    def _x_cap(self):
        """The least bound of the rows on sdot^2 alone (the joint speed limits of eq. q'^2 x <= v^2
        at the gridpoint), inf if none: where it is admissible it is the top, and no bisection
        needs to find it."""
        caps = [np.inf]
        for rows in self._row_sets():
            alone = (rows.a0 == 0) & (rows.a1 == 0) & (rows.p1 == 0) & (rows.q1 == 0) & (rows.p0 > 0)
            caps.extend((rows.upper[alone] - rows.q0[alone]) / rows.p0[alone])
        return min(caps)

    def _upper_bracket(self, x):
        cap = self._x_cap()
        if x < cap < np.inf:
            return cap
        high = max(1.0, 4.0 * x)
        while self.feasible(high) and high < MAX_X:
            high *= 4.0
        return high

    def _boundary(self, inside, outside, next_range):
        """Bisection between a feasible and an infeasible sdot^2; returns the feasible side."""
        if self.feasible(outside, next_range):
            return outside  # unbounded up to MAX_X
        for _ in range(_BISECTIONS):
            middle = 0.5 * (inside + outside)
            if self.feasible(middle, next_range):
                inside = middle
            else:
                outside = middle
            if abs(outside - inside) <= 1e-12 * max(1.0, abs(inside)):
                break
        return inside


class SplitStages(_StageSequence):
    """The :class:`SplitStage` of each gridpoint, held as arrays: a stage object is made when it
    is asked for, and TOPP-RA's passes, the switching integrator's curves and its splits run over
    all stages in compiled code (:mod:`cmms_drake.split_passes`: the stages' own questions,
    compiled).

    Args:
        rows: the stage array (N + 1, 8, w) of :func:`~cmms_drake.split_passes.stage_arrays`:
            each stage's rows, the last padded with free rows.
        grid: each gridpoint's own rows (N + 1, 8, r) (the last stage's, unpadded).
        deltas: s_{i+1} - s_i, shape (N + 1,) (0 last).
        alpha_range: (low, high) of the load share of arm 1.
    """

    #: sdot^2 the MVC search tries for a first admissible speed (:meth:`SplitStage._some_feasible_x`).
    LADDER = np.geomspace(1e-4, MAX_X, 97)

    def __init__(self, rows, grid, deltas, alpha_range):
        self.deltas, self.alpha_range = np.asarray(deltas, dtype=float), tuple(float(a) for a in alpha_range)
        super().__init__(self.deltas.size)
        self.rows, self._grid = rows, grid

    def _stage(self, i):
        rows = self.rows[i] if i < len(self) - 1 else self._grid[i]
        return SplitStage(old.StageRows(*rows), self.deltas[i], self.alpha_range)

    def backward_pass(self, x_end):
        """K (N + 1, 2) and the stage where the pass ends (-1: none), as
        :func:`~cmms_drake.reachability.controllable_sets` over the stages' ``x_range``."""
        return split_passes.backward_pass(self.rows, self.deltas, float(x_end), *self.alpha_range, MAX_X,
                                          _BISECTIONS, self.LADDER)

    def forward_pass(self, K, x_start):
        """sdot^2 (N + 1,), sddot (N,), the split of each stage (N,) and the stage where K was
        lost (-1: none), as :func:`~cmms_drake.reachability.reachability` over the stages' ``u_bounds``."""
        return split_passes.forward_pass(self.rows, self.deltas, K, float(x_start), *self.alpha_range)

    def switching_meet(self, s, x_start, x_end):
        """The switching integrator's first forward and backward curves until they cross, in
        compiled code (:func:`~cmms_drake.split_passes.switching_meet`)."""
        return split_passes.switching_meet(self.rows, self.deltas, *self.alpha_range, MAX_X, _BISECTIONS, self.LADDER,
                                           s, float(x_start), float(x_end))

    def splits_at(self, x, u):
        """``[self[i].split_at(max(x_i, 0), u_i) for i < N]`` as an array (N,), NaN where None, in
        compiled code, without making the stage objects (x (N + 1,) and u (N,), 1/s^2)."""
        return split_passes.splits_at(self.rows, self.deltas, np.asarray(x, dtype=float), np.asarray(u, dtype=float),
                                      *self.alpha_range)


class SimplexStage(SplitStage):
    """A stage of OLD over the simplex of K load shares (paper Sec. 4's remark for n arms):
    :mod:`cmms_drake.simplex` answers each question exactly; the splits are (K,) shares.

    Args:
        rows: each arm's :class:`~cmms_drake.old.StageRows` in (alpha_i, u, x), (K,).
        delta: s_{i+1} - s_i (0 at the last gridpoint).
    """

    def __init__(self, rows, delta):
        super().__init__(tuple(rows), delta, (0.0, 1.0))

    def _extremes_at_speed(self, x, low=-np.inf, high=np.inf):
        return self._solve(simplex.at_speed(self.rows, x), low, high)

    def _extremes_on_line(self, k, low=-np.inf, high=np.inf):
        return self._solve(simplex.on_line(self.rows, self.delta, k), low, high)

    def _solve(self, rows, low, high):
        result = simplex.simplex_load_distribution(rows, (low, high))
        return None if result is None else old.LoadSplitBounds(*result)

    def _split_near(self, x, u, side):
        shares = simplex.simplex_alphas(simplex.at_speed(self.rows, x), u, target=side)
        return side if shares is None else shares

    def _row_sets(self):
        return self.rows


class LppStage:
    """A stage answered by the LP (eq. 10-13) with sdot^2 as a variable.

    Args:
        program: an :class:`~cmms_drake.lpp.LppProblem` (with interpolation
            if ``next_coefficients`` is given); shared by all stages.
        coefficients: the gridpoint's :class:`~cmms_drake.dynamics.DynamicsCoefficients`.
        next_coefficients: the next gridpoint's (interpolation) or None.
        delta: s_{i+1} - s_i (0 at the last gridpoint).
        alpha: the fixed split the program holds, or None.
    """

    def __init__(self, program, coefficients, next_coefficients, delta, alpha=None):
        self.program, self.delta, self.alpha = program, float(delta), alpha
        self.coefficients, self.next_coefficients = coefficients, next_coefficients

    def _load(self, next_range):
        if self.program.loaded is not self:  # the program is shared: load this stage once
            self.program.set_stage(self.coefficients, self.next_coefficients, self.delta)
            self.program.loaded = self
        low, high = (-np.inf, np.inf) if next_range is None or self.delta == 0.0 else next_range
        self.program.set_next_x(low, high)

    def u_bounds(self, x, next_range=None, sides=(-1, +1)):
        """The extreme sddot (``sides``: -1 min, +1 max; the other bound is then NaN)."""
        self._load(next_range)
        self.program.set_x(x)
        values = {-1: np.nan, +1: np.nan}
        for side in sorted(sides, reverse=True):
            status, solution = self.program.extreme("u", side)
            if status != SolutionResult.kSolutionFound:
                return None
            values[side] = solution.sddot
        return StageStep(values[-1], values[+1], self.alpha, self.alpha)

    def x_range(self, next_range):
        self._load(next_range)
        self.program.set_x(0.0, np.inf)
        status, high = self.program.extreme("x", +1)
        if status != SolutionResult.kSolutionFound:
            return None
        _, low = self.program.extreme("x", -1)
        return low.x, min(high.x, MAX_X)

    def split_at(self, x, u):
        """The fixed alpha or None: the LP's split is its wrenches, which the Plan extracts."""
        return self.alpha

    def max_x(self):
        self._load(None)
        self.program.set_x(0.0, np.inf)
        status, high = self.program.extreme("x", +1)
        return None if status != SolutionResult.kSolutionFound else min(high.x, MAX_X)

    def reason(self):
        """Why the stage is infeasible (torque or internal-force limits), from the LP."""
        return self.program.reason()


class PolygonStage:
    """A stage of LPP answered on its exact admissible polygon in (sddot, sdot^2).

    The polygon is the LP's feasible set projected onto (u, x) (:mod:`cmms_drake.circuits`),
    with interpolation cut by the next gridpoint's, sheared (:func:`polygon_stages`); the
    answers are those of :class:`LppStage` on the same stage.

    Args:
        lines, vertices, count: the polygon (:mod:`cmms_drake.polygons`); count 0 if empty.
        delta: s_{i+1} - s_i (0 at the last gridpoint).
        explain: a function returning the :class:`LppStage` of the same stage (its ``reason``).
    """

    alpha = None

    def __init__(self, lines, vertices, count, delta, explain):
        self.lines, self.vertices, self.count = lines, vertices, int(count)
        self.delta, self._explain = float(delta), explain

    def u_bounds(self, x, next_range=None, sides=(-1, +1)):
        """The extreme sddot at sdot^2 = x reaching ``next_range`` (both sides come at once)."""
        low_next, high_next = (-np.inf, np.inf) if next_range is None else next_range
        return _polygon_step(self.lines, self.vertices, self.count, self.delta, x, low_next, high_next)

    def feasible(self, x, next_range=None):
        return x >= 0.0 and self.u_bounds(x, next_range) is not None

    def x_range(self, next_range):
        low, high = (-np.inf, np.inf) if next_range is None or self.delta == 0.0 else next_range
        found, x_low, x_high = polygons.x_extent(self.lines, self.vertices, self.count, self.delta,
                                                 float(low), float(high))
        return (x_low, min(x_high, MAX_X)) if found else None

    def split_at(self, x, u):
        """None: the LP's split is its wrenches, which the Plan extracts."""
        return None

    def max_x(self):
        return float(self.vertices[:self.count, 1].max()) if self.count else None

    def reason(self):
        """Why the stage is infeasible (torque or internal-force limits), from the LP."""
        return self._explain().reason()


def _polygon_step(lines, vertices, count, delta, x, low_next, high_next):
    """:meth:`PolygonStage.u_bounds` of a stage's polygon: a StageStep, or None."""
    found, low, high = polygons.reaching_interval(lines, vertices, count, delta, float(x), float(low_next),
                                                  float(high_next))
    return StageStep(low, high, None, None) if found else None


class PolygonStages(_StageSequence):
    """The :class:`PolygonStage` of each gridpoint, held as arrays: a stage object is made when
    it is asked for, and TOPP-RA's passes run over all stages in compiled code
    (:meth:`backward_pass`, :meth:`forward_pass`, the stage operations' own loops).

    Args:
        lines, vertices, counts: the stages' polygons (:mod:`cmms_drake.polygons`), (N + 1, L, 4),
            (N + 1, L, 2) and (N + 1,).
        deltas: s_{i+1} - s_i, shape (N + 1,) (0 last).
        explain: ``explain(i)`` returns the :class:`LppStage` of stage i (for its ``reason``).
    """

    #: No stage has a load split (LPP's split is its wrenches): ``split_at`` is None for all.
    split_free = True

    def __init__(self, lines, vertices, counts, deltas, explain):
        super().__init__(counts.size)
        self.lines, self.vertices, self.counts, self.deltas = lines, vertices, counts, deltas
        self._explain = explain

    def _stage(self, i):
        return PolygonStage(self.lines[i], self.vertices[i], self.counts[i], self.deltas[i], lambda: self._explain(i))

    def switching_meet(self, s, x_start, x_end):
        """The switching integrator's first forward and backward curves until they cross, in
        compiled code (:func:`~cmms_drake.polygons.switching_meet`)."""
        return polygons.switching_meet(self.lines, self.vertices, self.counts, self.deltas, s, float(x_start),
                                       float(x_end))

    def u_bounds(self, i, x, sides=(-1, +1)):
        """``self[i].u_bounds(x)``, without making the stage object (the switching integrator's step)."""
        return _polygon_step(self.lines[i], self.vertices[i], self.counts[i], self.deltas[i], x, -np.inf, np.inf)

    def backward_pass(self, x_end):
        """K (N + 1, 2) and the stage where the pass ends (-1: none), as
        :func:`~cmms_drake.reachability.controllable_sets` over the stages' ``x_range``."""
        return polygons.backward_pass(self.lines, self.vertices, self.counts, self.deltas, float(x_end), MAX_X)

    def forward_pass(self, K, x_start):
        """sdot^2 (N + 1,), sddot (N,), None (LPP has no split) and the stage where K was lost
        (-1: none), as :func:`~cmms_drake.reachability.reachability` over the stages' ``u_bounds``."""
        x, u, failed = polygons.forward_pass(self.lines, self.vertices, self.counts, self.deltas, K, float(x_start))
        return x, u, None, failed


def polygon_stages(planes, deltas, interpolation, explain):
    """The :class:`PolygonStages` of the gridpoints.

    Args:
        planes: each gridpoint's half-planes a u + b x <= c, shape (N + 1, H, 3)
            (:func:`~cmms_drake.circuits.half_planes`).
        deltas: s_{i+1} - s_i, shape (N + 1,) (0 last).
        interpolation: whether a stage also holds the next gridpoint's constraints.
        explain: ``explain(i)`` returns the :class:`LppStage` of stage i (for its ``reason``).
    """
    lines, vertices, counts = polygons.polygons(np.ascontiguousarray(planes), MAX_X)
    deltas = np.asarray(deltas, dtype=float)
    if interpolation:
        lines, vertices, counts = polygons.stage_polygons(lines, vertices, counts, deltas)
    return PolygonStages(lines, vertices, counts, deltas, explain)

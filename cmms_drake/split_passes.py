"""TOPP-RA's two passes and the switching integrator's curves over the stages of a load split
(OLD, or a fixed split), compiled.

Each function here is the compiled twin of one question of
:class:`~cmms_drake.stages.SplitStage` (its ``u_bounds``, ``x_range``, ``max_x``, ``split_at``),
written in the same order of floating-point operations over the same kernels
(:mod:`cmms_drake.old_kernels`), except that each search starts from the curves that bounded the
pass's last search of its kind (:func:`~cmms_drake.old_kernels.hinted`; most need no
full search then). So :func:`backward_pass` and :func:`forward_pass` give what
:func:`cmms_drake.reachability.reachability` gives over the stages one at a time to rounding,
without a Python call per question (about 430 of them a plan), and :func:`switching_meet` (made
by :mod:`cmms_drake.switching_kernels`) and :func:`splits_at` what
:func:`cmms_drake.switching.switching_integration` asks of them (about 330).

A stage is its rows (8, n): a0, a1, p0, p1, q0, q1, lower, upper of
:class:`~cmms_drake.old.StageRows`, stages of fewer rows padded with free rows (all
coefficients 0, limits -inf and inf), which every kernel passes over; :func:`stage_arrays` makes
them from the coefficients at the gridpoints. Each pass makes one
:func:`~cmms_drake.old_kernels.workspace` that all its searches use in turn (``work``).
"""

import numpy as np
from numba import njit

from cmms_drake import old_kernels, switching_kernels
from cmms_drake.errors import CmmsError, check_shape
from cmms_drake.old import FEASIBILITY_TOLERANCE


#: The warm starts (:func:`~cmms_drake.old_kernels.hinted`) of a pass's kinds of
#: question, each its own: sdot^2 on a stage's lower and upper face, sddot toward the next
#: controllable set, sddot alone (the splits, the switching curves), and sddot alone just above
#: and just below a controllable set (:func:`_surely_infeasible`). The feasibility tests
#: themselves take the full search: most find nothing, which a warm start cannot tell (it
#: confirms what it finds, not that nothing is there).
_LOWER_FACE, _UPPER_FACE, _TOWARD, _ALONE, _ABOVE, _BELOW = 0, 1, 2, 3, 4, 5

#: How far (relative to their magnitudes, as FEASIBILITY_TOLERANCE is) the least sddot at a
#: speed must lie above the sddot interval toward the next controllable set (or the largest
#: below it) for :func:`_surely_infeasible` to refuse the speed without the full test.
_CLEAR = 4.0 * FEASIBILITY_TOLERANCE


def stage_arrays(coefficients, internal_wrenches, torque_limits, shares, deltas, interpolation, extra=None):
    """The stage array these passes take, and each gridpoint's own rows, from the coefficients
    at the N + 1 gridpoints (a :class:`~cmms_drake.dynamics.CoefficientSeries`), in one compiled
    pass: what :func:`~cmms_drake.old.stage_rows` (eq. 21: arm i carries share_i(alpha) P + eps_i)
    with the rows ``extra`` stacked after them (:func:`~cmms_drake.old.stacked`; the joints'
    velocity and acceleration rows, a StageRows of (N + 1, e) arrays, or None) gives, in its
    order of operations, each stage i < N holding gridpoint i + 1's rows too, sheared
    (:func:`~cmms_drake.old.sheared`), where ``interpolation``; the last stage padded with free rows.

    Args:
        internal_wrenches: eps_i (K, 6); torque_limits (n,), N m; shares: the
            :class:`~cmms_drake.old.ShareLine`; deltas: s_{i+1} - s_i (N + 1,), 0 last.

    Returns:
        (stage array (N + 1, 8, w), gridpoint rows (N + 1, 8, n + e)); the package's error for
        shapes that do not fit the coefficients'.
    """
    c = coefficients
    m, n, K = len(c), c.a.shape[1], len(c.J)
    checked = [check_shape(name, values, shape) for name, values, shape in (
        ("internal_wrenches", internal_wrenches, (K, 6)), ("shares.base", shares.base, (K,)),
        ("shares.direction", shares.direction, (K,)), ("torque_limits", torque_limits, (n,)))]
    deltas = check_shape("deltas", deltas, (m,))
    arrays = [np.ascontiguousarray(x, dtype=float)
              for x in (c.a, c.b, c.g, c.H, c.c_v, c.c_g, np.concatenate(c.J, axis=2))]
    arms = np.repeat(np.arange(K), [J_i.shape[2] for J_i in c.J])
    try:
        extra_rows = np.zeros((m, 8, 0)) if extra is None else np.stack(extra, axis=1)
    except ValueError:  # (fields of unequal shapes)
        extra_rows = None
    if extra_rows is None or extra_rows.ndim != 3 or extra_rows.shape[:2] != (m, 8):
        raise CmmsError(f"extra must be a StageRows of ({m}, e) arrays, the rows after the torques")
    extra_rows = check_shape("extra", extra_rows, extra_rows.shape)
    return _stage_arrays(*arrays, *checked, arms, extra_rows, deltas, bool(interpolation))


@njit(cache=True, error_model="numpy")
def _stage_arrays(a, b, g, H, c_v, c_g, J, eps, base, direction, limits, arms, extra, deltas, interpolation):
    """:func:`stage_arrays` over the series' arrays (J all arms' (m, 6, n) side by side, the arm
    of each joint ``arms`` (n,)): J_i^T H, J_i^T c_v, J_i^T c_g and J_i^T eps_i summed as
    old.stage_rows' einsums. (Element by element: slices would compile numpy's broadcasting, a
    second of a first plan.)"""
    points, n, e = a.shape[0], a.shape[1], extra.shape[2]
    r = n + e
    grid = np.empty((points, 8, r))
    for p in range(points):
        for col in range(n):
            i = arms[col]
            inertial, velocity, gravity, internal = 0.0, 0.0, 0.0, 0.0
            for f in range(6):
                inertial += J[p, f, col] * H[p, f]
                velocity += J[p, f, col] * c_v[p, f]
                gravity += J[p, f, col] * c_g[p, f]
                internal += J[p, f, col] * eps[i, f]
            grid[p, 0, col], grid[p, 1, col] = a[p, col] + base[i] * inertial, direction[i] * inertial
            grid[p, 2, col], grid[p, 3, col] = b[p, col] + base[i] * velocity, direction[i] * velocity
            grid[p, 4, col] = g[p, col] + internal + base[i] * gravity
            grid[p, 5, col] = direction[i] * gravity
            grid[p, 6, col], grid[p, 7, col] = -limits[col], limits[col]
        for k in range(e):
            for field in range(8):
                grid[p, field, n + k] = extra[p, field, k]
    width = 2 * r if interpolation and points > 1 else r
    stages = np.zeros((points, 8, width))
    for p in range(points):
        for k in range(width):
            if k < r:
                for field in range(8):
                    stages[p, field, k] = grid[p, field, k]
            elif p == points - 1:
                stages[p, 6, k], stages[p, 7, k] = -np.inf, np.inf
            else:
                for field in range(8):
                    stages[p, field, k] = grid[p + 1, field, k - r]
                stages[p, 0, k] = grid[p + 1, 0, k - r] + 2.0 * deltas[p] * grid[p + 1, 2, k - r]
                stages[p, 1, k] = grid[p + 1, 1, k - r] + 2.0 * deltas[p] * grid[p + 1, 3, k - r]
    return stages, grid


@njit(cache=True, error_model="numpy")
def _u_interval(delta, x, low_next, high_next):
    """The sddot that take sdot^2 = x into [low_next, high_next] over a stage of length delta
    (any at the last gridpoint, delta = 0)."""
    if delta == 0.0:
        return -np.inf, np.inf
    return (low_next - x) / (2.0 * delta), (high_next - x) / (2.0 * delta)


@njit(cache=True, error_model="numpy")
def _feasible(rows, delta, x, low_next, high_next, alpha_low, alpha_high, work):
    """SplitStage.feasible (by the full search)."""
    if not x >= 0.0:
        return False
    low, high = _u_interval(delta, x, low_next, high_next)
    return old_kernels.extremes_at_speed(rows, x, low, high, alpha_low, alpha_high, work)[0]


@njit(cache=True, error_model="numpy", inline="always")
def _surely_infeasible(rows, delta, x, low_next, high_next, alpha_low, alpha_high, work, slot):
    """True where no sddot at sdot^2 = x >= 0 takes x into [low_next, high_next]: where no
    (sddot, alpha) is admissible at x at all, or the least admissible sddot lies clearly above
    the interval that reaches the set (or the largest clearly below it), told by a warm-started
    search of sddot alone (:func:`~cmms_drake.old_kernels.hinted`, hint ``slot``; about 1 us
    where the full test costs 5). False where they do not tell: then :func:`_feasible` must.
    (The least and largest admissible sddot bound every admissible one, so a True is the full
    test's False, up to the speeds within its tolerance of the set's edge.) Inlined into its
    caller, which compiles the warm search anyway: a function of its own would compile it again
    (a second of a first plan).)"""
    low, high = _u_interval(delta, x, low_next, high_next)
    found, u_min, u_max, _, _ = old_kernels.hinted(rows, delta, x, False, -np.inf, np.inf, alpha_low, alpha_high,
                                                   work, slot)
    if not found:
        return True
    return (u_min - high > _CLEAR * max(1.0, abs(high), abs(u_min)) or
            low - u_max > _CLEAR * max(1.0, abs(low), abs(u_max)))


@njit(cache=True, error_model="numpy")
def _boundary(rows, delta, inside, outside, low_next, high_next, alpha_low, alpha_high, work, bisections):
    """SplitStage._boundary: bisection between a feasible and an infeasible sdot^2."""
    if _feasible(rows, delta, outside, low_next, high_next, alpha_low, alpha_high, work):
        return outside
    for _ in range(bisections):
        middle = 0.5 * (inside + outside)
        if _feasible(rows, delta, middle, low_next, high_next, alpha_low, alpha_high, work):
            inside = middle
        else:
            outside = middle
        if abs(outside - inside) <= 1e-12 * max(1.0, abs(inside)):
            break
    return inside


@njit(cache=True, error_model="numpy")
def _x_cap(rows):
    """SplitStage._x_cap: the least bound of the rows on sdot^2 alone, inf if none."""
    cap = np.inf
    a0, a1, p0, p1, q0, q1, _, upper = old_kernels._fields(rows)
    for r in range(a0.size):
        if a0[r] == 0 and a1[r] == 0 and p1[r] == 0 and q1[r] == 0 and p0[r] > 0:
            cap = min(cap, (upper[r] - q0[r]) / p0[r])
    return cap


@njit(cache=True, error_model="numpy")
def _upper_bracket(rows, delta, x, alpha_low, alpha_high, work, x_max):
    """SplitStage._upper_bracket: an infeasible sdot^2 above a feasible x."""
    cap = _x_cap(rows)
    if x < cap < np.inf:
        return cap
    high = max(1.0, 4.0 * x)
    while _feasible(rows, delta, high, -np.inf, np.inf, alpha_low, alpha_high, work) and high < x_max:
        high *= 4.0
    return high


@njit(cache=True, error_model="numpy")
def _max_x(rows, delta, alpha_low, alpha_high, work, x_max, bisections, ladder):
    """SplitStage.max_x: (found, the largest admissible sdot^2); ``ladder`` the speeds tried
    for a first feasible one (np.geomspace(1e-4, MAX_X, 97))."""
    if _feasible(rows, delta, 0.0, -np.inf, np.inf, alpha_low, alpha_high, work):
        start = 0.0
    else:
        start = -1.0
        for x in ladder:
            if _feasible(rows, delta, x, -np.inf, np.inf, alpha_low, alpha_high, work):
                start = x
                break
        if start < 0.0:
            return False, 0.0
    outside = _upper_bracket(rows, delta, start, alpha_low, alpha_high, work, x_max)
    return True, _boundary(rows, delta, start, outside, -np.inf, np.inf, alpha_low, alpha_high, work, bisections)


@njit(cache=True, error_model="numpy", inline="always")
def _x_range(rows, delta, low_next, high_next, alpha_low, alpha_high, work, x_max, bisections, ladder):
    """SplitStage.x_range: (found, least, largest sdot^2 from which [low_next, high_next] is
    reachable). (Inlined into the pass, as :func:`_split_at` is: compiled on their own, each would
    compile the warm search once more, a second of a first plan.)"""
    found_face, low, high = False, np.inf, -np.inf
    faces = (min(low_next, high_next), max(low_next, high_next))
    for j in range(2):
        if j == 1 and faces[1] == faces[0]:
            break
        result = old_kernels.hinted(rows, delta, faces[j], True, 0.0, np.inf, alpha_low, alpha_high, work,
                                    _LOWER_FACE + j)
        if result[0]:
            found_face = True
            low, high = min(low, result[1]), max(high, result[2])
    if not found_face:
        found, top = _max_x(rows, delta, alpha_low, alpha_high, work, x_max, bisections, ladder)
        if not found or not _feasible(rows, delta, top, low_next, high_next, alpha_low, alpha_high, work):
            return False, 0.0, 0.0
        low = high = top
    above = high + 1e-9 * max(1.0, high)
    if not _surely_infeasible(rows, delta, above, low_next, high_next, alpha_low, alpha_high, work, _ABOVE) and \
            _feasible(rows, delta, above, low_next, high_next, alpha_low, alpha_high, work):
        outside = _upper_bracket(rows, delta, high, alpha_low, alpha_high, work, x_max)
        high = _boundary(rows, delta, high, outside, low_next, high_next, alpha_low, alpha_high, work, bisections)
    below = max(0.0, low - 1e-9 * max(1.0, low))
    if low > 0.0 and not _surely_infeasible(rows, delta, below, low_next, high_next, alpha_low, alpha_high, work,
                                            _BELOW) and \
            _feasible(rows, delta, below, low_next, high_next, alpha_low, alpha_high, work):
        if _feasible(rows, delta, 0.0, low_next, high_next, alpha_low, alpha_high, work):
            low = 0.0
        else:
            low = _boundary(rows, delta, low, 0.0, low_next, high_next, alpha_low, alpha_high, work, bisections)
    return True, low, high


@njit(cache=True, error_model="numpy", inline="always")
def _split_at(rows, delta, x, u, alpha_low, alpha_high, work):
    """SplitStage.split_at: the admissible alpha for sddot u at sdot^2 x nearest the one OLD
    picks at its bound on u's side (NaN where none is admissible at x)."""
    found, u_min, u_max, alpha_min, alpha_max = old_kernels.hinted(rows, delta, x, False, -np.inf, np.inf, alpha_low,
                                                                   alpha_high, work, _ALONE)
    if not found:
        return np.nan
    side = alpha_max if u >= 0.5 * (u_min + u_max) else alpha_min
    found, low, high = old_kernels.alphas_at_speed(rows, x, u, alpha_low, alpha_high)
    return min(max(side, low), high) if found else side


@njit(cache=True, error_model="numpy")
def backward_pass(rows, deltas, x_end, alpha_low, alpha_high, x_max, bisections, ladder):
    """The controllable sets K (N + 1, 2) of sdot^2 over the stages ``rows`` (N + 1, 8, n) and
    the stage where they end (-1: none; N: x_end is not admissible at the last gridpoint)."""
    N, work = rows.shape[0] - 1, old_kernels.workspace(rows.shape[2] + 1)
    K = np.full((N + 1, 2), x_end)
    if not old_kernels.extremes_at_speed(rows[N], x_end, -np.inf, np.inf, alpha_low, alpha_high, work)[0]:
        return K, N
    for i in range(N - 1, -1, -1):
        found, low, high = _x_range(rows[i], deltas[i], K[i + 1, 0], K[i + 1, 1], alpha_low, alpha_high, work, x_max,
                                    bisections, ladder)
        if not found:
            return K, i
        K[i, 0], K[i, 1] = low, high
    return K, -1


@njit(cache=True, error_model="numpy")
def forward_pass(rows, deltas, K, x_start, alpha_low, alpha_high):
    """sdot^2 (N + 1,), sddot (N,), the split of each stage (N,; NaN where none was found) and
    the stage where K was lost (-1: none), over the stages ``rows`` (N + 1, 8, n)."""
    N, work = rows.shape[0] - 1, old_kernels.workspace(rows.shape[2] + 1)
    x, u, alpha = np.zeros(N + 1), np.zeros(N), np.full(N, np.nan)
    x[0] = min(max(x_start, K[0, 0]), K[0, 1])
    for i in range(N):
        delta = deltas[i]
        low, high = _u_interval(delta, x[i], K[i + 1, 0], K[i + 1, 1])
        found, _, u_max, _, alpha_max = old_kernels.hinted(rows[i], delta, x[i], False, low, high, alpha_low,
                                                           alpha_high, work, _TOWARD)
        if not found:
            return x, u, alpha, i
        x[i + 1] = min(max(x[i] + 2.0 * delta * u_max, K[i + 1, 0]), K[i + 1, 1])
        u[i] = (x[i + 1] - x[i]) / (2.0 * delta)
        # as reachability's: where K_{i+1}, not a limit, caps sddot, the split nearest the limit's
        cap = (K[i + 1, 1] - x[i]) / (2.0 * delta)
        clipped = abs(u[i] - u_max) > 1e-9 * max(1.0, abs(u_max)) or abs(u_max - cap) <= 1e-9 * max(1.0, abs(cap))
        alpha[i] = _split_at(rows[i], delta, x[i], u[i], alpha_low, alpha_high, work) if clipped else alpha_max
    return x, u, alpha, -1


@njit(cache=True, error_model="numpy")
def switching_interval(stages, i, x):
    """_Integrator.u_bounds over split stages ``stages`` = (rows, deltas, alpha_low, alpha_high,
    tops, x_max, bisections, ladder, work): SplitStage.u_bounds(x)'s least and largest sddot at
    gridpoint i and sdot^2 x >= 0, NaN and NaN if none."""
    rows, deltas, alpha_low, alpha_high, work = stages[0], stages[1], stages[2], stages[3], stages[8]
    found, u_min, u_max, _, _ = old_kernels.hinted(rows[i], deltas[i], x, False, -np.inf, np.inf, alpha_low, alpha_high,
                                                   work, _ALONE)
    return (u_min, u_max) if found else (np.nan, np.nan)


@njit(cache=True, error_model="numpy")
def switching_top(stages, j):
    """_Integrator.mvc over split stages: SplitStage.max_x of gridpoint j, -inf if none;
    remembered in ``tops`` (NaN: not yet asked)."""
    rows, deltas, alpha_low, alpha_high, tops, x_max, bisections, ladder, work = stages
    if np.isnan(tops[j]):
        found, top = _max_x(rows[j], deltas[j], alpha_low, alpha_high, work, x_max, bisections, ladder)
        tops[j] = top if found else -np.inf
    return tops[j]


_switching_meet = switching_kernels.switching_meet_of(switching_interval, switching_top)


@njit(cache=True, error_model="numpy")
def switching_meet(rows, deltas, alpha_low, alpha_high, x_max, bisections, ladder, s, x_start, x_end):
    """The switching integrator's first curves over split stages
    (:func:`~cmms_drake.switching_kernels.switching_meet_of` :func:`switching_interval` and
    :func:`switching_top`, each stage's MVC found where a curve asks for it; see there for what
    it returns)."""
    tops, work = np.full(rows.shape[0], np.nan), old_kernels.workspace(rows.shape[2] + 1)
    stages = (rows, deltas, alpha_low, alpha_high, tops, x_max, bisections, ladder, work)
    return _switching_meet(stages, s, x_start, x_end)


@njit(cache=True, error_model="numpy")
def splits_at(rows, deltas, x, u, alpha_low, alpha_high):
    """SplitStage.split_at of each stage i < N at (max(x_i, 0), u_i): (N,), NaN where none
    (switching's _alphas over the stages ``rows`` (N + 1, 8, n), x (N + 1,), u (N,))."""
    alpha, work = np.empty(u.size), old_kernels.workspace(rows.shape[2] + 1)
    for i in range(u.size):
        alpha[i] = _split_at(rows[i], deltas[i], max(x[i], 0.0), u[i], alpha_low, alpha_high, work)
    return alpha

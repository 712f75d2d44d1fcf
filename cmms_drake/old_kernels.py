"""OLD's exact candidate search (:mod:`cmms_drake.old`), compiled: the same results, faster.

:func:`optimal_load_distribution` and :func:`alpha_interval` are the functions of the same
names in :mod:`cmms_drake.old` on the plain arrays of a :class:`~cmms_drake.old.LoadSplitRows`
(``kernel(*rows, *alpha_range)``). The rows of eq. (23),

    (a0_r + a1_r alpha) y + b0_r + b1_r alpha in [lower_r, upper_r],

bound a variable y (u = sddot in 1/s^2, or x = sdot^2 in 1/s^2 for rows from
:func:`~cmms_drake.old.on_line`) and the load share alpha. The search is old.py's: the pairwise
meetings of the limit curves of eq. (31) in the alpha range, its ends and 0.5 are the candidates,
the envelope [g, f] is evaluated at each, and ties go to the alpha nearest 0.5 (the smallest
such alpha on exact ties, as np.argmin over the sorted candidates). Every floating-point
operation is written in the numpy code's order, so the results are bit-identical to it
(up to the sign of a zero alpha); NaN propagates as through np.min and np.max.

The planners' stages (:class:`~cmms_drake.stages.SplitStage`) ask their questions through
:func:`extremes_at_speed`, :func:`extremes_on_line` and :func:`alphas_at_speed`, which take a
stage's :class:`~cmms_drake.old.StageRows` and apply :func:`~cmms_drake.old.at_speed`,
:func:`~cmms_drake.old.on_line` and :func:`~cmms_drake.old.bounded` in compiled code. The
compiled passes (:mod:`cmms_drake.split_passes`) ask :func:`hinted` instead: the same searches,
started from the curves that bounded the last search of their kind, which answer most of them
from a few candidates after a check that they bound the envelopes everywhere; their values equal
the full search's to rounding, not bit for bit.

Coefficients should be finite float64; limits may be infinite. The kernels are compiled with
numba (``cache=True``: the first call after an install compiles, in seconds, once for each kind of
argument; a read-only array, such as the torque limits of a problem's rows, is another kind).
The tolerances of :mod:`cmms_drake.old` are frozen into the compiled code: after changing them,
delete this module's ``__pycache__/old_kernels*.nbi/.nbc`` files.
"""

import numpy as np
from numba import njit

from cmms_drake.old import FEASIBILITY_TOLERANCE, LINEAR_TOLERANCE, POLE_TOLERANCE


@njit(cache=True, error_model="numpy")
def _minimum(a, b):
    """np.minimum of two floats: NaN if either is."""
    return a if a <= b or a != a else b


@njit(cache=True, error_model="numpy")
def _maximum(a, b):
    """np.maximum of two floats: NaN if either is."""
    return a if a >= b or a != a else b


@njit(cache=True, error_model="numpy")
def _finite_abs(value):
    """|value|, or 0 if it is infinite."""
    return abs(value) if np.isfinite(value) else 0.0


@njit(cache=True, error_model="numpy")
def _slack(upper):
    """Absolute tolerance (N m) of a row at a pole, relative to its upper limit if finite."""
    return FEASIBILITY_TOLERANCE * max(1.0, _finite_abs(upper))


@njit(cache=True, error_model="numpy")
def _kept_rows(a0, a1, b0, b1, lower, upper, kept):
    """(holds, kept[:m]): the indices (m,) of the rows other than constant ones (a0 = a1 = b1 = 0,
    e.g. a joint speed limit at a fixed sdot^2), written into ``kept``; holds is False if one of
    those is violated (old._without_constant_rows)."""
    m = 0
    for r in range(a0.size):
        if a0[r] == 0.0 and a1[r] == 0.0 and b1[r] == 0.0:
            slack = _slack(upper[r])
            if b0[r] < lower[r] - slack or b0[r] > upper[r] + slack:
                return False, kept[:0]
        else:
            kept[m] = r
            m += 1
    return True, kept[:m]


@njit(cache=True, error_model="numpy")
def _curves(a0, a1, b0, b1, lower, upper, kept, curves):
    """Rows n0, n1, d0, d1 (the first 2 m columns of ``curves`` (4, >= 2 m)) of the curves y =
    (n0 + n1 a) / (d0 + d1 a): curve k is row kept[k % m] at its upper (k < m) or lower limit
    (old.candidate_alphas)."""
    m = kept.size
    for k in range(2 * m):
        r = kept[k % m]
        curves[0, k] = (upper[r] if k < m else lower[r]) - b0[r]
        curves[1, k] = -b1[r]
        curves[2, k] = a0[r]
        curves[3, k] = a1[r]
    return curves


@njit(cache=True, error_model="numpy")
def _roots(A, B, C):
    """The two real roots of A a^2 + B a + C, NaN if complex (old._quadratic_roots)."""
    root = np.sqrt(B * B - 4.0 * A * C)
    q = -0.5 * (B + np.copysign(root, B))
    linear = abs(A) <= LINEAR_TOLERANCE * (abs(B) + abs(C))
    return (-C / B if linear else q / A), C / q


@njit(cache=True, error_model="numpy")
def _meetings(n0_i, n1_i, d0_i, d1_i, n0_j, n1_j, d0_j, d1_j):
    """The two alphas (NaN where none) where curves i and j, y = (n0 + n1 a) / (d0 + d1 a), meet:
    the roots of (n0_i + n1_i a)(d0_j + d1_j a) = (n0_j + n1_j a)(d0_i + d1_i a)."""
    A = n1_i * d1_j - n1_j * d1_i
    B = n0_i * d1_j + n1_i * d0_j - n0_j * d1_i - n1_j * d0_i
    C = n0_i * d0_j - n0_j * d0_i
    return _roots(A, B, C)


@njit(cache=True, error_model="numpy")
def _candidates(a0, a1, b0, b1, lower, upper, kept, low, high, curves, alphas):
    """The candidate alphas (old.candidate_alphas), in no order and repeats kept (which
    :func:`_best` allows for; a sort costs a fifth of the search): the first (<= 4 m^2) of
    ``alphas``, with ``curves`` as work space (see :func:`workspace`).

    old.py also takes roots up to 1e-12 outside the range and clips them in: copies of its ends,
    which are candidates anyway.
    """
    if low == high:
        alphas[0] = low
        return alphas[:1]
    _curves(a0, a1, b0, b1, lower, upper, kept, curves)
    n0, n1, d0, d1 = curves[0], curves[1], curves[2], curves[3]
    m = kept.size
    count = 0  # (appending through a helper function would cost more than the roots)
    for i in range(2 * m):
        if not np.isfinite(n0[i]):
            continue  # an infinite limit draws no curve
        for j in range(i + 1, 2 * m):
            if j == i + m or not np.isfinite(n0[j]):  # j = i + m: the same row's other curve
                continue
            for alpha in _meetings(n0[i], n1[i], d0[i], d1[i], n0[j], n1[j], d0[j], d1[j]):
                if low <= alpha <= high:  # NaN is not
                    alphas[count] = alpha
                    count += 1
    for alpha in (low, 0.5, high):
        if low <= alpha <= high:
            alphas[count] = alpha
            count += 1
    return alphas[:count]


@njit(cache=True, error_model="numpy")
def _envelopes(a0, a1, b0, b1, lower, upper, kept, alphas, f, g):
    """f = min_r f_r and g = max_r g_r (eq. 30-31) at each of ``alphas`` (k,): the first k of
    ``f`` and ``g``, 1/s^2 (old.limit_curves). The loop over the alphas calls nothing, so it
    vectorizes."""
    f, g = f[:alphas.size], g[:alphas.size]
    f[:] = np.inf
    g[:] = -np.inf
    for r in kept:
        a0_r, a1_r, b0_r, b1_r, lower_r, upper_r = a0[r], a1[r], b0[r], b1[r], lower[r], upper[r]
        slack = _slack(upper_r)
        for k in range(alphas.size):
            rho = a0_r + a1_r * alphas[k]
            bias = b0_r + b1_r * alphas[k]
            at_lower = (lower_r - bias) / rho
            at_upper = (upper_r - bias) / rho
            f_r, g_r = (at_upper, at_lower) if rho > 0 else (at_lower, at_upper)
            if abs(rho) <= POLE_TOLERANCE:  # a pole: the row bounds alpha alone
                inside = bias >= lower_r - slack and bias <= upper_r + slack
                f_r, g_r = (np.inf, -np.inf) if inside else (-np.inf, np.inf)
            f[k], g[k] = _minimum(f[k], f_r), _maximum(g[k], g_r)
    return f, g


@njit(cache=True, error_model="numpy")
def _feasible_first(alphas, f, g, count):
    """Moves the first ``count`` candidates whose envelopes admit some y (g <= f to
    FEASIBILITY_TOLERANCE, relative to their finite magnitudes) to the front of ``alphas``,
    ``f`` and ``g``, in order; returns how many."""
    feasible = 0
    for k in range(count):
        scale = max(1.0, max(_finite_abs(f[k]), _finite_abs(g[k])))
        if g[k] <= f[k] + FEASIBILITY_TOLERANCE * scale:
            alphas[feasible], f[feasible], g[feasible] = alphas[k], f[k], g[k]
            feasible += 1
    return feasible


@njit(cache=True, error_model="numpy")
def _best(alphas, values, sign, count):
    """Index of the alpha nearest 0.5 (the smallest of those as near: the first of them in
    old.py's sorted candidates) among the first ``count`` whose sign * value ties with the
    largest (old._best)."""
    best = -np.inf
    for k in range(count):
        best = max(best, sign * values[k])
    # an infinite best ties only with itself (the values hold no NaN)
    threshold = best - FEASIBILITY_TOLERANCE * max(1.0, abs(best)) if np.isfinite(best) else best
    chosen, distance = 0, np.inf
    for k in range(count):
        if sign * values[k] >= threshold:
            nearness = abs(alphas[k] - 0.5)
            if nearness < distance or (nearness == distance and alphas[k] < alphas[chosen]):
                chosen, distance = k, nearness
    return chosen


@njit(cache=True, error_model="numpy")
def optimal_load_distribution(a0, a1, b0, b1, lower, upper, alpha_low, alpha_high):
    """OLD's extremes of y over alpha in [alpha_low, alpha_high] (old.optimal_load_distribution).

    Args:
        a0, a1, b0, b1, lower, upper: the rows, each shape (n,) float64 (N m; a0, a1 per unit y).
        alpha_low, alpha_high: the alpha range, alpha_low <= alpha_high; equal for a fixed split.

    Returns:
        (found, y_min, y_max, alpha_min, alpha_max): the extreme values of y (1/s^2) and the
        alphas attaining them; found is False (and the rest NaN) if no alpha admits any y.

    Raises:
        ValueError: every row is constant (a0 = a1 = b1 = 0) and holds, as old.py's reduction
            over no rows does.
    """
    return _optimal(a0, a1, b0, b1, lower, upper, alpha_low, alpha_high, workspace(a0.size))


@njit(cache=True, error_model="numpy")
def workspace(rows):
    """Work arrays for the searches over up to ``rows`` rows: the kept rows' indices, the
    curves, the candidates and their envelopes f and g, the rows of :func:`_y_rows`, and the warm
    starts of :func:`hinted` (:data:`HINTS` rows of its hint, none yet). A caller that searches
    many times hands one to each search (as the planners' passes do): allocating them costs a
    seventh of a search."""
    candidates = 4 * rows * max(rows - 1, 0) + 7
    return (np.empty(rows, dtype=np.int64), np.empty((4, 2 * rows)), np.empty(candidates), np.empty(candidates),
            np.empty(candidates), np.empty((6, rows)), np.full((HINTS, 8), -1, dtype=np.int64))


#: The warm starts a workspace keeps: one for each kind of question a pass asks in turn.
HINTS = 6


@njit(cache=True, error_model="numpy")
def _optimal(a0, a1, b0, b1, lower, upper, alpha_low, alpha_high, work):
    """:func:`optimal_load_distribution` in the work arrays ``work`` (:func:`workspace`)."""
    kept_buffer, curves, alpha_buffer, f_buffer, g_buffer = work[0], work[1], work[2], work[3], work[4]
    holds, kept = _kept_rows(a0, a1, b0, b1, lower, upper, kept_buffer)
    if not holds:
        return False, np.nan, np.nan, np.nan, np.nan
    if kept.size == 0:
        raise ValueError("zero-size array to reduction operation minimum which has no identity")
    alphas = _candidates(a0, a1, b0, b1, lower, upper, kept, float(alpha_low), float(alpha_high), curves, alpha_buffer)
    f, g = _envelopes(a0, a1, b0, b1, lower, upper, kept, alphas, f_buffer, g_buffer)
    count = _feasible_first(alphas, f, g, alphas.size)
    if count == 0:
        return False, np.nan, np.nan, np.nan, np.nan
    i_max = _best(alphas, f, 1.0, count)
    i_min = _best(alphas, g, -1.0, count)
    return True, g[i_min], f[i_max], alphas[i_min], alphas[i_max]


@njit(cache=True, error_model="numpy")
def hinted(rows, delta, value, on_line, low, high, alpha_low, alpha_high, work, slot):
    """:func:`extremes_at_speed` of a stage's rows (8, n) at sdot^2 = ``value`` (``on_line``
    False), or :func:`extremes_on_line` on the line x + 2 delta u = ``value`` (True), with low <=
    y <= high, warm-started from the hint ``work[6][slot]``, which it updates.

    The last search of this kind (a pass's previous stage) left there the limit curves of eq.
    (31) that bound its optimum (row and limit of each): for the largest y a curve active at it
    that does not decrease before it and one that does not increase after it, for the least y
    their mirrors. Where the optimum has moved little along the path, the optimum now is where
    those curves meet again. :func:`_warm` evaluates the envelopes there, at the ends and at 0.5
    alone, and accepts its best values where curves active at them bound the envelopes over the
    whole range (:func:`_bounding`): then no other candidate is better, and the values are
    _optimal's to rounding (a meeting computed from the other curve first). Else the full search
    answers, and its optimum gives the next hint (none where it finds nothing: the next search of
    the kind is a full one at once, as a warm start can confirm an optimum but not that none exists).

    Ties: _optimal takes, among the candidates within FEASIBILITY_TOLERANCE of the best, the one
    nearest 0.5; the warm search takes it among its own. It accepts a strict corner (curves of
    nonzero slope, other candidates as good lie within about 1e-9 of it), or a stretch where the
    row low <= y <= high itself is the bound (there its alpha is some alpha of the stretch, not
    necessarily the one nearest 0.5: the passes read neither the split of a sddot the next
    controllable set bounds nor those of sdot^2 on a face); any other flat optimum goes to the
    full search.
    """
    if not 0 <= slot < work[6].shape[0]:  # (numba checks no bounds)
        raise ValueError("the hint slot is not one of the workspace's: 0 <= slot < HINTS")
    y = _line_rows(rows, delta, value, low, high, work) if on_line else _speed_rows(rows, value, low, high, work)
    a0, a1, b0, b1, lower, upper = y[0], y[1], y[2], y[3], y[4], y[5]
    hint = work[6][slot]
    if hint[0] != _NOTHING:
        result = _warm(a0, a1, b0, b1, lower, upper, float(alpha_low), float(alpha_high), hint, work)
        if result[0]:
            return result[1:]
    result = _optimal(a0, a1, b0, b1, lower, upper, alpha_low, alpha_high, work)
    _rehint(a0, a1, b0, b1, lower, upper, float(alpha_low), float(alpha_high), result, hint, work)
    return result


@njit(cache=True, error_model="numpy")
def _rehint(a0, a1, b0, b1, lower, upper, alpha_low, alpha_high, result, hint, work):
    """The hint after a full search's ``result`` (found, y_min, y_max, alpha_min, alpha_max): the
    curves that bound its optimum (:func:`_bounding`; -1 where none), :data:`_NOTHING` if it
    found nothing."""
    found, y_min, y_max, alpha_min, alpha_max = result
    hint[:] = -1 if found else _NOTHING
    if found:
        kept = _kept_rows(a0, a1, b0, b1, lower, upper, work[0])[1]
        _hint(hint, 0, _bounding(a0, a1, b0, b1, lower, upper, kept, alpha_low, alpha_high, alpha_max, y_max, True))
        _hint(hint, 4, _bounding(a0, a1, b0, b1, lower, upper, kept, alpha_low, alpha_high, alpha_min, y_min, False))


@njit(cache=True, error_model="numpy")
def _hint(hint, start, bounded):
    """hint[start:start + 4] = the rows and limits of :func:`_bounding`'s answer ``bounded``."""
    hint[start], hint[start + 1], hint[start + 2], hint[start + 3] = bounded[2], bounded[3], bounded[4], bounded[5]


#: A hint's rows after a search that found nothing: the next search of its kind is a full one.
_NOTHING = -2


@njit(cache=True, error_model="numpy")
def _warm(a0, a1, b0, b1, lower, upper, low, high, hint, work):
    """(accepted, found, y_min, y_max, alpha_min, alpha_max) of :func:`hinted`'s warm search."""
    nan = np.nan
    holds, kept = _kept_rows(a0, a1, b0, b1, lower, upper, work[0])
    if not holds:
        return True, False, nan, nan, nan, nan
    if kept.size == 0 or not low < high:
        return False, False, nan, nan, nan, nan
    alphas, count = work[2], 0
    for alpha in (low, 0.5, high):
        if low <= alpha <= high:
            alphas[count] = alpha
            count += 1
    for side in range(2):
        first = 4 * side
        left, left_limit, right, right_limit = hint[first], hint[first + 1], hint[first + 2], hint[first + 3]
        if left < 0 or right < 0:
            continue
        n0_i, n1_i, d0_i, d1_i = _limit_curve(a0[left], a1[left], b0[left], b1[left], lower[left], upper[left],
                                              left_limit)
        n0_j, n1_j, d0_j, d1_j = _limit_curve(a0[right], a1[right], b0[right], b1[right], lower[right],
                                              upper[right], right_limit)
        if not (np.isfinite(n0_i) and np.isfinite(n0_j)):
            continue
        for alpha in _meetings(n0_i, n1_i, d0_i, d1_i, n0_j, n1_j, d0_j, d1_j):
            if low <= alpha <= high:
                alphas[count] = alpha
                count += 1
    f, g = _envelopes(a0, a1, b0, b1, lower, upper, kept, alphas[:count], work[3], work[4])
    feasible = _feasible_first(alphas, f, g, count)
    if feasible == 0:
        return False, False, nan, nan, nan, nan
    top, bottom = 0, 0  # the peaks themselves (no tie rule)
    for k in range(feasible):
        top = k if f[k] > f[top] else top
        bottom = k if g[k] < g[bottom] else bottom
    if not (np.isfinite(f[top]) and np.isfinite(g[bottom])):
        return False, False, nan, nan, nan, nan
    upper_bound = _bounding(a0, a1, b0, b1, lower, upper, kept, low, high, alphas[top], f[top], True)
    lower_bound = _bounding(a0, a1, b0, b1, lower, upper, kept, low, high, alphas[bottom], g[bottom], False)
    if not (upper_bound[0] and upper_bound[1] <= f[top] + 1e-15 * abs(f[top])
            and lower_bound[0] and lower_bound[1] <= -g[bottom] + 1e-15 * abs(g[bottom])):
        return False, False, nan, nan, nan, nan
    _hint(hint, 0, upper_bound)
    _hint(hint, 4, lower_bound)
    i_max, i_min = _best(alphas, f, 1.0, feasible), _best(alphas, g, -1.0, feasible)
    return True, True, g[i_min], f[i_max], alphas[i_min], alphas[i_max]


@njit(cache=True, error_model="numpy")
def _limit_curve(a0_r, a1_r, b0_r, b1_r, lower_r, upper_r, limit):
    """A row's curve y = (n0 + n1 alpha) / (d0 + d1 alpha) at its upper (limit 1) or lower
    (limit -1) limit (:func:`_curves`'); n0 infinite: none. (The row's numbers, not the arrays:
    a call with arrays counts their references, 30 ns, more than the rest of a row in
    :func:`_bounding`.)"""
    return (upper_r if limit > 0 else lower_r) - b0_r, -b1_r, a0_r, a1_r


@njit(cache=True, error_model="numpy")
def _bounding(a0, a1, b0, b1, lower, upper, kept, low, high, peak, value, largest):
    """Whether curves active at ``peak`` (within 1e-12 of ``value``) bound the envelope over
    [low, high]: (holds, sign * the larger of their values at peak, left row, its limit, right row,
    its limit; rows -1 where none is needed or found).

    For the largest y (f = min_r f_r, eq. 30): a curve of f without a pole on [low, peak] that does
    not decrease there, so f <= it <= its value at peak there, and one without a pole on [peak,
    high] that does not increase; for the least y (g = max_r g_r) the mirror. A constant curve
    (zero slope) serves only if it is the last row, the bound on y itself (:func:`hinted`'s ties).
    """
    sign, last = (1.0 if largest else -1.0), a0.size - 1
    near = 1e-12 * max(1.0, abs(value))
    left = right = -1
    left_limit = right_limit = 0
    bound = -np.inf
    for r in kept:
        rho = a0[r] + a1[r] * peak
        if abs(rho) <= POLE_TOLERANCE:
            continue
        limit = (1 if rho > 0 else -1) * (1 if largest else -1)  # f_r: the upper limit where rho > 0
        n0, n1, d0, d1 = _limit_curve(a0[r], a1[r], b0[r], b1[r], lower[r], upper[r], limit)
        numerator = n0 + n1 * peak
        if not abs(numerator - value * rho) <= near * abs(rho):  # (|its value - value| <= near; inf: no curve)
            continue
        at_peak = numerator / rho
        slope = sign * (n1 * d0 - n0 * d1)  # the sign of sign * dy/dalpha, without a pole
        usable = slope != 0.0 or r == last
        if left < 0 and peak > low and usable and slope >= 0.0 and _pole_free(d0, d1, low, peak):
            left, left_limit, bound = r, limit, max(bound, sign * at_peak)
        if right < 0 and peak < high and usable and slope <= 0.0 and _pole_free(d0, d1, peak, high):
            right, right_limit, bound = r, limit, max(bound, sign * at_peak)
    holds = (peak <= low or left >= 0) and (peak >= high or right >= 0)
    return holds, bound, left, left_limit, right, right_limit


@njit(cache=True, error_model="numpy")
def _pole_free(d0, d1, low, high):
    """Whether rho = d0 + d1 alpha keeps one sign, beyond POLE_TOLERANCE, on [low, high]."""
    at_low, at_high = d0 + d1 * low, d0 + d1 * high
    return ((at_low > POLE_TOLERANCE and at_high > POLE_TOLERANCE)
            or (at_low < -POLE_TOLERANCE and at_high < -POLE_TOLERANCE))


@njit(cache=True, error_model="numpy")
def alpha_interval(a0, a1, b0, b1, lower, upper, value, alpha_low, alpha_high):
    """The alphas in [alpha_low, alpha_high] that admit y = ``value`` (old.alpha_interval).

    Args:
        a0, a1, b0, b1, lower, upper: the rows, each shape (n,) float64.
        value: y (1/s^2).
        alpha_low, alpha_high: the alpha range, alpha_low <= alpha_high.

    Returns:
        (found, low, high): the interval of alpha; found is False (and low, high NaN) if empty.

    Raises:
        ValueError: no rows, as old.py's reduction over them does.
    """
    if a0.size == 0:
        raise ValueError("zero-size array to reduction operation maximum which has no identity")
    starts, ends = -np.inf, np.inf  # max of the rows' lower ends of alpha, min of the upper
    for r in range(a0.size):
        slope = a1[r] * value + b1[r]
        rest = a0[r] * value + b0[r]
        tolerance = FEASIBILITY_TOLERANCE * _maximum(1.0, abs(upper[r]))
        if abs(slope) <= POLE_TOLERANCE:
            if rest < lower[r] - tolerance or rest > upper[r] + tolerance:
                return False, np.nan, np.nan
            continue
        first, second = (lower[r] - rest) / slope, (upper[r] - rest) / slope
        if second < first or first != first:  # np.sort: ascending, NaN last
            first, second = second, first
        starts = _maximum(starts, first - tolerance / abs(slope))
        ends = _minimum(ends, second + tolerance / abs(slope))
    low, high = float(alpha_low), float(alpha_high)
    if starts > low:
        low = starts
    if ends < high:
        high = ends
    if low <= high:
        return True, low, high
    return False, np.nan, np.nan


@njit(cache=True, error_model="numpy")
def _y_rows(lower, upper, low, high, rows):
    """``rows`` (6, n + 1: :func:`workspace`'s) for the n limits ``lower``, ``upper`` and, last,
    the row low <= y <= high (old.bounded; where both are infinite a free row, 0 y in
    [-inf, inf], which the search passes over as old.py's lack of it): the limits and that row
    filled in, the coefficients a0, a1, b0, b1 (rows 0 to 3) left for the caller (written
    element by element: an array assignment compiles numba's broadcasting)."""
    n = lower.size
    if rows.shape[1] != n + 1:  # (wider, its last columns would be rows of another search)
        raise ValueError("the workspace is not one for these rows: workspace(n + 1) for a stage's n rows")
    for r in range(n):
        rows[4, r], rows[5, r] = lower[r], upper[r]
    bounded = np.isfinite(low) or np.isfinite(high)
    rows[0, n], rows[1, n], rows[2, n], rows[3, n] = 1.0 if bounded else 0.0, 0.0, 0.0, 0.0
    rows[4, n], rows[5, n] = (low, high) if bounded else (-np.inf, np.inf)
    return rows


@njit(cache=True, error_model="numpy")
def _fields(rows):
    """The eight fields of a stage's rows (8, n), as contiguous arrays (unpacking the array itself
    gives arrays of any layout, for which every kernel would be compiled a second time)."""
    return rows[0], rows[1], rows[2], rows[3], rows[4], rows[5], rows[6], rows[7]


@njit(cache=True, error_model="numpy")
def extremes_at_speed(rows, x, low, high, alpha_low, alpha_high, work):
    """:func:`optimal_load_distribution` of a stage's rows at sdot^2 = x (old.at_speed), with
    low <= sddot <= high (old.bounded): the planners' question.

    Args:
        rows: the fields of a :class:`~cmms_drake.old.StageRows` (a0, a1, p0, p1, q0, q1, lower,
            upper) stacked, shape (8, n).
        work: :func:`workspace` (n + 1), which any search over such rows may use after.
    """
    y = _speed_rows(rows, x, low, high, work)
    return _optimal(y[0], y[1], y[2], y[3], y[4], y[5], alpha_low, alpha_high, work)


@njit(cache=True, error_model="numpy")
def _speed_rows(rows, x, low, high, work):
    """The rows (6, n + 1) in ``work`` of a stage's rows (8, n) at sdot^2 = x (old.at_speed),
    with low <= sddot <= high (old.bounded)."""
    a0, a1, p0, p1, q0, q1, lower, upper = _fields(rows)
    y = _y_rows(lower, upper, low, high, work[5])
    for r in range(a0.size):
        y[0, r], y[1, r], y[2, r], y[3, r] = a0[r], a1[r], p0[r] * x + q0[r], p1[r] * x + q1[r]
    return y


@njit(cache=True, error_model="numpy")
def extremes_on_line(rows, delta, k, low, high, alpha_low, alpha_high, work):
    """:func:`optimal_load_distribution` of a stage's rows (8, n) in sdot^2 on the line
    x + 2 delta u = k (old.on_line; delta > 0), with low <= sdot^2 <= high (``work`` as in
    :func:`extremes_at_speed`)."""
    y = _line_rows(rows, delta, k, low, high, work)
    return _optimal(y[0], y[1], y[2], y[3], y[4], y[5], alpha_low, alpha_high, work)


@njit(cache=True, error_model="numpy")
def _line_rows(rows, delta, k, low, high, work):
    """The rows (6, n + 1) in ``work`` of a stage's rows (8, n) in sdot^2 on the line
    x + 2 delta u = k (old.on_line), with low <= sdot^2 <= high (old.bounded)."""
    a0, a1, p0, p1, q0, q1, lower, upper = _fields(rows)
    h = 0.5 / delta
    y = _y_rows(lower, upper, low, high, work[5])
    for r in range(a0.size):
        y[0, r], y[1, r] = p0[r] - h * a0[r], p1[r] - h * a1[r]
        y[2, r], y[3, r] = q0[r] + h * k * a0[r], q1[r] + h * k * a1[r]
    return y


@njit(cache=True, error_model="numpy")
def alphas_at_speed(rows, x, u, alpha_low, alpha_high):
    """:func:`alpha_interval` of a stage's rows (8, n) at sdot^2 = x for sddot = u."""
    a0, a1, p0, p1, q0, q1, lower, upper = _fields(rows)
    return alpha_interval(a0, a1, p0 * x + q0, p1 * x + q1, lower, upper, u, alpha_low, alpha_high)

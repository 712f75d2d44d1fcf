"""Optimal load distribution (OLD) over the simplex: K arms, paper Sec. 4, eq. (20)-(32).

Arm i carries F_i = alpha_i P + eps_i (eq. 20, 27; sum_i eps_i = 0) with the shares alpha
in the simplex (sum_i alpha_i = 1, alpha_i >= 0). Its joint torques (eq. 21-23) involve
its own share only:

    tau_r = (a0_r + a1_r alpha_i) y + (b0_r + b1_r alpha_i)  in [lower_r, upper_r],

with y = sddot at a fixed sdot^2 (or y = sdot^2 on a line x + 2 delta sddot = k). For
fixed alpha they bound y by g(alpha) <= y <= f(alpha) (eq. 24-25); OLD is the largest
f and the smallest g over the simplex (eq. 32 for K = 2), which the paper leaves as an
(n - 1)-dimensional search for n arms. This module finds both exactly.

Method. At a fixed y each row is linear in alpha_i, so arm i admits an interval
I_i(y) = [lo_i(y), hi_i(y)] (lo_i the largest of 0 and its rows' lower ends, hi_i the
smallest of 1 and their upper ends), and the box prod_i I_i(y) meets the plane
sum_i alpha_i = 1 iff every I_i(y) is non-empty and sum_i lo_i(y) <= 1 <= sum_i hi_i(y):
an exact O(rows) test of y (the LP in alpha, solved in closed form).

Exactness. Each end of I_i(y) is one of the arm's boundary curves alpha_i =
(L_r - b0_r - a0_r y) / (b1_r + a1_r y) or the constant 0 or 1, and which one it is can
change only where two of these curves meet (a quadratic in y; a row's own two curves
meet at its pole b1_r + a1_r y = 0, where the row bounds y alone). Between consecutive
breakpoints every lo_i and hi_i is one fixed curve, so whether I_i is empty cannot
change, and sum_i lo_i(y) - 1 and sum_i hi_i(y) - 1 change sign only at roots of a
polynomial of degree <= K (denominators cleared; none vanishes inside a piece). The
admissible y form a closed set, not an interval in general (alpha_i y is bilinear), whose
status is constant between consecutive candidates (breakpoints and those roots) and
beyond the outermost: so its max and min, where finite, are candidates, and each
candidate is checked with the exact test (to FEASIBILITY_TOLERANCE of the torque
limits). For K = 2 the candidates are the corners of the (alpha, y) region that the
closed form of :mod:`cmms_drake.old` (Alg. 4.3-4.4) finds from the alpha axis.
Of several shares attaining an extreme, the one nearest equal sharing 1/K is returned.
"""

import functools
from typing import NamedTuple, Optional

import numpy as np

from cmms_drake import old
from cmms_drake.old import FEASIBILITY_TOLERANCE, POLE_TOLERANCE

#: Roots of the sum equations with |imaginary part| below this (piece coordinate t in
#: [-1, 1]) are kept: a tangency splits into a complex pair of size sqrt(eps).
_IMAGINARY = 1e-6
#: Pieces where an arm's interval is empty by less than this (in alpha) are still solved.
_PINCH = 1e-9
#: Padding of a shorter arm's rows (a0, a1, b0, b1, lower, upper): a row bounding nothing.
_PAD = (0.0, 0.0, 0.0, 1.0, -np.inf, np.inf)
#: (n0, n1, d0, d1) of the curves alpha_i = 0 and alpha_i = 1.
_CONSTANT_CURVES = np.array([[0.0, 1.0], [0.0, 0.0], [1.0, 1.0], [0.0, 0.0]])


class SimplexBounds(NamedTuple):
    """Extreme values of the rows' variable y (u = sddot or x = sdot^2, 1/s^2) over the
    simplex and the shares attaining each.

    Attributes:
        y_min, y_max: min g(alpha) and max f(alpha) over the admissible shares (eq. 25, 32);
            -inf / +inf if y is unbounded on that side.
        alpha_min, alpha_max: shape (K,), summing to 1: shares admitting y_min and y_max
            (where unbounded, shares admitting a y beyond every candidate).
    """

    y_min: float
    y_max: float
    alpha_min: np.ndarray
    alpha_max: np.ndarray


def simplex_rows(coefficients, internal_wrenches, torque_limits):
    """Each arm's torque rows of eq. (21) in (alpha_i, u, x), rigid contact: a tuple of K
    :class:`~cmms_drake.old.StageRows`, arm i's of shape (n_i,).

    a0 = a_i, a1 = J_i^T H, p0 = b_i, p1 = J_i^T c_v, q0 = g_i + J_i^T eps_i,
    q1 = J_i^T c_g (the share parameter is alpha_i itself).

    Args:
        coefficients: :class:`~cmms_drake.dynamics.DynamicsCoefficients`.
        internal_wrenches: eps_i of eq. (20), shape (K, 6) [m; f] in the world.
        torque_limits: shape (n,), N m (symmetric; inf where unbounded).
    """
    c = coefficients
    limits = np.asarray(torque_limits, dtype=float).ravel()
    return tuple(
        old.StageRows(c.a[rows], J.T @ c.H, c.b[rows], J.T @ c.c_v, c.g[rows] + J.T @ eps, J.T @ c.c_g,
                      -limits[rows], limits[rows])
        for J, rows, eps in zip(c.J, c.slices, np.asarray(internal_wrenches, dtype=float)))


def at_speed(arm_rows, x):
    """Each arm's :class:`~cmms_drake.old.LoadSplitRows` in u at sdot^2 = ``x``."""
    return tuple(old.at_speed(rows, x) for rows in arm_rows)


def on_line(arm_rows, delta, k):
    """Each arm's rows in x on the line x + 2 delta u = k (see :func:`old.on_line`)."""
    return tuple(old.on_line(rows, delta, k) for rows in arm_rows)


def sheared(arm_rows, delta):
    """Each arm's rows of the next gridpoint seen from a stage (see :func:`old.sheared`)."""
    return tuple(old.sheared(rows, delta) for rows in arm_rows)


def stacked(*arm_rows):
    """Per arm, one StageRows holding that arm's rows of every set in ``arm_rows``."""
    return tuple(old.stacked(*parts) for parts in zip(*arm_rows))


def simplex_load_distribution(arm_rows, y_bounds=(-np.inf, np.inf)) -> Optional[SimplexBounds]:
    """OLD over the simplex: the extreme y admitted by some shares alpha (eq. 25, 32; exact,
    see the module docstring), each with the shares nearest equal sharing that attain it.

    Args:
        arm_rows: each arm's :class:`~cmms_drake.old.LoadSplitRows` in (alpha_i, y),
            arm i's of shape (n_i,) (from :func:`at_speed` or :func:`on_line`).
        y_bounds: (low, high), an extra bound on y itself (it belongs to no arm).

    Returns:
        :class:`SimplexBounds` (+-inf where y is unbounded), or None if no y is admissible.
    """
    rows = _packed(arm_rows)
    candidates = _candidates(rows, y_bounds)
    low, high = candidates[0], candidates[-1]
    points = np.concatenate([[low - max(1.0, abs(low))], candidates, [high + max(1.0, abs(high))]])
    feasible = _feasible(rows, points, y_bounds)
    if not feasible.any():
        return None
    ends = np.flatnonzero(feasible)[[0, -1]]
    values = np.concatenate([[-np.inf], candidates, [np.inf]])[ends]
    lo, hi = _intervals(rows, points[ends])
    return SimplexBounds(float(values[0]), float(values[1]), _nearest(lo[:, 0], hi[:, 0]),
                         _nearest(lo[:, 1], hi[:, 1]))


def simplex_alphas(arm_rows, value, target=None):
    """The shares (K,) admitting the finite y = ``value`` nearest ``target`` (K,) (default
    equal sharing 1/K), or None if no shares admit it (exact test, as in
    :func:`simplex_load_distribution`)."""
    rows, value = _packed(arm_rows), np.array([float(value)])
    if not _feasible(rows, value, (-np.inf, np.inf))[0]:
        return None
    lo, hi = _intervals(rows, value)
    return _nearest(lo[:, 0], hi[:, 0], target)


def _nearest(lo, hi, target=None):
    """The point of the box [lo, hi] (K,) on sum alpha = 1 nearest ``target`` (K,), default
    (1/K, ..., 1/K).

    It is clip(target + lambda, lo, hi) for the lambda whose sum is 1 (the sum is piecewise
    linear and non-decreasing in lambda). Ends that cross within the feasibility tolerance
    meet at their mean; a sum within it of 1 is shifted onto the plane.
    """
    pinched = lo > hi
    lo, hi = np.where(pinched, 0.5 * (lo + hi), lo), np.where(pinched, 0.5 * (lo + hi), hi)
    target = np.full(lo.size, 1.0 / lo.size) if target is None else np.asarray(target, dtype=float)
    kinks = np.sort(np.concatenate([lo - target, hi - target]))
    sums = np.clip(target + kinks[:, None], lo, hi).sum(axis=1)
    alphas = np.clip(target + np.interp(1.0, sums, kinks), lo, hi)
    return alphas + (1.0 - alphas.sum()) / alphas.size


def _packed(arm_rows):
    """The arms' rows as one LoadSplitRows of (K, n) arrays, n = max n_i; missing rows are
    padded with rows that bound nothing (infinite limits, alpha coefficient 1)."""
    n = max(rows.a0.size for rows in arm_rows)
    padded = lambda rows: old.LoadSplitRows(*(np.append(field, np.full(n - field.size, pad))
                                              for field, pad in zip(rows, _PAD)))
    arm_rows = [rows if rows.a0.size == n else padded(rows) for rows in arm_rows]
    return old.LoadSplitRows(*(np.array(field, dtype=float) for field in zip(*arm_rows)))


def _feasible(rows, values, y_bounds):
    """The exact test of each y in ``values`` (m,) with the feasibility tolerance: (m,) bool."""
    lo, hi = _intervals(rows, values, widen=True)
    return ((lo <= hi).all(axis=0) & (lo.sum(axis=0) <= 1.0 + FEASIBILITY_TOLERANCE)
            & (hi.sum(axis=0) >= 1.0 - FEASIBILITY_TOLERANCE)
            & (values >= y_bounds[0]) & (values <= y_bounds[1]))


def _intervals(rows, values, widen=False):
    """lo_i, hi_i of every arm at each of ``values`` (m,): each (K, m) (see :func:`_row_ends`)."""
    low, high = _row_ends(rows, values, widen)
    return np.maximum(0.0, low.max(axis=1)), np.minimum(1.0, high.min(axis=1))


def _row_ends(rows, values, widen=False):
    """Each row's admissible alpha_i at each of ``values`` (m,): (low, high), each (K, n, m);
    with ``widen``, for torque limits widened by FEASIBILITY_TOLERANCE of their size.

    A row whose alpha coefficient b1 + a1 y vanishes (its pole) bounds y alone: no bound
    on alpha if its torque a0 y + b0 is within limits (always with the tolerance), else an
    empty interval.
    """
    magnitude = np.maximum(np.where(np.isfinite(rows.lower), np.abs(rows.lower), 0.0),
                           np.where(np.isfinite(rows.upper), np.abs(rows.upper), 0.0))
    tolerance = FEASIBILITY_TOLERANCE * np.maximum(1.0, magnitude)[..., None]
    slope = rows.a1[..., None] * values + rows.b1[..., None]
    rest = rows.a0[..., None] * values + rows.b0[..., None]
    lower, upper = rows.lower[..., None] - tolerance, rows.upper[..., None] + tolerance
    flat = np.abs(slope) <= POLE_TOLERANCE
    safe = np.where(flat, 1.0, slope)
    if widen:
        at_lower, at_upper = (lower - rest) / safe, (upper - rest) / safe
    else:
        at_lower, at_upper = (rows.lower[..., None] - rest) / safe, (rows.upper[..., None] - rest) / safe
    positive = safe > 0
    low, high = np.where(positive, at_lower, at_upper), np.where(positive, at_upper, at_lower)
    if flat.any():
        inside = (rest >= lower) & (rest <= upper)
        low = np.where(flat, np.where(inside, -np.inf, np.inf), low)
        high = np.where(flat, np.where(inside, np.inf, -np.inf), high)
    return low, high


def _curves(rows):
    """The arms' boundary curves alpha_i = (n0 + n1 y) / (d0 + d1 y): shape (4, K, 2 n + 2).

    Curve r < n is row r at its lower limit, n + r at its upper limit (n0 infinite for an
    infinite limit: it draws no curve); 2 n is alpha_i = 0 and 2 n + 1 alpha_i = 1.
    """
    K, n = rows.a0.shape
    at_limits = np.array([[limit - rows.b0, -rows.a0, rows.b1, rows.a1]
                          for limit in (rows.lower, rows.upper)])                 # (2, 4, K, n)
    constants = np.broadcast_to(_CONSTANT_CURVES[:, None, :], (4, K, 2))
    return np.concatenate([at_limits.transpose(1, 2, 0, 3).reshape(4, K, 2 * n), constants], axis=2)


def _breakpoints(rows, curves):
    """y where two of the ``curves`` of one arm meet (a row's own two: at its pole), (m,)."""
    n = rows.a0.shape[1]
    n0, n1, d0, d1 = curves
    i, j = _pairs(n)
    with np.errstate(invalid="ignore"):  # an infinite limit's curve: inf or NaN, no root
        A = n1[:, i] * d1[:, j] - n1[:, j] * d1[:, i]
        B = n0[:, i] * d1[:, j] + n1[:, i] * d0[:, j] - n0[:, j] * d1[:, i] - n1[:, j] * d0[:, i]
        C = n0[:, i] * d0[:, j] - n0[:, j] * d0[:, i]
    own = (j == i + n) & (i < n)  # the pole: (L - L') (a1 y + b1) = 0, also for an infinite limit
    B[:, own], C[:, own] = rows.a1, rows.b1
    roots = old._quadratic_roots(A.ravel(), B.ravel(), C.ravel())
    return roots[np.isfinite(roots)]


@functools.lru_cache(maxsize=16)
def _pairs(n):
    """Index pairs i < j of the 2 n + 2 curves of n rows but the constants' (never meet)."""
    i, j = np.triu_indices(2 * n + 2, k=1)
    return i[:-1], j[:-1]


def _candidates(rows, y_bounds):
    """Sorted y (m,) in ``y_bounds`` holding the finite max and min of the feasible set:
    every breakpoint, 0, the bounds, and the roots of the sum equations on each piece."""
    low, high = y_bounds
    curves = _curves(rows)
    points = np.concatenate([_breakpoints(rows, curves), [0.0, low, high]])
    points = np.unique(np.clip(points[np.isfinite(points)], low, high))
    starts, ends = np.append(-np.inf, points), np.append(points, np.inf)
    middle = _piece_maps(starts, ends)[0][:, 0]
    keep = (middle >= low) & (middle <= high)
    lo_index, hi_index, nonempty = _active(rows, middle[keep])
    keys = np.concatenate([lo_index, hi_index])[:, nonempty]
    starts, ends, keys = _runs(starts[keep][nonempty], ends[keep][nonempty], keys)
    K = rows.a0.shape[0]
    curves = np.take_along_axis(curves, np.concatenate([keys[:K], keys[K:]], axis=1)[None], axis=2)
    roots = _sum_roots(curves, np.tile(starts, 2), np.tile(ends, 2))
    return np.unique(np.concatenate([points, roots]))


def _active(rows, middle):
    """Which curve is lo_i and which hi_i on each piece (at a point ``middle`` (m,) inside
    it), each (K, m) indices into :func:`_curves`, and whether every I_i is non-empty (m,)."""
    K, n = rows.a0.shape
    low, high = _row_ends(rows, middle)
    low = np.concatenate([low, np.zeros((K, 1, middle.size))], axis=1)
    high = np.concatenate([high, np.ones((K, 1, middle.size))], axis=1)
    r_low, r_high = np.argmax(low, axis=1), np.argmin(high, axis=1)
    nonempty = (low.max(axis=1) <= high.min(axis=1) + _PINCH).all(axis=0)
    positive = rows.a1[..., None] * middle + rows.b1[..., None] > 0
    sign = lambda r: np.take_along_axis(positive, np.minimum(r, n - 1)[:, None], 1)[:, 0]
    lo_index = np.where(r_low == n, 2 * n, r_low + n * ~sign(r_low))
    hi_index = np.where(r_high == n, 2 * n + 1, r_high + n * sign(r_high))
    return lo_index, hi_index, nonempty


def _runs(starts, ends, keys):
    """Consecutive touching pieces with the same curves ``keys`` (2 K, m) merged."""
    new = np.ones(starts.size, dtype=bool)
    new[1:] = (starts[1:] != ends[:-1]) | np.any(keys[:, 1:] != keys[:, :-1], axis=0)
    first = np.flatnonzero(new)
    last = np.flatnonzero(np.append(new[1:], starts.size > 0))
    return starts[first], ends[last], keys[:, first]


def _sum_roots(curves, starts, ends):
    """Roots y of sum_i alpha_i(y) = 1, alpha_i = N_i / D_i the curves (4, K, m), on the
    pieces (starts, ends) (m,): those inside, (r,).

    With y(t) = (e0 + e1 t) / (1 + f1 t) mapping t in [-1, 1] onto a piece
    (:func:`_piece_maps`), P(t) = (1 + f1 t)^K (sum_i N_i prod_{j != i} D_j - prod_j D_j)
    (y(t)) is a polynomial of degree <= K with the same roots inside the piece (no D_i
    vanishes there). Its coefficients come from its values at K + 1 Chebyshev nodes, its
    roots from the eigenvalues of its companion matrix.
    """
    K = curves.shape[1]
    nodes, inverse = _chebyshev(K)
    e0, e1, f1 = _piece_maps(starts, ends)
    denominator = 1.0 + f1 * nodes
    y = (e0 + e1 * nodes) / denominator                                          # (m, K + 1)
    n0, n1, d0, d1 = curves[..., None]
    N, D = n0 + n1 * y, d0 + d1 * y                                             # (K, m, K + 1)
    ones = np.ones_like(D[:1])
    before = np.cumprod(np.concatenate([ones, D[:-1]]), axis=0)                  # prod_{j < i} D_j
    after = np.cumprod(np.concatenate([ones, D[:0:-1]]), axis=0)[::-1]           # prod_{j > i} D_j
    values = ((N * before * after).sum(axis=0) - before[-1] * D[-1]) * denominator ** K
    t = _real_roots(values @ inverse.T)
    with np.errstate(divide="ignore", invalid="ignore"):
        y = (e0 + e1 * t) / (1.0 + f1 * t)
    inside = (t >= -1.0) & (t <= 1.0) & np.isfinite(y)
    return np.clip(y, starts[:, None], ends[:, None])[inside]


@functools.lru_cache(maxsize=8)
def _chebyshev(K):
    """K + 1 Chebyshev nodes in (-1, 1) and the inverse of their Vandermonde matrix."""
    nodes = np.cos(np.pi * (2 * np.arange(K + 1) + 1) / (2 * K + 2))
    return nodes, np.linalg.inv(np.vander(nodes, K + 1, increasing=True))


def _piece_maps(starts, ends):
    """(e0, e1, f1), each (m, 1), of y(t) = (e0 + e1 t) / (1 + f1 t) taking t in [-1, 1]
    onto each piece (starts, ends) (m,): affine if bounded, y = start + w (1 + t) / (1 - t)
    above the last breakpoint, y = end - w (1 - t) / (1 + t) below the first (w = max(1, |
    the finite end|)). y(0) is a point inside."""
    up, down = np.isinf(ends)[:, None], np.isinf(starts)[:, None]
    start, end = np.where(down, 0.0, starts[:, None]), np.where(up, 0.0, ends[:, None])
    w = np.maximum(1.0, np.abs(start + end))
    e0 = np.where(up, start + w, np.where(down, end - w, 0.5 * (start + end)))
    e1 = np.where(up, w - start, np.where(down, end + w, 0.5 * (end - start)))
    return e0, e1, np.where(up, -1.0, np.where(down, 1.0, 0.0))


def _real_roots(poly):
    """Real parts of the near-real roots t of each polynomial of ``poly`` (m, K + 1),
    increasing powers: (m, K), NaN for the others. A vanishing leading coefficient is
    replaced by 1e-13 of the largest (its root then lies far outside [-1, 1])."""
    m, K = poly.shape[0], poly.shape[1] - 1
    scale = np.abs(poly).max(axis=1)
    lead = poly[:, -1]
    lead = np.where(np.abs(lead) >= 1e-13 * scale, lead, np.where(scale > 0, 1e-13 * scale, 1.0))
    companion = np.zeros((m, K, K))
    companion[:, np.arange(1, K), np.arange(K - 1)] = 1.0
    companion[:, :, -1] = -poly[:, :-1] / lead[:, None]
    roots = np.linalg.eigvals(companion)
    return np.where(np.abs(roots.imag) <= _IMAGINARY, roots.real, np.nan)

"""Optimal load distribution (OLD) over one load-share parameter: paper Sec. 4, eq. (20)-(32),
Alg. 4.1-4.4 (two arms; also a fixed split of K arms).

Each arm carries a share of the required wrench, F_1 = alpha P + eps,
F_2 = (1 - alpha) P - eps (eq. 29). Every joint torque is then

    tau_r = (a0_r + a1_r alpha) u + (b0_r + b1_r alpha),   u = sddot      (eq. 23)

and its limits bound u between g_r(alpha) and f_r(alpha), functions of the
form c + k / (alpha + beta) (eq. 31), or linear in alpha when k = 0. OLD
finds the largest min_r f_r (Alg. 4.3, acceleration) and the smallest
max_r g_r (Alg. 4.4, deceleration) over alpha in [0, 1].

The paper's candidate points are intersections of an increasing and a
decreasing curve. This module takes every pairwise intersection of the 2 n
limit curves (n torque rows: 6 for two 3-joint arms, 12 in the paper's
6-joint case) in [0, 1] plus the ends 0 and 1 as candidates and
evaluates the exact admissible interval [g(alpha), f(alpha)] at each. That is
a superset of the paper's candidates, so it covers what the text glosses over:
a pole (rho_r = a0 + a1 alpha = 0) inside [0, 1], where the constraint becomes
one on alpha alone and f_r and g_r swap (the sign switch of rho in eq. 31);
k = 0; parallel and coincident curves (no or infinitely many roots: they add
no corner); and alphas where g > f (no admissible u), which Alg. 4.3 ignores.
The extreme u over the admissible (alpha, u) region lies at a corner of it,
and every corner is such a candidate, so the result is exact (Theorem 4.2).
Ties (a flat optimum) go to the alpha nearest 0.5, equal sharing.
"""

import functools
from typing import NamedTuple

import numpy as np

#: |rho| below this (N m per unit sddot) counts as a pole: the row bounds alpha, not u.
POLE_TOLERANCE = 1e-12
#: Relative tolerance of g <= f at a candidate (f = g exactly at pinch corners).
FEASIBILITY_TOLERANCE = 1e-9
#: |A| <= this (|B| + |C|): the quadratic where two limit curves meet is linear.
LINEAR_TOLERANCE = 1e-14


class LoadSplitRows(NamedTuple):
    """The torque rows of eq. (23) at one phase-plane point, each shape (n,).

    tau_r = (a0_r + a1_r alpha) u + b0_r + b1_r alpha must lie in [lower_r, upper_r] (N m).
    """

    a0: np.ndarray
    a1: np.ndarray
    b0: np.ndarray
    b1: np.ndarray
    lower: np.ndarray
    upper: np.ndarray


class LoadSplitBounds(NamedTuple):
    """Extreme path accelerations (1/s^2) and the load split alpha that attains each."""

    sddot_min: float
    sddot_max: float
    alpha_min: float
    alpha_max: float


class StageRows(NamedTuple):
    """The torque rows of eq. (21)-(23) at one path point, in (alpha, u, x = sdot^2); each (n,).

    tau_r = (a0_r + a1_r alpha) u + (p0_r + p1_r alpha) x + (q0_r + q1_r alpha)
    must lie in [lower_r, upper_r] (N m).
    """

    a0: np.ndarray
    a1: np.ndarray
    p0: np.ndarray
    p1: np.ndarray
    q0: np.ndarray
    q1: np.ndarray
    lower: np.ndarray
    upper: np.ndarray


class ShareLine(NamedTuple):
    """Load shares along one parameter alpha: share_i = base_i + direction_i alpha, (K,) each.

    Two arms: :data:`TWO_ARMS`, arm 1 carries alpha, arm 2 1 - alpha (eq. 29); a fixed split
    of K arms is :func:`fixed_shares` (direction 0).
    """

    base: np.ndarray
    direction: np.ndarray

    def at(self, alpha):
        """The K shares at ``alpha`` (scalar), or at each of ``alpha`` (m,): (m, K)."""
        alpha = np.asarray(alpha, dtype=float)
        return self.base + np.multiply.outer(alpha, self.direction)


#: Arm 1 carries alpha P + eps_1, arm 2 (1 - alpha) P + eps_2 (eq. 29).
TWO_ARMS = ShareLine(np.array([0.0, 1.0]), np.array([1.0, -1.0]))


def fixed_shares(shares):
    """The :class:`ShareLine` of a fixed split ``shares`` (K,) (any alpha gives them)."""
    shares = np.asarray(shares, dtype=float)
    return ShareLine(shares, np.zeros_like(shares))


def stage_rows(coefficients, internal_wrenches, torque_limits, shares=TWO_ARMS):
    """:class:`StageRows` of eq. (21) with rigid contact: arm i carries share_i(alpha) P + eps_i.

    Args:
        coefficients: :class:`~cmms_drake.dynamics.DynamicsCoefficients` of one point, or a
            :class:`~cmms_drake.dynamics.CoefficientSeries` of m (the rows then have shape (m, n)).
        internal_wrenches: eps_i of eq. (29), shape (K, 6) [m; f] in the world, summing to 0.
        torque_limits: shape (n,), N m (symmetric; inf where unbounded).
        shares: the :class:`ShareLine` (default: two arms, alpha for arm 1).

    Rows are the joints of arm 1, then arm 2, ...
    """
    c = coefficients
    parts = []
    for J, rows, eps, base, direction in zip(c.J, c.slices, np.asarray(internal_wrenches), shares.base,
                                             shares.direction):
        # J_i^T H, J_i^T c_v, J_i^T c_g, J_i^T eps_i: (..., n_i)
        K, Yv, Yg, E = (np.einsum("...fj,...f->...j", J, w) for w in (c.H, c.c_v, c.c_g, eps))
        parts.append((c.a[..., rows] + base * K, direction * K, c.b[..., rows] + base * Yv, direction * Yv,
                      c.g[..., rows] + E + base * Yg, direction * Yg))
    limits = np.asarray(torque_limits, dtype=float).ravel()
    terms = [np.concatenate(kind, axis=-1) for kind in zip(*parts)]
    upper = np.broadcast_to(limits, terms[0].shape).copy()  # writable, as the compiled kernels take them
    return StageRows(*terms, lower=-upper, upper=upper)


def sheared(rows, delta):
    """The rows of the next gridpoint seen from a stage: its sdot^2 is x + 2 delta u, its sddot u."""
    return rows._replace(a0=rows.a0 + 2.0 * delta * rows.p0, a1=rows.a1 + 2.0 * delta * rows.p1)


def stacked(*rows):
    """One :class:`StageRows` holding all rows of ``rows`` (sharing alpha; along the last axis)."""
    return StageRows(*(np.concatenate(parts, axis=-1) for parts in zip(*rows)))


def at_speed(rows, x):
    """:class:`LoadSplitRows` in u at sdot^2 = ``x``."""
    return LoadSplitRows(rows.a0, rows.a1, rows.p0 * x + rows.q0, rows.p1 * x + rows.q1,
                         rows.lower, rows.upper)


def on_line(rows, delta, k):
    """:class:`LoadSplitRows` in x on the line x + 2 delta u = k (u eliminated; delta > 0)."""
    h = 0.5 / delta
    return LoadSplitRows(rows.p0 - h * rows.a0, rows.p1 - h * rows.a1,
                         rows.q0 + h * k * rows.a0, rows.q1 + h * k * rows.a1, rows.lower, rows.upper)


def bounded(rows, lower, upper):
    """``rows`` and one more, lower <= y <= upper, on the rows' variable y itself."""
    return LoadSplitRows(np.append(rows.a0, 1.0), np.append(rows.a1, 0.0), np.append(rows.b0, 0.0),
                         np.append(rows.b1, 0.0), np.append(rows.lower, lower),
                         np.append(rows.upper, upper))


def load_split_rows(coefficients, sdot, internal_wrenches, torque_limits, shares=TWO_ARMS):
    """:class:`LoadSplitRows` (eq. 23) in u at the phase-plane point (s, sdot)."""
    return at_speed(stage_rows(coefficients, internal_wrenches, torque_limits, shares), sdot ** 2)


def limit_curves(rows, alphas):
    """f_r(alpha) and g_r(alpha) of eq. (31) on ``alphas`` (m,); each shape (n, m).

    Where rho_r = 0 the row bounds no u: f_r = +inf and g_r = -inf if its
    torque b0 + b1 alpha is within limits, else f_r = -inf and g_r = +inf.
    """
    alphas = np.asarray(alphas, dtype=float)
    rho = rows.a0[:, None] + rows.a1[:, None] * alphas
    bias = rows.b0[:, None] + rows.b1[:, None] * alphas
    pole = np.abs(rho) <= POLE_TOLERANCE
    has_pole = pole.any()
    if has_pole:
        rho = np.where(pole, 1.0, rho)
    at_lower = (rows.lower[:, None] - bias) / rho
    at_upper = (rows.upper[:, None] - bias) / rho
    positive = rho > 0
    f = np.where(positive, at_upper, at_lower)
    g = np.where(positive, at_lower, at_upper)
    if has_pole:
        # Within the limits to the same relative tolerance as the candidates' g <= f test:
        # rows with no u term (a joint velocity limit, |q'|^2 x <= v^2) sit exactly at their
        # bound on the maximum-velocity curve.
        slack = FEASIBILITY_TOLERANCE * np.maximum(1.0, np.abs(np.where(np.isfinite(rows.upper), rows.upper, 0.0)))
        inside = (bias >= rows.lower[:, None] - slack[:, None]) & (bias <= rows.upper[:, None] + slack[:, None])
        f = np.where(pole, np.where(inside, np.inf, -np.inf), f)
        g = np.where(pole, np.where(inside, -np.inf, np.inf), g)
    return f, g


def acceleration_curves(rows, alphas):
    """The minimum acceleration curve f(alpha) = min_r f_r and the maximum g(alpha) = max_r g_r (eq. 30)."""
    f, g = limit_curves(rows, alphas)
    return f.min(axis=0), g.max(axis=0)


def candidate_alphas(rows, alpha_range=(0.0, 1.0)):
    """All alpha in ``alpha_range`` where two limit curves meet, plus its ends and 0.5 if inside.

    Sorted, shape (m,). 0.5 is not a corner; it lets a flat optimum settle on
    equal sharing. A range of one point (a fixed split) gives that point alone.
    """
    low, high = alpha_range
    if low == high:
        return np.array([float(low)])
    # Curve k of row k % n: u = (n0 + n1 a) / (d0 + d1 a) at the upper (k < n) or lower limit.
    n0 = np.concatenate([rows.upper - rows.b0, rows.lower - rows.b0])
    n1 = -np.concatenate([rows.b1, rows.b1])
    d0, d1 = np.concatenate([rows.a0, rows.a0]), np.concatenate([rows.a1, rows.a1])
    i, j = _pairs(rows.a0.size)
    finite = np.isfinite(n0)  # an infinite limit draws no curve
    if not finite.all():
        keep = finite[i] & finite[j]
        i, j = i[keep], j[keep]
        n0 = np.where(finite, n0, 0.0)
    # (n0_i + n1_i a)(d0_j + d1_j a) = (n0_j + n1_j a)(d0_i + d1_i a): A a^2 + B a + C = 0.
    A = n1[i] * d1[j] - n1[j] * d1[i]
    B = n0[i] * d1[j] + n1[i] * d0[j] - n0[j] * d1[i] - n1[j] * d0[i]
    C = n0[i] * d0[j] - n0[j] * d0[i]
    roots = np.concatenate([_quadratic_roots(A, B, C), [low, 0.5, high]])
    roots = roots[(roots >= low - 1e-12) & (roots <= high + 1e-12)]  # NaN fails both
    roots.sort()
    return np.clip(roots, low, high)


@functools.lru_cache(maxsize=64)
def _pairs(n):
    """Index pairs i < j of the 2 n curves of n rows, without a row's own two curves (they
    never meet); cached, as the row count repeats along a path."""
    i, j = np.triu_indices(2 * n, k=1)
    keep = j != i + n
    return i[keep], j[keep]


def _quadratic_roots(A, B, C):
    """Real roots of A a^2 + B a + C (vectorized; NaN where none). Shape (2 * len(A),).

    Where A vanishes against B and C the one root -C / B comes out twice.
    """
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):  # (B * B past floating point: inf and C / q)
        root = np.sqrt(B * B - 4.0 * A * C)  # NaN where the roots are complex
        q = -0.5 * (B + np.copysign(root, B))
        linear = np.abs(A) <= LINEAR_TOLERANCE * (np.abs(B) + np.abs(C))
        return np.concatenate([np.where(linear, -C / B, q / A), C / q])


def fixed_split_interval(rows, alpha):
    """[g(alpha), f(alpha)] at one alpha (eq. 24); empty when g > f."""
    f, g = acceleration_curves(rows, [alpha])
    return float(g[0]), float(f[0])


def optimal_load_distribution(rows, alpha_range=(0.0, 1.0)):
    """OLD extreme values of the rows' variable over alpha in ``alpha_range`` (Alg. 4.3, 4.4, exact).

    The variable is u = sddot for rows at a phase-plane point; planners also
    pass rows in x = sdot^2 (see :func:`on_line`).

    Returns:
        :class:`LoadSplitBounds`, or None if no alpha admits any value.
    """
    rows = _without_constant_rows(rows)
    if rows is None:
        return None
    alphas = candidate_alphas(rows, alpha_range)
    f, g = acceleration_curves(rows, alphas)
    scale = np.maximum(1.0, np.maximum(np.abs(np.where(np.isfinite(f), f, 0.0)),
                                       np.abs(np.where(np.isfinite(g), g, 0.0))))
    feasible = g <= f + FEASIBILITY_TOLERANCE * scale
    if not feasible.any():
        return None
    alphas, f, g = alphas[feasible], f[feasible], g[feasible]
    i_max = _best(alphas, f, np.max(f))
    i_min = _best(alphas, -g, -np.min(g))
    return LoadSplitBounds(float(g[i_min]), float(f[i_max]), float(alphas[i_min]), float(alphas[i_max]))


def _without_constant_rows(rows):
    """``rows`` without those that bound neither the variable nor alpha (a0 = a1 = b1 = 0: a joint
    speed limit at a fixed sdot^2), or None if one of them is violated (to the candidates'
    tolerance). They add no corner, only candidates to test."""
    constant = (rows.a0 == 0.0) & (rows.a1 == 0.0) & (rows.b1 == 0.0)
    if not constant.any():
        return rows
    b0, lower, upper = rows.b0[constant], rows.lower[constant], rows.upper[constant]
    slack = FEASIBILITY_TOLERANCE * np.maximum(1.0, np.abs(np.where(np.isfinite(upper), upper, 0.0)))
    if np.any((b0 < lower - slack) | (b0 > upper + slack)):
        return None
    return LoadSplitRows(*(part[~constant] for part in rows))


def _best(alphas, values, best):
    """Index of the alpha nearest 0.5 among those whose value ties with ``best``."""
    tie = values >= best - FEASIBILITY_TOLERANCE * max(1.0, abs(best)) if np.isfinite(best) \
        else values == best
    return int(np.flatnonzero(tie)[np.argmin(np.abs(alphas[tie] - 0.5))])


def alpha_interval(rows, value, alpha_range=(0.0, 1.0)):
    """The alphas in ``alpha_range`` that admit the variable's ``value``: (low, high) or None.

    With the variable fixed each row of eq. (23) is linear in alpha, so the
    admissible alphas are an interval (the exact test of a chosen sddot).
    """
    slope = rows.a1 * value + rows.b1
    rest = rows.a0 * value + rows.b0
    low, high = float(alpha_range[0]), float(alpha_range[1])
    flat = np.abs(slope) <= POLE_TOLERANCE
    tolerance = FEASIBILITY_TOLERANCE * np.maximum(1.0, np.abs(rows.upper))
    if np.any(flat & ((rest < rows.lower - tolerance) | (rest > rows.upper + tolerance))):
        return None
    safe = np.where(flat, 1.0, slope)
    ends = np.sort(np.stack([(rows.lower - rest) / safe, (rows.upper - rest) / safe]), axis=0)
    low = max(low, float(np.max(np.where(flat, -np.inf, ends[0] - tolerance / np.abs(safe)))))
    high = min(high, float(np.min(np.where(flat, np.inf, ends[1] + tolerance / np.abs(safe)))))
    return (low, high) if low <= high else None


def binding_rows(rows, alphas=None):
    """(upper_row, lower_row) that most nearly conflict: where max_r g_r - min_r f_r is least."""
    alphas = candidate_alphas(rows) if alphas is None else np.asarray(alphas)
    f, g = limit_curves(rows, alphas)
    k = int(np.argmin(g.max(axis=0) - f.min(axis=0)))
    return int(np.argmin(f[:, k])), int(np.argmax(g[:, k])), float(alphas[k])

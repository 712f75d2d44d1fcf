"""LPP's admissible set in (sddot, sdot^2) without an LP solver: Farkas' lemma over circuits.

At a path point the LP of eq. (10)-(13) with rigid contact and no given load split keeps the
wrenches F = (F_1 .. F_K) as variables beside u = sddot and x = sdot^2. Eq. (6) with B_i = I
fixes their sum, sum_i F_i = P(u, x) = H u + c_v x + c_g, so F_i = P / K + z_i with z_K =
-(z_1 + ... + z_{K-1}) and z free (the internal wrenches). Substituted into eq. (5) and (8),
every torque row (13) and internal-force row (12) becomes a slab

    lower_j <= c_j + alpha_j u + beta_j x + G_j z <= upper_j            (m rows, z in R^d).

By Farkas' lemma some z exists exactly where, for every lambda with lambda^T G = 0,

    sum_j min(lambda_j lower_j, lambda_j upper_j) <= lambda^T (c + alpha u + beta x)
        <= sum_j max(lambda_j lower_j, lambda_j upper_j),

and the lambda it suffices to take are the circuits of G: the minimal linearly dependent sets of
its rows (elementary vectors). With rank G = r each circuit is the one null vector of some r + 1
rows of rank r, and its entries are their signed r x r minors (Cramer's rule). Each circuit
gives two half-planes in (u, x); with the joints' velocity and acceleration rows (which have no
z) they cut out the point's exact admissible polygon (:mod:`cmms_drake.polygons`). The same
circuits give the least torque ratio of a motion (:func:`torque_ratios`) in closed form.

A rigid grasp carries any wrench; soft contact (point forces) and a given load split leave
(u, x) rows that hold with equality, which stay with the LP (:mod:`cmms_drake.lpp`).
"""

import functools
import itertools
import math
from typing import NamedTuple

import numpy as np
from numba import njit

from cmms_drake import work_arrays
from cmms_drake.errors import CmmsError, check_indices, plain, real_array
from cmms_drake.kinematic_limits import kinematic_rows

#: Singular values of G below this share of its largest are taken as zero (its rank).
RANK_TOLERANCE = 1e-10
#: A set of r + 1 unit rows whose minors are all below this has rank < r: not a circuit.
MINOR_TOLERANCE = 1e-12
#: Beyond this many circuits per point the LP answers instead (their count is C(rows, r + 1)).
MAX_CIRCUITS = 5000
#: Circuits whose sums :func:`_circuit_terms` makes before writing them out together: their sums
#: of a point are 32 float64 in a row of its output, four cache lines, where one circuit's fill an
#: eighth of one (20% of its time for the UR5 pair's 792 circuits).
_BLOCK = 32
#: A circuit needs its internal-force rows alone (no torque) to hold to this share of their scale.
FEASIBILITY_TOLERANCE = 1e-9


class SlabRows(NamedTuple):
    """The slab rows at m points: lower <= offset + u_coef u + x_coef x + G z <= upper.

    Attributes:
        offset, u_coef, x_coef: shape (m, rows), N m (torque rows) or N, N m (internal rows).
        G: shape (m, rows, r), the rows' coefficients of z in a basis of G's row space.
        lower, upper: shape (rows,) (torque rows: -+ the limit, symmetric; internal rows: eq. 8's bounds).
        torque: shape (rows,), the joint of each torque row (index in the stacked joint
            vector), -1 for an internal-force row.
    """

    offset: np.ndarray
    u_coef: np.ndarray
    x_coef: np.ndarray
    G: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    torque: np.ndarray


class Circuits(NamedTuple):
    """The circuits of G at m points and what each makes of the rows.

    Attributes:
        support: (C, r + 1) row indices of each circuit.
        complete: (m,) False at points where G itself has rank < r: their circuits are smaller
            sets, which the LP must stand in for.
        offset, u_coef, x_coef: (m, C) lambda^T of the rows' offsets and coefficients, lambda
            being the circuit's null vector (:meth:`weights`).
        per_ratio: (m, C) sum |lambda_j| tau_j^+ over its torque rows.
        low, high: (m, C) sum min and max of lambda_j lower_j, lambda_j upper_j over its other rows.
        minors, index, scale: what :meth:`weights` computes lambda from: the rank-r minors of
            the scaled rows (m, T), each circuit's minors without each member (C, r + 1) and
            the rows' scale factors (m, rows).
    """

    support: np.ndarray
    complete: np.ndarray
    offset: np.ndarray
    u_coef: np.ndarray
    x_coef: np.ndarray
    per_ratio: np.ndarray
    low: np.ndarray
    high: np.ndarray
    minors: np.ndarray
    index: np.ndarray
    scale: np.ndarray

    def weights(self, points, chosen):
        """The null vectors lambda (lambda^T G_S = 0) of circuits ``chosen`` at ``points``
        (index arrays that broadcast to a shape S): shape S + (r + 1,), all zero where the rows
        have rank < r. Cramer's rule, normalized to max-norm 1 on the scaled rows, then scaled
        back: the weights the sums were made with."""
        points, chosen = np.broadcast_arrays(points, chosen)
        signs = np.where(np.arange(self.index.shape[1]) % 2 == 0, 1.0, -1.0)
        values = signs * self.minors[points[..., None], self.index[chosen]]
        largest = np.abs(values).max(axis=-1, keepdims=True)
        unit = np.divide(values, largest, out=np.zeros_like(values), where=largest > MINOR_TOLERANCE)
        return unit * self.scale[points[..., None], self.support[chosen]]


def slab_rows(coefficients, torque_limits, internal_bounds=None):
    """The slab rows of the torques (13) and internal forces (12) at the points of ``coefficients``.

    Args:
        coefficients: a :class:`~cmms_drake.dynamics.CoefficientSeries` of m points (rigid contact).
        torque_limits: shape (n,), N m; joints with an infinite limit give no row.
        internal_bounds: None, or (lower, upper) of Lambda_i F_i, each (K, 6); rows with a
            finite bound enter.

    Returns:
        :class:`SlabRows`, with G in coordinates of the span of its columns (rank r).
    """
    rows = wrench_rows(coefficients, torque_limits, internal_bounds)
    return rows._replace(G=_row_space(rows.G))


def wrench_rows(coefficients, torque_limits, internal_bounds=None):
    """The slab rows of :func:`slab_rows` with G in the internal wrenches z = (z_1 .. z_{K-1})
    themselves (F_i = P / K + z_i, z_K = -sum z_i): G (m, rows, 6 (K - 1))."""
    c = coefficients
    K = len(c.slices)
    limits = np.asarray(torque_limits, dtype=float)
    torque = np.flatnonzero(np.isfinite(limits))
    # each row weighs one arm's wrench F_i (eq. 5: a joint's column of J_i^T; eq. 12: a row of Lambda)
    weights = np.concatenate([J.transpose(0, 2, 1) for J in c.J], axis=1)[:, torque]  # (m, rows, 6)
    arms = np.repeat(np.arange(K), [part.stop - part.start for part in c.slices])[torque]
    lower, upper, joints = -limits[torque], limits[torque], torque
    if internal_bounds is not None:
        low, high = (np.asarray(x, dtype=float).ravel() for x in internal_bounds)
        keep = np.flatnonzero(np.isfinite(low) | np.isfinite(high))
        weights = np.concatenate([weights, c.path_frame[:, keep % 6]], axis=1)
        arms = np.concatenate([arms, keep // 6])
        lower, upper, joints = (np.concatenate(parts) for parts in (
            (lower, low[keep]), (upper, high[keep]), (joints, np.full(keep.size, -1))))
    offset, u_coef, x_coef, G = _slab_terms(np.ascontiguousarray(weights), arms, K, *(
        np.ascontiguousarray(values) for values in (c.a[:, torque], c.b[:, torque], c.g[:, torque], c.H, c.c_v, c.c_g)))
    return SlabRows(offset, u_coef, x_coef, G, lower, upper, joints)


@njit(cache=True)
def _slab_terms(weights, arms, num_arms, a, b, g, H, c_v, c_g):
    """offset, u_coef, x_coef (m, rows) and G (m, rows, 6 (K - 1)) of the rows that weigh arm
    ``arms[r]``'s wrench by ``weights`` (m, rows, 6), K = ``num_arms``; the first a.shape[1]
    rows (the torques) add the arm terms a u + b x + g (each (m, that many)) of eq. (5).

    With F_i = P / K + z_i (eq. 6, B_i = I) and P = H u + c_v x + c_g, a row's P part is its
    weights / K, and its z part its weights in arm i's block of z, or minus them in every block
    for the last arm (z_K = -sum z_i)."""
    m, rows, torques = weights.shape[0], weights.shape[1], a.shape[1]
    offset, u_coef, x_coef = np.empty((m, rows)), np.empty((m, rows)), np.empty((m, rows))
    G = np.zeros((m, rows, 6 * (num_arms - 1)))
    for point in range(m):
        for r in range(rows):
            su, sx, s0 = _dot_shares(weights[point, r], num_arms, H[point], c_v[point], c_g[point])
            if r < torques:
                su, sx, s0 = a[point, r] + su, b[point, r] + sx, g[point, r] + s0
            u_coef[point, r], x_coef[point, r], offset[point, r] = su, sx, s0
            last = arms[r] == num_arms - 1
            for block in range(num_arms - 1):
                if last or block == arms[r]:
                    for k in range(6):
                        G[point, r, 6 * block + k] = -weights[point, r, k] if last else weights[point, r, k]
    return offset, u_coef, x_coef, G


@njit(cache=True)
def _dot_shares(weights, num_arms, H, c_v, c_g):
    """(weights / K) . H, . c_v and . c_g over the six wrench components, each summed as
    numpy's einsum sums six terms (the even and the odd ones apart, then the two), so that the
    rows equal the einsums they stand for to the last bit."""
    even_u = even_x = even_0 = odd_u = odd_x = odd_0 = 0.0
    for k in range(0, 6, 2):
        share, next_share = weights[k] / num_arms, weights[k + 1] / num_arms
        even_u, odd_u = even_u + share * H[k], odd_u + next_share * H[k + 1]
        even_x, odd_x = even_x + share * c_v[k], odd_x + next_share * c_v[k + 1]
        even_0, odd_0 = even_0 + share * c_g[k], odd_0 + next_share * c_g[k + 1]
    return even_u + odd_u, even_x + odd_x, even_0 + odd_0


@functools.lru_cache(maxsize=None)
def _internal_basis(K):
    """N (6 K, 6 (K - 1)): F_i = z_i for i < K and F_K = -sum z_i, the wrenches that sum to 0."""
    basis = np.zeros((6 * K, 6 * (K - 1)))
    basis[:6 * (K - 1)] = np.eye(6 * (K - 1))
    basis[6 * (K - 1):] = -np.tile(np.eye(6), K - 1)
    basis.setflags(write=False)
    return basis


def _row_space(G):
    """G (m, rows, d) in coordinates of the span of its columns over all points: (m, rows, r);
    G itself where that span is all d dimensions (its circuits and their minors are the same, up
    to sign, in any basis). (Where a point's own span is smaller, its circuits are incomplete:
    see :class:`Circuits`.)"""
    if G.shape[2] == 0:
        return G
    flat = G.reshape(-1, G.shape[2])
    _, S, Vt = np.linalg.svd(flat, full_matrices=False)
    rank = int((S > RANK_TOLERANCE * max(S[0], 1e-300)).sum())
    if rank == G.shape[2]:
        return G
    return (flat @ Vt[:rank].T).reshape(G.shape[0], G.shape[1], rank)  # (one product, not m small ones: half the time)


@functools.lru_cache(maxsize=None)
def _subsets(rows, rank):
    """The (rank + 1)-subsets of ``rows`` (C, rank + 1) and, for each circuit and member k, the
    index of its minor without k among the rank-subsets (C, rank + 1); and the tables of
    :func:`_minors`: every subset of size 0 .. rank (T, rank; -1 padded; by size, then
    lexicographic), each one's subsets without each member (T, rank) and where each size starts."""
    levels = [list(itertools.combinations(range(rows), k)) for k in range(rank + 2)]
    where = [{subset: i for i, subset in enumerate(level)} for level in levels]
    circuits = np.array(levels[rank + 1], dtype=int).reshape(-1, rank + 1)
    index = np.array([[where[rank][c[:k] + c[k + 1:]] for k in range(rank + 1)] for c in levels[rank + 1]],
                     dtype=int).reshape(-1, rank + 1)
    starts = np.cumsum([0] + [len(level) for level in levels[:rank + 1]])
    members, drops = np.full((starts[-1], max(rank, 1)), -1), np.full((starts[-1], max(rank, 1)), -1)
    for k, level in enumerate(levels[:rank + 1]):
        for i, subset in enumerate(level):
            members[starts[k] + i, :k] = subset
            drops[starts[k] + i, :k] = [starts[k - 1] + where[k - 1][subset[:p] + subset[p + 1:]] for p in range(k)]
    return circuits, index, members, drops, starts


@njit(cache=True)
def _minors(G, members, drops, starts, minors):
    """Every minor of G's first k columns and k of its rows, k = 0 .. r, for each of m points, by
    Laplace expansion along column k - 1 (about C(rows, k) k products a size), G given as
    (rows, r, m): written into ``minors`` (T, m), in the order of the tables of :func:`_subsets`
    (the points innermost, where the loops vectorize)."""
    rank, m = G.shape[1], G.shape[2]
    minors[0] = 1.0
    for k in range(1, rank + 1):
        for t in range(starts[k], starts[k + 1]):
            total = minors[t]
            total[:] = 0.0
            for p in range(k):
                sign = 1.0 if (p + k - 1) % 2 == 0 else -1.0
                column, lower = G[members[t, p], k - 1], minors[drops[t, p]]
                for point in range(m):
                    total[point] += sign * column[point] * lower[point]
    return minors


def circuit_count(rows):
    """How many (r + 1)-subsets of the rows :func:`circuits` examines (r: G's columns, at most
    its rows)."""
    return math.comb(rows.G.shape[1], min(rows.G.shape[1], rows.G.shape[2]) + 1)


def circuits(rows):
    """The :class:`Circuits` of the slab rows' G (their minors on rows scaled to unit G norm)."""
    support, index, scale, by_row, minors, complete = _scaled_minors(rows)
    sums = _circuit_terms(minors, index, support, *by_row, rows.lower, rows.upper, rows.torque,
                          work_arrays.empty((6, minors.shape[1], index.shape[0])),
                          work_arrays.empty((_BLOCK, 6, minors.shape[1])))
    return Circuits(support, complete, *sums, minors.T, index, scale)


def _scaled_minors(rows):
    """What the circuits of the slab rows are made from: their supports and minors' indices
    (:func:`_subsets`), the rows' unit scale (m, rows), the scale, offset, u_coef and x_coef
    with the points last (:func:`_point_last`), the rank-r minors (T_r, m) of the scaled rows
    and whether each point's G has rank r (m,) (rows == r: the one minor, det G)."""
    m, count, rank = rows.G.shape
    support, index, members, drops, starts = _subsets(count, rank)
    scale, unit_G, *by_row = _point_last(*(np.ascontiguousarray(values) for values in (
        rows.G, rows.offset, rows.u_coef, rows.x_coef)))
    minors = _minors(unit_G, members, drops, starts, work_arrays.empty((members.shape[0], m)))[starts[rank]:]
    return support, index, scale, by_row, minors, np.abs(minors).max(axis=0) > MINOR_TOLERANCE


@njit(cache=True)
def _point_last(G, offset, u_coef, x_coef):
    """The factors (m, rows) that scale each row's G part (m, rows, r) to norm 1 (1 for rows
    without one), and with the points last, where :func:`_minors` and :func:`_circuit_terms`
    vectorize: the scaled G (rows, r, m) and the factors, offset, u_coef and x_coef (rows, m)
    (norms summed as numpy's: in order over r)."""
    m, rows, rank = G.shape
    scale, unit_G = np.empty((m, rows)), np.empty((rows, rank, m))
    out = (np.empty((rows, m)), np.empty((rows, m)), np.empty((rows, m)), np.empty((rows, m)))
    for point in range(m):
        for r in range(rows):
            total = 0.0
            for k in range(rank):
                total += G[point, r, k] * G[point, r, k]
            norm = np.sqrt(total)
            factor = 1.0 / norm if norm > 0.0 else 1.0
            scale[point, r] = factor
            for k in range(rank):
                unit_G[r, k, point] = G[point, r, k] * factor
            out[0][r, point], out[1][r, point] = factor, offset[point, r]
            out[2][r, point], out[3][r, point] = u_coef[point, r], x_coef[point, r]
    return scale, unit_G, out[0], out[1], out[2], out[3]


@njit(cache=True)
def _circuit_terms(minors, index, support, scale, offset, u_coef, x_coef, lower, upper, torque, sums, block):
    """The six sums of :class:`Circuits`, written into ``sums`` (6, m, C) and returned, each
    circuit's lambda taken from the minors (T_r, m) as :meth:`Circuits.weights` takes it (and not
    kept: the planner needs the sums alone); the rows' scale, offset, u_coef and x_coef given as
    (rows, m). A circuit's sums are made for all points at once, the points innermost, where the
    loops vectorize (each point's sums in the same order as point by point), and written out
    from ``block`` (B, 6, m) B circuits at a time."""
    m, C, size, B = minors.shape[1], index.shape[0], index.shape[1], block.shape[0]
    values, largest = np.empty((size, m)), np.empty(m)
    for first in range(0, C, B):
        count = min(B, C - first)
        for j in range(count):
            _circuit_sums(first + j, minors, index, support, scale, offset, u_coef, x_coef, lower, upper, torque,
                          values, largest, block[j])
        for sum_ in range(6):  # (B sums in a row of ``sums``; one circuit's would each touch a cache line)
            for point in range(m):
                for j in range(count):
                    sums[sum_, point, first + j] = block[j, sum_, point]
    return sums


@njit(cache=True)
def _circuit_sums(c, minors, index, support, scale, offset, u_coef, x_coef, lower, upper, torque, values, largest,
                  circuit):
    """Circuit c's six sums at every point into ``circuit`` (6, m) (:func:`_circuit_terms`;
    ``values`` (r + 1, m) and ``largest`` (m,) are work space)."""
    m, size = minors.shape[1], index.shape[1]
    largest[:] = 0.0
    for k in range(size):
        sign, minor = (1.0 if k % 2 == 0 else -1.0), minors[index[c, k]]
        for point in range(m):
            value = sign * minor[point]
            values[k, point] = value
            largest[point] = max(largest[point], abs(value))
    circuit[:] = 0.0
    for k in range(size):
        row = support[c, k]
        joint, low, high = torque[row] >= 0, lower[row], upper[row]
        for point in range(m):
            if largest[point] <= MINOR_TOLERANCE:
                continue  # (rank < r: no circuit, its sums 0)
            w = values[k, point] / largest[point] * scale[row, point]
            circuit[0, point] += w * offset[row, point]
            circuit[1, point] += w * u_coef[row, point]
            circuit[2, point] += w * x_coef[row, point]
            if joint:
                circuit[3, point] += abs(w) * high
            elif w != 0.0:
                circuit[4, point] += min(w * low, w * high)
                circuit[5, point] += max(w * low, w * high)


@njit(cache=True)
def _circuit_ratios(minors, index, support, scale, offset, u_coef, x_coef, lower, upper, torque, x, u):
    """:func:`_ratios` of the circuits :func:`_circuit_terms` would make, at one motion x, u
    (m,) a point, each circuit's sums made and asked in turn and not kept: (ratio, best) (m,)."""
    m, C, size = minors.shape[1], index.shape[0], index.shape[1]
    largest_rho, best = np.full(m, -np.inf), np.zeros(m, dtype=np.int64)
    values, largest, circuit = np.empty((size, m)), np.empty(m), np.empty((6, m))
    for c in range(C):
        _circuit_sums(c, minors, index, support, scale, offset, u_coef, x_coef, lower, upper, torque, values, largest,
                      circuit)
        for point in range(m):
            rho = _rho(circuit[0, point], circuit[1, point], circuit[2, point], circuit[3, point], circuit[4, point],
                       circuit[5, point], x[point], u[point])
            if rho > largest_rho[point]:
                largest_rho[point], best[point] = rho, c
    ratio = np.empty(m)
    for point in range(m):
        ratio[point] = max(largest_rho[point], 0.0)
    return ratio, best


def take_rows(rows, index):
    """The :class:`SlabRows` of m points at the points ``index`` (k,) (repeats allowed; ``index``
    0 .. m - 1 in order gives them as they are, uncopied)."""
    if _in_order(index, rows.offset.shape[0]):
        return rows
    return rows._replace(**{name: getattr(rows, name)[index] for name in ("offset", "u_coef", "x_coef", "G")})


def _in_order(index, m):
    """Whether ``index`` is 0 .. m - 1 in order."""
    return index.size == m and np.array_equal(index, np.arange(m))


def half_planes(rows, found, kinematic=None):
    """The admissible set at each point as half-planes a u + b x <= c: shape (m, H, 3).

    Args:
        rows, found: :class:`SlabRows` and their :class:`Circuits`.
        kinematic: None, or more half-planes (m, H', 3) (:func:`kinematic_planes`).

    Half-planes that bound nothing (an infinite side) are 0 u + 0 x <= 1.
    """
    m, C = found.offset.shape
    extra = np.zeros((m, 0, 3)) if kinematic is None else np.ascontiguousarray(kinematic, dtype=float)
    planes = work_arrays.empty((m, 2 * C + extra.shape[1], 3))
    _fill_planes(*(np.ascontiguousarray(values) for values in (
        found.offset, found.u_coef, found.x_coef, found.per_ratio, found.low, found.high)), extra, planes)
    return planes


@njit(cache=True)
def _fill_planes(offset, u_coef, x_coef, per_ratio, low, high, extra, planes):
    """planes (m, 2 C + H', 3): each circuit's upper side (its C planes first), then its lower
    side, then the ``extra`` (m, H', 3); a plane with a non-finite c is 0 u + 0 x <= 1."""
    m, C = offset.shape
    for point in range(m):
        for c in range(C):
            _set_plane(planes, point, c, u_coef[point, c], x_coef[point, c],
                       per_ratio[point, c] + high[point, c] - offset[point, c])
            _set_plane(planes, point, C + c, -u_coef[point, c], -x_coef[point, c],
                       per_ratio[point, c] - low[point, c] + offset[point, c])
        for k in range(extra.shape[1]):
            _set_plane(planes, point, 2 * C + k, extra[point, k, 0], extra[point, k, 1], extra[point, k, 2])


@njit(cache=True)
def _set_plane(planes, point, k, a, b, c):
    """planes[point, k] = (a, b, c), or (0, 0, 1) if c is not finite (a side that bounds nothing)."""
    if np.isfinite(c):
        planes[point, k, 0], planes[point, k, 1], planes[point, k, 2] = a, b, c
    else:
        planes[point, k, 0], planes[point, k, 1], planes[point, k, 2] = 0.0, 0.0, 1.0


def kinematic_planes(coefficients, limits):
    """The joints' velocity and acceleration rows (:func:`~cmms_drake.kinematic_limits.kinematic_rows`)
    at each point as half-planes, shape (m, H, 3) (an open side is a plane with c = inf), or None
    if no joint has such a limit."""
    if not limits.bounded:
        return None
    rows = kinematic_rows(coefficients, limits)
    return np.concatenate([np.stack([rows.a0, rows.p0, rows.upper], axis=2),
                           np.stack([-rows.a0, -rows.p0, -rows.lower], axis=2)], axis=1)


class InternalCircuits(NamedTuple):
    """The circuits of the internal-force rows (12) alone, in the path frame's coordinates.

    Row (arm i, component j) bounds component j of Lambda F_i (eq. 8), Lambda the same path frame
    for every arm: in those coordinates the rows' G (the z of F_i = P / K + z_i) is one constant
    matrix, so one set of circuits serves every point. A circuit's value at a point is
    ``weights`` . (Lambda P), P the wrench the object needs (eq. 6).

    Attributes:
        weights: (C, 6) on Lambda P's components (f_t, f_n, f_b, m_t, m_n, m_b).
        low, high: (C,) what the circuit's rows allow of its value, N or N m.
    """

    weights: np.ndarray
    low: np.ndarray
    high: np.ndarray


def internal_circuits(K, internal_bounds):
    """The :class:`InternalCircuits` of K arms' internal-force bounds (lower, upper), each (K, 6)
    (infinite entries bound nothing), or None beyond :data:`MAX_CIRCUITS`."""
    low, high = (np.asarray(x, dtype=float).ravel() for x in internal_bounds)
    keep = np.flatnonzero(np.isfinite(low) | np.isfinite(high))
    if not keep.size:  # no finite bound: nothing to hold
        return InternalCircuits(np.zeros((0, 6)), np.zeros(0), np.zeros(0))
    W = np.zeros((1, keep.size, 6 * K))  # row (arm i, component j): component j of F_i
    W[0, np.arange(keep.size), keep] = 1.0
    zero = np.zeros((1, keep.size))
    rows = SlabRows(zero, zero, zero, W @ _internal_basis(K), low[keep], high[keep], np.full(keep.size, -1))
    if circuit_count(rows) > MAX_CIRCUITS:
        return None
    found = circuits(rows._replace(G=_row_space(rows.G)))
    count = found.support.shape[0]
    weights = np.zeros((count, 6))
    lam = found.weights(np.zeros(count, dtype=int), np.arange(count))  # (C, r + 1) on each circuit's rows
    np.add.at(weights, (np.arange(count)[:, None], keep[found.support] % 6), lam / K)
    return InternalCircuits(weights, found.low[0], found.high[0])


def wrenches_exist(found, P_path):
    """Whether wrenches within the internal-force limits supply the object's motion at m samples
    (torques free): every circuit's value within what its rows allow, shape (m,) bool (the test
    :func:`torque_ratios` makes of a circuit without torque rows, to FEASIBILITY_TOLERANCE).

    Args:
        found: the :class:`InternalCircuits` of the limits.
        P_path: Lambda P at the samples, (m, 6): the wrench each needs (eq. 6) in its path frame.
    """
    return _within(np.ascontiguousarray(P_path @ found.weights.T), found.low, found.high)


@njit(cache=True)
def _within(values, low, high):
    """Whether each point's circuit values (m, C) hold within [low, high] (C,) to the
    tolerance of :func:`_outside` (NaN holds, as in :func:`_ratios`): (m,) bool."""
    held = np.ones(values.shape[0], dtype=np.bool_)
    for point in range(values.shape[0]):
        for c in range(values.shape[1]):
            if _outside(values[point, c], low[c], high[c])[1]:
                held[point] = False
                break
    return held


def torque_ratios(rows, found, x, u, points=None):
    """The least max_j |tau_j| / tau_j^+ over the admissible wrenches at k motion samples.

    The LP of :class:`~cmms_drake.lpp.TorqueRatioProgram` in closed form: with the torque rows
    scaled by the ratio rho, each circuit bounds rho from below, (|v - centre| - half) / T, where
    v is lambda^T (c + alpha u + beta x), T the circuit's torque bounds per unit rho and
    [centre -+ half] what its internal-force rows allow; a circuit of internal rows alone (T = 0)
    must hold exactly, else no wrenches exist (inf).

    Args:
        rows, found: :class:`SlabRows` and :class:`Circuits` at m points.
        x, u: sdot^2 and sddot of each sample, shape (k,), 1/s^2.
        points: the point of each sample, whole numbers (k,) in [0, m) (default: sample j at
            point j, k = m); the circuits are read there in place, not copied per sample.

    Returns:
        ratio (k,) and the joint (k,) of a torque row at its bound at the optimum (-1 if none).
    """
    m = found.offset.shape[0]
    points = np.arange(m) if points is None else check_indices("points", points, m)
    x, u = _motions(x, u, points.size)
    ratio, best = _least_ratios(found, x, u, points)
    if best is None:
        return ratio, np.full(x.size, -1)
    return ratio, _bound_joints(found.minors, found.index, found.support, found.scale, rows.torque, rows.upper, best,
                                points)


def torque_ratios_at(rows, x, u):
    """:func:`torque_ratios` at the m points of ``rows`` themselves, one motion x, u (m,) each,
    without the :class:`Circuits`: each circuit's sums are asked as they are made, and only each
    point's least ratio, its circuit and their minors are kept (a plan's checks between its
    gridpoints, which ask the circuits there nothing else). None where G has rank < r at some
    point (its circuits are smaller sets: the LP must answer).

    Returns:
        ratio (m,) and the joint (m,) of a torque row at its bound at the optimum (-1 if none).
    """
    m = rows.G.shape[0]
    x, u = _motions(x, u, m)
    support, index, scale, by_row, minors, complete = _scaled_minors(rows)
    if not complete.all():
        return None
    if support.shape[0] == 0:
        return np.zeros(m), np.full(m, -1)
    ratio, best = _circuit_ratios(minors, index, support, *by_row, rows.lower, rows.upper, rows.torque, x, u)
    return ratio, _bound_joints(minors.T, index, support, scale, rows.torque, rows.upper, best, np.arange(m))


@njit(cache=True)
def _bound_joints(minors, index, support, scale, torque, upper, best, points):
    """The joint (k,) whose torque row weighs most, |lambda_j| tau_j^+, in the circuit ``best``
    (k,) of each sample at its point ``points`` (k,) (-1 if none does, or a weight is NaN): lambda
    as :meth:`Circuits.weights` makes it from the minors (m, T_r), in its order of operations."""
    samples, size = best.size, index.shape[1]
    joints = np.full(samples, -1)
    values = np.empty(size)
    for sample in range(samples):
        c, largest, point = best[sample], 0.0, points[sample]
        for k in range(size):
            values[k] = (1.0 if k % 2 == 0 else -1.0) * minors[point, index[c, k]]
            largest = max(largest, abs(values[k]))
        heaviest, chosen = 0.0, -1
        for k in range(size):
            row = support[c, k]
            unit = values[k] / largest if largest > MINOR_TOLERANCE else 0.0
            weight = abs(unit * scale[point, row]) * (upper[row] if torque[row] >= 0 else 0.0)
            if weight != weight:
                chosen = -1
                break
            if weight > heaviest:
                heaviest, chosen = weight, k
        if chosen >= 0:
            joints[sample] = torque[support[c, chosen]]
    return joints


def _motions(x, u, m):
    """sdot^2 and sddot of m samples as contiguous float arrays (m,) (non-finite values stay: the
    ratios make inf or 0 of them), or the package's error where they are not m numbers each (the
    compiled ratios index them by the samples' points)."""
    arrays = []
    for name, values in (("x", x), ("u", u)):
        try:
            array = np.ascontiguousarray(real_array(values))
        except (TypeError, ValueError):
            array = None
        if array is None or array.shape != (m,):
            raise CmmsError(f"{name} must be {m} numbers (one a sample), got {plain(values)}")
        arrays.append(array)
    return arrays


def _least_ratios(found, x, u, points):
    """The least ratio at each of k samples at their points ``points`` (:func:`torque_ratios`)
    and the circuit that bounds it there (k,; None if there are no circuits)."""
    if found.offset.shape[1] == 0:
        return np.zeros(x.size), None
    return _ratios(*(np.ascontiguousarray(values) for values in (
        found.offset, found.u_coef, found.x_coef, found.per_ratio, found.low, found.high)), x, u, points)


@njit(cache=True)
def _outside(value, low, high):
    """(over, beyond): how far ``value`` lies outside [low, high], max(value - high, low -
    value) (NaN if either is, as np.maximum), and whether that passes FEASIBILITY_TOLERANCE of
    the three's scale (what a circuit without torque rows must hold to)."""
    upper, lower = value - high, low - value
    over = upper if upper >= lower or upper != upper else lower
    return over, over > FEASIBILITY_TOLERANCE * (abs(value) + abs(high) + abs(low) + 1.0)


@njit(cache=True)
def _ratios(offset, u_coef, x_coef, per_ratio, low, high, x, u, points):
    """:func:`_least_ratios` over circuits' sums (m, C >= 1) at k samples: each circuit's rho
    (:func:`_rho`) at the sample's point; the largest (the first of equals) and its circuit, rho
    at least 0."""
    C = offset.shape[1]
    ratio, best = np.empty(points.size), np.empty(points.size, dtype=np.int64)
    for sample in range(points.size):
        point, largest, chosen = points[sample], -np.inf, 0
        for c in range(C):
            rho = _rho(offset[point, c], u_coef[point, c], x_coef[point, c], per_ratio[point, c], low[point, c],
                       high[point, c], x[sample], u[sample])
            if rho > largest:
                largest, chosen = rho, c
        ratio[sample], best[sample] = max(largest, 0.0), chosen
    return ratio, best


@njit(cache=True)
def _rho(offset, u_coef, x_coef, per_ratio, low, high, x, u):
    """A circuit's least torque ratio at sdot^2 = x, sddot = u: its value v = offset + u_coef u
    + x_coef x, (max(v - high, low - v)) / per_ratio, or where it has no torque rows (per_ratio
    0) inf if v is outside [low, high] by more than the tolerance, else 0 (NaN counts as 0)."""
    value = offset + u_coef * u + x_coef * x
    over, beyond = _outside(value, low, high)
    rho = over / per_ratio if per_ratio > 0.0 else np.inf if beyond else 0.0
    return 0.0 if rho != rho else rho

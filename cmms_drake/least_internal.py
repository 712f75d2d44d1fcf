"""The plans' LPP wrench choice in compiled code: the least internal wrench at each motion sample.

At a sample with sdot^2 = x and sddot = u given, LPP's admissible wrenches are those whose
torques (13) and internal forces (12) hold their limits. With rigid contact (eq. 6 with
B_i = I) the wrenches are F_i = P / K + z_i, with P the required wrench of eq. (2) and
z = (z_1 .. z_{K-1}), z_K = -(z_1 + ... + z_{K-1}) the internal wrenches, and every limit is a
slab in z (:func:`~cmms_drake.circuits.wrench_rows`). The plan takes the z of least internal
wrench sum_i |z_i|^2 = z^T Q z: a strictly convex QP whose minimizer is unique and continuous
in (s, x, u) where the admissible set is (:class:`~cmms_drake.lpp.LeastInternalProgram` is the
same QP through Drake's ``MathematicalProgram``; the tests hold the two together).

With y = L^T z (Q = L L^T) it is the least-distance problem min |y|^2 / 2 over a polyhedron,
solved here exactly by the dual active-set method of Goldfarb and Idnani (1983) with the
Hessian I: it starts at y = 0, the unconstrained minimum, and adds the most violated
constraint at a time, keeping the multipliers of the active ones >= 0, until none is
violated, or proves that none can be met.
"""

import functools

import numpy as np
from numba import njit

#: A constraint, scaled to a unit normal in y, may be violated by this share of 1 + |its bound|.
FEASIBILITY_TOLERANCE = 1e-11
#: A unit normal within this distance of the span of the active ones depends on them.
DEPENDENCE_TOLERANCE = 1e-9


def least_internal_wrenches(rows, x, u, ratio):
    """The least internal wrenches z (the first K - 1 arms' W_i = F_i - mean_j F_j) at m samples.

    Args:
        rows: :func:`~cmms_drake.circuits.wrench_rows` at the m samples, G in z (6 (K - 1)).
        x, u: sdot^2 and sddot of each sample, shape (m,), 1/s^2.
        ratio: shape (m,), >= 1: each sample's torque limits are taken ``ratio`` times.

    Returns:
        (z, found): z shape (m, K - 1, 6), N and N m (zero where not found); found (m,) bool:
        False where no wrenches within the (scaled) limits move the object so, or where the
        active-set method did not converge (it has not on any problem seen; callers ask the
        QP of :class:`~cmms_drake.lpp.LeastInternalProgram` there).
    """
    d = rows.G.shape[2]  # (0 for one arm: then only whether its torques hold is asked)
    m = x.size
    inverse = _inverse_cholesky(d // 6 + 1)
    scale = np.where(rows.torque >= 0, ratio[:, None], 1.0)  # (m, rows): the torque rows scaled
    value = rows.offset + rows.u_coef * u[:, None] + rows.x_coef * x[:, None]
    normals = np.concatenate([rows.G, -rows.G], axis=1) @ inverse  # a^T y >= b, y = L^T z
    bounds = np.concatenate([rows.lower * scale - value, value - rows.upper * scale], axis=1)
    norms = np.linalg.norm(normals, axis=2)
    unit = np.where(norms > 0.0, 1.0 / np.where(norms > 0.0, norms, 1.0), 1.0)
    y, found = _solve_all(normals * unit[..., None], bounds * unit)
    found &= ~(np.isnan(bounds).any(axis=1) | np.isnan(normals).any(axis=(1, 2)))  # (NaN rows hold nothing)
    return (y @ inverse.T).reshape(m, -1, 6), found


@functools.lru_cache(maxsize=None)
def _inverse_cholesky(K):
    """L^{-T} (6 (K - 1), 6 (K - 1)) for Q = L L^T, sum_i |z_i|^2 = z^T Q z with z_K = -sum z_i."""
    Q = np.kron(np.eye(K - 1) + np.ones((K - 1, K - 1)), np.eye(6))
    inverse = np.linalg.inv(np.linalg.cholesky(Q)).T
    inverse.setflags(write=False)
    return inverse


@njit(cache=True, error_model="numpy")
def _solve_all(normals, bounds):
    """min |y|^2 / 2 s.t. normals[k] y >= bounds[k] at each sample k: y (m, d), found (m,).
    Rows with bound -inf are absent."""
    m, rows, d = normals.shape
    y = np.zeros((m, d))
    found = np.zeros(m, dtype=np.bool_)
    work = (np.empty(d, dtype=np.int64), np.zeros(d), np.zeros((d, d)), np.zeros((d, d)), np.zeros(d),
            np.zeros(d), np.zeros(d))
    for k in range(m):
        found[k] = _solve(normals[k], bounds[k], y[k], work)
        if not found[k]:
            y[k] = 0.0
    return y, found


@njit(cache=True, error_model="numpy")
def _solve(A, b, y, work):
    """Goldfarb-Idnani with Hessian I for min |y|^2 / 2 s.t. A y >= b (A (rows, d) unit rows):
    y (d,) is filled in; whether a solution was found. ``work``: the active set and its
    multipliers, the Gram-Schmidt factors E and R of its normals, and the vectors z, c, r."""
    rows, d = A.shape
    active, multipliers, E, R, z, c, r = work
    q = 0
    for _ in range(4 * (rows + d)):
        p, worst = -1, 1.0  # the most violated row not active, by its violation over its tolerance
        for j in range(rows):
            if b[j] == np.inf:
                return False
            excess = (b[j] - _dot(A[j], y)) / (FEASIBILITY_TOLERANCE * (1.0 + abs(b[j])))  # (-inf: NaN, absent)
            if excess > worst and not _is_active(active, q, j):
                p, worst = j, excess
        if p < 0:
            return True
        added = 0.0  # the multiplier of p
        while True:
            _factor(A, active, q, E, R)
            _split(A[p], q, E, R, z, c, r)
            t_drop, drop = np.inf, -1
            for j in range(q):
                if r[j] > 0.0 and multipliers[j] / r[j] < t_drop:
                    t_drop, drop = multipliers[j] / r[j], j
            zz = _dot(z, z)
            independent = q < d and zz > DEPENDENCE_TOLERANCE ** 2
            t_full = -(_dot(A[p], y) - b[p]) / zz if independent else np.inf
            t = min(t_drop, t_full)
            if t == np.inf:
                return False  # a_p depends on the active normals with multipliers that cannot give
            for i in range(d if t_full < np.inf else 0):
                y[i] += t * z[i]
            for j in range(q):
                multipliers[j] = max(multipliers[j] - t * r[j], 0.0)  # (>= 0 also after rounding)
            added += t
            if t_full <= t_drop:
                active[q], multipliers[q] = p, added
                q += 1
                break
            for j in range(drop, q - 1):
                active[j], multipliers[j] = active[j + 1], multipliers[j + 1]
            q -= 1
    return False


@njit(cache=True, error_model="numpy")
def _is_active(active, q, j):
    """Whether row j is among the first q of ``active``."""
    for k in range(q):
        if active[k] == j:
            return True
    return False


@njit(cache=True, error_model="numpy")
def _factor(A, active, q, E, R):
    """Modified Gram-Schmidt, reorthogonalized once, on the first q active rows of A: rows
    E[:q] orthonormal and R[:q, :q] upper triangular with A[active[j]] = sum_i R[i, j] E[i]."""
    d = A.shape[1]
    for j in range(q):
        for k in range(d):
            E[j, k] = A[active[j], k]
        for i in range(q):
            R[i, j] = 0.0
        for _ in range(2):
            for i in range(j):
                projection = _dot(E[i], E[j])
                R[i, j] += projection
                for k in range(d):
                    E[j, k] -= projection * E[i, k]
        R[j, j] = np.sqrt(_dot(E[j], E[j]))
        for k in range(d):
            E[j, k] /= R[j, j]


@njit(cache=True, error_model="numpy")
def _split(a, q, E, R, z, c, r):
    """a (d,) = z + N^T r with z orthogonal to the q active normals N = R^T E (:func:`_factor`):
    z (reorthogonalized once) and r (R r = E a) are filled in."""
    d = a.size
    for k in range(d):
        z[k] = a[k]
    for i in range(q):
        c[i] = 0.0
    for _ in range(2):
        for i in range(q):
            projection = _dot(E[i], z)
            c[i] += projection
            for k in range(d):
                z[k] -= projection * E[i, k]
    for i in range(q - 1, -1, -1):
        total = c[i]
        for j in range(i + 1, q):
            total -= R[i, j] * r[j]
        r[i] = total / R[i, i]


@njit(cache=True, error_model="numpy")
def _dot(a, b):
    """a . b of two vectors (a loop: numba's BLAS call would take seconds to compile)."""
    total = 0.0
    for k in range(a.size):
        total += a[k] * b[k]
    return total

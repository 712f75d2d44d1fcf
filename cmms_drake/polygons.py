"""Convex polygons in (u, x) = (sddot, sdot^2) and the planning questions on them, compiled.

A polygon is its edges' lines a u + b x <= c (unit normals, counter-clockwise; a line's fourth
entry is the index of the row that made it, -1 for the box's) with vertex k
the meeting of lines k - 1 and k; a new vertex is always the meeting of two lines, never an
interpolation between far vertices, so it is as exact as the lines. Sets start as the box
|u| <= :data:`U_BOX`, 0 <= x <= ``x_max`` and are cut by half-planes one at a time
(:func:`polygons`); a planning stage with interpolation is a gridpoint's polygon cut by the next
gridpoint's, sheared by x' = x + 2 delta u (:func:`stage_polygons`). TOPP-RA's two passes
(:func:`backward_pass`, :func:`forward_pass`) and the switching integrator's first curves
(:func:`switching_meet`, made by :mod:`cmms_drake.switching_kernels` of the polygons'
:func:`switching_interval` and :func:`switching_top`) run over the stages' polygons here, as their
Python loops over the stages one at a time do (the tests hold them bit for bit).

The kernels are compiled with numba (``cache=True``: the first use after an install compiles
them, in seconds, and later processes load them from the cache).
"""

import numpy as np
from numba import njit

from cmms_drake import switching_kernels

#: |sddot| (1/s^2) of the box every polygon starts from: a bound there means "unbounded".
U_BOX = 1e12
#: Entries of a polygon's line: a, b, c and the index of the row that made it.
_LINE = 4
#: Relative tolerance of "on the line" when cutting.
_TOLERANCE = 1e-13
#: The rows :func:`_x_extent` cuts by: both sides of its band.
_BAND_ROWS = np.arange(2)


@njit(cache=True, error_model="numpy")
def _copy_row(dst, i, src, k):
    """dst[i] = src[k], element by element (an array assignment compiles numba's broadcasting,
    and its error message's string formatting: seconds of the first compile)."""
    for j in range(src.shape[1]):
        dst[i, j] = src[k, j]


@njit(cache=True, error_model="numpy")
def _copy_rows(dst, src, count):
    """dst[:count] = src[:count] (see :func:`_copy_row`)."""
    for k in range(count):
        _copy_row(dst, k, src, k)


@njit(cache=True, error_model="numpy")
def _crossing(lines, verts, distance, k, nxt, a, b, c):
    """Where edge k (on line k, from vertex k to vertex ``nxt``) crosses the line a u + b x = c:
    the two lines' meeting point or, where they are parallel, the point the vertices' distances
    to the line place on the edge."""
    line = lines[k]
    det = line[0] * b - line[1] * a
    if abs(det) >= 1e-14:
        return (line[2] * b - line[1] * c) / det, (line[0] * c - line[2] * a) / det
    t = 0.0 if distance[k] == distance[nxt] else min(max(distance[k] / (distance[k] - distance[nxt]), 0.0), 1.0)
    return verts[k, 0] + t * (verts[nxt, 0] - verts[k, 0]), verts[k, 1] + t * (verts[nxt, 1] - verts[k, 1])


@njit(cache=True, error_model="numpy")
def _cut(lines, verts, count, a, b, c, source, out_lines, out_verts, distance):
    """The polygon (``count`` lines and vertices) cut by a u + b x <= c into ``out_*``; its count
    (0: empty), the cut's edge made by row ``source``. Returns -1 if the half-plane holds the
    whole polygon (``out_*`` untouched).
    ``distance`` is scratch space for ``count`` values."""
    norm = np.sqrt(a * a + b * b)
    if norm == np.inf and np.isfinite(a) and np.isfinite(b):  # (the squares overflow, the line does not)
        norm = np.hypot(a, b)
    if norm == 0.0:
        return -1 if c >= 0.0 else 0
    a, b, c = a / norm, b / norm, c / norm
    if count == 0:
        return 0
    any_in, any_out = False, False
    for k in range(count):
        u, x = verts[k, 0], verts[k, 1]
        d = a * u + b * x - c
        inside = d <= _TOLERANCE * (abs(a * u) + abs(b * x) + abs(c))
        distance[k] = min(d, 0.0) if inside else d  # on the line within the tolerance: inside
        any_in |= inside
        any_out |= not inside
    if not any_out:
        return -1
    if not any_in:
        return 0
    m = 0
    for k in range(count):
        nxt = (k + 1) % count
        if distance[k] <= 0.0:
            _copy_row(out_lines, m, lines, k)
            _copy_row(out_verts, m, verts, k)
            m += 1
            if distance[nxt] > 0.0:  # the edge k leaves: the cut line follows it
                out_lines[m, 0], out_lines[m, 1], out_lines[m, 2], out_lines[m, 3] = a, b, c, source
                out_verts[m, 0], out_verts[m, 1] = _crossing(lines, verts, distance, k, nxt, a, b, c)
                m += 1
        elif distance[nxt] <= 0.0:  # the edge k enters: it starts on the cut line
            _copy_row(out_lines, m, lines, k)
            out_verts[m, 0], out_verts[m, 1] = _crossing(lines, verts, distance, k, nxt, a, b, c)
            m += 1
    return m


@njit(cache=True, error_model="numpy")
def _box(lines, verts, x_max):
    """The starting box |u| <= U_BOX, 0 <= x <= x_max (4 lines, counter-clockwise)."""
    lines[0, 0], lines[0, 1], lines[0, 2] = 0.0, -1.0, 0.0  # x >= 0
    lines[1, 0], lines[1, 1], lines[1, 2] = 1.0, 0.0, U_BOX  # u <= U
    lines[2, 0], lines[2, 1], lines[2, 2] = 0.0, 1.0, x_max  # x <= x_max
    lines[3, 0], lines[3, 1], lines[3, 2] = -1.0, 0.0, U_BOX  # u >= -U
    for k in range(4):
        lines[k, 3] = -1.0  # made by no row
    verts[0, 0], verts[0, 1] = -U_BOX, 0.0
    verts[1, 0], verts[1, 1] = U_BOX, 0.0
    verts[2, 0], verts[2, 1] = U_BOX, x_max
    verts[3, 0], verts[3, 1] = -U_BOX, x_max
    return np.int64(4)  # (typed int64, not the literal 4: one compilation of the cuts serves all callers)


@njit(cache=True, error_model="numpy")
def _cut_all(lines, verts, count, planes, rows, taken, shear, scratch_lines, scratch_verts, distance):
    """Cut the polygon in place by the rows ``rows[:taken]`` (indices, in that order) of
    ``planes`` (H, 3), a u + b x <= c taken at (u, x + shear u); returns the count. A row that
    holds on the polygon's bounding box holds on the polygon: it is passed over without looking
    at the vertices. ``scratch_*`` and ``distance`` are work space of the polygon's capacity."""
    if count == 0:
        return 0
    u_low, u_high, x_low, x_high = _bounding_box(verts, count)
    given_lines, given_verts, swapped = lines, verts, False
    for k in range(taken):
        j = rows[k]
        a, b, c = planes[j, 0] + shear * planes[j, 1], planes[j, 1], planes[j, 2]
        if a * (u_high if a > 0.0 else u_low) + b * (x_high if b > 0.0 else x_low) < c:
            continue
        m = _cut(lines, verts, count, a, b, c, float(j), scratch_lines, scratch_verts, distance)
        if m == -1:
            continue
        count = m  # the cut polygon is in the scratch arrays: they swap roles (no copy a cut)
        lines, scratch_lines, verts, scratch_verts = scratch_lines, lines, scratch_verts, verts
        swapped = not swapped
        if count == 0:
            break
        u_low, u_high, x_low, x_high = _bounding_box(verts, count)
    if swapped:
        _copy_rows(given_lines, lines, count)
        _copy_rows(given_verts, verts, count)
    return count


@njit(cache=True, error_model="numpy")
def _touches(planes, j, verts, count):
    """Whether row j of ``planes`` may cut the polygon (``count`` vertices): False only where it
    holds at every vertex by a margin (1e-12 of the terms, far above :func:`_cut`'s tolerance,
    so that :func:`_cut` would leave this polygon and any within it as they are)."""
    a, b, c = planes[j, 0], planes[j, 1], planes[j, 2]
    for k in range(count):
        u, x = verts[k, 0], verts[k, 1]
        if not (a * u + b * x - c < -1e-12 * (abs(a * u) + abs(b * x) + abs(c))):
            return True
    return False


@njit(cache=True, error_model="numpy")
def _pseudo_angle(a, b):
    """A number in [0, 4) that increases with the angle of (a, b) != 0 from the u axis
    counter-clockwise, as atan2 would (one division instead)."""
    p = b / (abs(a) + abs(b))
    if a >= 0.0:
        return p if b >= 0.0 else 4.0 + p
    return 2.0 - p


@njit(cache=True, error_model="numpy")
def _normal_order(lines, count, angles):
    """The edge where the polygon's edge normals start to increase in angle counter-clockwise,
    their pseudo-angles (:func:`_pseudo_angle`) from that edge on written into ``angles``; -1 if
    they do not increase strictly all round (fewer than three edges, or normals that rounding
    leaves out of order), where :func:`_surely_inside` cannot tell."""
    if count < 3:
        return -1
    first, least = 0, np.inf
    for k in range(count):
        angle = _pseudo_angle(lines[k, 0], lines[k, 1])
        if angle < least:
            first, least = k, angle
    for j in range(count):
        k = first + j - (count if first + j >= count else 0)
        angles[j] = _pseudo_angle(lines[k, 0], lines[k, 1])
        if j > 0 and not angles[j] > angles[j - 1]:
            return -1
    return first


@njit(cache=True, error_model="numpy")
def _surely_inside(planes, j, verts, count, angles, first, u_most, x_most):
    """True only where :func:`_touches` is False, in a few operations instead of one a vertex:
    row j's a u + b x is largest at the vertex whose two edges' normals enclose (a, b) (counted
    among the normals' ``angles`` from edge ``first``: :func:`_normal_order`), and True if it stays
    below c there by 3e-12 of the terms, ``u_most``, ``x_most`` the largest |u|, |x| of the
    vertices (those of their bounding box). (Three times :func:`_touches`' margin: rounding that
    misplaces (a, b) by a vertex takes one whose value differs by about 1e-16 of the terms. A
    non-finite row, or a = b = 0 with c <= 0, compares False.)"""
    a, b, c = planes[j, 0], planes[j, 1], planes[j, 2]
    angle, beyond = _pseudo_angle(a, b), 0
    for k in range(count):  # (sorted: the edges up to (a, b), counted without branches)
        beyond += angles[k] <= angle
    vertex = first + beyond - (count if first + beyond >= count else 0)
    largest = a * verts[vertex, 0] + b * verts[vertex, 1]
    return largest - c < -3e-12 * (abs(a) * u_most + abs(b) * x_most + abs(c))


@njit(cache=True, error_model="numpy")
def _reaching(planes, rows, box, reaching):
    """The rows of ``planes`` (the first ``rows``) that may cut into ``box`` (u_low, u_high, x_low,
    x_high): not (their largest a u + b x there < c), the test of :func:`_cut_all` in one
    branch-free loop; written into ``reaching`` in order, their number returned. A row left out
    holds on the box, so on every polygon within it."""
    u_low, u_high, x_low, x_high = box
    count = 0
    for j in range(rows):
        a, b = planes[j, 0], planes[j, 1]
        # (max drops a NaN of inf * 0: a row with an infinite coefficient always reaches)
        reaching[count] = j
        count += not (max(a * u_low, a * u_high) + max(b * x_low, b * x_high) < planes[j, 2]) or \
            not (np.isfinite(a) and np.isfinite(b))
    return count


@njit(cache=True, error_model="numpy")
def _bounding_box(verts, count):
    """(least u, largest u, least x, largest x) of the first ``count`` vertices (count >= 1)."""
    u_low = u_high = verts[0, 0]
    x_low = x_high = verts[0, 1]
    for k in range(1, count):
        u_low, u_high = min(u_low, verts[k, 0]), max(u_high, verts[k, 0])
        x_low, x_high = min(x_low, verts[k, 1]), max(x_high, verts[k, 1])
    return u_low, u_high, x_low, x_high


@njit(cache=True, error_model="numpy")
def _stored(out_lines, out_verts, i, lines, verts, count):
    """out_*[i] = the polygon (``count`` lines and vertices); returns ``out_*``, grown (their
    first i polygons copied) where it has more edges than they have room for."""
    capacity = out_lines.shape[1]
    if count > capacity:
        capacity = max(2 * capacity, count)
        m = out_lines.shape[0]
        grown_lines, grown_verts = np.zeros((m, capacity, _LINE)), np.zeros((m, capacity, 2))
        for k in range(i):
            _copy_rows(grown_lines[k], out_lines[k], out_lines.shape[1])
            _copy_rows(grown_verts[k], out_verts[k], out_lines.shape[1])
        out_lines, out_verts = grown_lines, grown_verts
    _copy_rows(out_lines[i], lines, count)
    _copy_rows(out_verts[i], verts, count)
    return out_lines, out_verts


@njit(cache=True, error_model="numpy")
def _made_rows(lines, count, rows):
    """The rows (ascending, each once) that made the first ``count`` of a polygon's ``lines``
    (the box's own lines, -1, left out), written into ``rows``; their number."""
    taken = 0
    for k in range(count):
        row = np.int64(lines[k, 3])
        if lines[k, 3] < 0.0:
            continue
        place = taken
        while place > 0 and rows[place - 1] > row:  # (insertion sort: a polygon has few edges)
            place -= 1
        if place > 0 and rows[place - 1] == row:
            continue
        for q in range(taken, place, -1):
            rows[q] = rows[q - 1]
        rows[place] = row
        taken += 1
    return taken


#: Edges a stored polygon has room for at first (:func:`_stored` grows the room as needed):
#: the rows are many (hundreds of half-planes), a polygon's edges are few.
_ROOM = 16


@njit(cache=True, error_model="numpy")
def polygons(planes, x_max):
    """Each point's polygon: the box cut by its half-planes ``planes`` (m, H, 3).

    Returns:
        lines (m, L, 4), vertices (m, L, 2) and counts (m,) (0 where the set is empty), L the
        most edges of any polygon or more.
    """
    m, H = planes.shape[0], planes.shape[1]
    capacity = H + 4
    out_lines, out_verts = np.zeros((m, min(capacity, _ROOM), _LINE)), np.zeros((m, min(capacity, _ROOM), 2))
    counts = np.zeros(m, dtype=np.int64)
    lines, verts = np.empty((capacity, _LINE)), np.empty((capacity, 2))
    scratch_lines, scratch_verts, distance = np.empty((capacity, _LINE)), np.empty((capacity, 2)), np.empty(capacity)
    made, reaching = np.zeros(H, dtype=np.bool_), np.empty(H, dtype=np.int64)
    angles = np.empty(capacity)
    made_rows, rest_rows = np.empty(capacity, dtype=np.int64), np.empty(H, dtype=np.int64)
    for i in range(m):
        count = _box(lines, verts, x_max)
        # the previous point's polygon is nearly this one: the rows that made its edges cut first
        # (in row order); of the others only those that reach into the polygon left then may cut
        # (the first point takes all rows in turn)
        made_count = _made_rows(out_lines[i - 1], counts[i - 1] if i > 0 else 0, made_rows)
        count = _cut_all(lines, verts, count, planes[i], made_rows, made_count, 0.0, scratch_lines, scratch_verts,
                         distance)
        if count > 0:
            box = _bounding_box(verts, count)
            u_low, u_high, x_low, x_high = box
            reach_count = _reaching(planes[i], H, box, reaching)
            for k in range(made_count):
                made[made_rows[k]] = True
            first = _normal_order(lines, count, angles)
            u_most, x_most = max(abs(u_low), abs(u_high)), max(abs(x_low), abs(x_high))
            rest_count = 0
            for j in reaching[:reach_count]:
                if not made[j] and (first < 0 or not _surely_inside(
                        planes[i], j, verts, count, angles, first, u_most, x_most)) and _touches(
                        planes[i], j, verts, count):
                    rest_rows[rest_count] = j
                    rest_count += 1
            for k in range(made_count):
                made[made_rows[k]] = False
            count = _cut_all(lines, verts, count, planes[i], rest_rows, rest_count, 0.0, scratch_lines, scratch_verts,
                             distance)
        counts[i] = count
        out_lines, out_verts = _stored(out_lines, out_verts, i, lines, verts, count)
    return out_lines, out_verts, counts


@njit(cache=True, error_model="numpy")
def stage_polygons(lines, verts, counts, deltas):
    """Interpolation stages: polygon i cut by polygon i + 1's edges at (u, x + 2 delta_i u), for
    i < m - 1 (the last stays as it is). Same layout as :func:`polygons` (a line from polygon
    i + 1 keeps as its fourth entry its index among that polygon's lines)."""
    m, L = lines.shape[0], lines.shape[1]
    capacity = 2 * L
    out_lines, out_verts = np.zeros((m, L, _LINE)), np.zeros((m, L, 2))
    out_counts = np.zeros(m, dtype=np.int64)
    work_lines, work_verts = np.empty((capacity, _LINE)), np.empty((capacity, 2))
    scratch_lines, scratch_verts, distance = np.empty((capacity, _LINE)), np.empty((capacity, 2)), np.empty(capacity)
    every = np.arange(L)
    for i in range(m):
        count = counts[i]
        _copy_rows(work_lines, lines[i], count)
        _copy_rows(work_verts, verts[i], count)
        if i < m - 1 and count > 0:
            count = _cut_all(work_lines, work_verts, count, lines[i + 1], every, counts[i + 1], 2.0 * deltas[i],
                             scratch_lines, scratch_verts, distance) if counts[i + 1] > 0 else 0
        out_counts[i] = count
        out_lines, out_verts = _stored(out_lines, out_verts, i, work_lines, work_verts, count)
    return out_lines, out_verts, out_counts


@njit(cache=True, error_model="numpy")
def x_extent(lines, verts, count, delta, low, high):
    """(found, least x, largest x) over the polygon where low <= x + 2 delta u <= high."""
    return _x_extent(lines, verts, count, delta, low, high, _work_space(count + 2))


@njit(cache=True, error_model="numpy")
def _work_space(capacity):
    """Work space for :func:`_x_extent` on polygons of up to ``capacity`` - 2 edges: the cut copy's
    lines and vertices, the cuts' scratch lines and vertices, the distances and the band."""
    return (np.empty((capacity, _LINE)), np.empty((capacity, 2)), np.empty((capacity, _LINE)), np.empty((capacity, 2)),
            np.empty(capacity), np.empty((2, 3)))


@njit(cache=True, error_model="numpy")
def _x_extent(lines, verts, count, delta, low, high, work):
    """:func:`x_extent` in the work space ``work`` (:func:`_work_space`)."""
    work_lines, work_verts, scratch_lines, scratch_verts, distance, band = work
    _copy_rows(work_lines, lines, count)
    _copy_rows(work_verts, verts, count)
    for side in range(2):  # 0 u + 0 x <= 1 where that side is open
        band[side, 0], band[side, 1], band[side, 2] = 0.0, 0.0, 1.0
    if np.isfinite(high):
        band[0, 0], band[0, 1], band[0, 2] = 2.0 * delta, 1.0, high
    if np.isfinite(low):
        band[1, 0], band[1, 1], band[1, 2] = -2.0 * delta, -1.0, -low
    count = _cut_all(work_lines, work_verts, count, band, _BAND_ROWS, band.shape[0], 0.0, scratch_lines, scratch_verts,
                     distance)
    if count == 0:
        return False, 0.0, 0.0
    box = _bounding_box(work_verts, count)
    return True, box[2], box[3]


@njit(cache=True, error_model="numpy")
def u_interval(lines, verts, count, x):
    """(found, least u, largest u) of the polygon at sdot^2 = x (x within 1e-12 of its extent
    is taken at the extent)."""
    if count == 0:
        return False, 0.0, 0.0
    _, _, x_low, x_high = _bounding_box(verts, count)
    slack = 1e-12 * max(1.0, abs(x_high))
    if x > x_high + slack or x < x_low - slack:
        return False, 0.0, 0.0
    x = min(max(x, x_low), x_high)
    low, high = np.inf, -np.inf
    for k in range(count):
        nxt = (k + 1) % count
        x0, x1 = verts[k, 1], verts[nxt, 1]
        if not min(x0, x1) <= x <= max(x0, x1):
            continue
        u0, u1 = verts[k, 0], verts[nxt, 0]
        a, b, c = lines[k, 0], lines[k, 1], lines[k, 2]
        if abs(a) >= 1e-6:  # steep enough: the line itself gives u
            u = min(max((c - b * x) / a, min(u0, u1)), max(u0, u1))
            low, high = min(low, u), max(high, u)
        else:  # (nearly) level with x: the edge's ends
            low, high = min(low, u0, u1), max(high, u0, u1)
    return low <= high, low, high


@njit(cache=True, error_model="numpy")
def backward_pass(lines, verts, counts, deltas, x_end, x_cap):
    """TOPP-RA's backward pass over polygon stages (as :func:`cmms_drake.reachability.controllable_sets`
    over their ``x_range``): the controllable sets K (N + 1, 2) of sdot^2, capped at ``x_cap``,
    and the stage where they end (-1: none; N: x_end is not admissible at the last gridpoint)."""
    N = counts.size - 1
    K = np.full((N + 1, 2), x_end)
    if not u_interval(lines[N], verts[N], counts[N], x_end)[0]:
        return K, N
    work = _work_space(lines.shape[1] + 2)
    for i in range(N - 1, -1, -1):
        low, high = (-np.inf, np.inf) if deltas[i] == 0.0 else (K[i + 1, 0], K[i + 1, 1])
        found, x_low, x_high = _x_extent(lines[i], verts[i], counts[i], deltas[i], low, high, work)
        if not found:
            return K, i
        K[i, 0], K[i, 1] = x_low, min(x_high, x_cap)
    return K, -1


@njit(cache=True, error_model="numpy")
def forward_pass(lines, verts, counts, deltas, K, x_start):
    """TOPP-RA's forward pass over polygon stages (as :func:`cmms_drake.reachability.reachability`
    over their ``u_bounds``): sdot^2 (N + 1,), sddot (N,) and the stage where the controllable
    sets were lost (-1: none)."""
    N = counts.size - 1
    x, u = np.zeros(N + 1), np.zeros(N)
    x[0] = min(max(x_start, K[0, 0]), K[0, 1])
    for i in range(N):
        found, _, high = reaching_interval(lines[i], verts[i], counts[i], deltas[i], x[i], K[i + 1, 0],
                                            K[i + 1, 1])
        if not found:
            return x, u, i
        delta = deltas[i]
        x[i + 1] = min(max(x[i] + 2.0 * delta * high, K[i + 1, 0]), K[i + 1, 1])
        u[i] = (x[i + 1] - x[i]) / (2.0 * delta)
    return x, u, -1


@njit(cache=True, error_model="numpy")
def reaching_interval(lines, verts, count, delta, x, low_next, high_next):
    """(found, least u, largest u) of the polygon at sdot^2 = x with x + 2 delta u in
    [low_next, high_next]; a band that meets the interval only within 1e-9 gives its middle.
    A bound on the starting box's side (within 0.1% of U_BOX) is none: -inf or inf."""
    found, low, high = u_interval(lines, verts, count, x)
    if found and delta > 0.0:
        low, high = max(low, (low_next - x) / (2.0 * delta)), min(high, (high_next - x) / (2.0 * delta))
        if low > high:
            if low - high > 1e-9 * max(1.0, abs(low)):
                return False, low, high
            low = high = 0.5 * (low + high)
    return found, -np.inf if low <= -0.999 * U_BOX else low, np.inf if high >= 0.999 * U_BOX else high


# --- The switching integrator's questions of polygon stages (cmms_drake.switching_kernels) ---

@njit(cache=True, error_model="numpy")
def switching_interval(stages, i, x):
    """_Integrator.u_bounds over the stages' polygons ``stages`` = (lines, verts, counts, deltas):
    the least and largest sddot at gridpoint i and sdot^2 x >= 0, NaN and NaN if none."""
    lines, verts, counts, deltas = stages
    found, low, high = reaching_interval(lines[i], verts[i], counts[i], deltas[i], x, -np.inf, np.inf)
    return (low, high) if found else (np.nan, np.nan)


@njit(cache=True, error_model="numpy")
def switching_top(stages, j):
    """_Integrator.mvc over the stages' polygons: the top sdot^2 of gridpoint j's, -inf if empty."""
    _, verts, counts, _ = stages
    return _bounding_box(verts[j], counts[j])[3] if counts[j] else -np.inf


_switching_meet = switching_kernels.switching_meet_of(switching_interval, switching_top)


@njit(cache=True, error_model="numpy")
def switching_meet(lines, verts, counts, deltas, s, x_start, x_end):
    """The switching integrator's first curves over the stages' polygons
    (:func:`~cmms_drake.switching_kernels.switching_meet_of` :func:`switching_interval` and
    :func:`switching_top`; see there for what it returns)."""
    return _switching_meet((lines, verts, counts, deltas), s, x_start, x_end)

"""The switching integrator's first curves, compiled over any stage sequence's compiled bounds.

:func:`switching_meet` is :mod:`cmms_drake.switching`'s ``_meet`` and the ``_Stepper`` and
``_Integrator`` steps it takes, in the same order of floating-point operations: a Python loop
asks about 3 bounds a gridpoint through the stage objects. It knows no planning method: a
stage sequence passes its own compiled functions, each taking the sequence's arrays
``stages`` (a tuple) first:

* ``bound(stages, i, x, side)``: ``_Integrator.bound``, the largest (side > 0) or least sddot
  (1/s^2) at gridpoint i and sdot^2 = x >= 0 (1/s^2), any next range; NaN if x is not admissible;
* ``top(stages, j)``: ``_Integrator.mvc``, the largest admissible sdot^2 at gridpoint j, -inf if
  none.

numba compiles :func:`switching_meet` once for each pair of functions (``cache=True``: at the
first use after an install).
"""

import numpy as np
from numba import njit


@njit(cache=True, error_model="numpy")
def _admits(bound, stages, i, x, u):
    """_Integrator.admits: whether sddot u is admissible at gridpoint i and sdot^2 x."""
    low, high = bound(stages, i, max(x, 0.0), -1), bound(stages, i, max(x, 0.0), 1)
    return not np.isnan(low) and low <= u <= high


@njit(cache=True, error_model="numpy")
def _slide(bound, top, stages, s, i, x, d):
    """_Integrator.slide: the MVC's sdot^2 at gridpoint i + d if the step onto it is admissible at
    both ends, else NaN."""
    j = i + d
    target = top(stages, j)
    if not np.isfinite(target):
        return np.nan
    u = (target - x) / (2.0 * (s[j] - s[i]))
    if _admits(bound, stages, i, x, u) and _admits(bound, stages, j, target, u):
        return target
    return np.nan


@njit(cache=True, error_model="numpy")
def _advance(bound, top, stages, walk, k, d):
    """_Stepper.advance of curve k in direction d; ``walk`` = (s, state, points, steps): the
    gridpoints, each curve's gridpoint, sdot^2 and on-MVC flag (``state[k]``), its points
    (``points[k]``, NaN where it has none) and the step count (steps[0])."""
    s, state, points, steps = walk
    N = s.size - 1
    i, x = int(state[k, 0]), state[k, 1]
    if not 0 <= i + d <= N or state[k, 2] > 0.0:
        return False
    side = 1 if d > 0 else -1
    h = s[i + d] - s[i]
    u1 = bound(stages, i, max(x, 0.0), side)
    predicted = np.nan if np.isnan(u1) else x + 2.0 * h * u1
    u2 = np.nan if np.isnan(predicted) or predicted < 0.0 else bound(stages, i + d, predicted, side)
    if not np.isnan(u1):
        steps[0] += 1
    if np.isnan(u2) or x + h * (u1 + u2) < 0.0:
        slide = _slide(bound, top, stages, s, i, x, d)
        if np.isnan(slide):
            state[k, 2] = 1.0
            return False
        x = slide
    else:
        x = x + h * (u1 + u2)
    state[k, 0], state[k, 1] = i + d, x
    points[k, i + d] = x
    return True


@njit(cache=True, error_model="numpy")
def switching_meet(bound, top, stages, s, x_start, x_end):
    """switching's _meet: forward from the start and backward from the end until they cross.

    Args:
        bound, top: the sequence's compiled functions (see the module's docstring).
        stages: the arrays they take, a tuple.
        s: the gridpoints (N + 1,).
        x_start, x_end: sdot^2 at both ends, 1/s^2.

    Returns:
        the points of both curves (2, N + 1; NaN where a curve has none), their state (2, 3:
        gridpoint, sdot^2, 1 if it ran into the MVC) and the step count.
    """
    N = s.size - 1
    points = np.full((2, N + 1), np.nan)
    state = np.array([[0.0, x_start, 0.0], [float(N), x_end, 0.0]])
    points[0, 0], points[1, N] = x_start, x_end
    steps = np.zeros(1, dtype=np.int64)
    walk = (s, state, points, steps)  # (the functions apart: in a tuple numba would call them indirectly)
    while state[0, 0] < state[1, 0]:
        ahead = _advance(bound, top, stages, walk, 0, 1)
        back = state[0, 0] < state[1, 0] and _advance(bound, top, stages, walk, 1, -1)
        if not (ahead or back):
            break
    if state[0, 2] > 0.0 or state[1, 2] > 0.0:
        while _advance(bound, top, stages, walk, 1, -1):
            pass
        while _advance(bound, top, stages, walk, 0, 1) and state[0, 1] < _or_inf(points[1, int(state[0, 0])]):
            pass
        for i in range(N + 1):
            if not np.isnan(points[0, i]) and points[0, i] >= _or_inf(points[1, i]):
                state[0, 2] = 0.0  # it crossed the backward curve before the MVC: they meet
        return points, state, steps[0]
    m = int(state[0, 0])
    if points[0, m] <= points[1, m]:
        while _advance(bound, top, stages, walk, 0, 1) and state[0, 1] < points[1, int(state[0, 0])]:
            pass
    else:
        while _advance(bound, top, stages, walk, 1, -1) and state[1, 1] < points[0, int(state[1, 0])]:
            pass
    return points, state, steps[0]


@njit(cache=True, error_model="numpy")
def _or_inf(x):
    """A curve's point, inf where it has none (dict.get(i, inf))."""
    return np.inf if np.isnan(x) else x

"""The switching integrator's first curves, compiled over any stage sequence's compiled bounds.

:func:`switching_meet_of` makes :mod:`cmms_drake.switching`'s ``_meet`` and the ``_Stepper`` and
``_Integrator`` steps it takes, in the same order of floating-point operations (a Python loop
asks about 3 bounds a gridpoint through the stage objects), for one kind of stage sequence. It
knows no planning method: the sequence's module gives its own compiled functions, each taking
the sequence's arrays ``stages`` (a tuple) first:

* ``interval(stages, i, x)``: ``_Integrator.u_bounds``, the least and largest sddot (1/s^2) at
  gridpoint i and sdot^2 = x >= 0 (1/s^2), any next range, from one question; NaN and NaN if x is
  not admissible;
* ``top(stages, j)``: ``_Integrator.mvc``, the largest admissible sdot^2 at gridpoint j, -inf if
  none.

The module calls what it gets from a cached kernel of array arguments of its own
(``polygons.switching_meet``, ``split_passes.switching_meet``), which numba compiles at the
first use after an install and loads from its cache after. The functions made here are compiled
into that kernel and are not cached themselves. (They hold ``interval`` and ``top`` as constants:
numba's cache cannot find a function again whose arguments are functions, and a function passed
on through loops becomes a pointer that no cache keeps.) After changing this module, delete the
``__pycache__/*.nbi`` and ``*.nbc`` files of the modules that use it.
"""

import numpy as np
from numba import njit


def switching_meet_of(interval, top):
    """The compiled ``switching_meet(stages, s, x_start, x_end)`` of the stages that ``interval``
    and ``top`` (compiled functions, see the module's docstring) answer for: forward from the start
    and backward from the end until they cross.

    The function made takes the sequence's arrays ``stages`` (a tuple), the gridpoints s (N + 1,)
    and sdot^2 at both ends (1/s^2), and returns the points of both curves (2, N + 1; NaN where a
    curve has none), their state (2, 3: gridpoint, sdot^2, 1 if it ran into the MVC) and the step
    count.
    """

    @njit(error_model="numpy")
    def bound(stages, i, x, side):
        """_Integrator.bound: sddot_max (side > 0) or sddot_min at gridpoint i and sdot^2 x >= 0,
        NaN if x is not admissible."""
        low, high = interval(stages, i, x)
        return high if side > 0 else low

    @njit(error_model="numpy")
    def admits(stages, i, x, u):
        """_Integrator.admits: whether sddot u is admissible at gridpoint i and sdot^2 x."""
        low, high = interval(stages, i, max(x, 0.0))
        return not np.isnan(low) and low <= u <= high

    @njit(error_model="numpy")
    def slide(stages, s, i, x, d):
        """_Integrator.slide: the MVC's sdot^2 at gridpoint i + d if the step onto it is
        admissible at both ends, else NaN."""
        j = i + d
        target = top(stages, j)
        if not np.isfinite(target):
            return np.nan
        u = (target - x) / (2.0 * (s[j] - s[i]))
        if admits(stages, i, x, u) and admits(stages, j, target, u):
            return target
        return np.nan

    @njit(error_model="numpy")
    def advance(stages, s, state, points, k, d, steps):
        """_Stepper.advance of curve k (its gridpoint, sdot^2 and on-MVC flag in ``state[k]``,
        its points in ``points[k]``, NaN where it has none), direction d; counts the steps in
        steps[0]."""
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
            moved = slide(stages, s, i, x, d)
            if np.isnan(moved):
                state[k, 2] = 1.0
                return False
            x = moved
        else:
            x = x + h * (u1 + u2)
        state[k, 0], state[k, 1] = i + d, x
        points[k, i + d] = x
        return True

    @njit(error_model="numpy")
    def switching_meet(stages, s, x_start, x_end):
        N = s.size - 1
        points = np.full((2, N + 1), np.nan)
        state = np.array([[0.0, x_start, 0.0], [float(N), x_end, 0.0]])
        points[0, 0], points[1, N] = x_start, x_end
        steps = np.zeros(1, dtype=np.int64)
        args = (stages, s, state, points)
        while state[0, 0] < state[1, 0]:
            ahead = advance(*args, 0, 1, steps)
            back = state[0, 0] < state[1, 0] and advance(*args, 1, -1, steps)
            if not (ahead or back):
                break
        if state[0, 2] > 0.0 or state[1, 2] > 0.0:
            while advance(*args, 1, -1, steps):
                pass
            while advance(*args, 0, 1, steps) and state[0, 1] < _or_inf(points[1, int(state[0, 0])]):
                pass
            for i in range(N + 1):
                if not np.isnan(points[0, i]) and points[0, i] >= _or_inf(points[1, i]):
                    state[0, 2] = 0.0  # it crossed the backward curve before the MVC: they meet
            return points, state, steps[0]
        m = int(state[0, 0])
        if points[0, m] <= points[1, m]:
            while advance(*args, 0, 1, steps) and state[0, 1] < points[1, int(state[0, 0])]:
                pass
        else:
            while advance(*args, 1, -1, steps) and state[1, 1] < points[0, int(state[1, 0])]:
                pass
        return points, state, steps[0]

    return switching_meet


@njit(cache=True, error_model="numpy")
def _or_inf(x):
    """A curve's point, inf where it has none (dict.get(i, inf))."""
    return np.inf if np.isnan(x) else x

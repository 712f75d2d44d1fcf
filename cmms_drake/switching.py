"""The paper's switching-point integration (Shin and McKay 1985; Bobrow et al. 1985) on a grid.

Integrate sdot^2 = x along s (dx/ds = 2 sddot) forward from the start at the
maximum acceleration and backward from the end at the maximum deceleration,
with Heun's method (second order) on the gridpoints. Where the forward curve
runs into the maximum-velocity curve (MVC), the next switching point is the
first gridpoint on the MVC from which both a backward deceleration curve and
a forward acceleration curve stay admissible (a tangent or discontinuity
point of the MVC); integration restarts from it. The profile is the lowest of
the curves at each gridpoint. The acceleration bounds come from the same
stages as reachability (LPP or OLD), queried without a next-stage constraint.

Where a curve cannot step on below the MVC, it slides along it if the step onto
the MVC's next gridpoint has an admissible sddot at both ends: the segments of
the MVC that joint velocity limits make (the admissible sddot there is a whole
interval). Where torque and force limits make the MVC, the admissible sddot
pinches to a point on it and the curves switch there instead. The method
assumes the admissible speeds at each s fill [0, MVC]. Where its curves cannot be joined into an admissible profile it
raises :class:`~cmms_drake.errors.SwitchingError`; reachability handles such
problems.
"""

import numpy as np

from cmms_drake.errors import InfeasibleError, SwitchingError
from cmms_drake.reachability import Profile, stage_splits

#: Junction sddot may leave the admissible range by this fraction of its width (Heun's error).
_JUNCTION_SLACK = 1e-2


class _Integrator:
    """Heun steps over the stages; counts the steps it takes."""

    def __init__(self, stages, gridpoints):
        self.stages, self.s = stages, np.asarray(gridpoints, dtype=float).tolist()  # floats: the loops are Python's
        self.steps = 0
        self._mvc = {}
        # a stage sequence may answer a stage's u_bounds itself, without making the stage
        self.u_bounds = getattr(stages, "u_bounds", lambda i, x, sides=(-1, +1): stages[i].u_bounds(x, sides=sides))

    def mvc(self, i):
        if i not in self._mvc:
            top = self.stages[i].max_x()
            self._mvc[i] = -np.inf if top is None else top
        return self._mvc[i]

    def bound(self, i, x, side):
        """sddot_max (side +1) or sddot_min (side -1) at gridpoint i and sdot^2 = x, None if inadmissible."""
        step = self.u_bounds(i, max(x, 0.0), (side,))
        if step is None:
            return None
        return step.u_max if side > 0 else step.u_min

    def admits(self, i, x, u):
        """Whether sddot ``u`` is admissible at gridpoint i and sdot^2 = x (strictly)."""
        step = self.u_bounds(i, max(x, 0.0))
        return step is not None and step.u_min <= u <= step.u_max

    def slide(self, i, x, direction):
        """The MVC's sdot^2 at gridpoint i + direction if the step from (i, x) onto it is
        admissible at both ends (a velocity-limit segment of the MVC), else None."""
        j = i + direction
        target = self.mvc(j)
        if not np.isfinite(target):
            return None
        u = (target - x) / (2.0 * (self.s[j] - self.s[i]))
        return target if self.admits(i, x, u) and self.admits(j, target, u) else None

    def curve(self, start, x0, direction, stop):
        """Integrate from gridpoint ``start`` at x0 in ``direction`` (+1 forward at max
        acceleration, -1 backward at max deceleration) until ``stop(i, x)`` or the MVC.

        Returns:
            dict gridpoint -> x along the curve, and whether it ended on the MVC.
        """
        stepper = _Stepper(self, start, x0, direction)
        while stepper.advance():
            if stop(stepper.i, stepper.x):
                break
        return stepper.points, stepper.on_mvc


class _Stepper:
    """One integration curve advanced a Heun step at a time."""

    def __init__(self, integrator, start, x0, direction):
        self.integrator, self.direction = integrator, direction
        self.i, self.x, self.points = start, x0, {start: x0}
        self.on_mvc = False

    def advance(self):
        """One step; False at the end of the path or on the MVC (then ``on_mvc`` is True)."""
        integrator, d = self.integrator, self.direction
        if not 0 <= self.i + d <= len(integrator.s) - 1 or self.on_mvc:
            return False
        side = 1 if d > 0 else -1
        h = integrator.s[self.i + d] - integrator.s[self.i]
        u1 = integrator.bound(self.i, self.x, side)
        predicted = None if u1 is None else self.x + 2.0 * h * u1
        u2 = None if predicted is None or predicted < 0.0 else integrator.bound(self.i + d, predicted, side)
        integrator.steps += u1 is not None
        if u2 is None or self.x + h * (u1 + u2) < 0.0:
            slide = integrator.slide(self.i, self.x, d)
            if slide is None:
                self.on_mvc = True
                return False
            self.i, self.x = self.i + d, slide
        else:
            self.i, self.x = self.i + d, self.x + h * (u1 + u2)
        self.points[self.i] = self.x
        return True


def _meet(integrator, x_start, x_end, N):
    """Forward from the start and backward from the end, a step each in turn, until they cross.

    Returns:
        the forward and the backward ``_Stepper``: their ``points``, and ``on_mvc`` set on the
        forward one if it ran into the MVC before meeting the backward curve.
    """
    forward, backward = _Stepper(integrator, 0, x_start, +1), _Stepper(integrator, N, x_end, -1)
    compiled = getattr(integrator.stages, "switching_meet", None)
    if compiled is not None:  # the same steps in the sequence's compiled code
        points, state, steps = compiled(np.asarray(integrator.s), x_start, x_end)
        integrator.steps += int(steps)
        for stepper, found, (i, x, on_mvc) in zip((forward, backward), points, state):
            stepper.points = {int(k): float(found[k]) for k in np.flatnonzero(~np.isnan(found))}
            stepper.i, stepper.x, stepper.on_mvc = int(i), float(x), bool(on_mvc)
        return forward, backward
    while forward.i < backward.i and (forward.advance() | (forward.i < backward.i and backward.advance())):
        pass
    if forward.on_mvc or backward.on_mvc:
        # One ran into the MVC: the backward curve goes on to the start, the forward one
        # until it crosses the backward curve or runs into the MVC too.
        while backward.advance():
            pass
        while forward.advance() and forward.x < backward.points.get(forward.i, np.inf):
            pass
        if any(x >= backward.points.get(i, np.inf) for i, x in forward.points.items()):
            forward.on_mvc = False  # it crossed the backward curve before the MVC: they meet
        return forward, backward
    m = forward.i
    if forward.points[m] <= backward.points[m]:
        while forward.advance() and forward.x < backward.points[forward.i]:
            pass
    else:
        while backward.advance() and backward.x < forward.points[backward.i]:
            pass
    return forward, backward


def _lowest(curves, N):
    """The lowest x (N + 1,) of ``curves`` (dicts gridpoint -> x) at each gridpoint and the index
    of the curve giving it (the first of equal ones; inf and -1 where none has a finite x)."""
    values = np.full((len(curves), N + 1), np.inf)
    for k, points in enumerate(curves):
        if points:
            values[k, np.fromiter(points, dtype=int, count=len(points))] = np.fromiter(
                points.values(), dtype=float, count=len(points))
    values[np.isnan(values)] = np.inf
    source = np.argmin(values, axis=0)
    profile = values[source, np.arange(N + 1)]
    source[~(profile < np.inf)] = -1
    return profile, source


def _check_junctions(integrator, x, u, source):
    """Where the profile passes from one curve to another, its sddot must be admissible, as far
    as a Heun step's is: within the bounds at the stage's two ends (the step averages them).

    Raises:
        SwitchingError: at the first junction where it is not (by more than 1% of that
            range): the curves do not meet there.
    """
    s = integrator.s
    for i in np.flatnonzero(source[1:] != source[:-1]):
        ends = [integrator.u_bounds(j, max(x[j], 0.0)) for j in (i, i + 1)]
        if None not in ends:
            low, high = min(e.u_min for e in ends), max(e.u_max for e in ends)
            slack = _JUNCTION_SLACK * (high - low) + 1e-9
            if low - slack <= u[i] <= high + slack:
                continue
        raise SwitchingError(
            f"the switching integrator's curves do not meet between s = {s[i]:.6g} and "
            f"{s[i + 1]:.6g} (path acceleration {u[i]:.6g} 1/s^2 there is not admissible), as "
            "where the profile would have to follow the maximum-velocity curve or pass a gap in "
            "the admissible speeds; use integrator='reachability'", float(s[i]))


def _switch_point(integrator, after, N):
    """First gridpoint after ``after`` where the MVC can be left both ways (None if none)."""
    for j in range(after + 1, N):
        x = integrator.mvc(j) * (1.0 - 1e-9)
        if not np.isfinite(x):
            continue
        back = integrator.bound(j, x, -1)
        ahead = integrator.bound(j, x, +1)
        if back is None or ahead is None:
            continue
        h_back, h_ahead = integrator.s[j] - integrator.s[j - 1], integrator.s[j + 1] - integrator.s[j]
        if integrator.bound(j - 1, x - 2.0 * h_back * back, -1) is not None and \
                integrator.bound(j + 1, x + 2.0 * h_ahead * ahead, +1) is not None:
            return j, x
    return None


def _crossings(profile_from, profile_to, s):
    """s (k,) where the profile passes from an acceleration curve to a deceleration curve."""
    with np.errstate(invalid="ignore"):  # (inf - inf where neither curve reaches: not a crossing)
        d = profile_from - profile_to
    d0, d1 = d[:-1], d[1:]
    i = np.flatnonzero(np.isfinite(d0) & np.isfinite(d1) & (d0 < 0.0) & (d1 >= 0.0))
    return s[i] + (s[i + 1] - s[i]) * (-d0[i]) / (d1[i] - d0[i])


def switching_integration(stages, gridpoints, x_start=0.0, x_end=0.0):
    """The profile of the switching-point method, its switching points (s) and its step count."""
    s = np.asarray(gridpoints, dtype=float)
    N = s.size - 1
    integrator = _Integrator(stages, s)
    first, backward = _meet(integrator, x_start, x_end, N)
    forwards, backwards = [first.points], [backward.points]
    on_mvc, reached = first.on_mvc, first.i
    while on_mvc and reached < N:
        switch = _switch_point(integrator, reached, N)
        if switch is None:
            raise SwitchingError(f"no switching point on the maximum-velocity curve after s = {s[reached]:.6g}: "
                                 "use integrator='reachability'", float(s[reached]))
        start, x0 = switch
        current, _ = _lowest(forwards, N)
        decel, _ = integrator.curve(start, x0, -1, lambda i, x: x >= current[i])
        backwards.append(decel)
        below = lambda i, x: i in backward.points and x >= backward.points[i]
        forward, on_mvc = integrator.curve(start, x0, +1, below)
        forwards.append(forward)
        reached = max(forward)
    (accelerating, _), (braking, _) = _lowest(forwards, N), _lowest(backwards, N)
    x, source = _lowest(forwards + backwards, N)
    if not np.all(np.isfinite(x)):
        i = int(np.argmax(~np.isfinite(x)))
        raise InfeasibleError(f"the integration curves do not cover the path at s = {s[i]:.6g}",
                              float(s[i]), None)
    if x[0] < x_start * (1.0 - 1e-9) - 1e-12:
        raise InfeasibleError(f"the start speed sdot^2 = {x_start:.6g} cannot brake to the end speed",
                              float(s[0]), float(np.sqrt(x_start)))
    u = np.diff(x) / (2.0 * np.diff(s))
    _check_junctions(integrator, x, u, source)
    profile = Profile(s, x, u, _alphas(stages, x, u), None)
    return profile, _crossings(accelerating, braking, s), integrator.steps


def _alphas(stages, x, u):
    """The split per stage at (x_i, u_i) for split stages (see :func:`stage_splits`), else None."""
    if getattr(stages, "split_free", False):
        return None  # (without making every stage to ask it)
    if hasattr(stages, "splits_at"):  # the same questions in the sequence's compiled code
        return stages.splits_at(x, u)
    return stage_splits([stage.split_at(max(xi, 0.0), ui) for stage, xi, ui in zip(stages, x, u)])

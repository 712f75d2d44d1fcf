"""The integrators on a toy phase plane whose maximum-velocity curve dips: the switching
integrator must leave the MVC at a switching point, and both must agree.

The stages are the integrators' only view of a problem (toppra's layering), so a toy stage
exercises them without any robot: |sddot| <= A sqrt(1 - sdot^2 / m(s)), so that, as with
torque limits, the admissible sddot pinches to a point on the MVC sdot^2 = m(s).
"""

import numpy as np
import pytest

from cmms_drake.reachability import reachability
from cmms_drake.stages import StageStep
from cmms_drake.switching import switching_integration
from cmms_drake.trajectories import stage_times

A = 1.0


def mvc(s):
    """sdot^2 limit with a narrow dip at s = 0.5 (a velocity-limited point)."""
    return 0.6 - 0.5 * np.exp(-((s - 0.5) / 0.04) ** 2)


class ToyStage:
    def __init__(self, s, delta):
        self.s, self.delta, self.m = s, delta, mvc(s)

    def _u_range(self, x, next_range):
        bound = A * np.sqrt(max(0.0, 1.0 - x / self.m))
        low, high = -bound, bound
        if next_range is not None and self.delta > 0:
            low = max(low, (next_range[0] - x) / (2 * self.delta))
            high = min(high, (next_range[1] - x) / (2 * self.delta))
        return low, high

    def u_bounds(self, x, next_range=None, sides=(-1, 1)):
        if not 0 <= x <= self.m * (1 + 1e-12):
            return None
        low, high = self._u_range(x, next_range)
        return StageStep(low, high, None, None) if low <= high + 1e-12 else None

    def x_range(self, next_range):
        # Dense scan, then bisection at both ends of the admissible x (a toy: no closed form).
        xs = np.linspace(0.0, self.m, 201)
        ok = np.array([self.u_bounds(x, next_range) is not None for x in xs])
        if not ok.any():
            return None
        first, last = np.flatnonzero(ok)[[0, -1]]
        low = xs[first] if first == 0 else self._edge(xs[first], xs[first - 1], next_range)
        high = xs[last] if last == xs.size - 1 else self._edge(xs[last], xs[last + 1], next_range)
        return low, high

    def _edge(self, inside, outside, next_range):
        for _ in range(60):
            middle = 0.5 * (inside + outside)
            if self.u_bounds(middle, next_range) is not None:
                inside = middle
            else:
                outside = middle
        return inside

    def max_x(self):
        return self.m

    def split_at(self, x, u):
        return None


def stages_on(grid):
    deltas = np.append(np.diff(grid), 0.0)
    return [ToyStage(s, d) for s, d in zip(grid, deltas)]


@pytest.mark.parametrize("N", [201, 401])
def test_switching_leaves_the_mvc_where_reachability_touches_it(N):
    grid = np.linspace(0, 1, N)
    stages = stages_on(grid)
    reach = reachability(stages, grid)
    switch, switches, steps = switching_integration(stages, grid)
    # Both touch the dip of the MVC and never pass it.
    k = np.argmin(np.abs(grid - 0.5))
    for profile in (reach, switch):
        assert np.all(profile.x <= mvc(grid) * (1 + 1e-9))
        assert profile.x[k] == pytest.approx(mvc(0.5), rel=0.05)
    # Two accelerate-to-brake switches: before the dip and before the end.
    assert len(switches) == 2 and switches[0] < 0.5 < switches[1]
    # ... and the curve left the MVC at a switching point near the dip's bottom.
    assert 0.45 < grid[np.argmax(switch.x[:N // 2 + 20] / mvc(grid[:N // 2 + 20]))] < 0.55
    t_reach = stage_times(grid, reach.x)[-1]
    t_switch = stage_times(grid, switch.x)[-1]
    assert t_switch == pytest.approx(t_reach, rel=5e-3)
    assert steps >= N - 1


def test_bang_bang_without_a_dip_matches_the_closed_form():
    # With a far MVC, |sddot| <= ~1 over s in [0, 1] from rest to rest: t ~ 2 sqrt(1 / A) = 2.
    grid = np.linspace(0, 1, 401)
    stages = [ToyStage(s, d) for s, d in zip(grid, np.append(np.diff(grid), 0.0))]
    for stage in stages:
        stage.m = 1e6
    for profile in (reachability(stages, grid), switching_integration(stages, grid)[0]):
        assert stage_times(grid, profile.x)[-1] == pytest.approx(2.0, rel=2e-3)

"""Reachability analysis (TOPP-RA; Pham and Pham 2018) over the stages of :mod:`cmms_drake.stages`.

A backward pass computes the controllable sets K_i = [x_lo, x_hi] of sdot^2
(from which the end speed can still be reached), then a forward greedy pass
takes the largest sddot at each stage that keeps the next sdot^2 in K_{i+1}.
The passes know the stages only through ``x_range`` and ``u_bounds``, or through the stage
sequence's own ``backward_pass`` and ``forward_pass`` where it has them (compiled).
"""

from typing import NamedTuple

import numpy as np

from cmms_drake.errors import InfeasibleError


class Profile(NamedTuple):
    """A phase-plane profile on N + 1 gridpoints.

    Attributes:
        gridpoints: s_i, shape (N + 1,).
        x: sdot^2 at each gridpoint, shape (N + 1,), 1/s^2.
        u: sddot of each stage (constant over [s_i, s_{i+1}]), shape (N,), 1/s^2.
        alpha: load share of arm 1 per stage, shape (N,) (OLD over K > 2 arms: the
            shares, (N, K)), or None (LPP).
        controllable: K_i of the backward pass, shape (N + 1, 2) (None if not computed).
    """

    gridpoints: np.ndarray
    x: np.ndarray
    u: np.ndarray
    alpha: object
    controllable: object


def controllable_sets(stages, gridpoints, x_end):
    """Backward pass: K_i for i = N..0 (shape (N + 1, 2)); raises InfeasibleError."""
    N = len(gridpoints) - 1
    K, failed = stages.backward_pass(x_end) if hasattr(stages, "backward_pass") else _backward_pass(stages, x_end)
    if failed == N:
        raise InfeasibleError(f"the end speed sdot^2 = {x_end:.6g} is not admissible at s = "
                              f"{gridpoints[N]:.6g}", float(gridpoints[N]), float(np.sqrt(x_end)))
    if failed >= 0:
        raise InfeasibleError(
            f"from no speed at s = {gridpoints[failed]:.6g} can the arms still brake (or hold the "
            "object) within their limits to reach the end speed: the path cannot be traversed",
            float(gridpoints[failed]), None)
    return K


def _backward_pass(stages, x_end):
    """The backward pass over the stages' ``x_range``: K (N + 1, 2) and the stage where it
    ends (-1: none; N: x_end is not admissible at the last gridpoint)."""
    N = len(stages) - 1
    K = np.full((N + 1, 2), float(x_end))
    if stages[N].u_bounds(x_end) is None:
        return K, N
    for i in range(N - 1, -1, -1):
        step = stages[i].x_range((K[i + 1, 0], K[i + 1, 1]))
        if step is None:
            return K, i
        K[i] = step
    return K, -1


def reachability(stages, gridpoints, x_start=0.0, x_end=0.0):
    """The time-optimal :class:`Profile` from sdot^2 = x_start at s_0 to x_end at s_N.

    Raises:
        InfeasibleError: naming the first infeasible s, or the unreachable start speed.
    """
    gridpoints = np.asarray(gridpoints, dtype=float)
    K = controllable_sets(stages, gridpoints, x_end)
    if not K[0, 0] - 1e-9 * max(1.0, K[0, 0]) <= x_start <= K[0, 1] + 1e-9 * max(1.0, K[0, 1]):
        raise InfeasibleError(
            f"the start speed sdot^2 = {x_start:.6g} at s = {gridpoints[0]:.6g} is outside the "
            f"controllable set [{K[0, 0]:.6g}, {K[0, 1]:.6g}]: the end cannot be reached from it",
            float(gridpoints[0]), float(np.sqrt(max(x_start, 0.0))))
    if hasattr(stages, "forward_pass"):
        x, u, alpha, failed = stages.forward_pass(K, x_start)
    else:
        x, u, alpha, failed = _forward_pass(stages, gridpoints, K, x_start)
    if failed >= 0:
        raise InfeasibleError(f"forward pass lost the controllable set at s = {gridpoints[failed]:.6g}",
                              float(gridpoints[failed]), float(np.sqrt(x[failed])))
    return Profile(gridpoints, x, u, alpha, K)


def _forward_pass(stages, gridpoints, K, x_start):
    """The greedy forward pass over the stages' ``u_bounds``: sdot^2 (N + 1,), sddot (N,), the
    split of each stage (:func:`stage_splits`) and the stage where K was lost (-1: none)."""
    N = len(gridpoints) - 1
    x, u, alpha = [0.0] * (N + 1), [0.0] * N, []
    grid, sets = gridpoints.tolist(), K.tolist()  # floats: the loop is Python's
    x[0] = min(max(float(x_start), sets[0][0]), sets[0][1])
    for i in range(N):
        step = stages[i].u_bounds(x[i], sets[i + 1], sides=(+1,))
        if step is None:
            return np.array(x), np.array(u), None, i
        delta = grid[i + 1] - grid[i]
        x[i + 1] = min(max(x[i] + 2.0 * delta * step.u_max, sets[i + 1][0]), sets[i + 1][1])
        u[i] = (x[i + 1] - x[i]) / (2.0 * delta)
        # Where the next controllable set, not a limit, caps sddot, a split method's optimum is
        # flat over the alphas that reach the cap; split_at takes the one nearest the limit's.
        cap = (sets[i + 1][1] - x[i]) / (2.0 * delta)
        clipped = abs(u[i] - step.u_max) > 1e-9 * max(1.0, abs(step.u_max)) \
            or abs(step.u_max - cap) <= 1e-9 * max(1.0, abs(cap))
        alpha.append(stages[i].split_at(x[i], u[i]) if clipped else step.alpha_max)
    return np.array(x), np.array(u), stage_splits(alpha), -1


def stage_splits(values):
    """The load split of each stage as an array, (N,) (two arms: alpha) or (N, K) (the
    shares), NaN where none was found; None if no stage has one (LPP)."""
    if all(value is None for value in values):
        return None
    width = next(np.size(value) for value in values if value is not None)
    splits = np.array([np.full(width, np.nan) if value is None else np.ravel(value) for value in values])
    return splits[:, 0] if width == 1 else splits

"""Joint velocity and acceleration limits as rows in (sddot, sdot^2): the canonical form the
stages share (toppra's "linear second order" constraints, with the wrenches kept elsewhere).

Along the joint path q(s) traversed at (sdot, sddot) = (sqrt(x), u):

    qdot_j  = q_j'(s) sdot,                   |q_j'| sdot <= v_j   <=>  q_j'^2 x <= v_j^2
    qddot_j = q_j'(s) u + q_j''(s) x,         |q_j' u + q_j'' x| <= a_j

Both are linear in (u, x) and independent of the load split, so they stack onto the torque
rows of eq. (21)-(23) as rows with no alpha terms (:func:`kinematic_rows`), and enter the LP
of eq. (10)-(13) as the same rows on its (sddot, sdot^2) variables.
"""

from typing import NamedTuple

import numpy as np

from cmms_drake.old import StageRows


class KinematicLimits(NamedTuple):
    """Symmetric joint limits, stacked over the arms, shape (n,): velocity in rad/s (or m/s),
    acceleration in rad/s^2 (or m/s^2); inf where unbounded."""

    velocity: np.ndarray
    acceleration: np.ndarray

    @property
    def bounded(self):
        """Whether any joint has a finite velocity or acceleration limit."""
        return bool(np.isfinite(self.velocity).any() or np.isfinite(self.acceleration).any())


def kinematic_rows(coefficients, limits):
    """The velocity and acceleration rows at one path point (or m), as alpha-free :class:`StageRows`.

    Args:
        coefficients: :class:`~cmms_drake.dynamics.DynamicsCoefficients` (uses q', q''), or a
            :class:`~cmms_drake.dynamics.CoefficientSeries` (rows of shape (m, rows)).
        limits: :class:`KinematicLimits`; only joints with a finite limit give a row.

    Returns:
        StageRows of the rows (velocity rows first): value = a0 u + p0 x within [lower, upper].
    """
    v = np.flatnonzero(np.isfinite(limits.velocity))
    a = np.flatnonzero(np.isfinite(limits.acceleration))
    dq, ddq = coefficients.dq, coefficients.ddq
    zero = np.zeros(dq.shape[:-1] + (v.size + a.size,))
    bounds = lambda values: np.broadcast_to(values, zero.shape).copy()
    with np.errstate(over="ignore"):  # (a speed limit past 1e154 bounds sdot^2 by inf: not at all)
        squared = limits.velocity[v] ** 2
    return StageRows(
        a0=np.concatenate([np.zeros(dq.shape[:-1] + (v.size,)), dq[..., a]], axis=-1), a1=zero,
        p0=np.concatenate([dq[..., v] ** 2, ddq[..., a]], axis=-1), p1=zero, q0=zero, q1=zero,
        lower=bounds(np.concatenate([np.full(v.size, -np.inf), -limits.acceleration[a]])),
        upper=bounds(np.concatenate([squared, limits.acceleration[a]])))


def kinematic_ratios(dq, ddq, sdot, sddot, limits):
    """|qdot| / v and |qddot| / a of a motion at m samples: two arrays of shape (m, n) (0 where
    unbounded; inf where a ratio passes floating point), from q' and q'' (m, n) and sdot, sddot (m,)."""
    sdot, sddot = np.asarray(sdot)[:, None], np.asarray(sddot)[:, None]
    with np.errstate(over="ignore"):
        velocity = np.abs(dq * sdot) / limits.velocity
        acceleration = np.abs(dq * sddot + ddq * sdot ** 2) / limits.acceleration
    return velocity, acceleration

"""Object paths the tests share."""

import numpy as np

from cmms_drake.path import ObjectPath, PathPoint


class TurningArc(ObjectPath):
    """A curved paper-plane path on which the bar turns: p(s) on a circle arc, theta(s) = 0.3 s^2 + theta0."""

    centre, radius = np.array([0.5, 0.9]), 0.25

    def __init__(self, theta0=0.0):
        self.theta0 = theta0

    def evaluate_many(self, s):
        s = np.asarray(s, dtype=float)
        phi = 2.0 + 0.8 * s
        direction = np.stack([np.cos(phi), np.sin(phi)], axis=1)
        tangent = np.stack([-np.sin(phi), np.cos(phi)], axis=1)
        return PathPoint(self.centre + self.radius * direction, 0.8 * self.radius * tangent,
                         -0.64 * self.radius * direction, 0.3 * s ** 2 + self.theta0, 0.6 * s,
                         np.full(s.size, 0.6))


class Line(ObjectPath):
    """A straight paper-plane path from ``start`` to ``end`` (m) at a fixed angle theta (rad)."""

    def __init__(self, start, end, theta=0.0):
        self.start, self.end, self.theta = np.asarray(start, float), np.asarray(end, float), float(theta)

    def evaluate_many(self, s):
        s = np.asarray(s, dtype=float)
        zero = np.zeros(s.size)
        return PathPoint(self.start + s[:, None] * (self.end - self.start), np.tile(self.end - self.start, (s.size, 1)),
                         np.zeros((s.size, 2)), zero + self.theta, zero, zero)

"""The object's path in the paper's plane as a function of s in [0, 1] (paper Sec. 2.2).

A path gives the object's centre of mass p(s) and its rotation angle theta(s)
in the paper's plane with their first and second derivatives in s, exactly.
:class:`StraightLinePath` is the paper's Sec. 5 path; a curved path or a
rotating object subclasses :class:`ObjectPath`.
"""

from typing import NamedTuple

import numpy as np

from cmms_drake.errors import CmmsError


class PathPoint(NamedTuple):
    """The object's pose and its s-derivatives at one s, in the paper's plane.

    Attributes:
        p, dp, ddp: centre of mass p(s), p'(s), p''(s), shape (2,), m.
        theta, dtheta, ddtheta: rotation angle (counter-clockwise) and its
            derivatives, rad.
    """

    p: np.ndarray
    dp: np.ndarray
    ddp: np.ndarray
    theta: float
    dtheta: float
    ddtheta: float


def check_path_parameter(s):
    """``s`` as a float in [0, 1], or the package's error."""
    try:
        value = float(s)
    except (TypeError, ValueError):
        raise CmmsError(f"path parameter s must be a number, got {s!r}") from None
    if not np.isfinite(value) or not 0.0 <= value <= 1.0:
        raise CmmsError(f"path parameter s must lie in [0, 1], got {s!r}")
    return value


class ObjectPath:
    """Base class of object paths, s in [0, 1] (normalized, REFERENCE.md Sec. 1)."""

    def evaluate(self, s):
        """The :class:`PathPoint` at ``s``."""
        raise NotImplementedError

    def frame(self, s):
        """The path frame of eq. (8) in the paper's plane at ``s``.

        Returns:
            (e_t, e_n): unit tangent and in-plane normal (e_t turned +90 deg),
            each shape (2,); the binormal is the plane's normal.
        """
        dp = self.evaluate(s).dp
        norm = np.linalg.norm(dp)
        if norm == 0.0:
            raise CmmsError(f"the path has no tangent at s = {s}: p'(s) = 0")
        e_t = dp / norm
        return e_t, np.array([-e_t[1], e_t[0]])


class StraightLinePath(ObjectPath):
    """p(s) = start + s (end - start), constant angle (paper Sec. 5).

    Args:
        start, end: (x, y) of the centre of mass at s = 0 and s = 1, m.
        theta: the constant rotation angle of the object, rad.
    """

    def __init__(self, start, end, theta=0.0):
        self.start = np.array(start, dtype=float)
        self.end = np.array(end, dtype=float)
        self.theta = float(theta)
        if np.allclose(self.start, self.end):
            raise CmmsError(f"straight path from {start} to {end} has no length")

    def evaluate(self, s):
        s = check_path_parameter(s)
        delta = self.end - self.start
        return PathPoint(self.start + s * delta, delta, np.zeros(2), self.theta, 0.0, 0.0)

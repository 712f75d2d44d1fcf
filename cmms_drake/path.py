"""The object's path in the paper's plane as a function of s in [0, 1] (paper Sec. 2.2).

A path gives the object's centre of mass p(s) and its rotation angle theta(s)
in the paper's plane with their first and second derivatives in s, exactly.
:class:`StraightLinePath` is the paper's Sec. 5 path; a curved path or a
rotating object subclasses :class:`ObjectPath`.
"""

from typing import NamedTuple

import numpy as np

from cmms_drake.errors import CmmsError, plain, real_array


class PathPoint(NamedTuple):
    """The object's pose and its s-derivatives at one s, in the paper's plane.

    Attributes:
        p, dp, ddp: centre of mass p(s), p'(s), p''(s), shape (2,), m
            (shape (m, 2) from :meth:`ObjectPath.evaluate_many`).
        theta, dtheta, ddtheta: rotation angle (counter-clockwise) and its
            derivatives, rad (shape (m,) from ``evaluate_many``).
    """

    p: np.ndarray
    dp: np.ndarray
    ddp: np.ndarray
    theta: float
    dtheta: float
    ddtheta: float


def check_path_parameter(s):
    """``s`` as a float in [0, 1], or the package's error (bools and strings are not numbers)."""
    if isinstance(s, (bool, np.bool_, str, bytes)):
        raise CmmsError(f"path parameter s must be a number, got {plain(s)}")
    try:
        value = float(s)
    except (TypeError, ValueError):
        raise CmmsError(f"path parameter s must be a number, got {plain(s)}") from None
    if not np.isfinite(value) or not 0.0 <= value <= 1.0:
        raise CmmsError(f"path parameter s must lie in [0, 1], got {plain(s)}")
    return value


def check_path_parameters(s):
    """``s`` (m,) as a float array in [0, 1], or the package's error (bools and strings are not
    numbers)."""
    values = np.asarray(s)
    given = values if isinstance(s, np.ndarray) else np.asarray(s, dtype=object)  # a list keeps its bools
    if values.dtype.kind in "bSU" or (given.dtype.kind == "O" and any(
            isinstance(value, (bool, np.bool_, str, bytes)) for value in given.ravel())):
        raise CmmsError(f"path parameters s must be numbers (not bools or strings), got {plain(s)}")
    try:
        values = values.astype(float)
    except (TypeError, ValueError):
        raise CmmsError(f"path parameters s must be numbers, got {type(s).__name__}") from None
    if values.ndim != 1:
        raise CmmsError(f"path parameters s must be a 1-D array, got shape {values.shape}")
    outside = ~((values >= 0.0) & (values <= 1.0))  # NaN fails too
    if outside.any():
        raise CmmsError(f"path parameters s must lie in [0, 1], got {values[outside.argmax()]:.6g}")
    return values


class ObjectPath:
    """Base class of planar object paths, s in [0, 1] (normalized: the paper's switching points lie in it).

    Subclasses implement :meth:`evaluate_many`.
    """

    def evaluate_many(self, s):
        """The :class:`PathPoint` at the m values ``s``: p, dp, ddp shape (m, 2), angles (m,)."""
        raise NotImplementedError

    def evaluate(self, s):
        """The :class:`PathPoint` at one ``s``: p, dp, ddp shape (2,), angles float."""
        point = self.evaluate_many(np.array([check_path_parameter(s)]))
        return PathPoint(*(part[0] for part in point))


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

    def evaluate_many(self, s):
        s = np.asarray(s, dtype=float)
        delta = self.end - self.start
        m = s.size
        return PathPoint(self.start + s[:, None] * delta, np.tile(delta, (m, 1)), np.zeros((m, 2)),
                         np.full(m, self.theta), np.zeros(m), np.zeros(m))


def checked_path_points(path, s):
    """``path.evaluate_many(s)`` of a user's planar path, validated: a :class:`PathPoint` of
    finite float arrays p, dp, ddp (m, 2) and theta, dtheta, ddtheta (m,).

    Raises:
        CmmsError: if ``evaluate_many`` raises (naming the path's class) or returns anything
            else; the message names the field and the first bad s.
    """
    s = np.asarray(s, dtype=float)
    name = type(path).__name__
    try:
        point = path.evaluate_many(s)
    except (CmmsError, KeyboardInterrupt):
        raise
    except BaseException as error:  # pydrake reports some failures as SystemExit
        raise CmmsError(f"{name}.evaluate_many failed: {type(error).__name__}: {error}") from error
    if not isinstance(point, tuple) or len(point) != 6:
        raise CmmsError(f"{name}.evaluate_many must return a PathPoint (p, dp, ddp, theta, dtheta, ddtheta), "
                        f"got {type(point).__name__}")
    fields = []
    for field, value, shape in zip(PathPoint._fields, point, [(s.size, 2)] * 3 + [(s.size,)] * 3):
        try:
            array = real_array(value)
        except (TypeError, ValueError):
            raise CmmsError(f"{name}.evaluate_many: {field} must be real numbers, got {type(value).__name__}") from None
        if array.shape != shape:
            raise CmmsError(f"{name}.evaluate_many: {field} must have shape {shape} for {s.size} values of s, "
                            f"got {array.shape}")
        if not np.isfinite(array).all():
            bad = ~np.isfinite(array.reshape(s.size, -1)).all(axis=1)
            raise CmmsError(f"{name}.evaluate_many: {field} is not finite at s = {s[bad.argmax()]:.6g}")
        fields.append(array)
    return PathPoint(*fields)

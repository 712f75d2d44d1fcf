"""The errors cmms_drake raises: every one is a ``ValueError`` subclass."""

import numbers

import numpy as np


class CmmsError(ValueError):
    """Bad input to cmms_drake: the message says what is wrong and where."""


class UnreachableError(CmmsError):
    """A pose of the object path cannot be reached by an arm (names s and the arm)."""


class InfeasibleError(CmmsError):
    """No admissible path acceleration exists (names s, sdot and the binding limits).

    Attributes:
        s: the path parameter where the problem is infeasible (None if unknown).
        sdot: the path speed there, 1/s (None if unknown).
    """

    def __init__(self, message, s=None, sdot=None):
        super().__init__(message)
        self.s = s
        self.sdot = sdot


class DiscretizationError(CmmsError):
    """The planned motion passes a torque limit between gridpoints by more than the tolerance.

    Attributes:
        s: where it passes the limit most (of the samples checked; a peak between two
            samples is named by the one next to it, with the peak's ratio).
        ratio: |tau| / limit there (> 1).
    """

    def __init__(self, message, s=None, ratio=None):
        super().__init__(message)
        self.s = s
        self.ratio = ratio


class SwitchingError(CmmsError):
    """The switching-point integrator cannot join its curves into a profile (names s);
    reachability handles such problems.

    Attributes:
        s: where the curves fail to meet.
    """

    def __init__(self, message, s=None):
        super().__init__(message)
        self.s = s


def plain(value):
    """``repr`` of a value for a message, numpy scalars and arrays as plain Python numbers."""
    tolist = getattr(value, "tolist", None)
    return repr(tolist() if callable(tolist) else value)


#: The largest whole number the package takes for counts of gridpoints, refinements and samples.
MAX_COUNT = 10 ** 6


def check_count(value, minimum, message):
    """``value`` as an int if it is a whole number (not a bool) in [``minimum``, :data:`MAX_COUNT`],
    else CmmsError(f"{message}, got {value}")."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < minimum:
        raise CmmsError(f"{message}, got {plain(value)}")
    if value > MAX_COUNT:
        raise CmmsError(f"{message} and at most {MAX_COUNT}, got {plain(value)}")
    return int(value)


def check_indices(name, values, m):
    """``values`` as an int64 array (k,) of whole numbers in [0, m) (the samples' points, which
    compiled loops read without checking bounds), or the package's error naming ``name``."""
    array = np.asarray(values)
    if array.ndim != 1 or array.dtype.kind not in "iu" or (array.size and not (
            0 <= array.min() and array.max() < m)):
        raise CmmsError(f"{name} must be whole numbers in [0, {m}), a sample's point each, got {plain(values)}")
    return np.ascontiguousarray(array, dtype=np.int64)


def check_shape(name, value, shape):
    """``value`` as a C-contiguous float array of ``shape`` (inf and NaN allowed: they propagate),
    or the package's error naming ``name`` (what compiled loops, which check no bounds, read)."""
    try:
        array = np.ascontiguousarray(real_array(value))
    except (TypeError, ValueError):
        raise CmmsError(f"{name} must be numbers, got {plain(value)}") from None
    if array.shape != tuple(shape):
        raise CmmsError(f"{name} must have shape {tuple(shape)}, got {array.shape}")
    return array


def check_finite(name, value, shape):
    """``value`` as a float array of ``shape`` with finite entries, or the package's error naming
    ``name`` (bools and strings are not numbers)."""
    try:
        array = real_array(value)
    except (TypeError, ValueError):
        raise CmmsError(f"{name} must be numbers, got {plain(value)}") from None
    if np.asarray(value).dtype.kind == "b" or array.shape != shape or not np.all(np.isfinite(array)):
        raise CmmsError(f"{name} must be finite numbers of shape {shape}, got {plain(value)}")
    return array


def real_array(value):
    """``value`` as a float array; TypeError where it holds complex numbers (which a cast to float
    would silently cut to their real part) and where numpy cannot make numbers of it."""
    if np.iscomplexobj(value):
        raise TypeError("complex numbers")
    return np.array(value, dtype=float)

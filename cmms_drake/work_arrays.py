"""Large work arrays, recycled per thread once nothing refers to them.

A plan of a large system makes a few arrays of megabytes (the circuits' minors and sums, the
half-planes: :mod:`cmms_drake.circuits`) and drops them at its end. Under glibc's default
allocator such arrays come fresh from the operating system each time (memory freed at the top of
the heap is given back), and every fresh 4 kB page costs a fault of about a microsecond: some
2300 faults a plan for the UR5 pair at 100 gridpoints, and 1900 for case 5.2 at 400.
:func:`empty` hands out such arrays from the thread's own arrays of the same shape that nothing
else refers to any more (the thread keeps them, as glibc would keep the memory if told to:
``MALLOC_TRIM_THRESHOLD_``), so the next plan of the same size writes into memory already
mapped: the UR5 pair's plan then faults no page, and takes about 1.8 ms less (of 15.7).

An array handed out is the caller's as long as anything refers to it, a view or a result that
keeps it (its reference count, CPython's): only then is it handed out again. A thread keeps
:data:`MAX_BYTES` at most; arrays smaller than :data:`MIN_BYTES` are numpy's own.
"""

import sys
import threading

import numpy as np

from cmms_drake.errors import CmmsError, check_count, plain

#: Arrays of fewer bytes are numpy's own (the allocator reuses freed memory of such sizes).
MIN_BYTES = 1 << 18

#: The most bytes of arrays a thread keeps for reuse.
MAX_BYTES = 1 << 26

_THREAD = threading.local()


def empty(shape):
    """A float64 array of ``shape`` (a tuple of whole numbers), uninitialized as np.empty's: one
    of this thread's kept arrays of that shape that nothing refers to any more, else a new one
    (kept for reuse while the thread keeps fewer than :data:`MAX_BYTES`)."""
    if not isinstance(shape, tuple):
        raise CmmsError(f"shape must be a tuple of whole numbers >= 0, got {plain(shape)}")
    shape = tuple(check_count(n, 0, "shape must be a tuple of whole numbers >= 0") for n in shape)
    size = 8 * int(np.prod(shape, dtype=np.int64))
    if size < MIN_BYTES:
        return np.empty(shape)
    kept = _kept()
    for k in range(len(kept)):
        # references: the list's and getrefcount's argument alone (then no view or result holds it)
        if kept[k].shape == shape and sys.getrefcount(kept[k]) == 2:
            array = kept.pop(k)
            kept.append(array)  # (the most recently used last)
            return array
    array = np.empty(shape)
    _make_room(kept, size)
    if sum(each.nbytes for each in kept) + size <= MAX_BYTES:
        kept.append(array)
    return array


def kept_bytes():
    """The bytes of the arrays this thread keeps (in use or free)."""
    return sum(array.nbytes for array in _kept())


def clear():
    """Forget this thread's kept arrays (those in use stay their holders')."""
    _kept().clear()


def _kept():
    if not hasattr(_THREAD, "arrays"):
        _THREAD.arrays = []
    return _THREAD.arrays


def _make_room(kept, size):
    """Forget the least recently used of the free ``kept`` arrays until ``size`` more bytes fit."""
    k = 0
    while k < len(kept) and sum(array.nbytes for array in kept) + size > MAX_BYTES:
        if sys.getrefcount(kept[k]) == 2:
            del kept[k]
        else:
            k += 1

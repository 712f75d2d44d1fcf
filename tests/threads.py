"""Running one call in several threads at once, for the tests of thread safety."""

import threading

import numpy as np


def assert_threads_agree(call, expected, count=4):
    """Run ``call()`` in ``count`` threads started together; each must return ``expected`` (a
    tuple of arrays) exactly."""
    results = [None] * count
    barrier = threading.Barrier(count)

    def work(slot):
        barrier.wait()
        results[slot] = call()

    threads = [threading.Thread(target=work, args=(slot,)) for slot in range(count)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    for result in results:
        for part, reference in zip(result, expected, strict=True):
            np.testing.assert_array_equal(part, reference)

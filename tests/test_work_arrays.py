import threading

import numpy as np
import pytest

from cmms_drake import CmmsError, CmmsProblem, paper_scenario, plan, work_arrays

SHAPE = (6, 100, 210)  # the circuits' sums of case 5.2 at 100 gridpoints: 1 MB


@pytest.fixture(autouse=True)
def fresh():
    work_arrays.clear()
    yield
    work_arrays.clear()


def test_an_array_nothing_refers_to_is_handed_out_again():
    first = work_arrays.empty(SHAPE)
    address = first.__array_interface__["data"][0]
    del first
    again = work_arrays.empty(SHAPE)
    assert again.__array_interface__["data"][0] == address
    assert again.shape == SHAPE and again.dtype == np.float64 and again.flags.writeable


def test_an_array_in_use_is_not_handed_out_again():
    first = work_arrays.empty(SHAPE)
    first[:] = 1.0
    view = first[2]  # a view keeps it the caller's
    del first
    second = work_arrays.empty(SHAPE)
    second[:] = 2.0
    assert np.all(view == 1.0)
    del view
    assert work_arrays.empty(SHAPE).__array_interface__["data"][0] != second.__array_interface__["data"][0]


def test_other_shapes_and_small_arrays_are_new():
    first = work_arrays.empty(SHAPE)
    address = first.__array_interface__["data"][0]
    del first
    assert work_arrays.empty((6, 210, 100)).__array_interface__["data"][0] != address
    small = work_arrays.empty((10, 10))
    assert small.shape == (10, 10) and work_arrays.kept_bytes() == 2 * 8 * np.prod(SHAPE)


def test_a_thread_keeps_its_own_arrays_within_the_bound():
    count = work_arrays.MAX_BYTES // (8 * np.prod(SHAPE))
    arrays = [work_arrays.empty(SHAPE) for _ in range(count + 3)]  # all in use: the last are not kept
    assert work_arrays.kept_bytes() <= work_arrays.MAX_BYTES
    del arrays
    work_arrays.empty((3,) + SHAPE[1:])  # a new shape makes room by forgetting free ones
    assert work_arrays.kept_bytes() <= work_arrays.MAX_BYTES
    seen = []
    thread = threading.Thread(target=lambda: seen.append(work_arrays.kept_bytes()))
    thread.start()
    thread.join()
    assert seen == [0]


def test_plans_of_two_threads_on_recycled_arrays_equal_one_alone():
    problem = CmmsProblem(paper_scenario("5.2"))
    grid = np.linspace(0.0, 1.0, 100)
    alone = plan(problem.scenario, "lpp", gridpoints=grid, problem=problem)
    planned = [None, None]

    def run(k):
        own = CmmsProblem(paper_scenario("5.2"))  # (a problem of its own: plans of one problem take turns)
        planned[k] = [plan(own.scenario, "lpp", gridpoints=grid, problem=own).sdot for _ in range(3)]

    threads = [threading.Thread(target=run, args=(k,)) for k in range(2)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    for sdots in planned:
        for sdot in sdots:
            np.testing.assert_array_equal(sdot, alone.sdot)


@pytest.mark.parametrize("shape", [[6, 100], (6, -1), (6, 2.5), ("6",), (True, 3), 600])
def test_bad_shapes_are_refused(shape):
    with pytest.raises(CmmsError, match="shape must be a tuple of whole numbers"):
        work_arrays.empty(shape)

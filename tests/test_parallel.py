"""Tests of corrugation.parallel."""

import pytest

from corrugation.parallel import ordered_map


def square(x):
    """A picklable function for the process pool."""
    return x * x


@pytest.mark.parametrize("processes", [False, True], ids=["threads", "processes"])
def test_results_come_back_in_input_order_with_progress(processes):
    """Results follow the inputs whatever the completion order; progress reaches the total."""
    calls = []
    result = ordered_map(square, range(20), workers=2, processes=processes,
                         progress=lambda done, total: calls.append((done, total)))
    assert result == [x * x for x in range(20)]
    assert calls[-1] == (20, 20)
    assert [done for done, _ in calls] == sorted(done for done, _ in calls)
    assert len(calls) == (20 if not processes else 10)


def test_an_exception_in_a_worker_reaches_the_caller():
    """A failing item raises in the caller, not silently dropped."""
    with pytest.raises(ZeroDivisionError):
        ordered_map(lambda x: 1 / x, [1, 0, 2], workers=2)

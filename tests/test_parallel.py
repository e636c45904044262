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


def worker_pid(_):
    """The worker's process id, after a pause that keeps every worker busy (picklable)."""
    import os
    import time
    time.sleep(0.05)
    return os.getpid()


def test_the_process_pool_is_kept_between_calls():
    """Two calls run on the same worker processes, so their caches survive."""
    first = set(ordered_map(worker_pid, range(8), workers=2, processes=True))
    second = set(ordered_map(worker_pid, range(8), workers=2, processes=True))
    assert first == second


def crash(x):
    """Kill the worker process on item 1 (picklable)."""
    import os
    if x == 1:
        os._exit(1)
    return x


def test_a_dead_worker_breaks_one_call_and_the_next_gets_a_fresh_pool():
    """A killed worker raises BrokenProcessPool once; the next call works again."""
    import concurrent.futures
    with pytest.raises(concurrent.futures.process.BrokenProcessPool):
        ordered_map(crash, range(8), workers=2, processes=True)
    assert ordered_map(square, range(8), workers=2, processes=True) == [x * x for x in range(8)]


def test_a_threaded_parent_gets_a_pool_that_works():
    """From a worker thread (as under Prefect) the process pool still maps correctly."""
    import threading
    results = []
    thread = threading.Thread(target=lambda: results.append(
        ordered_map(square, range(12), workers=3, processes=True)))
    thread.start()
    thread.join(120)
    assert results == [[x * x for x in range(12)]]


def native_threads(_):
    """BLAS's and OpenCV's thread counts in the worker (picklable)."""
    import cv2
    import threadpoolctl
    blas = [info["num_threads"] for info in threadpoolctl.threadpool_info()
            if info["user_api"] == "blas"]
    return cv2.getNumThreads(), blas


def test_pool_workers_run_native_libraries_on_one_thread():
    """Workers are the parallelism: BLAS and OpenCV do not add threads of their own."""
    for opencv, blas in ordered_map(native_threads, range(4), workers=2, processes=True):
        assert opencv == 1
        assert all(n == 1 for n in blas)


def own_pid(_):
    """The worker's own process id, at once (picklable)."""
    import os
    return os.getpid()


@pytest.mark.slow
def test_pool_workers_exit_when_their_owner_is_killed():
    """kill -9 of the process owning the pool does not leave its workers behind."""
    import os
    import signal
    import subprocess
    import sys
    import time
    script = ("import sys, time\n"
              "from corrugation.parallel import ordered_map\n"
              "from test_parallel import own_pid\n"
              "print(ordered_map(own_pid, [0], workers=1, processes=True)[0], flush=True)\n"
              "time.sleep(600)\n")
    owner = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE,
                             text=True, cwd=os.path.dirname(__file__))
    try:
        worker = int(owner.stdout.readline())
        os.kill(worker, 0)  # alive while its owner is
        owner.send_signal(signal.SIGKILL)
        owner.wait(30)
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            try:
                os.kill(worker, 0)
            except ProcessLookupError:
                break
            time.sleep(0.2)
        with pytest.raises(ProcessLookupError):
            os.kill(worker, 0)
    finally:
        owner.kill()

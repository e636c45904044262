"""Ordered parallel map with progress, shared by the sweeps, the detector and training."""

import concurrent.futures
import os


def ordered_map(function, items, *, workers=None, progress=None, processes=False):
    """``[function(item) for item in items]`` on a pool, results in input order.

    Parameters
    ----------
    function : callable
        Applied to each item; must be picklable with ``processes``.
    items : iterable
        The inputs.
    workers : int, optional
        Pool size; default the number of CPUs.
    progress : callable, optional
        Called with (done, total) after each item, in completion order.
    processes : bool
        A process pool (for Python-bound work that holds the GIL) instead of threads
        (for NumPy, OpenCV and numba work that releases it).

    Returns
    -------
    list
    """
    items = list(items)
    workers = workers or os.cpu_count() or 1
    pool_type = (concurrent.futures.ProcessPoolExecutor if processes
                 else concurrent.futures.ThreadPoolExecutor)
    results = [None] * len(items)
    with pool_type(max_workers=workers) as pool:
        futures = {pool.submit(function, item): i for i, item in enumerate(items)}
        for done, future in enumerate(concurrent.futures.as_completed(futures), 1):
            results[futures[future]] = future.result()
            if progress is not None:
                progress(done, len(items))
    return results

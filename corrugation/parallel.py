"""Ordered parallel map with progress, shared by the sweeps, the detector and training."""

import concurrent.futures
import os

#: Chunks per worker of a process pool's items.
CHUNKS_PER_WORKER = 4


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
        Called with (done, total) as items complete (per chunk on processes).
    processes : bool
        A process pool (for Python-bound work that holds the GIL) instead of threads
        (for NumPy, OpenCV and numba work that releases it).

    Returns
    -------
    list
    """
    items = list(items)
    workers = workers or os.cpu_count() or 1
    # A process pool pays a round trip per task: items go in chunks, about
    # CHUNKS_PER_WORKER per worker, so progress still moves and the load balances.
    size = max(1, len(items) // (CHUNKS_PER_WORKER * workers)) if processes else 1
    chunks = [items[i:i + size] for i in range(0, len(items), size)]
    pool_type = (concurrent.futures.ProcessPoolExecutor if processes
                 else concurrent.futures.ThreadPoolExecutor)
    results = [None] * len(chunks)
    done = 0
    with pool_type(max_workers=workers) as pool:
        futures = {pool.submit(_apply, function, chunk): i for i, chunk in enumerate(chunks)}
        for future in concurrent.futures.as_completed(futures):
            index = futures[future]
            results[index] = future.result()
            done += len(chunks[index])
            if progress is not None:
                progress(done, len(items))
    return [result for chunk in results for result in chunk]


def _apply(function, chunk):
    """``function`` on each item of a chunk (module level, so processes can run it)."""
    return [function(item) for item in chunk]

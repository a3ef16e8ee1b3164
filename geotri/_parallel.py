"""Run GIL-free kernels on every core: slices of a range, or items in order.

Every geotri kernel releases the GIL (``geotri._kernels.jit``), so plain
threads run them side by side.  Used where the work splits without
changing any result: per-triangle measures, raster windows, lines of text.
"""
import os
from concurrent.futures import ThreadPoolExecutor

#: Below this many items a split costs more than it saves.
SPLIT_AT = 1 << 16


def cores():
    """The cores this process may run on."""
    try:
        return max(len(os.sched_getaffinity(0)), 1)
    except AttributeError:                       # not Linux
        return os.cpu_count() or 1


def slices(n):
    """``(lo, hi)`` pieces of ``range(n)``, one per core (one if n is small)."""
    pieces = cores() if n >= SPLIT_AT else 1
    bounds = [n * k // pieces for k in range(pieces + 1)]
    return list(zip(bounds[:-1], bounds[1:]))


def each_slice(function, n):
    """``function(lo, hi)`` for the pieces of ``slices(n)``, on threads; their
    results in order.  An exception in one is raised here."""
    pieces = slices(n)
    if len(pieces) == 1:
        return [function(*pieces[0])]
    with ThreadPoolExecutor(len(pieces)) as pool:
        return list(pool.map(lambda piece: function(*piece), pieces))


def in_order(function, items):
    """``function(item)`` for each item, computed ahead on threads (one per
    core in flight beside the one yielded), yielded in order: the caller
    writes one result while the next are made."""
    items = list(items)
    workers = min(cores(), len(items))
    if workers <= 1:
        yield from map(function, items)
        return
    with ThreadPoolExecutor(workers) as pool:
        pending = []
        try:
            for item in items:
                pending.append(pool.submit(function, item))
                if len(pending) > workers:
                    yield pending.pop(0).result()
            while pending:
                yield pending.pop(0).result()
        finally:                  # the caller stopped early (an error, a cancel)
            for future in pending:
                future.cancel()

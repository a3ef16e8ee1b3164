"""Run GIL-free kernels on every core: slices of a range, or items in order.

Every geotri kernel releases the GIL (``geotri._kernels.jit``), so plain
threads run them side by side.  Used where the work splits without
changing any result: per-triangle measures, raster windows, lines of text.
"""
import contextlib
import contextvars
import os
import threading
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


def in_order(function, items, ahead=None):
    """``function(item)`` for each item, computed ahead on threads (one per
    core, or `ahead`, in flight beside the one yielded), yielded in order:
    the caller writes one result while the next are made."""
    items = list(items)
    workers = min(ahead or cores(), len(items))
    if cores() <= 1 or len(items) <= 1:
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


class Stopped(Exception):
    """Raised by :func:`check_stop` in work started by :func:`beside` whose
    caller failed or was interrupted."""


_STOP = contextvars.ContextVar("geotri_stop", default=None)


def check_stop():
    """Raise :class:`Stopped` if the caller of this work (:func:`beside`) has
    given up on it.  Long loops call it between steps."""
    stop = _STOP.get()
    if stop is not None and stop.is_set():
        raise Stopped("stopped: the work it was for failed or was interrupted")


@contextlib.contextmanager
def beside(function):
    """Run ``function()`` on a thread of its own while the block runs.

    Yields a future (``.result()``).  The thread runs in a copy of the
    caller's context, so files it writes join the caller's
    :func:`geotri.io.output_set`.  If the block fails (an error, Ctrl+C), the
    work is told to stop (:func:`check_stop`) and waited for before the
    failure goes on: nothing it stages outlives the set that discards it.
    """
    stop = threading.Event()
    context = contextvars.copy_context()
    context.run(_STOP.set, stop)
    pool = ThreadPoolExecutor(1)
    future = pool.submit(context.run, function)
    try:
        yield future
        future.result()
    except BaseException:
        stop.set()
        _wait_for(future)
        raise
    finally:
        pool.shutdown(wait=True)         # its work is done: the thread ends at once


def together(functions):
    """Call the functions at the same time (the first in this thread, the
    others :func:`beside` it); their results in order."""
    with contextlib.ExitStack() as stack:
        others = [stack.enter_context(beside(f)) for f in functions[1:]]
        first = functions[0]()
        return [first] + [other.result() for other in others]


def _wait_for(future):
    """Wait for a stopped future to end, through further Ctrl+Cs."""
    while True:
        try:
            future.exception()
            return
        except KeyboardInterrupt:
            continue

"""How much memory this process may still allocate, and a check before big arrays.

Refinement and rasters size their arrays from the input (an area bound, a
cell size), so a small number can ask for more memory than the machine
has; numpy then fails late, after minutes of work, or the system kills the
process.  Both check an estimate against :func:`available_bytes` first.
"""
import contextlib
import importlib
import os
import resource
import threading

from .errors import InputError

__all__ = ["available_bytes", "format_bytes", "require_memory", "without_huge_page_advice",
           "lean_pages"]

# The share of the available memory one result may take: the rest is for
# the caller's own data, copies made while writing, and other processes.
FRACTION = 0.5


def available_bytes():
    """Bytes this process can still allocate: the least of the system's
    available memory (``MemAvailable``), the room left under a cgroup
    memory limit (containers, CI) and under ``ulimit -v``.

    Examples
    --------
    >>> available_bytes() > 0
    True
    """
    limits = [_meminfo_available(), _cgroup_room(), _address_space_room()]
    known = [b for b in limits if b is not None]
    if not known:       # no /proc: the physical memory is the best guess
        return os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    return max(min(known), 0)


def _meminfo_available():
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def _cgroup_room():
    """cgroup v2: memory.max - memory.current of this process's cgroup."""
    try:
        with open("/proc/self/cgroup") as f:
            path = next(line.split(":", 2)[2].strip() for line in f if line.startswith("0::"))
        base = os.path.join("/sys/fs/cgroup", path.lstrip("/"))
        with open(os.path.join(base, "memory.max")) as f:
            limit = f.read().strip()
        if limit == "max":
            return None
        with open(os.path.join(base, "memory.current")) as f:
            return int(limit) - int(f.read())
    except (OSError, ValueError, StopIteration):
        return None


def _address_space_room():
    """RLIMIT_AS (ulimit -v) minus the address space already in use."""
    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    if soft == resource.RLIM_INFINITY:
        return None
    try:
        with open("/proc/self/status") as f:
            used = next(int(line.split()[1]) * 1024 for line in f if line.startswith("VmSize:"))
    except (OSError, ValueError, StopIteration):
        used = 0
    return soft - used


def format_bytes(n):
    """``n`` bytes as a short text: '512 MB', '3.2 GB'.

    >>> format_bytes(3_200_000_000)
    '3.2 GB'
    """
    for unit, size in (("PB", 1e15), ("TB", 1e12), ("GB", 1e9), ("MB", 1e6)):
        if n >= size:
            return f"{n / size:.1f} {unit}".replace(".0 ", " ")
    return f"{n / 1e3:.0f} kB"


def usable_bytes():
    """The memory one result may take: ``FRACTION`` of :func:`available_bytes`."""
    return int(FRACTION * available_bytes())


def require_memory(needed, what):
    """Raise InputError if ``needed`` bytes are more than one result may take.

    ``what`` starts the message, e.g. ``"raster: 20000 x 14000 cells"``.
    """
    usable = usable_bytes()
    if needed > usable:
        raise InputError(f"{what} would need about {format_bytes(needed)} of memory; "
                         f"{format_bytes(available_bytes())} is available (at most "
                         f"{FRACTION:.0%} of it for one result)")


def _huge_page_toggle():
    """numpy's ``_set_madvise_hugepage`` (None where there is none)."""
    for name in ("numpy._core.multiarray", "numpy.core.multiarray"):   # numpy 2, then 1
        try:
            return getattr(importlib.import_module(name), "_set_madvise_hugepage", None)
        except ImportError:
            continue
    return None


def without_huge_page_advice():
    """Stop numpy asking Linux for transparent huge pages (madvise) on large
    arrays, for the rest of the process (the command line does this).

    Where the kernel then compacts memory inside the page fault (Debian's
    default, ``defrag=madvise``), a TIN of 10**7 LiDAR points spent 4-5 s
    more in the system here, for no gain in user time.  The environment
    variable ``NUMPY_MADVISE_HUGEPAGE``, if set, decides instead.  Returns
    the setting before, or None where nothing was changed.
    """
    toggle = _huge_page_toggle()
    if toggle is None or "NUMPY_MADVISE_HUGEPAGE" in os.environ:
        return None
    return toggle(False)


_lean_lock = threading.Lock()
_lean_depth = 0
_lean_before = None


@contextlib.contextmanager
def lean_pages():
    """Without numpy's huge-page advice (see :func:`without_huge_page_advice`)
    inside the block; the caller's setting is back after it.

    For the library's big builds: the arrays they fill are written once,
    and faulting them in as compacted huge pages cost more system time
    (0.3-1.1 s a 2 x 10**6-point TIN here) than the pages ever saved.  Nested
    and concurrent blocks share one switch: the first in turns it off, the
    last out restores it.  (A block, not a decorator: a wrapper's frame
    would be what the library's warnings name as their caller.)
    """
    _enter_lean()
    try:
        yield
    finally:
        _leave_lean()


def _enter_lean():
    global _lean_depth, _lean_before
    with _lean_lock:
        if _lean_depth == 0:
            _lean_before = without_huge_page_advice()
        _lean_depth += 1


def _leave_lean():
    global _lean_depth, _lean_before
    with _lean_lock:
        _lean_depth -= 1
        if _lean_depth == 0 and _lean_before is not None:
            _huge_page_toggle()(_lean_before)
            _lean_before = None

"""The two decorators every kernel uses (both cache compiled code on disk).

``kernel`` is ``njit`` with numba's reference counting on: for functions
that create arrays.  ``noalloc`` is for the hot mesh operations, which
never allocate: numba increments and decrements a reference count for every
array argument of every call, with atomic instructions, and in the Delaunay
sweep those took two thirds of the run time.  A ``noalloc`` function may not
create or return arrays; functions it calls are compiled with the same
setting unless they were compiled on their own beforehand (the exact
predicates are, through explicit signatures, since their rare fallback
allocates a work array).

Both release the GIL (``nogil``): kernels touch only their array arguments,
so a QGIS GUI thread, or a thread reporting progress, runs while one
computes.  Only the outermost call matters; a kernel called from another
runs inside the caller's GIL-free region.
"""
from numba import njit

kernel = njit(cache=True, nogil=True, _nrt=True)
noalloc = njit(cache=True, nogil=True, _nrt=False)

"""Classic polygon-triangulation algorithms, exact and validated.

Every function takes a polygon as a shapely ``Polygon`` or an ``(n, 2)``
array of its exterior ring (with ``holes=[array, ...]``).  Vertices are
numbered in input order: the exterior ring, then each hole, the closing
vertex not repeated (:func:`vertices` returns them in that numbering).
Triangles are ``(m, 3)`` int64 rows of those numbers, counter-clockwise,
with ``m = n + 2h - 2`` (``n`` vertices, ``h`` holes).  A vertex repeating
its predecessor is merged into it (its number does not appear, and ``n``
counts distinct consecutive vertices).

Supported input: simple rings (no self-intersection or self-touching), holes
inside the exterior, and rings that are disjoint or touch one another at
single points -- any valid OGC polygon: a hole may touch the exterior or
another hole, at a shared vertex or with a vertex on the other's edge, while
the interior stays connected.  Collinear runs are fine.  Anything else
raises :class:`geotri.InputError`.

Where rings touch, the vertices at that point are one mesh vertex (the
triangles use the lowest of their numbers) and an edge holding another
ring's vertex is split there; then ``m = 2V - B + 2h - 2`` (``V`` distinct
points, ``B`` ring edges after splitting): two triangles fewer for each
shared vertex, one for each vertex on an edge.

>>> import geotri
>>> square = [(0, 0), (2, 0), (2, 2), (0, 2)]
>>> geotri.polygon.triangulate(square, method="earclip").tolist()
[[3, 0, 1], [1, 2, 3]]
>>> geotri.polygon.count_triangulations([(0, 0), (2, 0), (3, 1), (2, 2), (0, 2)])
5

Methods of :func:`triangulate` (papers and complexity in
``docs/polygon_algorithms.md``): ``"earclip"``, ``"monotone"``, ``"seidel"``,
``"diagonal"``, ``"graham"``, ``"fan"``, ``"optimal"``,
``"greedy"``, ``"delaunay"``; :func:`pseudo_triangulate` cuts a y-monotone
polygon into pseudo-triangles.
"""
import functools
import math
from typing import NamedTuple

import numpy as np
import shapely

from ._kernels import deferred
from ._progress import scaled as _share
from . import _touching
from ._touching import ring_name as _ring_name
from .errors import DegenerateInputError, GeotriError, InputError
from .predicates import orient2d

_earclip = deferred("earclip")
_diagonal = deferred("diagonal")
_fan = deferred("fan")
_graham = deferred("graham")
_greedy = deferred("greedy")
_monotone = deferred("monotone")
_mwt = deferred("mwt")
_check = deferred("polygon_check")
_common = deferred("polygon_common")
_pseudo = deferred("pseudo")
_seidel = deferred("seidel")

__all__ = ["METHODS", "Quality", "count_triangulations", "dual_tree", "flip", "generations",
           "greedy_points", "improve", "pseudo_triangulate", "quality", "triangulate", "vertices"]

METHODS = ("earclip", "monotone", "seidel", "diagonal", "graham", "fan", "optimal",
           "greedy", "delaunay")
OBJECTIVES = ("weight", "max_min_angle", "min_max_angle")


# ---------------------------------------------------------------- the door


class _Polygon(NamedTuple):
    """A checked polygon: input-numbered vertices, and the kernel's view.

    ``xy`` (N, 2) are all input vertices in input numbering; ``order`` the
    input numbers of the kernel's vertices (outer ring counter-clockwise,
    then each hole clockwise, consecutive repeats dropped); ``ring_start``
    the kernel's ring offsets; ``x``, ``y`` the kernel vertices' coordinates.
    """
    xy: np.ndarray
    order: np.ndarray
    ring_start: np.ndarray
    holes: int
    x: np.ndarray
    y: np.ndarray


def _rings_of(polygon, holes):
    """The rings of the input as float64 arrays (closing vertex removed)."""
    if isinstance(polygon, shapely.Polygon):
        if holes is not None:
            raise InputError("holes: give them inside the shapely Polygon, not separately")
        if polygon.is_empty:
            raise InputError("polygon: empty")
        rings = [polygon.exterior, *polygon.interiors]
        return [np.asarray(r.coords, np.float64)[:-1, :2] for r in rings]
    if isinstance(polygon, shapely.geometry.base.BaseGeometry):
        raise InputError(f"polygon: expected a Polygon, got a {polygon.geom_type}")
    rings = [polygon] + list(holes or [])
    out = []
    for k, ring in enumerate(rings):
        name = "exterior" if k == 0 else f"hole {k - 1}"
        try:
            arr = np.array(ring, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise InputError(f"{name}: not an array of numbers ({exc})") from None
        if arr.ndim != 2 or arr.shape[1] not in (2, 3):
            raise InputError(f"{name}: expected shape (n, 2), got {arr.shape}")
        if len(arr) > 1 and np.array_equal(arr[0], arr[-1]):
            arr = arr[:-1]
        out.append(arr[:, :2])
    return out


def _coords_of(polygon, holes):
    """Concatenated ring coordinates, rows per ring, whether closing vertices
    may be stripped (shapely rings: always closed; arrays: already stripped)."""
    if isinstance(polygon, shapely.Polygon) and holes is None and not polygon.is_empty:
        coords = shapely.get_coordinates(polygon)
        if len(polygon.interiors) == 0:
            return coords, np.array([len(coords)], np.int64), True
        lens = shapely.get_num_coordinates([polygon.exterior, *polygon.interiors])
        return coords, lens.astype(np.int64), True
    rings = _rings_of(polygon, holes)
    lens = np.array([len(r) for r in rings], np.int64)
    coords = np.concatenate(rings) if rings else np.empty((0, 2))
    return np.ascontiguousarray(coords, np.float64), lens, False


def prepare(polygon, holes=None, *, allow_holes=True, progress=None):
    """Check a polygon and build the kernel's view (see :class:`_Polygon`).

    One compiled pass (:mod:`geotri._kernels.polygon_check`): numbering,
    orientation, and the exact check of the contract over all rings at once;
    with ``progress``, the check runs in bounded steps with a report between
    them (fractions 0 to 1).
    """
    coords, lens, strip = _coords_of(polygon, holes)
    if not allow_holes and len(lens) > 1:
        raise InputError(f"polygon has {len(lens) - 1} hole(s): this method supports "
                         "polygons without holes only")
    xy, order, ring_start, x, y, code, info, where = _checked_rings(coords, lens, strip,
                                                                   progress, DOOR)
    if code != _check.OK:
        _raise_door(code, info, where, (x, y, order, ring_start))
    return _Polygon(xy, order, ring_start, len(lens) - 1, x, y)


DOOR = "checking the rings"


def _checked_rings(coords, lens, strip, progress=None, message=DOOR):
    """``polygon_check.prepare_rings``: one compiled call, or with
    ``progress`` its three steps, the scan in bounded calls between the
    first and the last."""
    if progress is None:
        return _check.prepare_rings(coords, lens, strip)
    xy, order, ring_start, x, y, code, info, where = _check.ring_numbering(coords, lens, strip)
    if code == _check.OK:
        a, b, _ = _scan_in_steps(x, y, ring_start, progress, message)
        code = _check.check_rings(order, ring_start, x, y, a, b, info, where)
    return xy, order, ring_start, x, y, code, info, where


def _scan_in_steps(x, y, ring_start, progress, message, points_ok=False):
    """The scan of ``polygon_check.first_conflict`` (``touch_scan`` with
    ``points_ok``), a bounded number of pair tests per kernel call: on
    spiky rings (long edges, close together) the grid's cells hold
    thousands of edges, and the scan takes seconds.  Returns (edge a, edge
    b, on_edge) as ``touch_scan``."""
    a, b, nxt, ring, on_edge, grid, state = _check.scan_setup(x, y, ring_start)
    total, cells = max(_check.scan_pairs(grid), 1), len(grid[1]) - 1
    while a < 0 and state[0] < cells:
        _report(progress, state[2] / total, message)
        a, b = _check.scan_steps(x, y, nxt, ring, on_edge, grid, points_ok, state,
                                 WORK_PER_CALL // 20)
    return a, b, on_edge


class _RingsTouch(InputError):
    """Rings touch (or cross): :func:`triangulate` can take the touching ones."""

    def __init__(self, message, rings):
        super().__init__(message)
        self.rings = rings


def _raise_door(code, info, where, rings):
    a, b = int(info[0]), int(info[1])
    at = (float(where[0]), float(where[1]))
    kx, ky, order, ring_start = rings
    if code == _check.NOT_FINITE:
        raise InputError(f"{_ring_name(a)}: row {b} is not finite ({list(at)}); rings "
                         "must hold finite numbers")
    if code == _check.FEW:
        raise InputError(f"{_ring_name(a)}: fewer than 3 distinct vertices ({b})")
    if code == _check.NOT_SIMPLE:
        raise InputError(f"{_ring_name(a)} is not simple (it crosses or touches itself "
                         f"near {at})")
    if code == _check.TOUCH:
        raise _RingsTouch(f"{_ring_name(a)} and {_ring_name(b)} touch or cross at {at}: "
                          "this function needs pairwise disjoint rings",
                          (kx, ky, order, ring_start))
    if code == _check.OUTSIDE:
        raise InputError(f"polygon is not valid: {_ring_name(a)} is not inside the "
                         f"exterior (its vertex {at})")
    raise InputError(f"polygon is not valid: {_ring_name(a)} lies inside {_ring_name(b)} "
                     f"(its vertex {at}): holes must not be nested")


def vertices(polygon, holes=None):
    """All vertices (N, 2) in input numbering (exterior, then holes; no closing vertex).

    >>> vertices([(0, 0), (1, 0), (0, 1), (0, 0)]).tolist()
    [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]
    """
    return np.ascontiguousarray(np.concatenate(_rings_of(polygon, holes)))


def _to_input(poly, tri):
    """Kernel-vertex triangles -> input numbers, counter-clockwise."""
    return poly.order[np.asarray(tri, np.int64)].reshape(-1, 3)


# ---------------------------------------------------------------- triangulate


def triangulate(polygon, method="earclip", *, holes=None, progress=None, **options):
    """Triangulate a polygon with one of the classic algorithms.

    Parameters
    ----------
    polygon : shapely.Polygon or array (n, 2)
        The polygon, or its exterior ring (closing vertex optional).
    method : str
        One of :data:`METHODS`:

        ``"earclip"``  ear clipping, holes by bridges, O(n r) (r reflex vertices);
        ``"monotone"`` plane sweep into y-monotone pieces + stack triangulation;
        ``"seidel"``   Seidel's randomized trapezoidation (``seed=`` option, default 0:
                       the random insertion order), then monotone pieces;
        ``"diagonal"`` recursive diagonal insertion, O(n^2), no holes;
        ``"graham"``   Kong-Everett-Toussaint Graham-scan ear cutting;
        ``"fan"``      fan from a kernel vertex (``apex=`` option), star-shaped only;
        ``"optimal"``  dynamic programming, O(n^3), no holes; ``objective=``
                       ``"weight"`` (minimum total diagonal length, the default),
                       ``"max_min_angle"`` or ``"min_max_angle"``;
        ``"greedy"``   shortest compatible diagonal first;
        ``"delaunay"`` the constrained Delaunay triangulation (:func:`geotri.triangulate`).
    holes : sequence of arrays, optional
        Hole rings, with an array ``polygon``.
    progress : callable(fraction, message), optional
        Called between bounded steps of the check of the rings (up to
        ``DOOR_SHARE`` of the range: seconds on spiky rings of 10^5
        vertices) and of the long methods (``"optimal"``, ``"greedy"``:
        their O(n^2) diagonal test and their main loop; ``"earclip"``:
        the hole bridges, then batches of ear tests; ``"monotone"``: the
        sweep; ``"seidel"``: the trapezoidation; each step a bounded share
        of work, well under a second; ``"delaunay"``: as
        :func:`geotri.triangulate`), and at the start and end of the others
        (one compiled call each: seconds only for polygons of 10^5 vertices
        or more).  Where rings touch, the scan of the touches and the check
        of the rings moved apart run in bounded steps too.  An exception it
        raises (a cancel) stops the work and propagates.  The kernels
        release the GIL, so other threads run meanwhile.  Without it,
        earclip, monotone and seidel run the check and the method in one
        compiled call.

    Returns
    -------
    (m, 3) int64 array of vertex numbers, counter-clockwise, m = n + 2h - 2
    (fewer where rings touch: see the module docstring).

    Raises
    ------
    InputError
        Malformed or unsupported polygon, unknown method or option.

    Examples
    --------
    >>> L = [(0, 0), (2, 0), (2, 1), (1, 1), (1, 2), (0, 2)]
    >>> len(triangulate(L, "monotone"))
    4
    >>> triangulate(L, "optimal", objective="weight").tolist()
    [[0, 3, 5], [3, 4, 5], [0, 1, 3], [1, 2, 3]]
    >>> corner = shapely.Polygon([(0, 0), (4, 0), (4, 4), (0, 4)], [[(4, 4), (2, 3), (3, 2)]])
    >>> len(triangulate(corner, "seidel"))      # the hole touches vertex 2: 7 + 2 - 2 - 2
    5
    """
    if method not in METHODS:
        raise InputError(f"method: unknown {method!r}; expected one of {', '.join(METHODS)}")
    _report(progress, 0.0, method)
    door, work = _share(progress, 0.0, DOOR_SHARE), _share(progress, DOOR_SHARE, 1.0)
    try:
        if method in _RING_KERNELS and progress is None:
            tri = _one_call(method, polygon, holes, **options)
        else:
            poly = prepare(polygon, holes, allow_holes=method not in _NO_HOLES, progress=door)
            tri = _runner(method, progress)(poly, progress=work, **options)
    except _RingsTouch as touch:
        tri = _triangulate_touching(method, polygon, holes, touch.rings, work, **options)
    _report(progress, 1.0, method)
    return tri


# The share of the progress range that the check of the rings reports in.
DOOR_SHARE = 0.2


# Inner steps of a long kernel between two progress reports: about a tenth
# of a second, so that a cancel acts quickly.
WORK_PER_CALL = 20_000_000


def _report(progress, fraction, message):
    if progress is not None:
        progress(fraction, message)


def _valid_diagonals(x, y, ring_start, progress, span=(0.0, 1.0)):
    """The (n, n) valid-diagonal matrix, a band of rows per kernel call.

    Returns (valid, nxt): the matrix and the kernel's next-vertex links.
    """
    n = len(x)
    nxt, prv = _common.ring_links(ring_start)
    valid = np.zeros((n, n), np.bool_)
    rows_per_call = max(WORK_PER_CALL // max(n * n, 1), 1)    # a row: n - i pairs x n edges
    for row in range(0, n, rows_per_call):
        left = n - row                      # share of the pairs not done yet
        _report(progress, _within(span, 1 - left * (left - 1) / max(n * (n - 1), 1)),
                "diagonals")
        _common.diagonal_rows(x, y, nxt, prv, valid, row, row + rows_per_call)
    return valid, nxt


def _within(span, fraction):
    return span[0] + (span[1] - span[0]) * fraction


def _earclip_in_steps(poly, progress, **options):
    """Ear clipping of a checked polygon: the hole bridges, then the ears,
    a bounded amount of work per kernel call (the one-call path is faster
    on small polygons)."""
    _no_options("earclip", options)
    holes = len(poly.ring_start) - 2
    bridged = BRIDGE_SHARE if holes else 0.0
    node_vert, nxt, prv, start = _bridges_in_steps(poly, _share(progress, 0.0, bridged))
    (nx, ny, nxt, prv, twin, is_reflex, cell_start, cell_live, cell_item, geometry, state,
     out) = _earclip.clip_setup(poly.x, poly.y, node_vert, nxt, prv, start)
    # An ear test scans the reflex vertices in the ear's grid cells: up to a
    # few thousand inner steps on spiky polygons.
    tests_per_call = max(WORK_PER_CALL // 5000, 1)
    total = max(len(out), 1)
    while True:
        m = _earclip.clip_steps(nx, ny, nxt, prv, twin, is_reflex, cell_start, cell_live,
                                cell_item, geometry, state, out, tests_per_call)
        if m != _earclip.UNFINISHED:
            break
        _report(progress, _within((bridged, 1.0), state[3] / total), "earclip")
    if m < 0:
        raise _kernel_failed("earclip")
    return _to_input(poly, _earclip.clipped_triangles(node_vert, out, m))


# The share of earclip's range that the hole bridges report in.
BRIDGE_SHARE = 0.2


def _bridges_in_steps(poly, progress):
    """earclip's hole bridges (``_earclip.bridge_holes``), about
    ``WORK_PER_CALL`` units of work per kernel call: each hole scans the
    ring built so far, and one whose nearest candidate is hidden tests
    the others, O(n) each.  Returns (node_vert, nxt, prv, start node)."""
    x, y = poly.x, poly.y
    node_vert, nxt, prv, bridging, state = _earclip.bridge_setup(x, y, poly.ring_start)
    holes = max(len(poly.ring_start) - 2, 1)
    while True:
        start = _earclip.bridge_steps(x, y, node_vert, nxt, prv, bridging, state,
                                      WORK_PER_CALL)
        if start != _earclip.UNFINISHED:
            break
        done, listed, tried = state.tolist()
        _report(progress, (done + max(tried, 0) / max(listed, 1)) / holes, "earclip bridges")
    if start < 0:
        raise _kernel_failed("earclip")
    return node_vert, nxt, prv, start


def _monotone_in_steps(poly, progress, **options):
    """The monotone sweep of a checked polygon, a bounded number of status
    visits per kernel call (its status is a flat list: thousands of edges
    on spiky polygons), then the pieces in one call (linear time)."""
    _no_options("monotone", options)
    x, y = poly.x, poly.y
    nxt, prv, order, kind, helper, status, diag, state = \
        _monotone.sweep_setup(x, y, poly.ring_start)
    while not _monotone.sweep_steps(x, y, nxt, prv, order, kind, helper, status, diag, state,
                                    WORK_PER_CALL // 10):
        _report(progress, 0.9 * state[0] / len(x), "monotone sweep")
    _report(progress, 0.9, "monotone pieces")
    return _pieces(poly, nxt, diag[:state[2]], "monotone")


def _seidel_in_steps(poly, progress, seed=0, **options):
    """Seidel's trapezoidation of a checked polygon, a bounded number of
    crossed trapezoids per kernel call, then the cusp diagonals and the
    pieces in one call each (linear time)."""
    _no_options("seidel", options)
    x, y = poly.x, poly.y
    order = _seidel.random_order(len(x), _seed(seed))
    first, last, east, west, hi, lo, leaf, after_node, scratch, dag, state = \
        _seidel.trapezoid_setup(x, y, poly.ring_start)
    # Each crossed trapezoid costs a query down the search DAG (tens of
    # levels, mostly cache misses on big polygons).
    while state[0] < len(order):
        _report(progress, 0.9 * state[0] / len(order), "seidel trapezoids")
        dag = _seidel.insert_steps(x, y, order, first, last, east, west, hi, lo, leaf,
                                   after_node, scratch, dag, state, WORK_PER_CALL // 400)
    _report(progress, 0.9, "seidel pieces")
    t = state[2]
    diag = _seidel.cusp_diagonals(east[:t], west[:t], lo[:t], hi[:t], first, last)
    nxt, _ = _common.ring_links(poly.ring_start)
    return _pieces(poly, nxt, diag, "seidel")


def _pieces(poly, nxt, diagonals, method):
    """The triangles of the monotone pieces cut by ``diagonals``, in input numbers."""
    h = len(poly.ring_start) - 2
    n = len(poly.x)
    out = np.empty((2 * n + 2 * h, 3), np.int64)
    m = _monotone.triangulate_pieces(poly.x, poly.y, nxt, np.ascontiguousarray(diagonals), out)
    if m != n + 2 * h - 2:
        raise _kernel_failed(method)
    return _to_input(poly, out[:m])


def _no_options(method, options):
    if options:
        raise InputError(f"method {method!r} takes no option {sorted(options)}")


def _kernel_failed(method):
    return GeotriError(f"{method}: the kernel found no triangulation (please report this "
                       "polygon: its checks passed, so this is a bug)")


def _one_call(method, polygon, holes, **options):
    """earclip, monotone, seidel: the door and the kernel in one compiled call
    (per-polygon Python work is most of the time on small polygons)."""
    extra = (_seed(options.pop("seed", 0)),) if method == "seidel" else ()
    _no_options(method, options)
    coords, lens, strip = _coords_of(polygon, holes)
    code, tri, ok = _RING_KERNELS[method].triangulate_rings(coords, lens, strip, *extra)
    if code != _check.OK:
        prepare(polygon, holes)     # raises, with the details of the violation
    if code != _check.OK or not ok:
        raise _kernel_failed(method)
    return tri


def _seed(seed):
    """The kernel's state for ``seed``: an integer mapped one-to-one (modulo
    2**32 - 1, by a multiplier coprime to it) into 1 .. 2**32 - 1, so that
    neighbouring seeds give unrelated insertion orders."""
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)):
        raise InputError(f"seed: expected an integer, got {seed!r}")
    return (int(seed) * 2654435761 + 0x7F4A7C15) % 0xFFFFFFFF + 1


def _run_optimal(poly, objective="weight", progress=None, **options):
    _no_options("optimal", options)
    if objective not in OBJECTIVES:
        raise InputError(f"objective: unknown {objective!r}; expected one of "
                         f"{', '.join(OBJECTIVES)}")
    x, y = poly.x, poly.y
    valid, _ = _valid_diagonals(x, y, poly.ring_start, progress, (0.0, 0.4))
    tri, ok = _optimal_by_gaps(x, y, valid, OBJECTIVES.index(objective), progress)
    if not ok:
        raise _kernel_failed("optimal")
    return _to_input(poly, tri)


def _optimal_by_gaps(x, y, valid, objective, progress):
    """Klincsek's DP, a band of gaps j - i per kernel call: (triangles, ok)."""
    n = len(x)
    value, apex = _mwt.new_tables(n, objective)
    total, done, gap = max((n - 2) ** 3 / 6, 1.0), 0, 2
    while gap < n:
        end, work = gap, 0
        while end < n and work < WORK_PER_CALL:      # gap g: n - g spans, g - 1 apexes
            work += (n - end) * (end - 1)
            end += 1
        _report(progress, _within((0.4, 1.0), min(done / total, 1.0)), "optimal")
        _mwt.fill_gaps(x, y, valid, objective, value, apex, gap, end)
        done, gap = done + work, end
    tri, _, ok = _mwt.solution(value, apex, n)
    return tri, ok


def _greedy_run(x, y, pairs, target, progress, span):
    """The greedy edges of sorted candidate pairs, a bounded number of
    conflict tests per kernel call: (kept (k, 2), positions in pairs)."""
    kept, where, adj, deg, count = _greedy.greedy_state(len(x), target)
    while not _greedy.greedy_steps(x, y, pairs, target, kept, where, adj, deg, count,
                                   WORK_PER_CALL):
        _report(progress, _within(span, count[1] / len(pairs)), "greedy")
    m = int(count[0])
    return kept[:m].copy(), where[:m].copy()


def _greedy_triangles(x, y, ring_start, progress=None):
    """Greedy triangulation of kernel rings: (triangles, diagonals)."""
    n, h = len(x), len(ring_start) - 2
    valid, nxt = _valid_diagonals(x, y, ring_start, progress, (0.0, 0.4))
    pairs = _greedy.sort_pairs(x, y, _greedy.valid_pairs(valid))
    _report(progress, 0.5, "greedy")
    kept, _ = _greedy_run(x, y, pairs, n + 3 * h - 3, progress, (0.5, 1.0))
    face_start, face_vertex = _common.faces_of(x, y, nxt, kept)
    if len(kept) != n + 3 * h - 3 or not (np.diff(face_start) == 3).all():
        raise _kernel_failed("greedy")
    return face_vertex.reshape(-1, 3), kept


def _run_greedy(poly, progress=None, **options):
    _no_options("greedy", options)
    tri, _ = _greedy_triangles(poly.x, poly.y, poly.ring_start, progress)
    return _to_input(poly, tri)


def _run_delaunay(poly, progress=None, **options):
    _no_options("delaunay", options)
    rings = [poly.xy[poly.order[a:b]] for a, b in zip(poly.ring_start[:-1], poly.ring_start[1:])]
    return _delaunay(poly, shapely.Polygon(rings[0], rings[1:]), progress)


def _delaunay(poly, source, progress=None):
    """The CDT of the shapely polygon ``source``, in ``poly``'s numbers."""
    from .constrained import triangulate as cdt
    tri = cdt(source, progress=progress)
    if (tri.source_index < 0).any():
        raise _kernel_failed("delaunay")
    kernel_xy = poly.xy[poly.order]
    number = {tuple(p): poly.order[i] for i, p in enumerate(kernel_xy.tolist())}
    try:
        vertex = np.array([number[tuple(p)] for p in tri.points.tolist()], np.int64)
    except KeyError:
        raise _kernel_failed("delaunay") from None
    return _inside_only(vertex[tri.triangles], poly)


def _inside_only(tri, poly):
    """Drop triangles outside the polygon (a guard, see below).

    geotri.triangulate classifies regions at one representative point, which
    can misplace slivers thinner than rounding (poly2tri's kzer-za.dat: two
    triangles of area 5e-13 outside a nearly flat vertex).  Here the rings
    are exact: a triangle using a ring edge backwards is outside, and so is
    everything reachable from it without crossing a ring edge.
    """
    ring = {}
    for a, b in zip(poly.ring_start[:-1], poly.ring_start[1:]):
        idx = poly.order[a:b].tolist()
        ring.update({(u, v): True for u, v in zip(idx, idx[1:] + idx[:1])})
    owner = {}
    for t, row in enumerate(tri.tolist()):
        for k in range(3):
            owner.setdefault(frozenset((row[k], row[k - 2])), []).append(t)
    todo = [t for t, row in enumerate(tri.tolist())
            if any((row[k], row[k - 1]) in ring for k in range(3))]
    outside = set(todo)
    while todo:
        row = tri[todo.pop()].tolist()
        for k in range(3):
            a, b = row[k - 1], row[k]
            if (a, b) in ring or (b, a) in ring:
                continue
            for u in owner[frozenset((a, b))]:
                if u not in outside:
                    outside.add(u)
                    todo.append(u)
    keep = np.ones(len(tri), bool)
    keep[list(outside)] = False
    return tri[keep]


def _run_ring_kernel(method, poly, progress=None, **options):
    """earclip, monotone or seidel on a checked polygon in one kernel call."""
    extra = ()
    if method == "seidel":
        extra = (_seidel.random_order(len(poly.x), _seed(options.pop("seed", 0))),)
    _no_options(method, options)
    tri, ok = _RING_KERNELS[method].triangulate(poly.x, poly.y, poly.ring_start, *extra)
    if not ok:
        raise _kernel_failed(method)
    return _to_input(poly, tri)


def _runner(method, progress):
    """The function that triangulates a checked polygon by ``method``: in
    bounded steps when ``progress`` is given and the method has them."""
    if progress is not None and method in _IN_STEPS:
        return _IN_STEPS[method]
    if method in _RING_KERNELS:
        return functools.partial(_run_ring_kernel, method)
    return _METHOD_RUNNERS[method]


def _triangulate_touching(method, polygon, holes, rings, progress=None, **options):
    """Rings touching at points (valid OGC): moved apart by a tiny eps, then
    triangulated and checked exactly (see :mod:`geotri._touching`).

    With ``progress``, the scan of the touches and the check of the moved
    rings run in bounded steps, and the method as with disjoint rings; each
    retry with a smaller eps takes most of the range still left."""
    scan = None
    if progress is not None:
        scan = functools.partial(_scan_in_steps, progress=_share(progress, 0.0, TOUCH_SHARE),
                                 message="checking where the rings touch", points_ok=True)
    lay = _touching.layout(*rings, touch_scan=scan)
    xy = vertices(polygon, holes)
    h = len(lay.ring_start) - 2
    if method == "delaunay":
        _no_options(method, options)
        poly = _Polygon(xy, lay.number, lay.ring_start, h, lay.x, lay.y)
        given = _rings_of(polygon, holes)
        tri = _delaunay(poly, shapely.Polygon(given[0], given[1:]),
                        _share(progress, TOUCH_SHARE, 1.0))
        if lay.accepts(tri, xy):
            return tri
        raise _kernel_failed(method)
    lens = np.diff(lay.ring_start)
    lo = TOUCH_SHARE
    for eps in lay.epsilons():
        hi = _within((lo, 1.0), 0.9)
        check, work = _share(progress, lo, _within((lo, hi), 0.2)), \
            _share(progress, _within((lo, hi), 0.2), hi)
        lo = hi
        _, order, ring_start, x, y, code, _, where = _checked_rings(
            lay.coords(eps), lens, False, check, "checking the separated rings")
        if code != _check.OK:
            continue            # eps too big here: a moved copy met something
        poly = _Polygon(xy, lay.number[order], ring_start, h, x, y)
        tri = _runner(method, work)(poly, progress=work, **options)
        tri = _touching.unflatten(tri, xy)
        if tri is not None and lay.accepts(tri, xy):
            return tri
    if code in (_check.OUTSIDE, _check.NESTED):
        raise InputError(f"polygon is not valid: a hole is outside the exterior or inside "
                         f"another hole (its vertex {(float(where[0]), float(where[1]))})")
    raise GeotriError(f"{method}: could not separate the rings where they touch (please "
                      "report this polygon)")


# The share of the range of triangulating touching rings that the scan of
# the touches reports in.
TOUCH_SHARE = 0.1


def _run_graham(poly, progress=None, **options):
    _no_options("graham", options)
    tri, ok = _graham.triangulate(poly.x, poly.y, poly.ring_start)
    if not ok:
        raise _kernel_failed("graham")
    return _to_input(poly, tri)


def _run_fan(poly, apex=None, progress=None, **options):
    _no_options("fan", options)
    x, y = poly.x, poly.y
    if apex is None:
        v = _fan.find_apex(x, y)
        if v < 0:
            raise InputError("fan: the polygon is not star-shaped from any of its vertices "
                             "(no vertex sees all the others); use another method")
    else:
        where = np.flatnonzero(poly.order == int(apex))
        if len(where) == 0:
            raise InputError(f"apex: {apex} is not a vertex number of this polygon")
        v = int(where[0])
        if not _fan.is_apex(x, y, v):
            raise InputError(f"apex: vertex {apex} does not see the whole polygon")
    return _to_input(poly, _fan.fan(len(x), v))


def _run_diagonal(poly, progress=None, **options):
    _no_options("diagonal", options)
    tri, ok = _diagonal.triangulate(poly.x, poly.y)
    if not ok:
        raise _kernel_failed("diagonal")
    return _to_input(poly, tri)


_RING_KERNELS = {"earclip": _earclip, "monotone": _monotone, "seidel": _seidel}
_METHOD_RUNNERS = {"diagonal": _run_diagonal, "graham": _run_graham, "fan": _run_fan,
                   "optimal": _run_optimal, "greedy": _run_greedy, "delaunay": _run_delaunay}
_NO_HOLES = {"diagonal", "fan", "optimal"}
# One-call methods that also run in bounded steps, when progress is asked for.
_IN_STEPS = {"earclip": _earclip_in_steps, "monotone": _monotone_in_steps,
             "seidel": _seidel_in_steps}


# ---------------------------------------------------------------- pseudo-triangles


def pseudo_triangulate(polygon, holes=None):
    """Cut a y-monotone polygon into pseudo-triangles by a sweep line.

    After Ahnaf et al. (2022).  A pseudo-triangle is a simple polygon with
    exactly three *convex* corners (interior angle strictly below 180
    degrees); its other corners are reflex or flat (exactly 180 degrees,
    collinear runs).  The sweep goes over the vertices from top to bottom
    and cuts off a piece at each vertex that closes one; then cuts are
    removed where their two pieces merge into a pseudo-triangle.  The cuts
    left are diagonals of the polygon.  Every convexity decision is an
    exact ``orient2d`` sign.  O(n log n) time (see
    ``geotri/_kernels/pseudo.py`` and docs/polygon_algorithms.md).

    A convex polygon has no reflex corner to spend, so every piece is a
    triangle: n - 2 of them (collinear vertices on its sides excepted, which
    stay on the sides of the pieces).  In general there are at least k - 2
    pieces for k convex corners; this does not promise that minimum (about
    1.3 (k - 2) on random polygons).

    Parameters
    ----------
    polygon : shapely.Polygon or array (n, 2)
        A simple polygon without holes that is y-monotone: every horizontal
        line meets it in one segment (its boundary is two chains from the
        topmost to the bottommost vertex, each with y never increasing;
        horizontal edges allowed).
    holes : sequence of arrays, optional
        Accepted for symmetry with :func:`triangulate`; any hole is an error.

    Returns
    -------
    list of int64 arrays
        One per piece: its vertex numbers (input numbering, see
        :func:`vertices`), counter-clockwise from its topmost vertex (ties:
        leftmost); pieces ordered by that vertex, top to bottom.

    Raises
    ------
    InputError
        Not y-monotone, with holes, or outside the contract of the module.

    Examples
    --------
    >>> arrow = [(0, 0), (3, 2), (0, 4), (1, 2)]   # one reflex corner: one piece
    >>> [p.tolist() for p in pseudo_triangulate(arrow)]
    [[2, 3, 0, 1]]
    >>> [p.tolist() for p in pseudo_triangulate([(0, 0), (1, 0), (1, 1), (0, 1)])]
    [[3, 0, 2], [2, 0, 1]]
    """
    h = len(polygon.interiors) if isinstance(polygon, shapely.Polygon) else len(holes or [])
    if h:
        raise InputError(f"pseudo_triangulate: the polygon has {h} hole(s); only y-monotone "
                         "polygons without holes are supported")
    poly = prepare(polygon, holes)
    x, y, number = poly.x, poly.y, poly.order
    mirrored = _pseudo.sweep_maxima(x, y) != 1
    if mirrored:
        # Monotone with the opposite tie-break?  Sweep the mirror image
        # (reversed, to stay counter-clockwise).
        x, y, number = -x[::-1].copy(), y[::-1].copy(), number[::-1]
        if _pseudo.sweep_maxima(x, y) != 1:
            raise _not_monotone(_pseudo.height_maxima(y))
    start, vertex, ok = _pseudo.pseudo_triangulate(x, y)
    if not ok:
        raise _kernel_failed("pseudo_triangulate")
    start, vertex = _pseudo.merge_pieces(x, y, start, vertex)
    xy = poly.xy
    start, vertex = _pseudo.in_order(np.ascontiguousarray(xy[:, 0]),
                                     np.ascontiguousarray(xy[:, 1]), start, number[vertex],
                                     mirrored)
    return [vertex[a:b] for a, b in zip(start[:-1].tolist(), start[1:].tolist())]


def _not_monotone(maxima):
    if maxima == 1:
        return InputError("pseudo_triangulate: the polygon is y-monotone, but only with "
                          "horizontal edges swept in both directions (as in a T or a "
                          "stepped pyramid), which the sweep does not support; rotate "
                          "it slightly")
    return InputError(f"pseudo_triangulate: the polygon is not y-monotone ({maxima} local "
                      "maxima in y): every horizontal line must meet it in one segment")


# ---------------------------------------------------------------- point sets


def _points(points):
    from ._validate import as_points
    xy, _ = as_points(points)
    if len(np.unique(xy, axis=0)) != len(xy):
        raise InputError("points: duplicate points (merge them first)")
    if len(xy) < 3:
        raise DegenerateInputError(f"points: {len(xy)} point(s); a triangulation needs 3")
    return np.ascontiguousarray(xy[:, 0]), np.ascontiguousarray(xy[:, 1])


def _greedy_point_edges(x, y):
    pairs = _greedy.sort_pairs(x, y, _greedy.all_pairs(len(x)))
    hull = _greedy.hull_point_count(x, y)
    if hull == len(x) and _all_collinear(x, y):
        raise DegenerateInputError("points: all collinear, no triangle")
    kept, where = _greedy.greedy_edges(x, y, pairs, 3 * len(x) - 3 - hull)
    return pairs, kept, where


def _all_collinear(x, y):
    xy = np.c_[x, y]
    return not (orient2d(xy[:1], xy[1:2], xy) != 0).any()


def greedy_points(points):
    """Greedy triangulation of a point set: shortest compatible edge first.

    Parameters
    ----------
    points : array (n, 2)
        Distinct points, not all collinear.

    Returns
    -------
    (m, 3) int64 counter-clockwise triangles, m = 2n - 2 - k (k points on
    the convex hull boundary).

    >>> greedy_points([(0, 0), (3, 0), (3, 1), (0, 1)]).tolist()
    [[0, 1, 2], [0, 2, 3]]
    """
    x, y = _points(points)
    _, kept, _ = _greedy_point_edges(x, y)
    return _common.bounded_triangles(x, y, kept)


def generations(points):
    """Rounds of the parallel greedy triangulation of a point set.

    In each round every candidate edge (point pair) that is shorter than all
    the remaining candidates it crosses is selected, and candidates crossing
    a selected edge are dropped.  Returns the round (1, 2, ...) of each
    greedy edge, in the order of :func:`greedy_points`' edges by length;
    ``generations(p).max()`` is the number of rounds.

    >>> int(generations([(0, 0), (4, 0), (4, 1), (0, 1)]).max())
    1
    """
    x, y = _points(points)
    pairs, _, where = _greedy_point_edges(x, y)
    return _greedy.generations(x, y, pairs, where)


# ---------------------------------------------------------------- structure


def count_triangulations(polygon, holes=None):
    """Number of triangulations of a simple polygon without holes (exact integer).

    Dynamic programming over valid diagonals (the DP of ``"optimal"``, with
    sums instead of minima); exact Python integers, O(n^3) steps: meant for
    polygons up to a few hundred vertices.

    >>> [count_triangulations([(math.cos(t), math.sin(t))
    ...   for t in np.linspace(0, 6.28, n, endpoint=False)]) for n in range(3, 8)]
    [1, 2, 5, 14, 42]
    """
    poly = prepare(polygon, holes, allow_holes=False)
    x, y = poly.x, poly.y
    nxt, prv = _common.ring_links(poly.ring_start)
    valid = _common.diagonal_matrix(x, y, nxt, prv)
    n = len(x)
    closes = valid.copy()
    closes[0, n - 1] = True
    for i in range(n - 1):
        closes[i, i + 1] = True
    count = {}
    for gap in range(1, n):
        for i in range(n - gap):
            j = i + gap
            if gap == 1:
                count[i, j] = 1
                continue
            if not (valid[i, j] or (i == 0 and j == n - 1)):
                continue
            ks = np.flatnonzero(closes[i, i + 1:j] & closes[i + 1:j, j]) + i + 1
            count[i, j] = sum(count.get((i, int(k)), 0) * count.get((int(k), j), 0) for k in ks)
    return int(count.get((0, n - 1), 0))


def dual_tree(triangles):
    """Pairs (k, 2) of triangles sharing an edge, sorted (the dual graph).

    For a polygon without holes it is a tree (k = m - 1); each hole adds a
    cycle.

    >>> dual_tree([[0, 1, 2], [0, 2, 3], [0, 3, 4]]).tolist()
    [[0, 1], [1, 2]]
    """
    tri = np.asarray(triangles, np.int64)
    owner = {}
    pairs = []
    for t, row in enumerate(tri.tolist()):
        for k in range(3):
            e = (min(row[k], row[k - 2]), max(row[k], row[k - 2]))
            if e in owner:
                pairs.append((owner.pop(e), t))
            else:
                owner[e] = t
    return np.array(sorted(pairs), np.int64).reshape(-1, 2)


def _xy_of(points):
    """Vertex coordinates of a polygon, or an (n, 2) array as it is."""
    if isinstance(points, np.ndarray) and points.ndim == 2:
        return np.asarray(points, np.float64)
    return vertices(points)


def flip(points, triangles, edge):
    """Flip a diagonal: the two triangles on it become the two on the other diagonal.

    ``points`` is the polygon (or its vertex array, see :func:`vertices`);
    ``edge`` a pair of vertex numbers.  The quadrilateral must be strictly
    convex (else the flip would leave the polygon or fold).

    >>> flip([(0, 0), (1, 0), (1, 1), (0, 1)], [[0, 1, 2], [0, 2, 3]], (0, 2)).tolist()
    [[1, 2, 3], [3, 0, 1]]
    """
    xy = _xy_of(points)
    tri = np.array(triangles, np.int64)
    a, b = int(edge[0]), int(edge[1])
    sides = _triangles_on(tri, a, b)
    if len(sides) != 2:
        raise InputError(f"edge {(a, b)}: in {len(sides)} triangle(s), a diagonal is in 2")
    (t, c), (u, d) = sides
    if not _convex_quad(xy, a, c, b, d):
        raise InputError(f"edge {(a, b)}: its quadrilateral is not strictly convex")
    p, q = _oriented(xy, c, d, b), _oriented(xy, d, c, a)
    tri[t], tri[u] = p, q
    return tri


def _triangles_on(tri, a, b):
    """[(triangle, opposite vertex)] of the triangles having edge ab."""
    out = []
    for t, row in enumerate(tri.tolist()):
        if a in row and b in row:
            out.append((t, next(v for v in row if v != a and v != b)))
    return out


def _orient(xy, a, b, c):
    return float(orient2d(xy[a], xy[b], xy[c]))


def _oriented(xy, a, b, c):
    return [a, b, c] if _orient(xy, a, b, c) > 0 else [a, c, b]


def _convex_quad(xy, a, c, b, d):
    """Whether a, c, b, d (in some rotation sense) is strictly convex."""
    s = [_orient(xy, p, q, r) for p, q, r in ((a, c, b), (c, b, d), (b, d, a), (d, a, c))]
    return all(v > 0 for v in s) or all(v < 0 for v in s)


def improve(polygon, triangles, objective="weight", *, max_flips=100_000):
    """Flip diagonals while a flip improves the objective locally.

    ``"weight"``: flip when the other diagonal is strictly shorter (the total
    weight decreases, so this ends); ``"max_min_angle"``: flip when the two
    new triangles have a strictly larger smallest angle (Lawson's flips,
    ending at the constrained Delaunay triangulation).  Returns new
    triangles; the input is not modified.

    >>> improve([(0, 0), (4, 0), (4, 1), (0, 1)], [[0, 1, 3], [1, 2, 3]]).tolist()
    [[0, 1, 3], [1, 2, 3]]
    """
    if objective not in ("weight", "max_min_angle"):
        raise InputError(f"objective: expected 'weight' or 'max_min_angle', got {objective!r}")
    xy = _xy_of(polygon)
    tri = np.array(triangles, np.int64)
    for _ in range(max_flips):
        edge = _improving_flip(xy, tri, objective)
        if edge is None:
            return tri
        tri = flip(xy, tri, edge)
    return tri


def _improving_flip(xy, tri, objective):
    owner = {}
    for t, row in enumerate(tri.tolist()):
        for k in range(3):
            a, b = row[k], row[(k + 1) % 3]
            owner.setdefault((min(a, b), max(a, b)), []).append((t, row[(k + 2) % 3]))
    for (a, b), sides in owner.items():
        if len(sides) != 2:
            continue
        c, d = sides[0][1], sides[1][1]
        if not _convex_quad(xy, a, c, b, d):
            continue
        if objective == "weight":
            better = np.hypot(*(xy[c] - xy[d])) < np.hypot(*(xy[a] - xy[b]))
        else:
            old = min(_min_angle(xy, a, b, c), _min_angle(xy, a, b, d))
            new = min(_min_angle(xy, c, d, a), _min_angle(xy, c, d, b))
            better = new > old
        if better:
            return a, b
    return None


def _min_angle(xy, a, b, c):
    return float(quality(xy, [[a, b, c]] if _orient(xy, a, b, c) > 0 else [[a, c, b]])
                 .min_angle[0])


class Quality(NamedTuple):
    """Quality summary of a triangulation (angles in degrees)."""
    min_angle: np.ndarray        #: (m,) smallest angle of each triangle
    max_angle: np.ndarray        #: (m,) largest angle of each triangle
    aspect_ratio: np.ndarray     #: (m,) longest edge / (2 sqrt(3) inradius), 1 = equilateral
    mean_min_angle: float        #: average of ``min_angle`` (Lamot & Zalik's measure)
    smallest_angle: float        #: min of ``min_angle``
    largest_angle: float         #: max of ``max_angle``
    total_weight: float          #: total length of all distinct edges
    diagonal_weight: float       #: total length of edges shared by two triangles


def quality(points, triangles):
    """Angles, aspect ratios and edge weights of a triangulation.

    >>> q = quality([(0, 0), (1, 0), (0, 1)], [[0, 1, 2]])
    >>> round(q.mean_min_angle, 6), round(q.largest_angle, 6)
    (45.0, 90.0)
    """
    xy = _xy_of(points)
    tri = np.asarray(triangles, np.int64).reshape(-1, 3)
    p = xy[tri]                                         # (m, 3, 2)
    side = np.linalg.norm(p[:, [1, 2, 0]] - p[:, [2, 0, 1]], axis=2)   # side opposite k
    u = p[:, [1, 2, 0]] - p
    v = p[:, [2, 0, 1]] - p
    cross = np.abs(u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0])
    dot = (u * v).sum(axis=2)
    angles = np.degrees(np.arctan2(cross, dot))
    area = 0.5 * cross[:, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        aspect = side.max(axis=1) * side.sum(axis=1) / (4 * math.sqrt(3) * area)
    edges = np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), axis=1)
    uniq, counts = np.unique(edges, axis=0, return_counts=True)
    length = np.linalg.norm(xy[uniq[:, 0]] - xy[uniq[:, 1]], axis=1)
    mins, maxs = angles.min(axis=1), angles.max(axis=1)
    return Quality(mins, maxs, aspect, float(mins.mean()) if len(tri) else math.nan,
                   float(mins.min(initial=math.inf)), float(maxs.max(initial=-math.inf)),
                   float(length.sum()), float(length[counts == 2].sum()))


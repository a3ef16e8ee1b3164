"""Quality meshes: Ruppert's Delaunay refinement with off-centres.

``refine`` takes a triangulation (usually from :func:`geotri.triangulate`)
and adds Steiner points until no triangle has an angle below ``min_angle``
or an area above ``max_area``, keeping every constraint (as a chain of
subsegments), every hole and every region.  The algorithm is in
``geotri/_kernels/ruppert.py``.
"""
import math
import numbers
import warnings

import numpy as np

from . import _memory
from ._cdt import padded
from ._kernels import deferred
from ._validate import require_in_range
from .errors import GeotriError, GeotriWarning, InputError
from .triangulation import Triangulation

ruppert = deferred("ruppert")
_mesh = deferred("mesh")

__all__ = ["refine", "RefinementWarning", "steiner_memory_limit"]

STEPS = 20_000         # kernel steps between progress reports
SAFE_ANGLE = 33.9      # above this, refinement may not terminate before the budget
MAX_ANGLE = 60.0
# A segment or edge shorter than this, relative to the coordinates' magnitude,
# is not split: float64 cannot place a vertex on it reliably.
RESOLUTION = 64 * np.finfo(float).eps
OFF_CENTRE_MARGIN = 0.95   # off-centres a little closer than the bound needs
INDEX = np.int32           # the kernel's vertex, edge and triangle numbers
# Bytes of a mesh vertex at its peak (see _peak_bytes_per_vertex): the
# result's int64 arrays and classification, per vertex (about two triangles).
RESULT_BYTES_PER_VERTEX = 2 * (3 * 8 * 3 + 8 + 8) + 16 + 8 + 8 + 8


class RefinementWarning(GeotriWarning):
    """Refinement stopped at its Steiner budget, or left triangles it could not fix."""


def _reasons():
    """The name of each kind of bad triangle the kernel leaves."""
    return {ruppert.BAD: "budget", ruppert.PROTECTED: "small input angle",
            ruppert.TOO_SMALL: "resolution"}


def refine(tri, *, min_angle=None, max_area=None, max_steiner=None, conforming=False,
           progress=None):
    """Refine a triangulation into a quality mesh (Ruppert, with off-centres).

    Parameters
    ----------
    tri : Triangulation
        From :func:`geotri.triangulate` or :func:`geotri.delaunay`; it is not
        changed.  Its boundary edges count as segments.
    min_angle : float, optional
        Degrees, below 60: no triangle may have a smaller angle, except
        where the input forces one (two segments meeting at a smaller
        angle).  Termination is guaranteed up to 20.7 degrees and usual up
        to about 33; above ``SAFE_ANGLE`` a warning says the budget decides.
    max_area : float, mapping or array, optional
        An upper bound of triangle area: one number for every triangle, a
        mapping ``{region: bound}``, or an array indexed by region (the
        input geometry of each triangle, ``tri.region``); triangles in
        regions without a bound (and region -1 unless the mapping names it)
        have none.
    max_steiner : int, optional
        A hard limit on the Steiner points added.  Default: ``20 * n +
        10_000`` for n vertices, plus four times the domain area over the
        smallest area bound; but never more than a mesh that fits in half
        the memory available (about 1.2 kB per vertex, see
        :func:`steiner_memory_limit`).  When reached, the result has
        ``refinement_complete = False`` and a :class:`RefinementWarning`.
        A larger ``max_steiner`` is lowered to that limit too, unless the
        refinement would need more points than fit: then an
        :class:`InputError` gives the estimated vertex count and memory
        before anything is allocated.
    conforming : bool
        Also split every constraint subsegment that is not a Delaunay edge
        (cocircular points: by the tie rule of :func:`geotri.delaunay`), so
        the result is a conforming Delaunay triangulation (alone, it adds
        Steiner points only on segments).
    progress : callable(fraction, message), optional
        Called between bounded steps; the fraction is that of the budget used.

    Returns
    -------
    Triangulation
        A new triangulation; the old vertices keep their indices, Steiner
        points follow.  Extra attributes: ``steiner_count``,
        ``refinement_complete``, ``unrefined`` (indices of triangles still
        breaking a bound) and ``unrefined_reason`` (for each of them:
        ``"small input angle"``, ``"resolution"`` (too small for float64)
        or ``"budget"``).  A Steiner point on a segment takes z linearly
        along it; an interior one takes z from the triangle it falls in.

    Examples
    --------
    >>> import shapely, geotri
    >>> square = shapely.box(0, 0, 10, 10)
    >>> mesh = geotri.refine(geotri.triangulate(square), min_angle=30, max_area=2)
    >>> bool(mesh.refinement_complete), mesh.steiner_count > 0
    (True, True)
    >>> bool((mesh.min_angles >= 30).all()), bool((mesh.areas <= 2).all())
    (True, True)
    """
    with _memory.lean_pages():
        if not isinstance(tri, Triangulation):
            raise InputError(f"refine: expected a geotri.Triangulation, got {type(tri).__name__}")
        require_in_range(tri.points, "refine: tri.points")
        cos_bound, off_factor = _angle_bound(min_angle)
        region_area = _area_bounds(max_area, tri.region)
        if min_angle is None and max_area is None and not conforming:
            raise InputError("refine: give min_angle, max_area or conforming=True")
        n = len(tri.points)
        budget = _budget(max_steiner, n, tri, region_area)
        state = _State(tri)
        scale = float(np.abs(tri.points).max()) if n else 0.0
        min_len2 = (RESOLUTION * scale) ** 2
        # Conforming alone splits only segments that are not Delaunay edges.
        quality = min_angle is not None or max_area is not None
        enc_cos = _lens(min_angle) if quality else -1.0
        params = (cos_bound, off_factor, region_area, n, min_len2, bool(conforming), enc_cos)
        added, status = 0, ruppert.BUDGET_SPENT
        needs_rescan = True
        while True:
            if needs_rescan:
                if not ruppert.rescan(*state.scan_arrays(), cos_bound, region_area, n, min_len2,
                                      bool(conforming), enc_cos):
                    state.grow(queues=True)
                    continue
                needs_rescan = False
            status, step_added = ruppert.refine_steps(*state.arrays(), *params,
                                                      budget - added, STEPS)
            added += step_added
            if status == ruppert.FINISHED or status == ruppert.STEINER_LIMIT:
                break
            if status == ruppert.NEED_ROOM:
                full = state.queues_full()
                state.grow(queues=full)
                needs_rescan = full
            if progress is not None:
                progress(min(1.0, added / max(budget, 1)), "refining")
        return _result(tri, state, added, status, params)


def _angle_bound(min_angle):
    """(cosine of the bound, off-centre distance per shortest-edge length)."""
    if min_angle is None:
        return 2.0, 0.0          # cos > 2 never: no angle bound
    try:
        theta = float(min_angle)
    except (TypeError, ValueError):
        raise InputError(f"min_angle: expected degrees, got {min_angle!r}") from None
    if not (0.0 < theta < MAX_ANGLE):
        raise InputError(f"min_angle: expected 0 < min_angle < {MAX_ANGLE:g} degrees, "
                         f"got {min_angle!r}")
    if theta > SAFE_ANGLE:
        warnings.warn(f"refine: min_angle {theta:g} is above {SAFE_ANGLE:g} degrees; "
                      "refinement may only stop at max_steiner", RefinementWarning,
                      stacklevel=3)
    half = math.radians(theta) / 2
    # The isosceles triangle on the shortest edge with apex angle theta has
    # its apex at 0.5 * cot(theta / 2) edge lengths from the edge.
    return math.cos(math.radians(theta)), OFF_CENTRE_MARGIN * 0.5 / math.tan(half)


def _lens(min_angle):
    """Cosine below which a vertex encroaches a segment (see ruppert.encroaches):
    Shewchuk's diametral lens for angle bounds up to 45 degrees, else the
    diametral circle."""
    if min_angle is None or float(min_angle) >= 45.0:
        return 0.0
    return -math.cos(2 * math.radians(float(min_angle)))


def _area_bounds(max_area, region):
    """Area bound per region + 1 (index 0: region -1), inf where unbounded."""
    n_regions = int(region.max()) + 1 if region.size else 0
    bounds = np.full(n_regions + 1, np.inf)
    if max_area is None:
        return bounds
    if isinstance(max_area, numbers.Real):
        bounds[:] = _positive_area(max_area, "max_area")
        return bounds
    if isinstance(max_area, dict):
        for key, value in max_area.items():
            if not isinstance(key, numbers.Integral) or not -1 <= key < n_regions:
                raise InputError(f"max_area: region {key!r} is not a region of this "
                                 f"triangulation (-1 .. {n_regions - 1})")
            bounds[int(key) + 1] = _positive_area(value, f"max_area[{key!r}]")
        return bounds
    try:
        values = np.asarray(max_area, dtype=float).ravel()
    except (TypeError, ValueError):
        raise InputError(f"max_area: expected an area, a mapping {{region: area}} or an "
                         f"array of areas, got {max_area!r}") from None
    if len(values) < n_regions:
        raise InputError(f"max_area: {len(values)} bounds for {n_regions} regions")
    for r in range(n_regions):
        bounds[r + 1] = _positive_area(values[r], f"max_area[{r}]")
    return bounds


def _positive_area(value, name):
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected an area, got {value!r}") from None
    if not (v > 0):
        raise InputError(f"{name}: expected an area > 0 (or inf), got {value!r}")
    return v


def _budget(max_steiner, n, tri, region_area):
    """The Steiner budget: the given or default one, within what memory holds."""
    if max_steiner is not None and (not isinstance(max_steiner, numbers.Integral)
                                    or max_steiner < 0):
        raise InputError(f"max_steiner: expected an integer >= 0, got {max_steiner!r}")
    needed = _expected_steiner(n, tri, region_area)
    limit = steiner_memory_limit(n)
    if max_steiner is None:
        return min(needed, limit)
    if max_steiner > limit and needed > limit:
        wanted = n + min(int(max_steiner), needed)
        raise InputError(
            f"refine: max_steiner {max_steiner:,} with this max_area allows a mesh of about "
            f"{wanted:,} vertices, which would need about "
            f"{_memory.format_bytes(wanted * _peak_bytes_per_vertex())} of memory; "
            f"{_memory.format_bytes(_memory.available_bytes())} is available, enough for "
            f"about {limit:,} Steiner points: lower max_steiner or raise max_area")
    # A larger limit could only be reached by an estimate gone wrong; stop
    # at what fits rather than fail in the middle.
    return min(int(max_steiner), limit)


def _expected_steiner(n, tri, region_area):
    """Steiner points a refinement typically needs: 20 per vertex + 10,000 for
    the angle bound, and four per smallest area bound over the domain."""
    expected = 20 * n + 10_000
    smallest = region_area.min()
    if np.isfinite(smallest):
        corners = tri.points[tri.triangles]
        d1, d2 = corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]
        area = 0.5 * np.abs(d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]).sum()
        expected += int(min(4 * area / smallest, 2.0 ** 62))
    return expected


def steiner_memory_limit(n):
    """The most Steiner points a refinement of ``n`` vertices may add: the
    mesh must fit in the memory one result may take (half the available
    memory, :mod:`geotri._memory`) and in the kernel's int32 indices.

    Examples
    --------
    >>> steiner_memory_limit(1000) > 10_000
    True
    """
    vertices = min(_memory.usable_bytes() // _peak_bytes_per_vertex(),
                   np.iinfo(INDEX).max // 12)       # see _require_index_room and grow
    return max(int(vertices) - n, 0)


def _peak_bytes_per_vertex():
    """Memory per mesh vertex at the peak of a refinement: the kernel's
    arrays (_State) at up to twice the vertex count (capacity doubles), old
    and new copies at once while they grow, then the result's arrays."""
    return 3 * _State.bytes_per_capacity() + RESULT_BYTES_PER_VERTEX


def _grown(a, size, dtype=None):
    """a copied into a new array of ``size`` rows, the rest left unset: for
    arrays the kernel never reads beyond what it has written (the vertex and
    triangle counts), so no time goes into filling memory it may not use."""
    out = np.empty((size,) + a.shape[1:], a.dtype if dtype is None else dtype)
    out[:len(a)] = a
    return out


def _require_index_room(cap_v):
    """The kernel's largest index, a half-edge, is below 3 * (2 * cap_v)."""
    if 6 * cap_v > np.iinfo(INDEX).max:
        raise GeotriError(f"refine: a mesh of {cap_v:,} vertices is beyond the refinement's "
                          f"{np.dtype(INDEX).name} indices; refine the layer in parts, or "
                          "lower max_steiner")


class _State:
    """The growable mesh arrays the kernel works on."""

    def __init__(self, tri):
        n, m3 = len(tri.points), tri._tri.size
        cap_v = 3 * n + 64        # enough for a 30-degree bound on most inputs
        cap_t = 2 * cap_v
        _require_index_room(cap_v)
        self.x = _grown(tri.points[:, 0], cap_v)
        self.y = _grown(tri.points[:, 1], cap_v)
        z = tri.z if tri.z is not None else np.full(n, np.nan)
        self.z = _grown(np.asarray(z, float), cap_v)
        self.tri = _grown(tri._tri, 3 * cap_t, INDEX)
        self.half = _grown(tri.halfedges, 3 * cap_t, INDEX)
        # Constraint edges: their segment + 1 (at least 1); others 0.  In place:
        # numpy temporaries of this size cost more than the arithmetic.
        self.fixed = np.empty(3 * cap_t, INDEX)
        f = self.fixed[:m3]
        np.maximum(tri.edge_segment, 0, out=f)
        f += 1
        f *= tri._fixed
        self.hull_tri = np.full(cap_v, -1, INDEX)
        self.count = np.array([m3 // 3], np.int64)
        self.nv = np.array([n], np.int64)
        # Per vertex: the input segment ends of a Steiner point on a segment;
        # for input vertices, column 2 the smallest angle between segments there.
        self.root = np.empty((cap_v, 3), INDEX)   # Steiner rows: set by the kernel
        self.root[:n, :2] = -1
        self.root[:n, 2] = ruppert.segment_angles(self.x[:n], self.y[:n], self.tri[:m3],
                                                  self.half[:m3], self.fixed[:m3], n)
        self.region = _grown(tri.region, cap_t, INDEX)
        self.vert_edge = np.full(cap_v, -1, INDEX)
        self.queue_key = np.empty(2 * cap_t)        # the queue: see ruppert.queue_push
        self.queue_tri = np.empty((2 * cap_t, 5), INDEX)
        self.queue_n = np.zeros(ruppert.QUEUE_HEADER, np.int64)
        self.seg_queue = np.empty((cap_t, 4), INDEX)
        self.seg_n = np.zeros(1, np.int64)
        self.mark = np.zeros(cap_t, INDEX)
        self.stamp = np.zeros(1, np.int64)
        self.cavity = np.empty(cap_t, INDEX)
        self.stack = _mesh.new_stack(cap_v)
        self.given_up = np.zeros((cap_t, 3), INDEX)   # see ruppert.give_up

    @staticmethod
    def bytes_per_capacity():
        """Bytes of all the arrays per vertex of capacity (a triangle
        capacity of two per vertex), as ``__init__`` and ``grow`` size them."""
        i, f = np.dtype(INDEX).itemsize, 8
        per_vertex = 3 * f + i + 3 * i + i + 8             # x y z, hull_tri, root, vert_edge, stack
        per_triangle = (3 * 3 * i + i + 2 * f + 2 * 5 * i  # tri half fixed, region, queue
                        + 4 * i + i + i + 3 * i)           # seg_queue, mark, cavity, given_up
        return per_vertex + 2 * per_triangle

    def arrays(self):
        return (self.x, self.y, self.z, self.tri, self.half, self.fixed, self.hull_tri,
                self.count, self.nv, self.root, self.region, self.vert_edge, self.queue_key,
                self.queue_tri, self.queue_n, self.seg_queue, self.seg_n, self.mark,
                self.stamp, self.cavity, self.stack, self.given_up)

    def scan_arrays(self):
        return (self.x, self.y, self.tri, self.half, self.fixed, self.root, self.region,
                self.count, self.vert_edge, self.queue_key, self.queue_tri, self.queue_n,
                self.seg_queue, self.seg_n)

    def queues_full(self):
        cap = len(self.queue_key) // 2
        return (self.queue_n[ruppert.Q_SIZE] >= cap - 1
                or (self.queue_n[ruppert.Q_TOP] >= cap and self.queue_n[ruppert.Q_FREE] < 0)
                or self.seg_n[0] >= len(self.seg_queue) - 1)

    def grow(self, queues):
        cap_v = 2 * len(self.x)
        cap_t = 2 * cap_v
        _require_index_room(cap_v)
        for name in ("x", "y", "z"):
            setattr(self, name, _grown(getattr(self, name), cap_v))
        self.vert_edge = padded(self.vert_edge, cap_v, -1)
        self.hull_tri = padded(self.hull_tri, cap_v, -1)
        self.root = padded(self.root, cap_v, -1)
        for name in ("tri", "half", "fixed"):
            setattr(self, name, _grown(getattr(self, name), 3 * cap_t))
        self.region = _grown(self.region, cap_t)
        self.mark = padded(self.mark, cap_t)
        self.given_up = padded(self.given_up, cap_t)
        self.cavity = np.empty(cap_t, INDEX)
        self.stack = _mesh.new_stack(cap_v)
        if queues:
            size = 2 * len(self.queue_key)
            self.queue_key = np.empty(size)
            self.queue_tri = np.empty((size, 5), INDEX)
            self.seg_queue = np.empty((2 * len(self.seg_queue), 4), INDEX)


def _result(tri, state, added, status, params):
    cos_bound, _, region_area, n, min_len2, _, _ = params
    nv, m3 = int(state.nv[0]), 3 * int(state.count[0])
    points = np.stack([state.x[:nv], state.y[:nv]], axis=1)
    # Constraint edges: their segment; others -1.
    edge_segment = np.subtract(state.fixed[:m3], 1, dtype=np.int64)
    out = Triangulation(
        points, state.tri[:m3].astype(np.int64), state.half[:m3].astype(np.int64),
        z=None if tri.z is None else state.z[:nv].copy(),
        source_index=np.concatenate([tri.source_index, np.full(nv - n, -1, np.int64)]),
        vertex_of_input=tri.vertex_of_input,
        fixed=edge_segment >= 0,
        region=state.region[:m3 // 3].astype(np.int64),
        clipped=tri.clipped,
        edge_segment=edge_segment,
    )
    out._copy_checks(tri)
    out.steiner_count = added
    out.refinement_complete = status == ruppert.FINISHED
    kinds = np.empty(m3 // 3, np.int64)
    ruppert.classify_triangles(state.x[:nv], state.y[:nv], state.tri[:m3], state.half[:m3],
                               state.fixed[:m3], state.root[:nv], state.region[:m3 // 3],
                               state.given_up, cos_bound, region_area, n, min_len2, kinds)
    out.unrefined = np.flatnonzero(kinds != ruppert.GOOD)
    # A bad triangle left when the work ran out is the budget's; left when
    # the work was finished, the kernel could not place a vertex for it.
    reasons = _reasons()
    if out.refinement_complete:
        reasons[ruppert.BAD] = "resolution"
    out.unrefined_reason = np.array([reasons[k] for k in kinds[out.unrefined]], dtype=object)
    if not out.refinement_complete:
        warnings.warn(f"refine: stopped at the Steiner budget ({added:,} points, see "
                      f"max_steiner); {len(out.unrefined):,} triangles still break a bound "
                      "(see .unrefined)", RefinementWarning, stacklevel=3)
    return out

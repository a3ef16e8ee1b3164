"""The Triangulation result: flat half-edge arrays plus views of them."""
import math

import numpy as np

from ._kernels import deferred
from .errors import ValidationError

checks = deferred("checks")
parity = deferred("parity")
sweep = deferred("delaunay_sweep")

#: Relative distance (to the segment length) within which a vertex created at
#: a crossing counts as lying on its segment (plus a few ulps of the
#: coordinates, the rounding of the crossing point itself).
CREATED_VERTEX_RTOL = 1e-12
#: Relative tolerance of the area check of a constrained result.
AREA_RTOL = 1e-12


def _read_only(a):
    a.flags.writeable = False
    return a


# Shared by every unrefined result (refine assigns new arrays, never writes these).
_NO_TRIANGLES = _read_only(np.zeros(0, np.int64))
_NO_REASONS = _read_only(np.zeros(0, dtype=object))


class MadeOnFirstUse:
    """An array attribute whose default, ``make(obj)``, is made only when it is
    first read: a Delaunay result of 10**7 points never needs its all -1 edge
    arrays, which would take 64 bytes a point.  ``None`` in ``obj._name``
    means "the default"; setting the attribute stores the given array."""

    def __init__(self, make):
        self.make = make

    def __set_name__(self, owner, name):
        self.key = "_" + name

    def __get__(self, obj, owner=None):
        if obj is None:
            return self
        value = obj.__dict__.get(self.key)
        if value is None:
            value = obj.__dict__[self.key] = self.make(obj)
        return value

    def __set__(self, obj, value):
        obj.__dict__[self.key] = value


class Triangulation:
    """A planar triangulation with the identity of its input kept.

    Attributes
    ----------
    points : (n, 2) float64
        The output vertices (exact duplicates of the input merged).
    z : (n,) float64 or None
        A value carried with each vertex (the input's third column).
    triangles : (m, 3) int64
        Vertex indices of each triangle, counter-clockwise.
    halfedges : (3m,) int64
        ``halfedges[e]`` is the twin of half-edge ``e`` (-1 on the boundary);
        half-edge ``e`` belongs to triangle ``e // 3`` and runs from
        ``triangles.flat[e]`` to the next vertex of that triangle.
    neighbors : (m, 3) int64
        ``neighbors[t, j]`` is the triangle across the edge opposite vertex
        ``j`` of triangle ``t`` (-1 on the boundary).
    source_index : (n,) int64
        The input row of each output vertex (-1 for a vertex geotri made).
    vertex_of_input : (N,) int64
        The output vertex of each input row (several rows map to one vertex
        where the input repeats a point).
    constrained : (m, 3) bool
        Whether the edge opposite vertex ``j`` is a constraint.
    segments : (k, 2) int64
        The constraint edges (each once), as vertex pairs.
    edge_segment : (3m,) int64
        Per half-edge, the input segment it lies along (-1: not a
        constraint).  With vertex + segment input, the row of ``segments``;
        with geometry input, the index of the segment between consecutive
        coordinates of a line or ring, counted over all geometries in input
        order (zero-length pieces included).  Overlapping input segments
        share edges: one of them is named.
    region : (m,) int64
        Per triangle, the input geometry (polygon) containing it; -1 if none
        (always -1 for :func:`geotri.delaunay`).
    clipped : bool
        Whether triangles were removed from the convex hull (an exterior or
        holes cut away); then the boundary need not be one convex cycle.
    """

    # Without duplicates both are the identity; with them (geotri.delaunay)
    # only vertex_of_input is kept, and the first rows are found from it.
    source_index = MadeOnFirstUse(lambda t: np.arange(t._vertex_count, dtype=np.int64)
                                  if t._vertex_of_input is None
                                  else sweep.first_rows(t._vertex_of_input, t._vertex_count))
    vertex_of_input = MadeOnFirstUse(lambda t: np.arange(t._vertex_count, dtype=np.int64))
    edge_segment = MadeOnFirstUse(lambda t: np.full(t._edge_count, -1, np.int64))
    region = MadeOnFirstUse(lambda t: np.full(t._edge_count // 3, -1, np.int64))

    def __init__(self, points, triangles, halfedges, *, z=None, source_index=None,
                 vertex_of_input=None, fixed=None, region=None, clipped=False,
                 edge_segment=None):
        self.points = points
        self.z = z
        self._tri = triangles
        self.halfedges = halfedges
        # None: vertex i is input row i (the class's defaults above); a
        # vertex_of_input alone numbers the vertices in order of their first rows.
        self._vertex_count = len(points)
        self._source_index = source_index
        self._vertex_of_input = vertex_of_input
        self._fixed = np.zeros(triangles.size, np.bool_) if fixed is None else fixed
        # None: all -1, in the size of the triangles given here.
        self._edge_count = triangles.size
        self._edge_segment = edge_segment
        self._region = region
        self.clipped = bool(clipped)
        self._segment_checks = None   # the two arrays below, or a function making them
        self._hole_seeds = None       # (h, 2)
        self._domain = None           # callable -> expected domain (shapely)
        self._snap = 0.0              # distance within which crossings were snapped
        self.steiner_count = 0        # set by geotri.refine
        self.refinement_complete = True
        self.unrefined = _NO_TRIANGLES
        self.unrefined_reason = _NO_REASONS

    def _set_checks(self, segment_xy, segment_vertices, hole_seeds, domain, snap=0.0):
        """Remember what the input asked for, so that ``validate`` can check it.

        ``snap``: the CDT kernel moves a crossing onto an existing vertex
        within this distance, so a chain vertex may be that far off its segment.
        """
        self._snap = float(snap)
        self._segment_checks = (segment_xy, segment_vertices)
        self._hole_seeds = hole_seeds
        self._domain = domain

    def _set_lazy_checks(self, segments, hole_seeds, domain, snap=0.0):
        """As ``_set_checks``, with ``segments()`` returning its first two
        arguments when ``validate`` first needs them (most results are
        never validated, and the arrays cost a pass over the input)."""
        self._set_checks(None, None, hole_seeds, domain, snap)
        self._segment_checks = segments

    @property
    def _input_segments(self):
        """(k, 2, 2) coordinates of the input segments (None: not known)."""
        return self._checked_segments()[0]

    @property
    def _input_vertices(self):
        """(k, 2) the input segments' end vertices (-1: cut away)."""
        return self._checked_segments()[1]

    def _checked_segments(self):
        if callable(self._segment_checks):
            self._segment_checks = self._segment_checks()
        return self._segment_checks or (None, None)

    def _copy_checks(self, other):
        """Check against what ``other`` (the unrefined input) was asked for."""
        self._set_checks(None, None, other._hole_seeds, other._domain, other._snap)
        self._segment_checks = other._segment_checks

    @property
    def areas(self):
        """Area of each triangle (m,)."""
        c = self.points[self.triangles]
        d1, d2 = c[:, 1] - c[:, 0], c[:, 2] - c[:, 0]
        return 0.5 * (d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0])

    @property
    def min_angles(self):
        """Smallest angle of each triangle, in degrees (m,).

        >>> import geotri
        >>> geotri.delaunay([[0, 0], [1, 0], [0, 1]]).min_angles.round(6).tolist()
        [45.0]
        """
        c = self.points[self.triangles]
        sides = np.stack([c[:, 2] - c[:, 1], c[:, 0] - c[:, 2], c[:, 1] - c[:, 0]], axis=1)
        length = np.linalg.norm(sides, axis=2)
        # The angle at corner j lies between the sides that do not face it.
        cos = np.stack([-(sides[:, 1] * sides[:, 2]).sum(1) / (length[:, 1] * length[:, 2]),
                        -(sides[:, 2] * sides[:, 0]).sum(1) / (length[:, 2] * length[:, 0]),
                        -(sides[:, 0] * sides[:, 1]).sum(1) / (length[:, 0] * length[:, 1])],
                       axis=1)
        return np.degrees(np.arccos(np.clip(cos, -1, 1))).min(axis=1)

    @property
    def triangles(self):
        return self._tri.reshape(-1, 3)

    @property
    def neighbors(self):
        opposite = self.halfedges.reshape(-1, 3)[:, [1, 2, 0]]
        return np.where(opposite >= 0, opposite // 3, -1)

    @property
    def constrained(self):
        return self._fixed.reshape(-1, 3)[:, [1, 2, 0]]

    @property
    def segments(self):
        """The constraint edges, each once, as (k, 2) vertex pairs."""
        e = np.flatnonzero(self._fixed & (self.halfedges < np.arange(self.halfedges.size)))
        ends = self._tri[e - e % 3 + (e % 3 + 1) % 3]
        return np.stack([self._tri[e], ends], axis=1)

    @property
    def edges(self):
        """Each edge once, as (E, 2) vertex pairs."""
        ends = self.triangles[:, [1, 2, 0]].ravel()
        # Keep the twin with the larger index; a hull edge (twin -1) always.
        keep = self.halfedges < np.arange(self.halfedges.size)
        return np.stack([self._tri[keep], ends[keep]], axis=1)

    def __len__(self):
        return self._tri.size // 3

    def __repr__(self):
        return (f"<Triangulation: {len(self.points)} vertices, {len(self)} triangles"
                f"{', with z' if self.z is not None else ''}>")

    def validate(self, *, delaunay=True, convex_hull=None):
        """Check every invariant; raise :class:`ValidationError` if one fails.

        Checked: vertex indices in range; half-edge twins consistent (and
        constraint flags symmetric); every triangle strictly
        counter-clockwise by the exact ``orient2d``; every unconstrained
        interior edge locally Delaunay by the exact ``incircle``, and where
        its four points are cocircular, the diagonal that geotri's tie rule
        chooses (:func:`geotri.predicates.incircle_sos`), so that only the
        one triangulation geotri makes passes (if ``delaunay``; except an
        edge whose flip would restore a segment that a Steiner point
        splits: the point is off the segment only by its rounding); every
        vertex used.  Then, for a triangulation of the
        convex hull (``convex_hull``; by default: unless ``clipped``): the
        boundary one closed convex cycle and the Euler count
        ``m == 2n - 2 - h`` for h boundary edges.  For a clipped one
        instead: each vertex's star is fans from boundary edge to boundary
        edge, or one closed wheel (so the boundary is closed cycles).

        For a result of :func:`geotri.triangulate`, also: every input
        segment is exactly covered by a chain of constraint edges whose
        vertices lie on it (exactly collinear and between the ends, or
        within ``CREATED_VERTEX_RTOL`` of the segment length plus a few
        ulps: the rounding of crossing points, which also moves the pieces
        of a segment after a crossing; plus the kernel's snap distance of
        crossings onto nearby vertices, ``geotri._kernels.cdt.SNAP`` times the
        extent), except where the domain was cut away; no triangle has a hole seed strictly inside; and the
        triangle areas sum (``math.fsum``) to the area of the domain
        computed independently by shapely (the union of the polygons, the
        faces enclosed by the lines, or the convex hull, minus the seeded
        regions) within ``AREA_RTOL`` (plus, per created crossing vertex,
        a few ulps of the coordinates times the extent: its rounding).

        Returns ``self``, so ``tri = geotri.delaunay(p).validate()`` works.
        """
        x = np.ascontiguousarray(self.points[:, 0])
        y = np.ascontiguousarray(self.points[:, 1])
        tri, half, fixed, n = self._tri, self.halfedges, self._fixed, len(self.points)
        if tri.size == 0:
            return self
        if convex_hull is None:
            # Steiner points on hull edges are rounded: the hull is then only
            # convex up to that rounding.
            convex_hull = not self.clipped and self.steiner_count == 0
        _raise(self, *checks.check_topology(tri, half, fixed, n))
        _raise(self, *checks.check_orientation(x, y, tri))
        if delaunay:
            _raise(self, *checks.check_locally_delaunay(x, y, tri, half, fixed,
                                                        self.edge_segment))
        if not convex_hull:
            self._check_clipped(x, y, n)
            return self
        code, index, h = checks.check_hull(x, y, tri, half, n, convex_hull)
        _raise(self, code, index)
        unused = checks.find_unused_vertex(tri, n)
        if unused >= 0:
            _raise(self, checks.UNUSED_VERTEX, unused)
        if convex_hull and len(self) != 2 * n - 2 - h:
            raise ValidationError(
                f"Euler count broken: {len(self)} triangles, but {n} vertices with "
                f"{h} on the hull need 2n - 2 - h = {2 * n - 2 - h}")
        self._check_input(x, y)
        return self

    def _check_clipped(self, x, y, n):
        """The checks of a triangulation whose boundary need not be the hull."""
        code, v = parity.check_fans(self._tri, self.halfedges, n)
        if code != parity.FAN_OK:
            raise ValidationError(
                f"invalid triangulation: the triangles around vertex {v} do not form "
                + ("fans between boundary edges" if code == parity.FAN_BROKEN
                   else "a single star (some are left over)"))
        unused = checks.find_unused_vertex(self._tri, n)
        if unused >= 0:
            _raise(self, checks.UNUSED_VERTEX, unused)
        self._check_input(x, y)

    def _check_input(self, x, y):
        """Segments, hole seeds and area against what the input asked for."""
        if self._input_segments is not None:
            _check_segments(self, x, y)
        if self._hole_seeds is not None and len(self._hole_seeds):
            _check_seeds(self, x, y)
        if self._domain is not None:
            _check_area(self)

    def to_shapely(self):
        """The triangles as a numpy array of shapely Polygons (with z if present).

        Examples
        --------
        >>> import geotri
        >>> polys = geotri.delaunay([[0, 0], [1, 0], [0, 1]]).to_shapely()
        >>> polys[0].area
        0.5
        """
        import shapely

        corners = self.triangles[:, [0, 1, 2, 0]]
        coords = self.points[corners]
        if self.z is not None:
            coords = np.concatenate([coords, self.z[corners][..., None]], axis=2)
        if len(corners) == 0:
            return np.empty(0, dtype=object)
        return shapely.polygons(coords)


def _check_segments(tri, x, y):
    """Every input segment is a chain of constraint edges (see ``validate``)."""
    seg_v = tri._input_vertices
    both = np.flatnonzero((seg_v >= 0).all(axis=1))
    start, adj = _constraint_adjacency(tri)
    created = tri.source_index < 0
    stuck = parity.walk_segments(x, y, start, adj, np.ascontiguousarray(seg_v[both]),
                                 created, CREATED_VERTEX_RTOL, tri._snap)
    bad = list(both[stuck >= 0])
    if tri.clipped:
        bad += list(np.flatnonzero((seg_v < 0).any(axis=1)))
    elif bad or (seg_v < 0).any():
        s = int(bad[0]) if bad else int(np.flatnonzero((seg_v < 0).any(axis=1))[0])
        raise ValidationError(f"invalid triangulation: input segment {s} "
                              f"{tri._input_segments[s].tolist()} is not a chain of "
                              "constraint edges")
    for s in bad:
        _check_clipped_segment(tri, x, y, start, adj, created, int(s))


def _constraint_adjacency(tri):
    """CSR lists of the vertices joined to each vertex by a constraint edge."""
    seg = tri.segments
    both = np.concatenate([seg, seg[:, ::-1]])
    order = np.argsort(both[:, 0], kind="stable")
    start = np.searchsorted(both[order, 0], np.arange(len(tri.points) + 1)).astype(np.int64)
    return start, np.ascontiguousarray(both[order, 1])


def _check_clipped_segment(tri, x, y, start, adj, created, s):
    """A segment of a clipped result: constraint edges along it, gaps outside.

    The vertices on the segment cut its parameter range [0, 1] into pieces;
    each piece must be covered by a constraint edge joining vertices on the
    segment, or lie outside the triangulation (its midpoint in no triangle).
    """
    (ax, ay), (bx, by) = tri._input_segments[s]
    on, t, on_line, t_line = _vertices_on_segment(tri.points, created, ax, ay, bx, by,
                                                  tri._snap)
    seg = tri.segments
    # Constraint edges along the segment's line (a collinear overlapping
    # segment may carry them beyond its ends), clipped to it.
    inner = on_line[seg].all(axis=1)
    lo = np.minimum(t_line[seg[inner, 0]], t_line[seg[inner, 1]])
    hi = np.maximum(t_line[seg[inner, 0]], t_line[seg[inner, 1]])
    stops = np.unique(np.concatenate([[0.0, 1.0], t[on]]))
    long_enough = np.diff(stops) > 1e-9       # not a rounding-sized sliver of it
    for mid in ((stops[1:] + stops[:-1]) / 2)[long_enough]:
        if not ((lo < mid) & (mid < hi)).any():
            _require_outside(tri, x, y, s, ax + (bx - ax) * mid, ay + (by - ay) * mid)


def _vertices_on_segment(pts, created, ax, ay, bx, by, snap=0.0):
    """Which vertices lie on segment a-b (the rule of ``validate``), and their t.

    Returns ``(on, t clipped to [0, 1], on the line, t)``.
    """
    from .predicates import orient2d

    unit = max(abs(bx - ax), abs(by - ay))       # no underflow for tiny segments
    d = np.array([bx - ax, by - ay]) / unit
    rel = (pts - [ax, ay]) / unit
    length = math.hypot(*d)
    t = (rel @ d) / (length * length)
    end = ((pts == [ax, ay]) | (pts == [bx, by])).all(axis=1)
    if ax != bx:
        between = (np.minimum(ax, bx) < pts[:, 0]) & (pts[:, 0] < np.maximum(ax, bx))
    else:
        between = (np.minimum(ay, by) < pts[:, 1]) & (pts[:, 1] < np.maximum(ay, by))
    collinear = orient2d([ax, ay], [bx, by], pts) == 0
    exact = collinear & between
    scale = np.maximum(np.abs(pts).max(axis=1), max(abs(ax), abs(ay), abs(bx), abs(by))) / unit
    dist = np.abs(rel[:, 0] * d[1] - rel[:, 1] * d[0]) / length
    slack = CREATED_VERTEX_RTOL * length + snap / unit + 8 * np.finfo(float).eps * scale
    close = dist <= slack
    near = close & (t > -slack) & (t < 1 + slack)
    del created   # the rounding rule applies to all (see parity.on_segment)
    return end | exact | near, np.clip(t, 0.0, 1.0), end | collinear | close, t


def _require_outside(tri, x, y, s, mx, my):
    inside = parity.locate_points(x, y, tri._tri, np.array([mx]), np.array([my]), False)
    if inside[0] >= 0:
        raise ValidationError(
            f"invalid triangulation: input segment {s} "
            f"{tri._input_segments[s].tolist()} is not covered by constraint edges "
            f"near ({float(mx)!r}, {float(my)!r})")


def _check_seeds(tri, x, y):
    seeds = tri._hole_seeds
    hit = parity.locate_points(x, y, tri._tri, np.ascontiguousarray(seeds[:, 0]),
                               np.ascontiguousarray(seeds[:, 1]), True)
    if (hit >= 0).any():
        i = int(np.flatnonzero(hit >= 0)[0])
        raise ValidationError(f"invalid triangulation: hole seed {i} "
                              f"{seeds[i].tolist()} lies inside triangle {int(hit[i])}")


def _check_area(tri):
    import shapely

    try:
        expected = float(tri._domain().area)
    except shapely.errors.GEOSException as exc:
        import warnings

        from .errors import GeotriWarning
        warnings.warn(f"validate: area check skipped, shapely could not build the "
                      f"reference domain ({exc})", GeotriWarning, stacklevel=4)
        return
    p = tri.points[tri.triangles]
    doubled = ((p[:, 1, 0] - p[:, 0, 0]) * (p[:, 2, 1] - p[:, 0, 1])
               - (p[:, 1, 1] - p[:, 0, 1]) * (p[:, 2, 0] - p[:, 0, 0]))
    total = math.fsum(doubled.tolist()) / 2
    # Crossing points are rounded: each created vertex may move the area by
    # a few ulps of the coordinates times the extent of the triangulation.
    created = int((tri.source_index < 0).sum())
    extent = float(np.ptp(tri.points, axis=0).max())
    scale = float(np.abs(tri.points).max())
    slack = AREA_RTOL * max(expected, total) + created * 64 * np.finfo(float).eps * scale * extent
    if abs(total - expected) > slack:
        raise ValidationError(f"invalid triangulation: the triangles cover an area of "
                              f"{total!r}, but the domain has {expected!r} (relative "
                              f"difference {abs(total - expected) / max(expected, 1e-300):.3g})")


def _raise(tri, code, index):
    if code == checks.OK:
        return
    what = {
        checks.BAD_VERTEX_INDEX: lambda i: f"half-edge {i} names vertex {tri._tri[i]}, "
                                           f"outside 0..{len(tri.points) - 1}",
        checks.BAD_TWIN: lambda i: f"half-edge {i} (triangle {i // 3}) and its twin "
                                   f"{tri.halfedges[i]} do not match",
        checks.FIXED_MISMATCH: lambda i: f"half-edge {i} and its twin disagree on "
                                         f"being a constraint",
        checks.NOT_CCW: lambda i: f"triangle {i} {tri.triangles[i].tolist()} is not "
                                  f"strictly counter-clockwise",
        checks.NOT_DELAUNAY: lambda i: f"edge {i} of triangle {i // 3} is not locally "
                                       f"Delaunay (the opposite vertex is inside the circumcircle)",
        checks.TIE_AGAINST_RULE: lambda i: f"edge {i} of triangle {i // 3} is the diagonal of "
                                           f"a cocircular quadrilateral that geotri's tie rule "
                                           f"does not choose (see "
                                           f"geotri.predicates.incircle_sos)",
        checks.HULL_BRANCHES: lambda i: f"vertex {i} starts two boundary edges",
        checks.HULL_NOT_ONE_CYCLE: lambda i: f"the boundary edges do not form one closed "
                                             f"cycle (at vertex {i})",
        checks.HULL_NOT_CONVEX: lambda i: f"the boundary turns clockwise at vertex {i}: "
                                          f"it is not the convex hull",
        checks.UNUSED_VERTEX: lambda i: f"vertex {i} belongs to no triangle",
    }[code]
    raise ValidationError(f"invalid triangulation: {what(index)}")

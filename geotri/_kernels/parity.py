"""Regions of a constrained triangulation: components, even-odd parity, checks.

The constrained Delaunay triangulation (CDT) of a planar straight-line graph
covers the convex hull of its vertices.  A *region* (a polygon, a hole, the
outside) is a union of triangles, and the triangles of one region are
connected across unconstrained edges.  So this file:

* labels the connected components of triangles separated by constrained
  edges (``label_components``; union-find), or, where only the outside and
  the hole seeds are cut away (no polygons to classify), floods just the
  removed triangles (``flood_removed``);
* picks one representative triangle per component (its largest, whose
  centroid is farthest from rounding trouble: ``largest_triangles``);
* decides which polygons contain a point by the even-odd rule: count the
  crossings of a ray towards +x with the polygon's ring segments
  (``crossing_parity``; the side of the segment by the exact ``orient2d``,
  the half-open rule ``(y1 > py) != (y2 > py)`` for vertices on the ray);
* finds the triangles holding each hole seed by a walk (``triangles_at``),
  and locates points by brute force where the mesh may not be convex
  (``locate_points``, for checks);
* and checks what ``Triangulation.validate`` needs for clipped results:
  each vertex's star is made of fans that start and end on the boundary
  (``check_fans``), and each input segment is a chain of constrained edges
  (``walk_segments``).

Assumes triangles are counter-clockwise, half-edge ``e`` in triangle
``e // 3``, twins in ``half`` (-1 on the boundary).  No allocation in loops;
no recursion.
"""
import math

import numpy as np

from .cdt import edge_around
from .halfedge import next_edge, prev_edge
from .jit import kernel, noalloc
from .mesh import INSIDE, ON_EDGE, ON_VERTEX, locate
from .predicates import orient2d

FAN_OK = 0
FAN_BROKEN = 1       # a walk around a vertex did not close or end on the boundary
FAN_MISSED = 2       # some triangles at a vertex are in no fan (two stars at one vertex)


@kernel
def label_components(half, blocked):
    """Component label of every triangle; edges with ``blocked[e]`` separate.

    Returns ``(comp, count)``: ``comp[t]`` in ``0 .. count - 1``, numbered
    in order of each component's first triangle.  Union-find over one
    pass through the half-edges in memory order (a flood fill jumps around
    the arrays, and on large meshes waited on the cache).
    """
    m = half.size // 3
    parent = np.arange(m)
    for e in range(3 * m):
        h = half[e]
        if h < e or blocked[e]:      # each interior edge once; h = -1 on the hull
            continue
        ra = find_root(parent, e // 3)
        rb = find_root(parent, h // 3)
        if ra < rb:
            parent[rb] = ra
        elif rb < ra:
            parent[ra] = rb
    # Roots are the smallest triangle of their set, so one pass in order
    # numbers the components as met.
    comp = parent
    count = 0
    for t in range(m):
        r = parent[t]
        if r == t:
            comp[t] = count
            count += 1
        else:
            comp[t] = comp[r]
    return comp, count


@kernel
def flood_removed(half, constraint, start, from_open_hull):
    """Which triangles to keep when the regions of the ``start`` triangles
    (and, with ``from_open_hull``, of every hull edge that is not a
    constraint) are cut away; a region ends at constraints
    (``constraint[e] >= 0``).

    The same as removing those components of ``label_components``, but
    visits only the removed triangles (about half of them on the world
    map) and needs no labels when no polygon is classified.
    """
    m = half.size // 3
    keep = np.ones(m, np.bool_)
    stack = np.empty(m, np.int64)
    top = 0
    for i in range(start.size):
        t = start[i]
        if keep[t]:
            keep[t] = False
            stack[top] = t
            top += 1
    if from_open_hull:
        for e in range(3 * m):
            if half[e] < 0 and constraint[e] < 0 and keep[e // 3]:
                keep[e // 3] = False
                stack[top] = e // 3
                top += 1
    while top > 0:
        top -= 1
        t = stack[top]
        for e in range(3 * t, 3 * t + 3):
            h = half[e]
            if h >= 0 and constraint[e] < 0 and keep[h // 3]:
                keep[h // 3] = False
                stack[top] = h // 3
                top += 1
    return keep


@noalloc
def find_root(parent, t):
    """The root of t's set, halving the path on the way."""
    while parent[t] != t:
        parent[t] = parent[parent[t]]
        t = parent[t]
    return t


@kernel
def largest_triangles(x, y, tri, comp, count):
    """The triangle of largest area in each component, ``(count,)``."""
    best = np.full(count, -1, np.int64)
    area = np.full(count, -1.0)
    for t in range(tri.size // 3):
        a, b, c = tri[3 * t], tri[3 * t + 1], tri[3 * t + 2]
        s = (x[b] - x[a]) * (y[c] - y[a]) - (y[b] - y[a]) * (x[c] - x[a])
        k = comp[t]
        if s > area[k]:
            area[k] = s
            best[k] = t
    return best


@kernel
def crossing_parity(px, py, pair_point, pair_part, part_start, x1, y1, x2, y2):
    """Even-odd containment of point ``pair_point[i]`` in part ``pair_part[i]``.

    The segments of part ``p`` are ``part_start[p] .. part_start[p + 1] - 1``
    of the segment arrays ``(x1, y1) -> (x2, y2)``.  Returns an int8 per
    pair: 1 inside, 0 outside, -1 the point lies exactly on a segment.
    """
    q = pair_point.size
    out = np.zeros(q, np.int8)
    for i in range(q):
        p = pair_point[i]
        out[i] = point_in_part(px[p], py[p], part_start[pair_part[i]],
                               part_start[pair_part[i] + 1], x1, y1, x2, y2)
    return out


@noalloc
def point_in_part(X, Y, s0, s1, x1, y1, x2, y2):
    """Even-odd test of point (X, Y) against segments ``s0 .. s1 - 1``:
    1 inside, 0 outside, -1 exactly on a segment."""
    inside = False
    for s in range(s0, s1):
        ay, by = y1[s], y2[s]
        if (ay > Y) == (by > Y):
            continue
        side = orient2d(x1[s], ay, x2[s], by, X, Y)
        if side == 0.0:
            return -1
        # An upward segment crosses the ray right of the point iff the
        # point is on its left; a downward one iff it is on its right.
        if (side > 0.0) == (by > ay):
            inside = not inside
    return 1 if inside else 0


#: The interior points tried in turn in a component's representative
#: triangle (barycentric weights): the centroid, then two others where a
#: point lies exactly on a ring.
REPRESENTATIVE_WEIGHTS = ((1 / 3, 1 / 3, 1 / 3), (0.5, 0.25, 0.25), (0.25, 0.5, 0.25))


@kernel
def regions_of_all_parts(x, y, tri, comp, count, part_start, part_feature, x1, y1, x2, y2):
    """For each component, the first feature containing it (-1: none),
    testing each representative point against every part (few parts:
    cheaper than a tree of their bounds).

    As ``largest_triangles`` + ``crossing_parity`` over all (point, part)
    pairs, point by point of ``REPRESENTATIVE_WEIGHTS`` until none lies on
    a ring; a component whose points all lie on rings keeps what the last
    one found.
    """
    rep = largest_triangles(x, y, tri, comp, count)
    region = np.full(count, -1, np.int64)
    for k in range(count):
        a, b, c = tri[3 * rep[k]], tri[3 * rep[k] + 1], tri[3 * rep[k] + 2]
        for wa, wb, wc in REPRESENTATIVE_WEIGHTS:
            # The order of the sum is that of ``corners @ w`` in numpy.
            X = x[a] * wa + x[b] * wb + x[c] * wc
            Y = y[a] * wa + y[b] * wb + y[c] * wc
            found = -1
            unsure = False
            for p in range(part_feature.size):
                side = point_in_part(X, Y, part_start[p], part_start[p + 1], x1, y1, x2, y2)
                if side < 0:
                    unsure = True
                elif side == 1 and (found < 0 or part_feature[p] < found):
                    found = part_feature[p]
            region[k] = found
            if not unsure:
                break
    return region


@kernel
def locate_points(x, y, tri, qx, qy, strict):
    """First triangle containing each query point (-1 if none).

    ``strict``: only points strictly inside count (not on an edge).
    """
    out = np.full(qx.size, -1, np.int64)
    for i in range(qx.size):
        X, Y = qx[i], qy[i]
        for t in range(tri.size // 3):
            a, b, c = tri[3 * t], tri[3 * t + 1], tri[3 * t + 2]
            if (X < min(x[a], x[b], x[c]) or X > max(x[a], x[b], x[c])
                    or Y < min(y[a], y[b], y[c]) or Y > max(y[a], y[b], y[c])):
                continue
            s0 = orient2d(x[a], y[a], x[b], y[b], X, Y)
            s1 = orient2d(x[b], y[b], x[c], y[c], X, Y)
            s2 = orient2d(x[c], y[c], x[a], y[a], X, Y)
            if strict:
                hit = s0 > 0 and s1 > 0 and s2 > 0
            else:
                hit = s0 >= 0 and s1 >= 0 and s2 >= 0
            if hit:
                out[i] = t
                break
    return out


@kernel
def cut_mesh(tri, half, constraint, keep, n_vertices):
    """The kept triangles (``keep`` per triangle), compacted, with the
    vertices they use renumbered in order.

    Returns (tri, half, constraint, new_id): ``new_id[v]`` is the new number
    of old vertex v, -1 where no kept triangle uses it; a twin in a removed
    triangle becomes -1 (a boundary edge).
    """
    m = keep.size
    new_t = np.full(m, -1, np.int64)
    kept = 0
    for t in range(m):
        if keep[t]:
            new_t[t] = kept
            kept += 1
    new_id = np.full(n_vertices, -1, np.int64)
    for t in range(m):
        if keep[t]:
            for j in range(3):
                new_id[tri[3 * t + j]] = 0
    nv = 0
    for v in range(n_vertices):
        if new_id[v] == 0:
            new_id[v] = nv
            nv += 1
    out_tri = np.empty(3 * kept, np.int64)
    out_half = np.empty(3 * kept, np.int64)
    out_constraint = np.empty(3 * kept, np.int64)
    for t in range(m):
        u = new_t[t]
        if u < 0:
            continue
        for j in range(3):
            e, f = 3 * t + j, 3 * u + j
            out_tri[f] = new_id[tri[e]]
            out_constraint[f] = constraint[e]
            twin = half[e]
            out_half[f] = -1 if twin < 0 or new_t[twin // 3] < 0 else \
                3 * new_t[twin // 3] + twin % 3
    return out_tri, out_half, out_constraint, new_id


@kernel
def triangles_at(x, y, tri, half, qx, qy):
    """Mark every triangle containing a query point (closed: on an edge or a
    vertex, all the triangles there).  The mesh must cover a convex hull,
    so that a walk reaches every point."""
    hit = np.zeros(tri.size // 3, np.bool_)
    count = np.array([tri.size // 3], np.int64)
    t = 0
    for i in range(qx.size):
        kind, e = locate(x, y, tri, half, count, qx[i], qy[i], t)
        if kind == INSIDE:
            hit[e] = True
            t = e
        elif kind == ON_EDGE:
            hit[e // 3] = True
            if half[e] >= 0:
                hit[half[e] // 3] = True
            t = e // 3
        elif kind == ON_VERTEX:
            mark_star(half, e, hit)
            t = e // 3
    return hit


@kernel
def mark_star(half, e, hit):
    """Mark the triangles around the vertex where half-edge ``e`` starts."""
    f = e
    while True:                     # counter-clockwise: e -> twin of its previous edge
        hit[f // 3] = True
        f = half[prev_edge(f)]
        if f == e:
            return                  # a closed wheel
        if f < 0:
            break
    f = half[e]
    while f >= 0:                   # clockwise, for a vertex on the hull
        f = next_edge(f)
        hit[f // 3] = True
        f = half[f]


@kernel
def check_fans(tri, half, n):
    """Every vertex's star is fans between boundary edges, or one closed wheel.

    Rotating counter-clockwise around vertex ``v`` goes from half-edge ``e``
    (out of ``v``) to ``half[prev_edge(e)]``.  A boundary half-edge out of
    ``v`` starts a fan, which must end at a boundary half-edge into ``v``;
    a vertex without boundary edges must have one wheel that closes.  All
    triangles at ``v`` must be visited exactly once.  This also makes the
    boundary edges closed cycles (as many leave each vertex as enter it).

    Returns ``(code, vertex)``.
    """
    ne = tri.size
    degree = np.zeros(n, np.int64)
    seen = np.zeros(n, np.int64)
    first = np.full(n, -1, np.int64)
    on_boundary = np.zeros(n, np.bool_)
    for e in range(ne):
        v = tri[e]
        degree[v] += 1
        if first[v] < 0:
            first[v] = e
        if half[e] < 0:
            on_boundary[v] = True
    for e in range(ne):
        if half[e] >= 0:
            continue
        v = tri[e]
        cur = e
        while True:
            seen[v] += 1
            if seen[v] > degree[v]:
                return FAN_BROKEN, v
            into = prev_edge(cur)
            if half[into] < 0:
                break
            cur = half[into]
    for v in range(n):
        if first[v] < 0 or on_boundary[v]:
            continue
        cur = first[v]
        while True:
            seen[v] += 1
            if seen[v] > degree[v]:
                return FAN_BROKEN, v
            into = prev_edge(cur)
            if half[into] < 0:
                return FAN_BROKEN, v
            cur = half[into]
            if cur == first[v]:
                break
    for v in range(n):
        if seen[v] != degree[v]:
            return FAN_MISSED, v
    return FAN_OK, -1


@kernel
def on_segment(x, y, a, b, w, created, rel_tol, abs_tol):
    """Whether vertex ``w`` lies on segment ``a b``; returns ``(on, t)``.

    Exactly collinear (``orient2d == 0``) and strictly between the ends; or
    within ``rel_tol * |ab| + abs_tol`` plus a few ulps of the coordinates
    of the line, with its projection inside (up to that slack).  The second rule is for
    vertices created at crossings (rounded), and for original vertices that
    the CDT kernel put on a *piece* of the segment starting at a created
    vertex (the piece's line differs from the segment's by that rounding).
    ``created`` is kept for callers that want to tell the two apart.
    ``t`` is the projection parameter (0 at ``a``, 1 at ``b``).
    """
    if w == b:
        return True, 1.0
    if w == a:
        return True, 0.0
    ax, ay, bx, by = x[a], y[a], x[b], y[b]
    # Work in units of the segment's larger extent (no underflow for tiny ones).
    unit = max(abs(bx - ax), abs(by - ay))
    dx, dy = (bx - ax) / unit, (by - ay) / unit
    px, py = (x[w] - ax) / unit, (y[w] - ay) / unit
    length2 = dx * dx + dy * dy
    t = (px * dx + py * dy) / length2
    if orient2d(ax, ay, bx, by, x[w], y[w]) == 0.0:
        if ax != bx:
            return min(ax, bx) < x[w] < max(ax, bx), t
        return min(ay, by) < y[w] < max(ay, by), t
    scale = max(abs(ax), abs(ay), abs(bx), abs(by), abs(x[w]), abs(y[w])) / unit
    length = math.sqrt(length2)
    slack = rel_tol * length + abs_tol / unit + 8.0 * 2.220446049250313e-16 * scale
    distance = abs(px * dy - py * dx) / length
    return distance <= slack and -slack < t < 1.0 + slack, t


@kernel
def walk_segments(x, y, adj_start, adj, seg, created, rel_tol, abs_tol):
    """Follow each segment ``seg[s] = (a, b)`` from a to b along constraint edges.

    ``adj[adj_start[v]:adj_start[v + 1]]`` are the vertices joined to ``v``
    by a constrained edge.  A depth-first search from a: step to the
    unvisited neighbour on the segment (see ``on_segment``) with the
    smallest parameter not below the current one less the rounding slack
    (two crossings can round to points an ulp apart, in either order along
    the segment, and one of them may be a dead end); back up from dead
    ends.  Each vertex is entered at most once per segment.  Returns, per
    segment, -1 if b was reached, else the farthest vertex reached.
    """
    k = seg.shape[0]
    stuck = np.full(k, -1, np.int64)
    visited = np.full(x.size, -1, np.int64)
    path = np.empty(x.size, np.int64)
    path_t = np.empty(x.size)
    for s in range(k):
        a, b = seg[s, 0], seg[s, 1]
        length = math.hypot(x[b] - x[a], y[b] - y[a])
        scale = max(abs(x[a]), abs(y[a]), abs(x[b]), abs(y[b]))
        slack = rel_tol + (abs_tol + 16.0 * 2.220446049250313e-16 * scale) / length
        top = 0
        path[0], path_t[0] = a, 0.0
        visited[a] = s
        farthest, far_t = a, 0.0
        while top >= 0 and path[top] != b:
            v, tv = path[top], path_t[top]
            best, best_t = -1, 2.0
            for i in range(adj_start[v], adj_start[v + 1]):
                w = adj[i]
                if visited[w] == s:
                    continue
                ok, t = on_segment(x, y, a, b, w, created[w], rel_tol, abs_tol)
                if ok and t > tv - slack and t < best_t:
                    best, best_t = w, t
            if best < 0:
                top -= 1
                continue
            visited[best] = s
            top += 1
            path[top], path_t[top] = best, best_t
            if best_t > far_t:
                farthest, far_t = best, best_t
        if top < 0:
            stuck[s] = farthest
    return stuck


@kernel
def suspect_parts(tri, half, constraint, seg, part, n_parts, n_input, n_vertices):
    """Polygon parts whose rings may cross or touch themselves or each other.

    ``constraint[e]`` names the input segment (row of ``seg``) along
    half-edge e, -1 for none; overlapping segments name their shared edges
    by the lowest id.  ``part[s]`` is the polygon part of segment s (-1:
    not a ring); the segments of a part are contiguous.  Vertices from
    ``n_input`` on were created at crossings.

    Two ring segments of one part meet only at the vertex they share in
    the ring unless (1) a vertex starts two segments of the part (a ring
    passing twice, or two rings meeting), (2) a segment's chain of edges
    runs through a vertex of its own part or a crossing, or (3) a segment
    lies along others of its part.  Each is flagged; so is (3') a segment
    covered by several lower ones (rare; not sorted out).  Vertices of
    other parts on a ring (a neighbour's border) flag nothing.
    """
    k = seg.shape[0]
    out = np.zeros(n_parts, np.bool_)
    # (1) and the contiguous range of each part.
    first = np.full(n_parts, -1, np.int64)
    last_seg = np.full(n_parts, -1, np.int64)
    mark = np.full(n_vertices, -1, np.int64)
    for s in range(k):
        p = part[s]
        if p < 0:
            continue
        if first[p] < 0:
            first[p] = s
        last_seg[p] = s
        v = seg[s, 0]
        if mark[v] == p:
            out[p] = True
        mark[v] = p
    # (2): chain vertices that are not the segment's own ends, by part.
    count = np.zeros(k, np.int64)
    pair_part = np.empty(2 * tri.size // 3 + 2, np.int64)
    pair_vertex = np.empty(2 * tri.size // 3 + 2, np.int64)
    npairs = 0
    for e in range(tri.size):
        s = constraint[e]
        if s < 0 or half[e] > e:      # each edge once (its higher half, or on the hull)
            continue
        count[s] += 1
        p = part[s]
        if p < 0:
            continue
        for j in range(2):
            x = tri[e] if j == 0 else tri[next_edge(e)]
            if x == seg[s, 0] or x == seg[s, 1]:
                continue
            if x >= n_input:
                out[p] = True
            else:
                pair_part[npairs] = p
                pair_vertex[npairs] = x
                npairs += 1
    # (3), (3'): a segment naming no edge lies along lower ones; find the
    # edge between its ends, if there is one.
    need = np.zeros(n_vertices, np.bool_)
    for s in range(k):
        if part[s] >= 0 and count[s] == 0:
            need[seg[s, 0]] = True
    vert_edge = np.full(n_vertices, -1, np.int64)
    for e in range(tri.size):
        if need[tri[e]]:
            vert_edge[tri[e]] = e
    for s in range(k):
        p = part[s]
        if p < 0 or count[s] > 0:
            continue
        t = named_between(tri, half, constraint, vert_edge, seg[s, 0], seg[s, 1])
        if t < 0 or part[t] == p:
            out[p] = True
    # (2) per part: mark the part's vertices, test its pairs (grouped by part:
    # a counting sort, cheaper than argsort for the few pairs of a small input).
    order = _grouped(pair_part, npairs, n_parts)
    i = 0
    for p in range(n_parts):
        if i >= npairs or pair_part[order[i]] != p:
            continue
        for s in range(first[p], last_seg[p] + 1):
            mark[seg[s, 0]] = n_parts + p     # fresh stamp, apart from (1)'s
            mark[seg[s, 1]] = n_parts + p
        while i < npairs and pair_part[order[i]] == p:
            if mark[pair_vertex[order[i]]] == n_parts + p:
                out[p] = True
            i += 1
    return np.flatnonzero(out)


@kernel
def _grouped(key, n, n_keys):
    """The indices 0 .. n - 1 ordered by ``key`` (values 0 .. n_keys - 1), stably."""
    start = np.zeros(n_keys + 1, np.int64)
    for i in range(n):
        start[key[i] + 1] += 1
    for k in range(n_keys):
        start[k + 1] += start[k]
    order = np.empty(n, np.int64)
    for i in range(n):
        order[start[key[i]]] = i
        start[key[i]] += 1
    return order


@kernel
def named_between(tri, half, constraint, vert_edge, a, b):
    """The segment named by the edge a-b, or -1 if there is no such edge."""
    if vert_edge[a] < 0:
        return -1
    e = edge_around(tri, half, vert_edge[a], b)
    return constraint[e] if e >= 0 else -1


@kernel
def ring_segments(segments, segment_part, n_parts, x, y, vertex_of_row):
    """The ring segments grouped by polygon part, in input order within a part:
    ``(part_start, x1, y1, x2, y2)``, the ends at their vertex's coordinates
    (``x[vertex_of_row[row]]``: merged or snapped).  A stable counting sort."""
    part_start = np.zeros(n_parts + 1, np.int64)
    for s in range(segment_part.size):
        if segment_part[s] >= 0:
            part_start[segment_part[s] + 1] += 1
    for p in range(n_parts):
        part_start[p + 1] += part_start[p]
    k = part_start[n_parts]
    x1, y1, x2, y2 = np.empty(k), np.empty(k), np.empty(k), np.empty(k)
    fill = part_start[:n_parts].copy()
    for s in range(segment_part.size):
        p = segment_part[s]
        if p < 0:
            continue
        i = fill[p]
        fill[p] += 1
        a, b = vertex_of_row[segments[s, 0]], vertex_of_row[segments[s, 1]]
        x1[i], y1[i], x2[i], y2[i] = x[a], y[a], x[b], y[b]
    return part_start, x1, y1, x2, y2


@kernel
def open_hull_components(half, constraint, comp, count):
    """Per component: whether it has a convex-hull edge that is not a constraint."""
    touches = np.zeros(count, np.bool_)
    for e in range(half.size):
        if half[e] < 0 and constraint[e] < 0:
            touches[comp[e // 3]] = True
    return touches


@kernel
def kept_vertices(points, first_row, new_id, vertex_of_row):
    """After ``cut_mesh``: the points of the kept vertices, their input rows
    (``first_row``; -1 for a vertex created at a crossing), and the new
    vertex of each input row (-1: cut away)."""
    nv = 0
    for v in range(new_id.size):
        if new_id[v] >= 0:
            nv += 1
    out = np.empty((nv, 2))
    source = np.empty(nv, np.int64)
    for v in range(new_id.size):
        i = new_id[v]
        if i >= 0:
            out[i, 0], out[i, 1] = points[v, 0], points[v, 1]
            source[i] = first_row[v] if v < first_row.size else -1
    vertex_of_input = np.empty(vertex_of_row.size, np.int64)
    for r in range(vertex_of_row.size):
        vertex_of_input[r] = new_id[vertex_of_row[r]]
    return out, source, vertex_of_input



@kernel
def classify_few_parts(x, y, tri, half, constraint, segments, segment_part, part_feature,
                       vertex_of_row):
    """The components of a CDT and the region of each (the first feature
    containing it, -1: none; a component reaching an unconstrained hull
    edge is outside) for few polygon parts, in one call: ``label_components``,
    ``ring_segments``, ``regions_of_all_parts`` and ``open_hull_components``.
    Returns ``(comp, region)``."""
    blocked = np.empty(constraint.size, np.bool_)
    for e in range(constraint.size):
        blocked[e] = constraint[e] >= 0
    comp, count = label_components(half, blocked)
    start, x1, y1, x2, y2 = ring_segments(segments, segment_part, part_feature.size, x, y,
                                          vertex_of_row)
    region = regions_of_all_parts(x, y, tri, comp, count, start, part_feature, x1, y1, x2, y2)
    outside = open_hull_components(half, constraint, comp, count)
    for k in range(count):
        if outside[k]:
            region[k] = -1
    return comp, region

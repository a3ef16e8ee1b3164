"""Ruppert's Delaunay refinement, with off-centres, on a constrained mesh.

The mesh is constrained Delaunay and stays so: every new vertex goes in by
splitting its triangle or edge and legalising (``mesh.py``).  *Segments*
are the constrained edges and the boundary edges (a convex hull edge that
no constraint covers is a segment too, as in Triangle's ``-c``).

1. A segment is *encroached* when the apex of a triangle beside it lies
   inside its diametral circle (sees it at more than 90 degrees).  Encroached
   segments are split first, from a stack: at the midpoint, or, when
   exactly one end is an input vertex where segments meet below 60 degrees,
   at the power of two nearest half the length measured from that end
   (Ruppert's concentric shells: subsegments around a small input angle
   then end at equal distances from its apex).  Elsewhere the midpoint is
   better: uneven splits only make shorter subsegments.
2. A triangle is *bad* when its smallest angle is below the bound or its
   area above the bound of its region.  Bad triangles are taken from a
   queue, shortest edge first (ties by index), as Triangle does: small features are settled
   before the coarse mesh around them, which then needs fewer vertices
   (about 9% fewer than worst angle first on coastlines).  The new vertex
   is the circumcentre, or Üngör's
   off-centre when that is closer to the shortest edge: the point on the
   edge's bisector that makes a triangle with it whose angle is just above
   the bound.
3. Before a vertex p goes in, its Bowyer-Watson cavity (the triangles
   whose circumcircle holds it, without crossing segments) is found; if p
   encroaches a segment on its rim, or the way to p crosses a segment, p
   is rejected and those segments are split instead (Ruppert's rule).
4. A triangle whose small angle is forced by the input is left alone
   (Shewchuk's rules, after Miller-Pav-Walkington): the angle sits between
   two segments at a vertex, or the shortest edge joins two shell vertices
   on segments from one input vertex, at equal distances; or its vertex
   would encroach a subsegment near a small input angle that is already
   shorter than twice its shortest edge (the "terminator").

Every operation is local; the kernel stops after a number of steps so the
caller can report progress, grow arrays or stop at the Steiner budget.
Changed triangles are exactly the star of the new vertex, so the star is
where the queue, the segment stack and the vertex-to-edge map are updated.
"""
import math

import numpy as np
from numba import njit

from .delaunay_sweep import circumcentre
from .halfedge import next_edge, prev_edge
from .jit import kernel, noalloc
from .mesh import INSIDE, ON_EDGE, ON_VERTEX, insert_in_cavity, \
    split_edge, split_edge_in_cavity
from .predicates import incircle_sos, orient2d

# The steps of the driver with many array arguments are inlined into it (in
# numba's IR): a call that is not inlined passes every field of every array
# argument, and LLVM did not inline them (Norway q30: 21.7 -> 18.1 ms).
inline = njit(cache=True, _nrt=False, inline="always")

# insert_points results
FINISHED, NEED_ROOM, BUDGET_SPENT, STEINER_LIMIT = 0, 1, 2, 3
# triangle_status results
GOOD, BAD, PROTECTED, TOO_SMALL = 0, 1, 2, 3
# walk_to results beyond mesh.INSIDE / ON_EDGE / ON_VERTEX
BLOCKED, LOST = 4, 5
SHELL_RTOL = 1e-3   # "equal distances" of two shell vertices from their apex


@noalloc
def is_segment(half, fixed, e):
    return fixed[e] != 0 or half[e] < 0


@noalloc
def encroaches(ax, ay, bx, by, vx, vy, enc_cos):
    """Whether v sees segment a-b at an angle whose cosine is below enc_cos.

    enc_cos = 0: v strictly inside the diametral circle; -1: never; -cos(2 theta): inside
    the diametral lens of a minimum angle theta (Shewchuk), which spares
    segments that a vertex sees at an angle the bound still allows.
    """
    dot = (ax - vx) * (bx - vx) + (ay - vy) * (by - vy)
    if dot >= 0.0:
        return False
    if enc_cos == 0.0:
        return True
    return dot < enc_cos * math.sqrt(((ax - vx) ** 2 + (ay - vy) ** 2)
                                     * ((bx - vx) ** 2 + (by - vy) ** 2))


@noalloc
def sees_at_obtuse(x, y, a, b, v, enc_cos):
    return encroaches(x[a], y[a], x[b], y[b], x[v], y[v], enc_cos)


@inline
def needs_split(x, y, tri, half, root, e, n_input, conforming, enc_cos):
    """Segment e is encroached by an apex (or, conforming: not locally Delaunay).

    An apex on another segment of the same small-angle cluster does not
    count: splitting for it would only make that segment encroach back,
    forever (the concentric shells have done what can be done there).
    """
    a, b = tri[e], tri[next_edge(e)]
    c = tri[prev_edge(e)]
    if apex_encroaches(x, y, root, n_input, a, b, c, enc_cos):
        return True
    f = half[e]
    if f < 0:
        return False
    d = tri[prev_edge(f)]
    if apex_encroaches(x, y, root, n_input, a, b, d, enc_cos):
        return True
    if conforming:
        return incircle_sos(x[a], y[a], x[b], y[b], x[c], y[c], x[d], y[d]) > 0
    return False


@noalloc
def apex_encroaches(x, y, root, n_input, a, b, v, enc_cos):
    return sees_at_obtuse(x, y, a, b, v, enc_cos) and not cluster_mates(root, n_input, v, a, b)


@noalloc
def length2(x, y, a, b):
    return (x[a] - x[b]) ** 2 + (y[a] - y[b]) ** 2


@noalloc
def smallest_angle(x, y, tri, t, cos_bound):
    """(corner j of the smallest angle, whether its cosine is above
    cos_bound, twice the area).  Without a square root or a division: this
    runs on every new triangle."""
    a, b, c = tri[3 * t], tri[3 * t + 1], tri[3 * t + 2]
    lab, lbc, lca = length2(x, y, a, b), length2(x, y, b, c), length2(x, y, c, a)
    area2 = (x[b] - x[a]) * (y[c] - y[a]) - (y[b] - y[a]) * (x[c] - x[a])
    # The smallest angle is opposite the shortest edge; by the law of
    # cosines, cos = (s1 + s2 - opp) / (2 sqrt(s1 s2)).
    if lbc <= lab and lbc <= lca:
        j, opp, s1, s2 = 0, lbc, lab, lca
    elif lca <= lab:
        j, opp, s1, s2 = 1, lca, lab, lbc
    else:
        j, opp, s1, s2 = 2, lab, lbc, lca
    twice_cos_num = s1 + s2 - opp
    sharp = (cos_bound < 1.0 and twice_cos_num > 0.0
             and twice_cos_num * twice_cos_num > 4.0 * cos_bound * cos_bound * s1 * s2)
    return j, sharp, area2


@inline
def triangle_status(x, y, tri, half, fixed, root, region, t, cos_bound, region_area,
                    n_input, min_len2):
    """(GOOD / BAD / PROTECTED / TOO_SMALL, queue key: the squared shortest
    edge; and for the insertion point: the corner j of the smallest angle,
    whether that angle is below the bound, and whether the area is above it)."""
    j, sharp, area2 = smallest_angle(x, y, tri, t, cos_bound)
    area_bad = 0.5 * area2 > region_area[region[t] + 1]
    if not (area_bad or sharp):
        return GOOD, 0.0, j, sharp, area_bad        # most triangles
    e = 3 * t + j
    key = length2(x, y, tri[next_edge(e)], tri[prev_edge(e)])
    if key < min_len2:
        return TOO_SMALL, key, j, sharp, area_bad
    if not area_bad and input_angle(x, y, tri, half, fixed, root, e, n_input, cos_bound):
        return PROTECTED, key, j, sharp, area_bad
    return BAD, key, j, sharp, area_bad


@inline
def input_angle(x, y, tri, half, fixed, root, e, n_input, cos_bound):
    """Whether the small angle at the corner where e starts is forced by the input.

    Either both triangle edges at that corner are segments, or the opposite
    (shortest) edge joins two vertices on two segments from one input
    vertex, at equal distances from it, and those segments meet at an angle
    below the bound.
    """
    if is_segment(half, fixed, e) and is_segment(half, fixed, prev_edge(e)):
        return True
    p, q = tri[next_edge(e)], tri[prev_edge(e)]
    if p < n_input or q < n_input:
        return False
    same = ((root[p, 0] == root[q, 0] and root[p, 1] == root[q, 1])
            or (root[p, 0] == root[q, 1] and root[p, 1] == root[q, 0]))
    if same:
        return False                # p and q on one segment: no angle between them
    for i in range(2):
        w = root[p, i]
        if w >= 0 and (root[q, 0] == w or root[q, 1] == w):
            dp = math.sqrt(length2(x, y, w, p))
            dq = math.sqrt(length2(x, y, w, q))
            if abs(dp - dq) > SHELL_RTOL * max(dp, dq):
                continue
            # ... and only when the segments themselves meet at a small angle
            cos_w = ((x[p] - x[w]) * (x[q] - x[w]) + (y[p] - y[w]) * (y[q] - y[w])) / (dp * dq)
            if cos_w > cos_bound:
                return True
    return False


# --- the queue of bad triangles ------------------------------------------------
#
# Bad triangles come out in the order of (key, triangle): shortest edge
# first, ties by index, so the order does not depend on how the queue is
# built.  It is built in two parts, because most entries go stale before
# their turn (an insertion destroys bad triangles nearby): a binary heap
# (the front) of every entry whose key lies in the lowest buckets, and
# unsorted lists (QUEUE_RES buckets per doubling of the key) of the rest.
# When the front runs empty, the next bucket's live entries move into it,
# so stale entries far from the front are dropped without ever being
# sifted through a big heap.
#
# Layout: ``queue_key`` and ``queue_tri`` have 2 * cap rows: the first cap
# are the heap (key; triangle and its corners, to detect it going stale),
# the others a pool of list entries (column 4: the next entry of the list
# or of the free list).  ``queue_n``: the counters below, then the first
# entry of each bucket.

QUEUE_RES_BITS = 2
QUEUE_RES = 1 << QUEUE_RES_BITS       # buckets per doubling of the key
QUEUE_SHIFT = 52 - QUEUE_RES_BITS     # leaves a float64's exponent and first mantissa bits
QUEUE_BUCKETS = 256 * QUEUE_RES       # keys up to 2**256 times min_len2 (all float64 edges)
Q_SIZE, Q_FRONT, Q_TOP, Q_FREE, Q_BASE, Q_HEADS = 0, 1, 2, 3, 4, 8
QUEUE_HEADER = Q_HEADS + QUEUE_BUCKETS


@noalloc
def queue_reset(queue_n, min_len2):
    """Empty the queue; keys are bucketed relative to min_len2."""
    queue_n[Q_SIZE] = 0
    queue_n[Q_FRONT] = -1
    queue_n[Q_TOP] = 0
    queue_n[Q_FREE] = -1
    queue_n[Q_BASE] = np.float64(min_len2).view(np.int64) >> QUEUE_SHIFT
    for b in range(QUEUE_BUCKETS):
        queue_n[Q_HEADS + b] = -1


@noalloc
def queue_bucket(queue_n, key):
    if not key > 0.0:
        return 0
    # The bits of a positive float64 grow with it: the exponent and the
    # first mantissa bits give QUEUE_RES buckets per doubling, without log2.
    b = (np.float64(key).view(np.int64) >> QUEUE_SHIFT) - queue_n[Q_BASE]
    return min(max(b, 0), QUEUE_BUCKETS - 1)


@inline
def queue_push(queue_key, queue_tri, queue_n, key, t, tri):
    """Queue triangle t (with its corners, to detect it going stale); False if full."""
    b = queue_bucket(queue_n, key)
    if b <= queue_n[Q_FRONT]:
        return front_push(queue_key, queue_tri, queue_n, key, t, tri[3 * t], tri[3 * t + 1],
                          tri[3 * t + 2])
    cap = queue_key.size // 2
    i = queue_n[Q_FREE]
    if i >= 0:
        queue_n[Q_FREE] = queue_tri[i, 4]
    else:
        if queue_n[Q_TOP] >= cap:
            return False
        i = cap + queue_n[Q_TOP]
        queue_n[Q_TOP] += 1
    queue_key[i] = key
    queue_tri[i, 0] = t
    for k in range(3):
        queue_tri[i, k + 1] = tri[3 * t + k]
    queue_tri[i, 4] = queue_n[Q_HEADS + b]
    queue_n[Q_HEADS + b] = i
    return True


@inline
def front_push(queue_key, queue_tri, queue_n, key, t, a, b, c):
    """Push entry (key, t, corners a b c) on the front heap; False if full."""
    i = queue_n[Q_SIZE]
    if i >= queue_key.size // 2:
        return False
    queue_n[Q_SIZE] = i + 1
    while i > 0:
        parent = (i - 1) // 2
        if queue_key[parent] < key or (queue_key[parent] == key and queue_tri[parent, 0] <= t):
            break
        queue_key[i] = queue_key[parent]
        for k in range(4):
            queue_tri[i, k] = queue_tri[parent, k]
        i = parent
    queue_key[i] = key
    queue_tri[i, 0] = t
    queue_tri[i, 1] = a
    queue_tri[i, 2] = b
    queue_tri[i, 3] = c
    return True


@noalloc
def is_alive(queue_tri, i, tri):
    t = queue_tri[i, 0]
    return (tri[3 * t] == queue_tri[i, 1] and tri[3 * t + 1] == queue_tri[i, 2]
            and tri[3 * t + 2] == queue_tri[i, 3])


@inline
def advance_front(queue_key, queue_tri, queue_n, tri):
    """Move the live entries of the next non-empty bucket into the (empty)
    front heap; False if every bucket is empty."""
    b = queue_n[Q_FRONT] + 1
    while b < QUEUE_BUCKETS and queue_n[Q_HEADS + b] < 0:
        b += 1
    if b >= QUEUE_BUCKETS:
        return False
    queue_n[Q_FRONT] = b
    i = queue_n[Q_HEADS + b]
    queue_n[Q_HEADS + b] = -1
    while i >= 0:
        following = queue_tri[i, 4]
        if is_alive(queue_tri, i, tri):   # the front holds at most cap entries
            front_push(queue_key, queue_tri, queue_n, queue_key[i], queue_tri[i, 0],
                       queue_tri[i, 1], queue_tri[i, 2], queue_tri[i, 3])
        queue_tri[i, 4] = queue_n[Q_FREE]      # the entry goes to the free list
        queue_n[Q_FREE] = i
        i = following
    return True


@inline
def queue_pop(queue_key, queue_tri, queue_n, tri):
    """The first triangle still alive in (key, index) order (-1 if none is left)."""
    while True:
        while queue_n[Q_SIZE] == 0:      # (a bucket may hold only stale entries)
            if not advance_front(queue_key, queue_tri, queue_n, tri):
                return -1
        t = queue_tri[0, 0]
        alive = is_alive(queue_tri, 0, tri)
        n = queue_n[Q_SIZE] - 1
        queue_n[Q_SIZE] = n
        key = queue_key[n]
        last = queue_tri[n, 0]
        i = 0
        while True:
            child = 2 * i + 1
            if child >= n:
                break
            if child + 1 < n and (queue_key[child + 1] < queue_key[child] or (
                    queue_key[child + 1] == queue_key[child]
                    and queue_tri[child + 1, 0] < queue_tri[child, 0])):
                child += 1
            if queue_key[child] > key or (queue_key[child] == key and queue_tri[child, 0] >= last):
                break
            queue_key[i] = queue_key[child]
            for k in range(4):
                queue_tri[i, k] = queue_tri[child, k]
            i = child
        queue_key[i] = key
        for k in range(4):
            queue_tri[i, k] = queue_tri[n, k]
        if alive:
            return t


# --- finding things --------------------------------------------------------------

@inline
def find_edge(tri, half, vert_edge, a, b, hint):
    """A half-edge joining a and b (either direction); -1 if there is none.

    ``hint`` is where it was last seen; else a walk around a (which misses
    it where a is a pinch vertex with two separate fans, and the hint is
    stale).
    """
    if hint >= 0 and hint < tri.size:
        u, w = tri[hint], tri[next_edge(hint)]
        if (u == a and w == b) or (u == b and w == a):
            return hint
    h = vert_edge[a]
    if h < 0 or tri[h] != a:
        return -1
    f = h
    while True:                     # counter-clockwise around a
        if tri[next_edge(f)] == b:
            return f
        g = prev_edge(f)
        if tri[g] == b:
            return g
        f = half[g]
        if f == h:
            return -1               # a closed wheel without b
        if f < 0:
            break
    f = half[h]
    while f >= 0:                   # clockwise, when a is on the boundary
        f = next_edge(f)
        if tri[next_edge(f)] == b:
            return f
        if tri[prev_edge(f)] == b:
            return prev_edge(f)
        f = half[f]
    return -1


@inline
def walk_to(x, y, tri, half, fixed, t, px, py):
    """Walk from the centroid of t towards p, never across a segment.

    Returns (INSIDE, triangle), (ON_EDGE, half-edge), (ON_VERTEX, half-edge),
    (BLOCKED, the segment half-edge in the way) or (LOST, -1).
    """
    a, b, c = tri[3 * t], tri[3 * t + 1], tri[3 * t + 2]
    sx = (x[a] + x[b] + x[c]) / 3.0
    sy = (y[a] + y[b] + y[c]) / 3.0
    for _ in range(tri.size + 16):
        # classify_in_triangle, keeping the three orientations for the exit
        # (p equal to a vertex makes all three >= 0, so testing every vertex
        # before the signs is the same)
        o0, o1, o2 = 0.0, 0.0, 0.0
        zero_edge = -1
        for k in range(3):
            e = 3 * t + k
            u, w = tri[e], tri[next_edge(e)]
            if x[u] == px and y[u] == py:
                return ON_VERTEX, e
            o = orient2d(x[u], y[u], x[w], y[w], px, py)
            if k == 0:
                o0 = o
            elif k == 1:
                o1 = o
            else:
                o2 = o
            if o == 0.0:
                zero_edge = e
        if o0 >= 0.0 and o1 >= 0.0 and o2 >= 0.0:
            return (ON_EDGE, zero_edge) if zero_edge >= 0 else (INSIDE, t)
        exit_edge = -1
        for k in range(3):
            e = 3 * t + k
            o = o0 if k == 0 else (o1 if k == 1 else o2)
            if o >= 0.0:
                continue
            u, w = tri[e], tri[next_edge(e)]
            if exit_edge < 0:
                exit_edge = e           # p is beyond this edge
            ou = orient2d(sx, sy, px, py, x[u], y[u])
            ow = orient2d(sx, sy, px, py, x[w], y[w])
            if (ou <= 0 <= ow) or (ow <= 0 <= ou):   # the line towards p passes here
                exit_edge = e
                break
        if exit_edge < 0:
            return LOST, -1
        if is_segment(half, fixed, exit_edge):
            return BLOCKED, exit_edge
        t = half[exit_edge] // 3
    return LOST, -1


# --- inserting vertices ------------------------------------------------------------

@inline
def after_insert(x, y, tri, half, fixed, root, region, vert_edge, p, t, queue_key, queue_tri,
                 queue_n, seg_queue, seg_n, cos_bound, region_area, n_input, min_len2,
                 conforming, enc_cos):
    """Update the map, the queue and the segment stack over the star of new vertex p.

    ``t`` is a triangle at p.  Returns False if the queue or the stack ran full.
    """
    h = 3 * t
    while tri[h] != p:
        h += 1
    ok = True
    f = h
    while True:                 # counter-clockwise around p
        ok &= visit_star_triangle(x, y, tri, half, fixed, root, region, vert_edge, f // 3,
                                  queue_key, queue_tri, queue_n, seg_queue, seg_n, cos_bound,
                                  region_area, n_input, min_len2, conforming, enc_cos)
        f = half[prev_edge(f)]
        if f < 0 or f == h:
            break
    if f < 0:
        f = half[h]
        while f >= 0:           # clockwise, for p on the boundary
            f = next_edge(f)
            ok &= visit_star_triangle(x, y, tri, half, fixed, root, region, vert_edge, f // 3,
                                      queue_key, queue_tri, queue_n, seg_queue, seg_n,
                                      cos_bound, region_area, n_input, min_len2, conforming,
                                      enc_cos)
            f = half[f]
    return ok


@inline
def visit_star_triangle(x, y, tri, half, fixed, root, region, vert_edge, s, queue_key,
                        queue_tri, queue_n, seg_queue, seg_n, cos_bound, region_area, n_input,
                        min_len2, conforming, enc_cos):
    ok = True
    for k in range(3):
        e = 3 * s + k
        vert_edge[tri[e]] = e
        if is_segment(half, fixed, e) and needs_split(x, y, tri, half, root, e, n_input,
                                                      conforming, enc_cos):
            ok &= push_segment(seg_queue, seg_n, e, tri[e], tri[next_edge(e)], 0)
    status, key, _, _, _ = triangle_status(x, y, tri, half, fixed, root, region, s, cos_bound,
                                           region_area, n_input, min_len2)
    if status == BAD:
        ok &= queue_push(queue_key, queue_tri, queue_n, key, s, tri)
    return ok


@inline
def push_segment(seg_queue, seg_n, e, a, b, forced):
    """Queue segment a-b (now half-edge e): to split if still encroached, or
    (forced) anyway, because a rejected vertex encroached it."""
    i = seg_n[0]
    if i >= seg_queue.shape[0]:
        return False
    seg_queue[i, 0] = a
    seg_queue[i, 1] = b
    seg_queue[i, 2] = forced
    seg_queue[i, 3] = e
    seg_n[0] = i + 1
    return True


@noalloc
def split_fraction(x, y, root, a, b, n_input):
    """Where to split segment a-b, as a fraction from a (see the module notes)."""
    a_in = a < n_input and is_apex(root, a, CLUSTER_ANGLE)
    b_in = b < n_input and is_apex(root, b, CLUSTER_ANGLE)
    if a_in == b_in:
        return 0.5
    length = math.sqrt(length2(x, y, a, b))
    shell = 2.0 ** round(math.log2(0.5 * length))
    return shell / length if a_in else 1.0 - shell / length


@noalloc
def fits_on_edge(x, y, tri, half, e, px, py):
    """Whether p splits edge e into triangles that all stay counter-clockwise."""
    a, b = tri[e], tri[next_edge(e)]
    c = tri[prev_edge(e)]
    if not (orient2d(x[a], y[a], px, py, x[c], y[c]) > 0
            and orient2d(px, py, x[b], y[b], x[c], y[c]) > 0):
        return False
    f = half[e]
    if f >= 0:
        d = tri[prev_edge(f)]
        return (orient2d(x[b], y[b], px, py, x[d], y[d]) > 0
                and orient2d(px, py, x[a], y[a], x[d], y[d]) > 0)
    return True


@inline
def split_point(x, y, tri, half, root, e, n_input, min_len2):
    """(fraction from the start of e, x, y) of the vertex splitting segment e;
    fraction -1 if e is too short or no point on it fits (rounding)."""
    a, b = tri[e], tri[next_edge(e)]
    if length2(x, y, a, b) < min_len2:
        return -1.0, 0.0, 0.0
    frac = split_fraction(x, y, root, a, b, n_input)
    for _ in range(2):
        px = x[a] + frac * (x[b] - x[a])
        py = y[a] + frac * (y[b] - y[a])
        if fits_on_edge(x, y, tri, half, e, px, py):
            return frac, px, py
        frac = 0.5
    return -1.0, 0.0, 0.0


@noalloc
def is_apex(root, w, below):
    """Whether input vertex w is where segments meet at less than ``below``
    millidegrees (``root[w, 2]``: the smallest angle there, set by the
    caller; -1 for none)."""
    return w >= 0 and 0 <= root[w, 2] < below


CLUSTER_ANGLE = 60_000   # millidegrees: segments closer than this encroach each other
CLUSTER_REACH = 2.0      # the terminator works within this many |e| / sin(angle) of an apex


@noalloc
def in_cluster(x, y, tri, root, e, n_input, below):
    """Whether segment e lies on an input segment from an apex of segments
    meeting below ``below``, close enough to it that the angle limits how
    long e can be: within CLUSTER_REACH * |e| / sin(angle) of the apex."""
    a, b = tri[e], tri[next_edge(e)]
    reach2 = length2(x, y, a, b) * CLUSTER_REACH ** 2
    for v in (a, b):
        for w in ((v, v) if v < n_input else (root[v, 0], root[v, 1])):
            if not is_apex(root, w, below):
                continue
            sine = math.sin(math.radians(root[w, 2] / 1000.0))
            if min(length2(x, y, w, a), length2(x, y, w, b)) * sine * sine <= reach2:
                return True
    return False


@noalloc
def cluster_mates(root, n_input, v, a, b):
    """Whether Steiner vertex v lies on a segment sharing a small-angle apex
    with the segment that a-b is part of."""
    if v < n_input:
        return False
    for w in (root[v, 0], root[v, 1]):
        if not is_apex(root, w, CLUSTER_ANGLE):
            continue
        for u in (a, b):
            if u == w or (u >= n_input and (root[u, 0] == w or root[u, 1] == w)):
                return True
    return False


@inline
def worth_splitting(x, y, tri, half, root, e, n_input, min_len2, rmin2, bound_mdeg):
    """Split segment e for a rejected vertex of a bad triangle with shortest
    edge sqrt(rmin2)?  Not when it cannot be split, nor (Shewchuk's
    terminator) when it lies in a small-angle cluster and the new vertex
    would be nearer its neighbours than that edge: the triangle is then
    skinny because of the input angle.  Returns 1 (split), 0 (too short to
    split), -1 (spared by the terminator)."""
    if split_point(x, y, tri, half, root, e, n_input, min_len2)[0] < 0:
        return 0
    if 0.25 * length2(x, y, tri[e], tri[next_edge(e)]) < rmin2 and in_cluster(
            x, y, tri, root, e, n_input, bound_mdeg):
        return -1
    return 1


@noalloc
def give_up(given_up, tri, t):
    """Remember that bad triangle t (as these corners) is left to the input angle.

    The corners are stored plus one, so that a zeroed array (cheap: the
    memory is mapped lazily) means "none"."""
    for k in range(3):
        given_up[t, k] = tri[3 * t + k] + 1


@noalloc
def was_given_up(given_up, tri, t):
    return (given_up[t, 0] == tri[3 * t] + 1 and given_up[t, 1] == tri[3 * t + 1] + 1
            and given_up[t, 2] == tri[3 * t + 2] + 1)


@inline
def split_segment(x, y, z, tri, half, fixed, hull_tri, count, nv, root, region, e,
                  n_input, stack):
    """Put a new vertex on segment e; returns it, or -1 if e cannot be split."""
    frac, px, py = split_point(x, y, tri, half, root, e, n_input, 0.0)
    if frac < 0:
        return -1
    a, b = tri[e], tri[next_edge(e)]
    p = nv[0]
    nv[0] = p + 1
    x[p], y[p] = px, py
    z[p] = z[a] + frac * (z[b] - z[a])
    root[p, 2] = -1
    if a < n_input and b < n_input:
        root[p, 0], root[p, 1] = a, b
    elif a < n_input:
        root[p, 0], root[p, 1] = root[b, 0], root[b, 1]
    else:
        root[p, 0], root[p, 1] = root[a, 0], root[a, 1]
    t_e, f = e // 3, half[e]
    first_new = count[0]
    split_edge(x, y, tri, half, fixed, hull_tri, count, e, p, stack)
    region[first_new] = region[t_e]
    if f >= 0:
        region[first_new + 1] = region[f // 3]
    return p


@inline
def rim_encroached(x, y, tri, half, fixed, root, kind, index, px, py, mark, stamp,
                   cavity, seg_queue, seg_n, n_input, min_len2, enc_cos, rmin2, bound_mdeg):
    """Push the segments on the rim of p's cavity that p encroaches.

    Returns (pushed, spared): how many were pushed (-1 if the stack ran
    full) and how many the terminator spared (see ``worth_splitting``).
    """
    top = 0
    if kind == INSIDE:
        cavity[0] = index
        top = 1
    else:
        cavity[0] = index // 3
        top = 1
        if half[index] >= 0:
            cavity[1] = half[index] // 3
            top = 2
    for i in range(top):
        mark[cavity[i]] = stamp
    pushed, spared = 0, 0
    while top > 0:
        top -= 1
        t = cavity[top]
        for k in range(3):
            e = 3 * t + k
            a, b = tri[e], tri[next_edge(e)]
            if is_segment(half, fixed, e):
                if encroaches(x[a], y[a], x[b], y[b], px, py, enc_cos):
                    worth = worth_splitting(x, y, tri, half, root, e, n_input, min_len2,
                                            rmin2, bound_mdeg)
                    if worth < 0:
                        spared += 1
                    elif worth > 0:
                        if not push_segment(seg_queue, seg_n, e, a, b, 1):
                            return -1, spared
                        pushed += 1
                continue
            u = half[e] // 3
            if mark[u] == stamp:
                continue
            ua, ub, uc = tri[3 * u], tri[3 * u + 1], tri[3 * u + 2]
            if incircle_sos(x[ua], y[ua], x[ub], y[ub], x[uc], y[uc], px, py) > 0:
                mark[u] = stamp
                cavity[top] = u
                top += 1
    return pushed, spared


@inline
def insertion_point(x, y, tri, t, j, sharp, off_factor):
    """Üngör's off-centre of t, or its circumcentre when that is nearer
    (the smallest angle of t is at corner j; sharp: below the bound)."""
    e = 3 * t + j
    p, q = tri[next_edge(e)], tri[prev_edge(e)]
    a, b, c = tri[3 * t], tri[3 * t + 1], tri[3 * t + 2]
    cx, cy = circumcentre(x[a], y[a], x[b], y[b], x[c], y[c])
    if not sharp or off_factor <= 0.0:
        return cx, cy                       # only the area is bad: circumcentre
    mx, my = 0.5 * (x[p] + x[q]), 0.5 * (y[p] + y[q])
    dist = math.sqrt((cx - mx) ** 2 + (cy - my) ** 2)
    reach = off_factor * math.sqrt(length2(x, y, p, q))
    if dist <= reach or dist == 0.0:
        return cx, cy
    return mx + (cx - mx) * (reach / dist), my + (cy - my) * (reach / dist)


@noalloc
def interpolate_z(x, y, z, tri, t, px, py):
    """z at p from the plane of triangle t."""
    a, b, c = tri[3 * t], tri[3 * t + 1], tri[3 * t + 2]
    wa = (x[b] - px) * (y[c] - py) - (y[b] - py) * (x[c] - px)
    wb = (x[c] - px) * (y[a] - py) - (y[c] - py) * (x[a] - px)
    wc = (x[a] - px) * (y[b] - py) - (y[a] - py) * (x[b] - px)
    total = wa + wb + wc
    if total == 0.0:
        return z[a]
    return (wa * z[a] + wb * z[b] + wc * z[c]) / total


@inline
def insert_interior(x, y, z, tri, half, fixed, hull_tri, count, nv, root, region, kind,
                    index, px, py, stack, mark, stamp):
    """Insert p found by walk_to (INSIDE a triangle or ON a non-segment edge),
    whose cavity rim_encroached has just marked ``stamp``.

    Returns (p, a triangle at p)."""
    p = nv[0]
    nv[0] = p + 1
    x[p], y[p] = px, py
    root[p, 0], root[p, 1], root[p, 2] = -1, -1, -1     # on no segment
    first_new = count[0]
    if kind == INSIDE:
        z[p] = interpolate_z(x, y, z, tri, index, px, py)
        insert_in_cavity(x, y, tri, half, fixed, hull_tri, count, index, p, stack, mark,
                         stamp)
        region[first_new] = region[index]
        region[first_new + 1] = region[index]
        return p, index
    z[p] = interpolate_z(x, y, z, tri, index // 3, px, py)
    t_e, t_f = index // 3, half[index] // 3
    split_edge_in_cavity(x, y, tri, half, fixed, hull_tri, count, index, p, stack, mark, stamp)
    region[first_new] = region[t_e]
    region[first_new + 1] = region[t_f]
    return p, t_e


# --- the driver ----------------------------------------------------------------------

@noalloc
def rescan(x, y, tri, half, fixed, root, region, count, vert_edge, queue_key, queue_tri, queue_n,
           seg_queue, seg_n, cos_bound, region_area, n_input, min_len2, conforming, enc_cos):
    """Fill the queue, the segment stack and the vertex map from scratch."""
    queue_reset(queue_n, min_len2)
    seg_n[0] = 0
    ok = True
    for t in range(count[0]):
        ok &= visit_star_triangle(x, y, tri, half, fixed, root, region, vert_edge, t,
                                  queue_key, queue_tri, queue_n, seg_queue, seg_n, cos_bound,
                                  region_area, n_input, min_len2, conforming, enc_cos)
    return ok


@noalloc
def refine_steps(x, y, z, tri, half, fixed, hull_tri, count, nv, root, region, vert_edge,
                 queue_key, queue_tri, queue_n, seg_queue, seg_n, mark, stamp, cavity, stack,
                 given_up,
                 cos_bound, off_factor, region_area, n_input, min_len2, conforming,
                 enc_cos, steiner_left, budget):
    """Refine until done, ``budget`` steps, the Steiner limit, or full arrays.

    Returns (status, Steiner points added).  NEED_ROOM: grow the arrays; if
    the queue or stack ran full, the caller must also ``rescan``.
    """
    # The terminator looks at apexes of input angles below the bound.
    bound_mdeg = 1000.0 * math.degrees(math.acos(cos_bound)) if cos_bound <= 1.0 else 0.0
    added = 0
    for _ in range(budget):
        if nv[0] + 2 > x.size or 3 * (count[0] + 4) > tri.size:
            return NEED_ROOM, added
        if seg_n[0] > 0:
            seg_n[0] -= 1
            i = seg_n[0]
            e = find_edge(tri, half, vert_edge, seg_queue[i, 0], seg_queue[i, 1],
                          seg_queue[i, 3])
            if (e < 0 or not is_segment(half, fixed, e)
                    or length2(x, y, tri[e], tri[next_edge(e)]) < min_len2
                    or not (seg_queue[i, 2] or needs_split(x, y, tri, half, root, e, n_input,
                                                           conforming, enc_cos))):
                continue
            if added >= steiner_left:
                return STEINER_LIMIT, added
            p = split_segment(x, y, z, tri, half, fixed, hull_tri, count, nv, root, region, e,
                              n_input, stack)
            if p < 0:
                continue
            added += 1
            if not after_insert(x, y, tri, half, fixed, root, region, vert_edge, p, e // 3,
                                queue_key, queue_tri, queue_n, seg_queue, seg_n, cos_bound,
                                region_area, n_input, min_len2, conforming, enc_cos):
                return NEED_ROOM, added
            continue
        t = queue_pop(queue_key, queue_tri, queue_n, tri)
        if t < 0:
            return FINISHED, added
        status, key, j, sharp, area_bad = triangle_status(x, y, tri, half, fixed, root, region,
                                                        t, cos_bound, region_area, n_input,
                                                        min_len2)
        if status != BAD:
            continue
        px, py = insertion_point(x, y, tri, t, j, sharp, off_factor)
        kind, index = walk_to(x, y, tri, half, fixed, t, px, py)
        if kind == LOST or kind == ON_VERTEX:
            continue
        # The terminator spares segments only for triangles bad by angle
        # alone; key is the squared shortest edge.
        rmin2 = 0.0 if area_bad else key
        if kind == BLOCKED or (kind == ON_EDGE and is_segment(half, fixed, index)):
            worth = worth_splitting(x, y, tri, half, root, index, n_input, min_len2, rmin2,
                                    bound_mdeg)
            if worth < 0:
                give_up(given_up, tri, t)
            if worth <= 0:
                continue                # nothing finer is possible or useful here
            if added >= steiner_left:
                return STEINER_LIMIT, added
            p = split_segment(x, y, z, tri, half, fixed, hull_tri, count, nv, root, region,
                              index, n_input, stack)
            if p < 0:
                continue
            added += 1
            if not (after_insert(x, y, tri, half, fixed, root, region, vert_edge, p,
                                 index // 3, queue_key, queue_tri, queue_n, seg_queue, seg_n,
                                 cos_bound, region_area, n_input, min_len2, conforming, enc_cos)
                    and queue_push(queue_key, queue_tri, queue_n, key, t, tri)):
                return NEED_ROOM, added
            continue
        stamp[0] += 1
        pushed, spared = rim_encroached(x, y, tri, half, fixed, root, kind, index, px, py,
                                        mark, stamp[0], cavity, seg_queue, seg_n, n_input,
                                        min_len2, enc_cos, rmin2, bound_mdeg)
        if pushed < 0:
            return NEED_ROOM, added
        if pushed > 0:
            if not queue_push(queue_key, queue_tri, queue_n, key, t, tri):
                return NEED_ROOM, added
            continue
        if spared > 0:
            give_up(given_up, tri, t)
            continue
        if added >= steiner_left:
            return STEINER_LIMIT, added
        p, at = insert_interior(x, y, z, tri, half, fixed, hull_tri, count, nv, root, region,
                                kind, index, px, py, stack, mark, stamp[0])
        added += 1
        if not after_insert(x, y, tri, half, fixed, root, region, vert_edge, p, at,
                            queue_key, queue_tri, queue_n, seg_queue, seg_n, cos_bound,
                            region_area, n_input, min_len2, conforming, enc_cos):
            return NEED_ROOM, added
    return BUDGET_SPENT, added


@noalloc
def classify_triangles(x, y, tri, half, fixed, root, region, given_up, cos_bound, region_area,
                       n_input, min_len2, out):
    """out[t]: triangle_status of triangle t (for the final report); a bad
    one the terminator gave up on counts as protected by its input angle.
    (noalloc: with numba's reference counting on, the inlined status would
    count references to its array arguments for every triangle.)"""
    for t in range(tri.size // 3):
        status, _, _, _, _ = triangle_status(x, y, tri, half, fixed, root, region, t,
                                             cos_bound, region_area, n_input, min_len2)
        if status == BAD and was_given_up(given_up, tri, t):
            status = PROTECTED
        out[t] = status


@kernel
def segment_angles(x, y, tri, half, fixed, n):
    """Per vertex v < n: the smallest angle (millidegrees, rounded down)
    between two segments (constraints or boundary edges) meeting there, or
    CLUSTER_ANGLE if none is smaller (the kernel needs only the small ones);
    -1 where fewer than two meet.  No atan2 for the wide ones, which are
    most: this runs on every refinement."""
    first = np.zeros(n + 1, np.int64)
    for e in range(tri.size):
        if is_segment_once(half, fixed, e):
            first[tri[e] + 1] += 1
            first[tri[next_edge(e)] + 1] += 1
    for v in range(n):
        first[v + 1] += first[v]
    fill = first[:n].copy()
    dx = np.empty(first[n])
    dy = np.empty(first[n])
    for e in range(tri.size):
        if is_segment_once(half, fixed, e):
            a, b = tri[e], tri[next_edge(e)]
            dx[fill[a]], dy[fill[a]] = x[b] - x[a], y[b] - y[a]
            dx[fill[b]], dy[fill[b]] = x[a] - x[b], y[a] - y[b]
            fill[a] += 1
            fill[b] += 1
    out = np.full(n, -1, np.int64)
    for v in range(n):
        lo, hi = first[v], first[v + 1]
        if hi - lo < 2:
            continue
        if hi - lo > 16:            # sorted headings: adjacent ones are closest
            heading = np.sort(np.arctan2(dy[lo:hi], dx[lo:hi]))
            gap = heading[0] + 2 * math.pi - heading[-1]
            for i in range(1, hi - lo):
                gap = min(gap, heading[i] - heading[i - 1])
            out[v] = capped_millidegrees(gap)
            continue
        best_cos, bi, bj = 0.5, -1, -1          # cos 60 degrees
        for i in range(lo, hi):
            for j in range(i + 1, hi):
                dot = dx[i] * dx[j] + dy[i] * dy[j]
                if dot <= 0.0:
                    continue
                cos = dot / math.sqrt((dx[i] ** 2 + dy[i] ** 2) * (dx[j] ** 2 + dy[j] ** 2))
                if cos > best_cos:
                    best_cos, bi, bj = cos, i, j
        out[v] = CLUSTER_ANGLE
        if bi >= 0:
            angle = math.atan2(abs(dx[bi] * dy[bj] - dy[bi] * dx[bj]),
                               dx[bi] * dx[bj] + dy[bi] * dy[bj])
            out[v] = capped_millidegrees(angle)
    return out


@noalloc
def is_segment_once(half, fixed, e):
    """Half-edge e is a segment, and the one of its twins that stands for it."""
    return is_segment(half, fixed, e) and (half[e] < 0 or half[e] > e)


@noalloc
def capped_millidegrees(angle):
    """An angle in radians as whole millidegrees (rounded down), at most CLUSTER_ANGLE."""
    return min(int(math.floor(math.degrees(angle) * 1000)), CLUSTER_ANGLE)

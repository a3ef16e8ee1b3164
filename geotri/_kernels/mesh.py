"""A triangle mesh in flat arrays, and the local operations that change it.

The mesh is a handful of arrays, passed to every operation in this order:

- ``x``, ``y``: vertex coordinates (only where geometry is needed);
- ``tri`` (3 * capacity,): ``tri[e]`` is the vertex half-edge ``e`` starts at;
- ``half`` (3 * capacity,): the twin half-edge, -1 on the hull;
- ``fixed`` (3 * capacity,): the edge is a constraint and is never flipped;
- ``hull_tri`` (vertices,): for a hull vertex v, the hull half-edge from v;
- ``count`` (1,): the number of triangles in use.

Every operation keeps twins, constraint flags and ``hull_tri`` consistent,
so the mesh is valid between any two calls.  The predicates are exact
(``predicates.py``), so every decision taken here is the correct one; an
edge is Delaunay by ``incircle_sos`` (cocircular points: the tie rule), so
flipping ends at one triangulation, whatever the order of the flips.
"""
import numpy as np
from numba import njit

from .halfedge import next_edge, prev_edge
from .jit import kernel, noalloc
from .predicates import incircle_sos, orient2d

LINK_LATER = -2  # twin placeholder for an edge whose twin is placed next

INSIDE, ON_EDGE, ON_VERTEX, OUTSIDE = 0, 1, 2, 3

# Inlined into callers in numba's IR: a call that is not inlined passes
# every field of each of its many array arguments.
inline = njit(cache=True, _nrt=False, inline="always")


@kernel
def new_mesh(n_vertices, max_triangles):
    """Empty (tri, half, fixed, hull_tri, count) arrays."""
    n3 = 3 * max(max_triangles, 1)
    return (np.empty(n3, np.int64), np.empty(n3, np.int64), np.zeros(n3, np.bool_),
            np.full(n_vertices, -1, np.int64), np.zeros(1, np.int64))


@kernel
def new_stack(max_vertices):
    """A flip stack big enough for a vertex of any degree."""
    return np.empty(max_vertices + 16, np.int64)


@noalloc
def new_triangle(count):
    t = count[0]
    count[0] = t + 1
    return t


@noalloc
def place(tri, half, fixed, hull_tri, e, v, twin, flag):
    """Write half-edge e, starting at v, with its twin and constraint flag."""
    tri[e] = v
    half[e] = twin
    fixed[e] = flag
    if twin >= 0:
        half[twin] = e
        fixed[twin] = flag
    elif twin == -1:
        hull_tri[v] = e


@noalloc
def flip(tri, half, fixed, hull_tri, a):
    """Replace the diagonal a of a convex quadrilateral by the other one.

    ::

               pl                      pl
             /  |  \\                  /    \\
          al/   |   \\bl            al/  a   \\
           /   a|b   \\              /        \\
        p0     |      p1   ->   p0 ----ar/bl---- p1
           \\    |    /              \\        /
          ar\\   |   /br             \\   b  /
             \\  |  /                  \\    /
               pr                      pr

    Returns b, the twin of a before the flip; afterwards a lies in the
    triangle (p1, pl, p0) and b in (p0, pr, p1).
    """
    b = half[a]
    ar = prev_edge(a)
    bl = prev_edge(b)
    p0 = tri[ar]
    p1 = tri[bl]
    h_bl, f_bl = half[bl], fixed[bl]
    h_ar, f_ar = half[ar], fixed[ar]
    place(tri, half, fixed, hull_tri, a, p1, h_bl, f_bl)
    place(tri, half, fixed, hull_tri, b, p0, h_ar, f_ar)
    place(tri, half, fixed, hull_tri, ar, p0, bl, False)
    return b


@noalloc
def edge_is_illegal(x, y, tri, half, fixed, a):
    b = half[a]
    if b < 0 or fixed[a]:
        return False
    p0 = tri[prev_edge(a)]
    pr = tri[a]
    pl = tri[next_edge(a)]
    p1 = tri[prev_edge(b)]
    return incircle_sos(x[pr], y[pr], x[pl], y[pl], x[p0], y[p0], x[p1], y[p1]) > 0


@noalloc
def legalize(x, y, tri, half, fixed, hull_tri, a, stack):
    """Flip until every edge around the apex of ``a`` is locally Delaunay.

    ``a`` is the edge opposite a newly inserted vertex; each flip brings two
    new edges opposite that vertex onto the explicit stack, which needs room
    for one more entry than the largest vertex degree (``new_stack``).
    """
    stack[0] = a
    legalize_stacked(x, y, tri, half, fixed, hull_tri, stack, 1)


@noalloc
def legalize_stacked(x, y, tri, half, fixed, hull_tri, stack, sp):
    """``legalize`` of the edges ``stack[sp - 1]``, ..., ``stack[0]``, in that
    order: one call instead of one per edge (every call of a function that
    is not inlined copies all its array arguments, word by word)."""
    while sp > 0:
        sp -= 1
        a = stack[sp]
        if not edge_is_illegal(x, y, tri, half, fixed, a):
            continue
        b = flip(tri, half, fixed, hull_tri, a)
        stack[sp] = a
        stack[sp + 1] = next_edge(b)
        sp += 2


@noalloc
def restore_delaunay(x, y, tri, half, fixed, hull_tri, a, stack):
    """Lawson's flip algorithm from one suspect edge a.

    Unlike ``legalize`` (where only edges opposite the new vertex can go
    bad), every flip here may spoil the four outer edges of its
    quadrilateral, so all four are checked again.  Returns False if the
    stack ran out of room (the mesh is then valid but not all Delaunay).
    """
    stack[0] = a
    sp = 1
    while sp > 0:
        sp -= 1
        a = stack[sp]
        if not edge_is_illegal(x, y, tri, half, fixed, a):
            continue
        if sp + 4 > stack.size:
            return False
        b = flip(tri, half, fixed, hull_tri, a)
        stack[sp] = a
        stack[sp + 1] = next_edge(a)
        stack[sp + 2] = b
        stack[sp + 3] = next_edge(b)
        sp += 4
    return True


@inline
def legalize_cavity(tri, half, fixed, hull_tri, stack, sp, mark, stamp):
    """``legalize_stacked`` for a vertex whose Bowyer-Watson cavity is known:
    the triangles marked ``stamp`` are those whose circumcircle holds it.

    Every edge tested lies opposite the new vertex p, with an old triangle
    u across it, and the incircle test of ``edge_is_illegal`` (is u's apex
    inside the circle through the edge and p?) is the same determinant, up
    to an even permutation, as "is p inside u's circumcircle?", which the
    cavity search has already answered, exactly (by ``incircle_sos`` too,
    which, a determinant of perturbed points, keeps its sign under even
    permutations).  So the flips are the same,
    without a second incircle test each.
    """
    while sp > 0:
        sp -= 1
        a = stack[sp]
        b = half[a]
        if b < 0 or fixed[a] or mark[b // 3] != stamp:
            continue
        b = flip(tri, half, fixed, hull_tri, a)
        stack[sp] = a
        stack[sp + 1] = next_edge(b)
        sp += 2


@inline
def legalize_new(x, y, tri, half, fixed, hull_tri, stack, sp, mark, stamp):
    """legalize_cavity when stamp >= 0, else legalize_stacked."""
    if stamp >= 0:
        legalize_cavity(tri, half, fixed, hull_tri, stack, sp, mark, stamp)
    else:
        legalize_stacked(x, y, tri, half, fixed, hull_tri, stack, sp)


@noalloc
def insert_in_triangle(x, y, tri, half, fixed, hull_tri, count, t, p, stack):
    """Split triangle t into three around vertex p (strictly inside t)."""
    insert_in_cavity(x, y, tri, half, fixed, hull_tri, count, t, p, stack, stack, -1)


@inline
def insert_in_cavity(x, y, tri, half, fixed, hull_tri, count, t, p, stack, mark, stamp):
    """insert_in_triangle, with p's cavity marked ``stamp`` in ``mark``
    (see legalize_cavity), or unknown (stamp -1)."""
    e0 = 3 * t
    v0, v1, v2 = tri[e0], tri[e0 + 1], tri[e0 + 2]
    h1, f1 = half[e0 + 1], fixed[e0 + 1]
    h2, f2 = half[e0 + 2], fixed[e0 + 2]
    e1 = 3 * new_triangle(count)
    e2 = 3 * new_triangle(count)
    # t keeps edge v0->v1; the new triangles take v1->v2 and v2->v0.
    place(tri, half, fixed, hull_tri, e0 + 1, v1, LINK_LATER, False)
    place(tri, half, fixed, hull_tri, e0 + 2, p, LINK_LATER, False)
    place(tri, half, fixed, hull_tri, e1, v1, h1, f1)
    place(tri, half, fixed, hull_tri, e1 + 1, v2, LINK_LATER, False)
    place(tri, half, fixed, hull_tri, e1 + 2, p, e0 + 1, False)
    place(tri, half, fixed, hull_tri, e2, v2, h2, f2)
    place(tri, half, fixed, hull_tri, e2 + 1, v0, e0 + 2, False)
    place(tri, half, fixed, hull_tri, e2 + 2, p, e1 + 1, False)
    stack[0], stack[1], stack[2] = e2, e1, e0      # e0 first
    legalize_new(x, y, tri, half, fixed, hull_tri, stack, 3, mark, stamp)


@inline
def split_half(tri, half, fixed, hull_tri, count, e, p):
    """Split the triangle of half-edge e (a->b, apex c) at p on a->b.

    The triangle becomes (a, p, c) and a new one (p, b, c) is made.  Returns
    (the half-edge a->p, the half-edge p->b); their twins are left to link.
    """
    en = next_edge(e)
    ep = prev_edge(e)
    b, c = tri[en], tri[ep]
    h_n, f_n = half[en], fixed[en]
    g = 3 * new_triangle(count)
    # Rewrite e's triangle in its own slots: e = a->p, en = p->c, ep = c->a.
    place(tri, half, fixed, hull_tri, en, p, LINK_LATER, False)
    place(tri, half, fixed, hull_tri, g, p, LINK_LATER, False)
    place(tri, half, fixed, hull_tri, g + 1, b, h_n, f_n)
    place(tri, half, fixed, hull_tri, g + 2, c, en, False)
    return e, g


@noalloc
def split_edge(x, y, tri, half, fixed, hull_tri, count, e, p, stack):
    """Insert vertex p lying on the interior of edge e (hull or not)."""
    split_edge_in_cavity(x, y, tri, half, fixed, hull_tri, count, e, p, stack, stack, -1)


@inline
def split_edge_in_cavity(x, y, tri, half, fixed, hull_tri, count, e, p, stack, mark, stamp):
    """split_edge, with p's cavity marked ``stamp`` in ``mark`` (see
    legalize_cavity), or unknown (stamp -1)."""
    f = half[e]
    flag = fixed[e]
    a_p, p_b = split_half(tri, half, fixed, hull_tri, count, e, p)
    if f < 0:
        place(tri, half, fixed, hull_tri, a_p, tri[a_p], -1, flag)
        place(tri, half, fixed, hull_tri, p_b, p, -1, flag)
        stack[0], stack[1] = next_edge(p_b), prev_edge(a_p)
        legalize_new(x, y, tri, half, fixed, hull_tri, stack, 2, mark, stamp)
        return
    b_p, p_a = split_half(tri, half, fixed, hull_tri, count, f, p)
    place(tri, half, fixed, hull_tri, a_p, tri[a_p], p_a, flag)
    place(tri, half, fixed, hull_tri, p_b, p, b_p, flag)
    # The edges opposite p in its four triangles, the first on top;
    # legalizing one of them never touches the slots of the others.
    stack[0], stack[1] = next_edge(p_a), prev_edge(b_p)
    stack[2], stack[3] = next_edge(p_b), prev_edge(a_p)
    legalize_new(x, y, tri, half, fixed, hull_tri, stack, 4, mark, stamp)


@noalloc
def locate(x, y, tri, half, count, px, py, t):
    """Find where (px, py) lies, walking from triangle t.

    Returns (kind, index): (INSIDE, triangle), (ON_EDGE, half-edge),
    (ON_VERTEX, a half-edge starting at that vertex) or (OUTSIDE, the hull
    half-edge it lies beyond).
    The walk turns through a varying edge first so it cannot cycle forever,
    and falls back to a scan of every triangle after too many steps.
    """
    ntri = count[0]
    seed = 12345
    for _ in range(4 * ntri + 16):
        seed = (seed * 1103515245 + 12345) & 0x7FFFFFFF
        moved = False
        for k in range(3):
            e = 3 * t + (seed + k) % 3
            a, b = tri[e], tri[next_edge(e)]
            if orient2d(x[a], y[a], x[b], y[b], px, py) < 0:
                if half[e] < 0:
                    return OUTSIDE, e
                t = half[e] // 3
                moved = True
                break
        if not moved:
            return classify_in_triangle(x, y, tri, px, py, t)
    for t in range(ntri):
        kind, index = classify_in_triangle(x, y, tri, px, py, t)
        if kind >= 0:
            return kind, index
    return OUTSIDE, -1


@noalloc
def classify_in_triangle(x, y, tri, px, py, t):
    """Where p lies in the closed triangle t; (-1, -1) if outside it."""
    zero_edge = -1
    for k in range(3):
        e = 3 * t + k
        v = tri[e]
        if x[v] == px and y[v] == py:
            return ON_VERTEX, e
        w = tri[next_edge(e)]
        o = orient2d(x[v], y[v], x[w], y[w], px, py)
        if o < 0:
            return -1, -1
        if o == 0:
            zero_edge = e
    if zero_edge >= 0:
        return ON_EDGE, zero_edge
    return INSIDE, t


@noalloc
def insert_vertex(x, y, tri, half, fixed, hull_tri, count, p, t_start, stack):
    """Insert vertex p (inside the mesh or on its hull).

    Returns -1 when p was inserted, the vertex it coincides with when it is a
    duplicate, or -2 when p lies outside the mesh.
    """
    kind, index = locate(x, y, tri, half, count, x[p], y[p], t_start)
    if kind == INSIDE:
        insert_in_triangle(x, y, tri, half, fixed, hull_tri, count, index, p, stack)
    elif kind == ON_EDGE:
        split_edge(x, y, tri, half, fixed, hull_tri, count, index, p, stack)
    elif kind == ON_VERTEX:
        return tri[index]
    else:
        return -2
    return -1

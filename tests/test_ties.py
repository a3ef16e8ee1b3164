"""One Delaunay triangulation for cocircular points, whatever the input order (issue #16).

Every kernel decides "is this edge Delaunay" with ``incircle_sos``: the exact
incircle, with exact ties broken by a symbolic perturbation of the lifts
``x**2 + y**2`` by ``eps**(1 + rank)``, rank in the lexicographic order of
(x, y).  The oracle here expands that perturbed 4 x 4 determinant literally,
with polynomials in eps over ``fractions.Fraction``.  The triangulations are
then unique: the same triangles (as sets of coordinates) in any input order,
and a tile seeing a subset of the points keeps every triangle of the whole
set whose circumcircle lies inside it.
"""
import itertools
import math
from fractions import Fraction

import numpy as np
import pytest
import shapely

import geotri
from geotri import predicates as api
from geotri._kernels import predicates as kp
from geotri.errors import ValidationError
from geotri.tin import build_tin
from geotri.triangulation import Triangulation

# ------------------------------------------------------------------ oracle


def sign(v):
    return int(v > 0) - int(v < 0)


def permutation_parity(p):
    inversions = sum(p[i] > p[j] for i in range(len(p)) for j in range(i + 1, len(p)))
    return -1 if inversions % 2 else 1


def poly_mul(f, g):
    """Product of polynomials in eps, as {power: coefficient}."""
    out = {}
    for i, u in f.items():
        for j, v in g.items():
            out[i + j] = out.get(i + j, 0) + u * v
    return out


def perturbed_incircle(a, b, c, d):
    """Sign of det[[x, y, x**2 + y**2 + eps**(1 + rank), 1]] over the rows a, b, c, d
    as eps -> 0+, rank in the lexicographic order of the four points: the
    Leibniz expansion, term by term (every float is a Fraction, exactly)."""
    pts = [(Fraction(p[0]), Fraction(p[1])) for p in (a, b, c, d)]
    rank = {i: r for r, i in enumerate(sorted(range(4), key=lambda i: pts[i]))}
    rows = [[{0: x}, {0: y}, {0: x * x + y * y, 1 + rank[i]: Fraction(1)}, {0: Fraction(1)}]
            for i, (x, y) in enumerate(pts)]
    total = {}
    for p in itertools.permutations(range(4)):
        term = {0: Fraction(permutation_parity(p))}
        for r in range(4):
            term = poly_mul(term, rows[r][p[r]])
        for power, v in term.items():
            total[power] = total.get(power, 0) + v
    for power in sorted(total):            # the lowest power of eps dominates
        if total[power] != 0:
            return sign(total[power])
    return 0


def exact_incircle(a, b, c, d):
    (ax, ay), (bx, by), (cx, cy), (dx, dy) = [(Fraction(p[0]), Fraction(p[1]))
                                              for p in (a, b, c, d)]
    adx, ady, bdx, bdy, cdx, cdy = ax - dx, ay - dy, bx - dx, by - dy, cx - dx, cy - dy
    return sign((adx * adx + ady * ady) * (bdx * cdy - bdy * cdx)
                + (bdx * bdx + bdy * bdy) * (cdx * ady - cdy * adx)
                + (cdx * cdx + cdy * cdy) * (adx * bdy - ady * bdx))


def kernel_sign(a, b, c, d):
    return sign(kp.incircle_sos(*map(float, (*a, *b, *c, *d))))


def check_quadruple(quad, orders=None):
    """The kernel (and the public function) agree with the oracle on every
    order of the four points (or ``orders`` of them); returns the sign in
    the given order."""
    perms = list(itertools.permutations(quad))
    for p in perms if orders is None else perms[:orders]:
        want = perturbed_incircle(*p)
        assert kernel_sign(*p) == want, p
        assert sign(api.incircle_sos(*p)) == want, p
    return perturbed_incircle(*quad)


# ------------------------------------------------------------------ point sets

PYTHAGOREAN = {  # integer points on circles about the origin
    5: [(3, 4), (4, 3), (5, 0)],
    25: [(7, 24), (15, 20), (20, 15), (24, 7), (25, 0)],
    65: [(16, 63), (25, 60), (33, 56), (39, 52), (52, 39), (56, 33), (60, 25), (63, 16),
         (65, 0)],
}


def circle_points(r, cx=0.0, cy=0.0, scale=1.0):
    """Every point with integer coordinates on the circle of radius r (from
    PYTHAGOREAN), moved to (cx, cy) and scaled, all exact in float64."""
    pts = set()
    for x, y in PYTHAGOREAN[r]:
        for sx, sy in itertools.product((1, -1), repeat=2):
            pts.add((sx * x, sy * y))
            pts.add((sx * y, sy * x))
    return sorted((cx + scale * x, cy + scale * y) for x, y in pts)


def square_grid(n, m=None, dx=1.0, dy=1.0, x0=0.0, y0=0.0):
    gx, gy = np.meshgrid(x0 + dx * np.arange(n), y0 + dy * np.arange(m or n))
    return np.column_stack([gx.ravel(), gy.ravel()])


def rotated_grid(n, x0=1000.5, y0=-250.25):
    """A square lattice turned by the exact rotation (3/5, 4/5) (spacing 5)."""
    i, j = np.meshgrid(np.arange(n), np.arange(n))
    return np.column_stack([(3 * i - 4 * j).ravel() + x0, (4 * i + 3 * j).ravel() + y0])


def hex_lattice(n, m):
    """A hexagonal lattice (rows offset by half a spacing).  Its rectangles
    and symmetric trapezoids are exactly cocircular (sqrt(3) rounded or
    not), but their circles hold other points: no tie decides an edge here,
    near-ties (the rounded sqrt(3)) do."""
    h = math.sqrt(3.0) / 2.0
    return np.array([(i + 0.5 * (j % 2), j * h) for j in range(m) for i in range(n)])


def concentric_circles():
    pts = [(0.5, 0.25)]
    for r in (5, 25, 65):
        pts += circle_points(r, 0.5, 0.25)
    return np.array(pts)


def without_some(points, fraction=0.1, seed=0):
    rng = np.random.default_rng(seed)
    return points[rng.random(len(points)) >= fraction]


POINT_SETS = {
    "square grid": square_grid(14),
    "rectangular grid": square_grid(9, 15, dx=0.5, dy=0.25, x0=1000.0, y0=-250.0),
    "rotated grid": rotated_grid(12),
    "rotated grid, points removed": without_some(rotated_grid(12), 0.15, seed=1),
    "square grid, points removed": without_some(square_grid(16), 0.1, seed=2),
    "concentric circles": concentric_circles(),
    "hexagonal lattice": hex_lattice(12, 11),
}


def orders(points, seed=0):
    """Named permutations of the rows: shuffled, reversed, sorted, by tiles."""
    rng = np.random.default_rng(seed)
    n = len(points)
    x, y = points[:, 0], points[:, 1]
    yield "reversed", np.arange(n)[::-1]
    for k in range(3):
        yield f"shuffled {k}", rng.permutation(n)
    yield "by y then x", np.lexsort((x, y))
    yield "by x, descending", np.lexsort((-y, -x))
    span = max(np.ptp(x), np.ptp(y)) / 3.0
    block = (np.floor((x - x.min()) / span) * 7 + np.floor((y - y.min()) / span)).astype(int)
    blocks = rng.permutation(block.max() + 1)
    yield "tiles in blocks", np.lexsort((rng.random(n), blocks[block]))


def triangle_set(tri, points=None):
    """The triangles as frozensets of (x, y) tuples."""
    pts = tri.points if points is None else points
    return {frozenset(map(tuple, pts[t].tolist())) for t in tri.triangles}


def segment_set(tri):
    return {frozenset(map(tuple, tri.points[s].tolist())) for s in tri.segments}


# ------------------------------------------------------------------ the predicate


def test_unit_square_takes_the_diagonal_that_avoids_its_smallest_corner():
    square = [(1, 0), (1, 1), (0, 1), (0, 0)]
    assert exact_incircle(*square) == 0
    assert check_quadruple(square) == -1     # (0, 0) outside the circle of the others
    tri = geotri.delaunay(np.array(square, float)).validate()
    assert triangle_set(tri) == {frozenset({(1.0, 0.0), (1.0, 1.0), (0.0, 1.0)}),
                                 frozenset({(0.0, 0.0), (1.0, 0.0), (0.0, 1.0)})}


@pytest.mark.parametrize("r", sorted(PYTHAGOREAN))
@pytest.mark.parametrize("centre, scale", [((0.0, 0.0), 1.0), ((0.5, -1.25), 1.0),
                                           ((1e6 + 0.5, -3e5), 0.125), ((0.0, 0.0), 2.0 ** -40)])
def test_kernel_matches_oracle_on_points_of_a_circle(r, centre, scale):
    pts = circle_points(r, *centre, scale=scale)
    rng = np.random.default_rng(r)
    quads = list(itertools.combinations(pts, 4))
    for k in rng.choice(len(quads), size=min(len(quads), 60), replace=False):
        quad = quads[k]
        assert exact_incircle(*quad) == 0
        assert check_quadruple(quad, orders=6) != 0


def test_kernel_matches_oracle_on_every_cocircular_quadruple_of_a_grid():
    """Squares, rectangles, symmetric trapezoids, ... and four collinear
    points (then 0: the perturbation of the lifts cannot break that tie)."""
    pts = [tuple(p) for p in square_grid(4, 4, dx=0.5, dy=1.5, x0=-1.0)]
    cocircular = collinear = 0
    for quad in itertools.combinations(pts, 4):
        if exact_incircle(*quad) != 0:
            continue
        want = check_quadruple(quad, orders=4)
        all_collinear = all(api.orient2d(*t) == 0 for t in itertools.combinations(quad, 3))
        assert (want == 0) == all_collinear, quad
        collinear += all_collinear
        cocircular += not all_collinear
    assert cocircular > 50 and collinear > 0


def test_kernel_matches_oracle_with_collinear_triples():
    """Three collinear points and a fourth off their line are never
    cocircular: the sign is the exact incircle's."""
    rng = np.random.default_rng(5)
    for _ in range(200):
        a, b = rng.integers(-8, 8, size=(2, 2))
        if (a == b).all():
            continue
        t = Fraction(int(rng.integers(-5, 9)), 4)
        c = (float(a[0] + t * (b[0] - a[0])), float(a[1] + t * (b[1] - a[1])))
        d = tuple(float(v) for v in rng.integers(-8, 8, size=2))
        quad = (tuple(map(float, a)), tuple(map(float, b)), c, d)
        if len(set(quad)) < 4:
            continue
        want = check_quadruple(quad, orders=4)
        assert want == exact_incircle(*quad)


def test_kernel_equals_incircle_off_ties():
    """Random (non-degenerate) quadruples: the oracle's sign is the exact
    incircle's, and the kernel returns incircle's value itself."""
    rng = np.random.default_rng(7)
    pts = rng.uniform(-1, 1, size=(300, 4, 2)) * np.array([1.0, 1e-3])
    for quad in pts:
        quad = [tuple(p) for p in quad]
        flat = [float(v) for p in quad for v in p]
        assert kp.incircle_sos(*flat) == kp.incircle(*flat)
        assert kernel_sign(*quad) == perturbed_incircle(*quad) == exact_incircle(*quad) != 0


def test_public_incircle_sos_vectorised():
    square = np.array([[0.0, 0], [1, 0], [1, 1], [0, 1]])
    d = np.array([[0.0, 0], [0.5, 0.5], [3, 3]])
    out = api.incircle_sos(square[1], square[2], square[3], d)
    assert out.shape == (3,) and [sign(v) for v in out] == [-1, 1, -1]
    assert api.incircle(square[1], square[2], square[3], d)[0] == 0.0      # unchanged


# ------------------------------------------------------------------ order independence


@pytest.mark.parametrize("name", POINT_SETS)
def test_delaunay_is_the_same_in_every_order(name):
    points = POINT_SETS[name]
    ref = geotri.delaunay(points).validate()
    want = triangle_set(ref)
    assert len(want) == len(ref)
    for how, order in orders(points):
        got = geotri.delaunay(points[order]).validate()
        assert triangle_set(got) == want, how


def circle_inside(tri_points, window):
    """Whether the circumcircle of the three points lies strictly inside the
    box window = (x0, y0, x1, y1), in exact rational arithmetic."""
    (ax, ay), (bx, by), (cx, cy) = [(Fraction(x), Fraction(y)) for x, y in tri_points]
    bx, by, cx, cy = bx - ax, by - ay, cx - ax, cy - ay
    d = 2 * (bx * cy - by * cx)
    ux = (cy * (bx * bx + by * by) - by * (cx * cx + cy * cy)) / d
    uy = (bx * (cx * cx + cy * cy) - cx * (bx * bx + by * by)) / d
    r2 = ux * ux + uy * uy
    ux, uy = ux + ax, uy + ay
    x0, y0, x1, y1 = map(Fraction, window)
    return all(gap > 0 and gap * gap > r2 for gap in (ux - x0, x1 - ux, uy - y0, y1 - uy))


def inside_box(points, box):
    x0, y0, x1, y1 = box
    return ((points[:, 0] >= x0) & (points[:, 0] <= x1)
            & (points[:, 1] >= y0) & (points[:, 1] <= y1))


def final_triangles(tri, window):
    return {t for t in triangle_set(tri) if circle_inside(tuple(t), window)}


TILE_CASES = {  # point set, window, margin
    "square grid": ("square grid, points removed", (3.0, 2.0, 9.0, 11.0), 2.0),
    "rotated grid": ("rotated grid, points removed", (975.0, -215.0, 1015.0, -175.0), 8.0),
    "hexagonal lattice": ("hexagonal lattice", (2.2, 1.5, 7.9, 6.1), 1.5),
    "concentric circles": ("concentric circles", (-30.0, -40.0, 20.0, 30.0), 20.0),
}


@pytest.mark.parametrize("case", TILE_CASES)
def test_a_tile_keeps_the_whole_sets_triangles_inside_it(case):
    """The triangles whose circumcircle lies strictly inside a window W are
    the same in the triangulation of all points and in that of the points
    of W plus a margin, in another order and with other row numbers."""
    name, window, margin = TILE_CASES[case]
    points = POINT_SETS[name]
    whole = final_triangles(geotri.delaunay(points).validate(), window)
    x0, y0, x1, y1 = window
    seen = points[inside_box(points, (x0 - margin, y0 - margin, x1 + margin, y1 + margin))]
    assert 0 < len(seen) < len(points)
    for how, order in itertools.islice(orders(seen, seed=3), 3):
        tile = final_triangles(geotri.delaunay(seen[order]).validate(), window)
        assert tile == whole, how
    assert len(whole) > 20


# ------------------------------------------------------------------ constrained


def grid_with_breaklines(n=12):
    """An n x n grid and breaklines across its cells (through grid points
    and between them), none crossing another."""
    points = square_grid(n)
    extra = np.array([[0.5, 3.5], [6.5, 9.5], [8.25, 1.0], [10.75, 6.0]])
    points = np.vstack([points, extra])
    index = {tuple(p): i for i, p in enumerate(points.tolist())}
    lines = [[(1.0, 1.0), (7.0, 4.0), (9.0, 4.0)],       # through (3, 2) and (5, 3)
             [(0.5, 3.5), (6.5, 9.5)],
             [(8.25, 1.0), (10.75, 6.0)],
             [(2.0, 10.0), (5.0, 8.0), (9.0, 10.0)]]
    segments = [(index[a], index[b]) for line in lines for a, b in zip(line, line[1:])]
    return points, np.array(segments), lines


def test_constrained_is_the_same_in_every_order():
    points, segments, _ = grid_with_breaklines()
    ref = geotri.triangulate(points, segments).validate()
    want, want_segments = triangle_set(ref), segment_set(ref)
    rng = np.random.default_rng(4)
    for how, order in orders(points):
        rows = np.empty(len(order), np.int64)
        rows[order] = np.arange(len(order))                  # new row of each old row
        seg = rows[segments][rng.permutation(len(segments))]
        flip = rng.random(len(seg)) < 0.5
        seg[flip] = seg[flip][:, ::-1]
        got = geotri.triangulate(points[order], seg).validate()
        assert triangle_set(got) == want, how
        assert segment_set(got) == want_segments, how


def test_constrained_edges_are_kept_against_the_rule():
    """A constraint along the diagonal the rule does not choose stays; the
    rule decides only the other edges."""
    points = square_grid(4)
    index = {tuple(p): i for i, p in enumerate(points.tolist())}
    segment = np.array([[index[(1.0, 1.0)], index[(2.0, 2.0)]]])
    free = triangle_set(geotri.delaunay(points).validate())
    assert frozenset({(1.0, 1.0), (2.0, 1.0), (1.0, 2.0)}) in free   # (2, 1)-(1, 2) by the rule
    tri = geotri.triangulate(points, segment).validate()
    assert frozenset({(1.0, 1.0), (2.0, 2.0)}) in segment_set(tri)
    assert len(triangle_set(tri) ^ free) == 4       # only that square's two triangles differ


def tin_of(points, lines, z_of):
    pts = np.column_stack([points, z_of(points)])
    breaklines = [shapely.LineString([(x, y, z_of(np.array([[x, y]]))[0]) for x, y in line])
                  for line in lines]
    return build_tin(pts, breaklines=breaklines)


def test_tin_is_the_same_in_every_order():
    points, _, lines = grid_with_breaklines()
    grid = points[:144]                              # the breakline vertices come with the lines

    def z_of(p):
        return p[:, 0] * 0.5 + p[:, 1] ** 2 * 0.125

    ref = tin_of(grid, lines, z_of).validate()
    want = triangle_set(ref)
    rng = np.random.default_rng(8)
    for how, order in itertools.islice(orders(grid), 4):
        shuffled = [lines[k] if rng.random() < 0.5 else lines[k][::-1]
                    for k in rng.permutation(len(lines))]
        got = tin_of(grid[order], shuffled, z_of).validate()
        assert triangle_set(got) == want, how
        assert segment_set(got) == segment_set(ref), how


def constrained_tile(points, segments, lines, window, margin, how):
    """The triangles inside ``window`` of the constrained triangulation
    (``how``: triangulate or build_tin) of the points within ``window``
    plus ``margin`` (with every breakline), shuffled."""
    keep = inside_box(points, (window[0] - margin, window[1] - margin,
                               window[2] + margin, window[3] + margin))
    assert keep[segments].all()
    rows = np.cumsum(keep) - 1
    seen, seg = points[keep], rows[segments]
    order = np.random.default_rng(6).permutation(len(seen))
    new = np.empty_like(order)
    new[order] = np.arange(len(order))
    if how == "build_tin":
        tri = tin_of(seen[order], lines, lambda p: p[:, 0] - 0.25 * p[:, 1])
    else:
        tri = geotri.triangulate(seen[order], new[seg])
    return final_triangles(tri.validate(), window)


@pytest.mark.parametrize("how", ["triangulate", "build_tin"])
def test_a_constrained_tile_keeps_the_whole_sets_triangles_inside_it(how):
    """With breaklines inside the tile's points, the constrained triangles
    whose circumcircle lies inside the window are the same in the whole
    set and the tile."""
    points, segments, lines = grid_with_breaklines(16)
    window, margin = (1.0, 1.0, 9.5, 9.5), 1.5
    x0, y0, x1, y1 = window
    assert not inside_box(points, (x0 - margin, y0 - margin, x1 + margin, y1 + margin)).all()
    tile = constrained_tile(points, segments, lines, window, margin, how)
    whole = constrained_tile(points, segments, lines, window, 100.0, how)
    assert tile == whole and len(whole) > 40


# ------------------------------------------------------------------ refinement


def test_refined_grid_is_the_delaunay_triangulation_of_its_vertices():
    """Ruppert's cavities and flips decide ties by the rule too: refining a
    grid (its Steiner points at circumcentres and midpoints, cocircular
    with grid points everywhere) gives what geotri.delaunay gives on the
    refined vertices."""
    mesh = geotri.refine(geotri.delaunay(square_grid(8)), max_area=0.2).validate()
    assert mesh.steiner_count > 10
    assert triangle_set(mesh) == triangle_set(geotri.delaunay(mesh.points).validate())


def test_conforming_splits_a_constraint_against_the_rule():
    """A constraint along the diagonal the rule does not choose is not a
    Delaunay edge: conforming refinement splits it, and the result is
    geotri.delaunay's triangulation of its vertices."""
    points = square_grid(4)
    index = {tuple(p): i for i, p in enumerate(points.tolist())}
    tri = geotri.triangulate(points, np.array([[index[(1.0, 1.0)], index[(2.0, 2.0)]]]))
    mesh = geotri.refine(tri, conforming=True).validate()
    assert mesh.steiner_count == 1
    assert triangle_set(mesh) == triangle_set(geotri.delaunay(mesh.points).validate())


# ------------------------------------------------------------------ brute force


def as_integers(points):
    """The points scaled by one power of two to integers (exactly): the
    exact incircle's sign does not change."""
    fractions = [Fraction(v) for v in points.ravel().tolist()]
    scale = max(f.denominator for f in fractions)
    ints = [int(f * scale) for f in fractions]
    return list(zip(ints[0::2], ints[1::2]))


def brute_force_delaunay(points):
    """Every CCW triangle whose perturbed circumcircle holds no other point:
    with the perturbation, exactly the triangles of the unique Delaunay
    triangulation.  (The oracle's expansion is needed only where the exact
    incircle, its eps**0 term, is 0.)"""
    pts = [tuple(p) for p in points.tolist()]
    ints = as_integers(points)

    def outside(i, j, k, m):
        return (exact_incircle(ints[i], ints[j], ints[k], ints[m])
                or perturbed_incircle(pts[i], pts[j], pts[k], pts[m])) < 0

    out = set()
    for i, j, k in itertools.combinations(range(len(pts)), 3):
        o = api.orient2d(pts[i], pts[j], pts[k])
        if o == 0:
            continue
        if o < 0:
            j, k = k, j
        if all(outside(i, j, k, m) for m in range(len(pts)) if m not in (i, j, k)):
            out.add(frozenset((pts[i], pts[j], pts[k])))
    return out


SMALL_SETS = {
    "5 x 5 grid": square_grid(5),
    "12 points of one circle": np.array(circle_points(5)),
    "circle of radius 65, moved, and its centre": np.array(
        circle_points(65, 0.5, 0.25)[::3] + [(0.5, 0.25)]),
    "circle of radius 25, moved": np.array(circle_points(25, 0.5, 0.25))[::2],
    "rotated grid with holes": without_some(rotated_grid(5), 0.2, seed=3),
    "hexagonal patch": hex_lattice(5, 5),
    "two rectangles of a grid": square_grid(6, 5, dx=0.5, dy=2.0)[
        np.random.default_rng(9).permutation(30)[:26]],
}


@pytest.mark.parametrize("name", SMALL_SETS)
def test_delaunay_is_the_brute_force_oracles(name):
    points = SMALL_SETS[name]
    assert len(points) <= 30
    tri = geotri.delaunay(points).validate()
    assert triangle_set(tri) == brute_force_delaunay(points)


# ------------------------------------------------------------------ validation


def edge_ends(tri, e):
    """The vertices (p, q) of half-edge e, which runs p -> q."""
    corners = tri.triangles.ravel()
    return int(corners[e]), int(corners[e - e % 3 + (e % 3 + 1) % 3])


def flipped(tri, e):
    """The arrays (triangles, half-edges) of tri with its interior edge e
    flipped, and the ends (r, s) of the new diagonal."""
    t = tri.triangles.copy()
    a, b = e // 3, tri.halfedges[e] // 3
    p, q = edge_ends(tri, e)
    r = [v for v in t[a].tolist() if v not in (p, q)][0]      # left of p -> q
    s = [v for v in t[b].tolist() if v not in (p, q)][0]      # right of it
    t[a], t[b] = (s, q, r), (p, s, r)                    # the quadrilateral p, s, q, r
    flat = t.ravel()
    nxt = [k - k % 3 + (k % 3 + 1) % 3 for k in range(flat.size)]
    where = {(flat[k], flat[nxt[k]]): k for k in range(flat.size)}
    half = np.array([where.get((flat[nxt[k]], flat[k]), -1) for k in range(flat.size)])
    return flat, half, r, s


def test_validate_rejects_the_other_diagonal_of_a_cocircular_square():
    """A Delaunay triangulation by the exact incircle, but not the rule's:
    validate must say so."""
    points = square_grid(5)
    tri = geotri.delaunay(points).validate()
    x, y = points[:, 0], points[:, 1]
    flips = 0
    for e in range(tri._tri.size):
        f = tri.halfedges[e]
        if f < e:
            continue
        p, q = edge_ends(tri, e)
        if x[p] == x[q] or y[p] == y[q]:
            continue                                     # a grid line, not a diagonal
        flat, half, r, s = flipped(tri, e)
        other = Triangulation(points, flat, half)
        # still Delaunay by the exact incircle: the four points are cocircular
        assert api.incircle(points[p], points[s], points[q], points[r]) == 0
        with pytest.raises(ValidationError, match="tie rule"):
            other.validate()
        other.validate(delaunay=False)                   # valid otherwise
        flips += 1
    assert flips == 16

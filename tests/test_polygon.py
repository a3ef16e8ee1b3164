"""Tests of geotri.polygon: every method on fixtures, random and degenerate polygons.

Every triangulation produced here goes through ``assert_triangulates``
(tests/test_polygon_support.py): exact count, exact orientation, edge
manifold, areas summing to shapely's area, centroids inside.  Oracles:
shapely for areas and diagonal validity, brute-force enumeration for
optimal triangulations and counts, a naive O(n^3) greedy, a literal
round-by-round simulation of the parallel greedy.
"""
import itertools
import math

import numpy as np
import pytest
import shapely

import geotri
from geotri import polygon as gp
from test_polygon_support import (EARCUT, EXPECTED, POLY2TRI, as_shapely, assert_triangulates,
                                  earcut_polygon, grid_polygon, insert_collinear,
                                  poly2tri_polygon, polygon_with_holes, random_polygon)

HOLES_OK = ["earclip", "monotone", "seidel", "graham", "greedy", "delaunay"]
NO_HOLES = ["optimal", "diagonal"]          # "fan" too, tested on star-shaped polygons only
ALL = HOLES_OK + NO_HOLES

# earcut's recorded counts differ where earcut drops or merges vertices; the
# difference is this many triangles (checked against the fixtures).
EARCUT_FEWER = {
    "earcut": "10 collinear ring vertices filtered by earcut",
    "eberly-6": "1 collinear vertex filtered",
    "issue52": "1 collinear vertex filtered",
    "filtered-bridge-jhl": "earcut filters a collinear vertex and merges near-duplicates",
    "issue34": "earcut leaves a T-junction (a vertex inside another triangle's edge)",
    "issue35": "earcut leaves two T-junctions",
}
EARCUT_FEWER_BY = {"earcut": 10, "eberly-6": 1, "issue52": 1, "filtered-bridge-jhl": 3,
                   "issue34": 1, "issue35": 2}
# Where rings touch, earcut leaves T-junctions (a vertex inside another
# triangle's edge), one triangle fewer each; counted with mapbox_earcut.
EARCUT_T_JUNCTIONS = {"boxy": 6, "rain": 12, "self-tangent-3": 3, "self-tangent-4": 8,
                      "touching-holes4": 27, "touching-holes5": 27, "touching-holes6": 12,
                      "touching4": 1, "water-huge3": 30}
for _name, _count in EARCUT_T_JUNCTIONS.items():
    EARCUT_FEWER[_name] = "earcut leaves T-junctions where rings touch"
    EARCUT_FEWER_BY[_name] = _count


def supported(poly):
    """Independent statement of the input contract: a valid OGC polygon (GEOS:
    simple rings, touching one another only at points, connected interior)."""
    return poly.is_valid


def touching(poly):
    rings = [poly.exterior, *poly.interiors]
    return any(a.intersects(b) for a, b in itertools.combinations(rings, 2))


def run(poly, method, **options):
    tri = gp.triangulate(poly, method, **options)
    assert_triangulates(poly, tri)
    return tri


def vertex_count(poly):
    return len(shapely.get_coordinates(poly)) - 1 - len(poly.interiors)


# ====================================================================== fixtures


@pytest.mark.parametrize("name", sorted(EXPECTED))
@pytest.mark.parametrize("method", HOLES_OK)
def test_earcut_fixture(name, method):
    poly = earcut_polygon(name)
    if not supported(poly):
        # Self-touching or self-intersecting rings, disconnected interiors:
        # outside the contract, and said so clearly.
        with pytest.raises(geotri.InputError,
                           match="simple|valid|cross|disconnected|overlap|fewer than 3"):
            gp.triangulate(poly, method)
        return
    if method == "greedy" and len(shapely.get_coordinates(poly)) > 4000:
        pytest.skip("O(n^3) diagonal candidates: kept to smaller fixtures in tests")
    tri = run(poly, method)
    if name == "steiner":
        return      # earcut's count includes Steiner points, dropped by the loader
    assert len(tri) == EXPECTED[name] + EARCUT_FEWER_BY.get(name, 0), EARCUT_FEWER.get(name)


@pytest.mark.parametrize("path", sorted(POLY2TRI.glob("*.dat")), ids=lambda p: p.stem)
@pytest.mark.parametrize("method", ALL)
def test_poly2tri_fixture(path, method):
    poly = poly2tri_polygon(path)
    if not supported(poly):
        with pytest.raises(geotri.InputError):
            gp.triangulate(poly, method)
        return
    if method in NO_HOLES and poly.interiors:
        pytest.skip(f"{method}: no holes")
    if method in ("optimal", "greedy") and vertex_count(poly) > 1500:
        pytest.skip("O(n^3) diagonal candidates: kept to small fixtures in tests")
    run(poly, method)


@pytest.mark.parametrize("name", ["dude", "hilbert", "issue35", "eberly-6"])
@pytest.mark.parametrize("method", ["earclip", "monotone", "seidel"])
@pytest.mark.parametrize("quarter", [1, 2, 3])
def test_exact_quarter_turns(name, method, quarter):
    # Exact rotations keep every horizontal/vertical tie: the sweep's
    # symbolic tie-breaking and the exact ear test get all of them.
    poly = earcut_polygon(name)
    for _ in range(quarter):
        poly = shapely.transform(poly, lambda c: np.c_[-c[:, 1], c[:, 0]])
    run(poly, method)


def test_fixture_polygons_are_mostly_supported():
    # The test above is not vacuous: it really triangulates most of them,
    # the 19 with touching rings among them.
    names = [n for n in EXPECTED if supported(earcut_polygon(n))]
    assert len(names) >= 31
    assert sum(touching(earcut_polygon(n)) for n in names) == 19


# ====================================================================== random


@pytest.mark.parametrize("method", ALL)
def test_random_star_polygons(method):
    rng = np.random.default_rng(7)
    for n in [3, 4, 5, 8, 13, 40, 120]:
        for _ in range(3):
            run(random_polygon(rng, n), method)


@pytest.mark.parametrize("method", ALL)
def test_convex_polygons(method):
    rng = np.random.default_rng(1)
    for n in [3, 4, 7, 50]:
        run(random_polygon(rng, n, kind="convex"), method)


@pytest.mark.parametrize("method", ALL)
def test_collinear_runs(method):
    rng = np.random.default_rng(3)
    for n in [4, 9, 30]:
        for _ in range(3):
            run(grid_polygon(rng, n), method)
    # Exactly collinear runs along every edge of a square and a triangle.
    square = np.array([(0, 0), (1, 0), (2, 0), (3, 0), (4, 0), (4, 1), (4, 2), (4, 4),
                       (3, 4), (2, 4), (0, 4), (0, 3), (0, 1)], float)
    run(square, method)
    run(np.array([(0, 0), (1, 0), (2, 0), (3, 0), (1.5, 3)]), method)
    run(insert_collinear(rng, random_polygon(rng, 12)), method)


@pytest.mark.parametrize("method", HOLES_OK)
def test_random_polygons_with_holes(method):
    rng = np.random.default_rng(11)
    for n, h in [(8, 1), (20, 3), (60, 6)]:
        for _ in range(2):
            poly = polygon_with_holes(rng, n, h)
            assert len(poly.interiors) >= 1
            run(poly, method)


@pytest.mark.parametrize("method", HOLES_OK)
def test_hole_aligned_with_outer_vertices(method):
    # Hole vertices on the same horizontal and vertical lines as outer ones.
    poly = shapely.Polygon([(0, 0), (6, 0), (6, 6), (0, 6)],
                           [[(2, 2), (2, 4), (4, 4), (4, 2)], [(5, 1), (5, 3), (5.5, 2)]])
    run(poly, method)


@pytest.mark.parametrize("method", ALL)
def test_repeated_vertices_are_merged(method):
    ring = [(0, 0), (0, 0), (2, 0), (2, 1), (2, 1), (2, 1), (1, 2), (0, 1), (0, 0)]
    tri = gp.triangulate(ring, method)
    assert_triangulates(np.array(ring[:-1], float), tri)
    assert not ({1, 4, 5} & set(tri.ravel().tolist()))


@pytest.mark.parametrize("method", ALL)
def test_input_order_and_orientation(method):
    # Clockwise input: numbers still refer to the input order; output CCW.
    cw = [(0, 2), (1, 1.2), (2, 2), (2, 0), (0, 0)]
    tri = gp.triangulate(cw, method)
    assert_triangulates(np.array(cw, float), tri)


# ====================================================================== optimal


def brute_force(polygon):
    """All triangulations of a small polygon without holes, as diagonal sets.

    Candidate diagonals: segments whose interior lies in the polygon's
    interior (shapely DE-9IM); triangulations: sets of n - 3 pairwise
    non-crossing candidates.
    """
    poly = as_shapely(polygon)
    xy = np.asarray(poly.exterior.coords)[:-1]
    n = len(xy)
    cands = [(i, j) for i in range(n) for j in range(i + 2, n) if not (i == 0 and j == n - 1)
             and shapely.relate_pattern(shapely.LineString([xy[i], xy[j]]), poly, "1FF******")]
    def cross(e, f):
        if set(e) & set(f):
            return False
        return shapely.LineString(xy[list(e)]).intersects(shapely.LineString(xy[list(f)]))
    out = []
    for subset in itertools.combinations(cands, n - 3):
        if not any(cross(e, f) for e, f in itertools.combinations(subset, 2)):
            out.append(subset)
    return xy, out


def diagonal_weight(xy, tri):
    return gp.quality(xy, tri).diagonal_weight


def triangles_of_diagonals(xy, diags):
    n = len(xy)
    edges = {frozenset(e) for e in diags} | {frozenset((i, (i + 1) % n)) for i in range(n)}
    return [t for t in itertools.combinations(range(n), 3)
            if all(frozenset(p) in edges for p in itertools.combinations(t, 2))]


def test_optimal_matches_brute_force():
    rng = np.random.default_rng(5)
    for n in [4, 5, 6, 7, 8]:
        for _ in range(3):
            ring = random_polygon(rng, n)
            xy, all_tris = brute_force(ring)
            assert gp.count_triangulations(ring) == len(all_tris)
            weights = [sum(math.dist(xy[a], xy[b]) for a, b in d) for d in all_tris]
            tri = run(ring, "optimal", objective="weight")
            assert diagonal_weight(xy, tri) == pytest.approx(min(weights), rel=1e-12)
            for objective, pick, field in [("max_min_angle", max, "smallest_angle"),
                                           ("min_max_angle", min, "largest_angle")]:
                values = [getattr(gp.quality(xy, triangles_of_diagonals(xy, d)), field)
                          for d in all_tris]
                tri = run(ring, "optimal", objective=objective)
                assert getattr(gp.quality(xy, tri), field) == pytest.approx(pick(values),
                                                                             abs=1e-9)


def test_optimal_is_lightest():
    rng = np.random.default_rng(9)
    for n in [10, 30, 80]:
        ring = random_polygon(rng, n)
        best = diagonal_weight(ring, run(ring, "optimal"))
        for method in HOLES_OK:
            assert best <= diagonal_weight(ring, run(ring, method)) * (1 + 1e-12)


def test_fan():
    rng = np.random.default_rng(37)
    for n in [3, 5, 20]:
        run(random_polygon(rng, n, kind="convex"), "fan")
    star = [(0, 0), (4, 0), (4, 4), (2, 1), (0, 4)]        # only the reflex 3 sees all
    tri = run(star, "fan")
    assert (tri == 3).any(axis=1).all()
    assert len(run(star, "fan", apex=3)) == 3
    with pytest.raises(geotri.InputError, match="does not see"):
        gp.triangulate(star, "fan", apex=1)
    comb = [(0, 0), (6, 0), (6, 3), (5, 1), (4, 3), (3, 1), (2, 3), (1, 1), (0, 3)]
    with pytest.raises(geotri.InputError, match="star-shaped"):
        gp.triangulate(comb, "fan")
    with pytest.raises(geotri.InputError, match="hole"):
        gp.triangulate(shapely.Polygon(star, [[(1, 0.5), (2, 0.5), (1.5, 0.8)]]), "fan")


def test_count_triangulations_catalan():
    for n, catalan in zip(range(3, 11), [1, 2, 5, 14, 42, 132, 429, 1430]):
        t = np.linspace(0, 2 * np.pi, n, endpoint=False)
        assert gp.count_triangulations(np.c_[np.cos(t), np.sin(t)]) == catalan


def test_count_triangulations_non_convex():
    # An L: the reflex corner admits only the diagonals from it.
    L = [(0, 0), (2, 0), (2, 1), (1, 1), (1, 2), (0, 2)]
    assert gp.count_triangulations(L) == len(brute_force(L)[1])
    # Big counts are exact integers (Catalan C(38) for a convex 40-gon).
    t = np.linspace(0, 2 * np.pi, 40, endpoint=False)
    assert gp.count_triangulations(np.c_[np.cos(t), np.sin(t)]) == math.comb(76, 38) // 39


# ====================================================================== greedy


def naive_greedy(polygon):
    """O(n^3) greedy from its definition, with shapely as the geometry oracle."""
    poly = as_shapely(polygon)
    xy = np.asarray(poly.exterior.coords)[:-1]
    n = len(xy)
    cands = [(i, j) for i in range(n) for j in range(i + 1, n)
             if shapely.relate_pattern(shapely.LineString([xy[i], xy[j]]), poly, "1FF******")]
    cands.sort(key=lambda e: ((xy[e[1], 0] - xy[e[0], 0]) ** 2
                              + (xy[e[1], 1] - xy[e[0], 1]) ** 2, e))
    kept = []
    for e in cands:
        if all(not conflict(xy, e, f) for f in kept):
            kept.append(e)
    return kept


def conflict(xy, e, f):
    """Whether segments e and f share a point other than a common endpoint."""
    a, b = shapely.LineString(xy[list(e)]), shapely.LineString(xy[list(f)])
    common = a.intersection(b)
    if common.is_empty:
        return False
    shared = set(e) & set(f)
    return not (len(shared) == 1 and common.geom_type == "Point"
                and np.array_equal(np.asarray(common.coords)[0], xy[shared.pop()]))


def diagonals_of(tri, n):
    edges = {frozenset((t[k], t[(k + 1) % 3])) for t in np.asarray(tri).tolist() for k in range(3)}
    return edges - {frozenset((i, (i + 1) % n)) for i in range(n)}


def test_greedy_matches_naive():
    rng = np.random.default_rng(13)
    for n in [5, 8, 12, 20]:
        for _ in range(3):
            ring = random_polygon(rng, n)
            tri = run(ring, "greedy")
            assert diagonals_of(tri, n) == {frozenset(e) for e in naive_greedy(ring)}


def naive_greedy_points(xy):
    n = len(xy)
    cands = sorted(itertools.combinations(range(n), 2),
                   key=lambda e: ((xy[e[1], 0] - xy[e[0], 0]) ** 2
                                  + (xy[e[1], 1] - xy[e[0], 1]) ** 2, e))
    kept = []
    for e in cands:
        if all(not conflict(xy, e, f) for f in kept):
            kept.append(e)
    return kept


def test_greedy_points_matches_naive():
    rng = np.random.default_rng(17)
    for n in [3, 4, 6, 10, 16]:
        xy = rng.random((n, 2))
        tri = gp.greedy_points(xy)
        hull = len(shapely.MultiPoint(xy).convex_hull.exterior.coords) - 1
        assert len(tri) == 2 * n - 2 - hull
        assert (geotri.predicates.orient2d(xy[tri[:, 0]], xy[tri[:, 1]], xy[tri[:, 2]]) > 0).all()
        edges = {frozenset((t[k], t[(k + 1) % 3])) for t in tri.tolist() for k in range(3)}
        assert edges == {frozenset(e) for e in naive_greedy_points(xy)}
        area = sum(shapely.area(shapely.polygons(xy[tri])))
        assert area == pytest.approx(shapely.MultiPoint(xy).convex_hull.area, rel=1e-12)


def test_greedy_points_collinear_hull_points():
    xy = np.array([(0, 0), (1, 0), (2, 0), (2, 1), (0, 1), (1, 0.5)])
    tri = gp.greedy_points(xy)
    assert len(tri) == 2 * 6 - 2 - 5
    assert sum(shapely.area(shapely.polygons(xy[tri]))) == pytest.approx(2.0)


def rounds_by_simulation(xy):
    """The parallel greedy literally: rounds of simultaneous selection."""
    n = len(xy)
    key = lambda e: ((xy[e[1], 0] - xy[e[0], 0]) ** 2 + (xy[e[1], 1] - xy[e[0], 1]) ** 2, e)
    cands = set(itertools.combinations(range(n), 2))
    rounds = {}
    r = 0
    while cands:
        r += 1
        chosen = [e for e in cands
                  if all(key(e) < key(f) for f in cands if f != e and conflict(xy, e, f))]
        assert chosen
        for e in chosen:
            rounds[e] = r
        cands = {f for f in cands if f not in rounds
                 and not any(conflict(xy, e, f) for e in chosen)}
    return rounds


def test_generations_match_simulation():
    rng = np.random.default_rng(19)
    for n in [4, 6, 9, 12]:
        for _ in range(2):
            xy = rng.random((n, 2))
            gen = gp.generations(xy)
            sim = rounds_by_simulation(xy)
            assert sorted(gen.tolist()) == sorted(sim.values())
            assert len(gen) == len(sim)


# ====================================================================== structure


def test_quality_values():
    h = math.sqrt(3) / 2
    q = gp.quality(np.array([(0, 0), (1, 0), (0.5, h)]), [[0, 1, 2]])
    assert q.min_angle[0] == pytest.approx(60) and q.max_angle[0] == pytest.approx(60)
    assert q.aspect_ratio[0] == pytest.approx(1)
    q = gp.quality(np.array([(0, 0), (4, 0), (4, 3), (0, 3)]), [[0, 1, 2], [0, 2, 3]])
    assert q.total_weight == pytest.approx(4 + 3 + 4 + 3 + 5)
    assert q.diagonal_weight == pytest.approx(5)
    assert q.smallest_angle == pytest.approx(math.degrees(math.atan2(3, 4)))
    assert q.largest_angle == pytest.approx(90)
    assert q.aspect_ratio.min() > 1


def test_dual_tree():
    rng = np.random.default_rng(23)
    ring = random_polygon(rng, 30)
    tri = run(ring, "earclip")
    dual = gp.dual_tree(tri)
    assert len(dual) == len(tri) - 1
    # connected: a tree
    parent = list(range(len(tri)))
    def find(a):
        while parent[a] != a:
            a = parent[a]
        return a
    for a, b in dual.tolist():
        parent[find(a)] = find(b)
    assert len({find(t) for t in range(len(tri))}) == 1
    poly = polygon_with_holes(rng, 20, 2)
    tri = run(poly, "earclip")
    assert len(gp.dual_tree(tri)) == len(tri) - 1 + len(poly.interiors)


def test_flip_and_improve():
    square = [(0, 0), (1, 0), (1, 1), (0, 1)]
    tri = gp.flip(square, [[0, 1, 2], [0, 2, 3]], (0, 2))
    assert_triangulates(np.array(square, float), tri)
    assert {frozenset(t) for t in tri.tolist()} == {frozenset((1, 2, 3)), frozenset((0, 1, 3))}
    with pytest.raises(geotri.InputError, match="convex"):
        gp.flip([(0, 0), (2, 0), (0.5, 0.5), (0, 2)], [[0, 1, 2], [0, 2, 3]], (0, 2))
    with pytest.raises(geotri.InputError, match="diagonal"):
        gp.flip(square, [[0, 1, 2], [0, 2, 3]], (0, 1))
    rng = np.random.default_rng(29)
    ring = random_polygon(rng, 40)
    start = run(ring, "earclip")
    lighter = gp.improve(ring, start, "weight")
    assert_triangulates(ring, lighter)
    assert diagonal_weight(ring, lighter) <= diagonal_weight(ring, start)
    assert diagonal_weight(ring, lighter) >= diagonal_weight(ring, run(ring, "optimal")) * (1 - 1e-12)


def test_improve_angles_reaches_delaunay():
    # Convex polygon in general position: Lawson's flips end at the Delaunay
    # triangulation, which is unique there.
    rng = np.random.default_rng(31)
    pts = rng.random((40, 2))
    hull = np.asarray(shapely.MultiPoint(pts).convex_hull.exterior.coords)[:-1]
    tri = gp.improve(hull, run(hull, "earclip"), "max_min_angle")
    assert_triangulates(hull, tri)
    assert {frozenset(t) for t in tri.tolist()} == {frozenset(t) for t in
                                                    run(hull, "delaunay").tolist()}


def test_seidel_any_insertion_order():
    # Seidel's map does not depend on the random order; the triangulation
    # must be exact for every order (seeds), with and without holes.
    rng = np.random.default_rng(11)
    polys = [random_polygon(rng, 60), grid_polygon(rng, 50), polygon_with_holes(rng, 80, 5),
             earcut_polygon("dude"), earcut_polygon("hilbert")]
    for poly in polys:
        for seed in range(6):
            assert_triangulates(poly, gp.triangulate(poly, "seidel", seed=seed))
    with pytest.raises(geotri.InputError, match="seed"):
        gp.triangulate(polys[0], "seidel", seed="x")


def test_door_checks_all_rings_at_once():
    # The compiled door: crossings and touches anywhere, found exactly.
    outer = [(0, 0), (10, 0), (10, 10), (0, 10)]
    cases = {
        "cross": [[(2, 2), (4, 2), (3, 4)], [(3, 3), (8, 3), (8, 5)]],     # holes cross
        "not simple": [[(2, 2), (4, 4), (4, 2), (2, 4)]],                   # bow-tie hole
        "nested": [[(1, 1), (9, 1), (9, 9), (1, 9)], [(4, 4), (5, 4), (5, 5)]],
        "not inside": [[(20, 20), (21, 20), (21, 21)]],
    }
    for message, holes in cases.items():
        with pytest.raises(geotri.InputError, match=message):
            gp.triangulate(np.array(outer, float), "earclip", holes=holes)
        with pytest.raises(geotri.InputError, match="touch" if message == "cross" else message):
            gp.prepare(np.array(outer, float), holes=holes)
    # rings touching at a shared vertex or a vertex on an edge (T-touch):
    # triangulate takes them, the other functions need disjoint rings
    for holes in ([[(2, 2), (4, 2), (4, 4)], [(4, 4), (6, 4), (6, 6)]],
                  [[(0, 5), (3, 4), (3, 6)]]):
        run(shapely.Polygon(outer, holes), "earclip")
        with pytest.raises(geotri.InputError, match="touch"):
            gp.prepare(np.array(outer, float), holes=holes)
    with pytest.raises(geotri.InputError, match="not simple"):
        gp.triangulate([(0, 0), (4, 0), (2, 0), (2, 2)])
    # long edges next to many short ones (the grid is coarsened)
    t = np.linspace(0, np.pi, 2000)
    arc = np.c_[np.cos(t), np.sin(t)]
    run(arc, "earclip")
    assert_triangulates(arc, gp.triangulate(arc, "seidel"))


# ====================================================================== errors


@pytest.mark.parametrize("bad, message", [
    ([(0, 0), (1, 0)], "fewer than 3"),
    ([(0, 0), (1, 0), (1, 0), (0, 0)], "fewer than 3"),
    ([(0, 0), (1, float("nan")), (0, 1)], "not finite"),
    ([(0, 0, 0, 0), (1, 0, 0, 0), (0, 1, 0, 0)], "shape"),
    ([[0, 0], [1], [0, 1]], "not an array"),
    ([(0, 0), (2, 2), (2, 0), (0, 2)], "not simple"),
    ([(0, 0), (1, 0), (2, 0)], "simple|valid"),
    (shapely.MultiPolygon([shapely.box(0, 0, 1, 1), shapely.box(2, 0, 3, 1)]), "MultiPolygon"),
    (shapely.Polygon([(0, 0), (4, 0), (4, 4), (0, 4)], [[(0, 0), (2, 0), (1, 1)]]), "overlap"),
    (shapely.Polygon([(0, 0), (4, 0), (4, 4), (0, 4)], [[(0, 0), (4, 4), (1, 3)]]),
     "disconnected"),
    (shapely.Polygon([(0, 0), (4, 0), (4, 4), (0, 4)], [[(5, 5), (6, 5), (6, 6)]]), "valid"),
])
@pytest.mark.parametrize("method", ALL)
def test_bad_input(bad, message, method):
    if method in NO_HOLES:
        message += "|hole"        # holes are refused before they are looked at
    with pytest.raises(geotri.InputError, match=message):
        gp.triangulate(bad, method)


def test_method_errors():
    square = [(0, 0), (1, 0), (1, 1), (0, 1)]
    with pytest.raises(geotri.InputError, match="unknown 'nope'"):
        gp.triangulate(square, "nope")
    with pytest.raises(geotri.InputError, match="objective"):
        gp.triangulate(square, "optimal", objective="beauty")
    with pytest.raises(geotri.InputError, match="no option"):
        gp.triangulate(square, "earclip", speed=3)
    holed = shapely.Polygon([(0, 0), (4, 0), (4, 4), (0, 4)], [[(1, 1), (2, 1), (2, 2)]])
    for method in NO_HOLES:
        with pytest.raises(geotri.InputError, match="hole"):
            gp.triangulate(holed, method)
    with pytest.raises(geotri.InputError, match="hole"):
        gp.count_triangulations(holed)
    with pytest.raises(geotri.DegenerateInputError):
        gp.greedy_points([(0, 0), (1, 1), (2, 2)])
    with pytest.raises(geotri.InputError, match="duplicate"):
        gp.greedy_points([(0, 0), (1, 1), (0, 0), (1, 0)])


# ====================================================================== touching rings


def chain_of_holes(k):
    """A square with k diamond holes in a diagonal chain, each touching the
    next at a vertex and the first touching the exterior's corner."""
    outer = [(0, 0), (4 * k + 4, 0), (4 * k + 4, 4 * k + 4), (0, 4 * k + 4)]
    holes = [[(4 * i, 4 * i), (4 * i + 3, 4 * i + 1), (4 * i + 4, 4 * i + 4),
              (4 * i + 1, 4 * i + 3)] for i in range(k)]
    return shapely.Polygon(outer, holes)


SQUARE = [(0, 0), (8, 0), (8, 8), (0, 8)]
TOUCHING = {
    "corner": [[(8, 8), (5, 6), (6, 5)]],
    "on edge": [[(4, 0), (5, 2), (3, 2)]],
    "two on one edge": [[(2, 0), (3, 2), (1, 2)], [(5, 0), (6, 2), (4, 2)]],
    "holes share a vertex": [[(2, 2), (4, 4), (2, 4)], [(4, 4), (6, 4), (6, 6)]],
    "hole vertex on hole edge": [[(2, 2), (6, 2), (4, 4)], [(5, 3), (7, 5), (6, 6)]],
    "three rings at a point": [[(0, 0), (3, 1), (2, 2)], [(0, 0), (2, 3), (1, 3)]],
}
TOUCHING = {name: shapely.Polygon(SQUARE, holes) for name, holes in TOUCHING.items()}
TOUCHING.update({
    # beside the hole, the exterior's reflex vertex (6, 2) keeps a reflex wedge
    "reflex corner": shapely.Polygon([(0, 0), (6, 0), (6, 2), (10, 2), (10, 8), (0, 8)],
                                     [[(6, 2), (7, 3), (6.6, 3.4)]]),
    # collinear runs through the touch points (boxy-like)
    "collinear runs": shapely.Polygon([(0, 0), (2, 0), (4, 0), (6, 0), (6, 6), (0, 6)],
                                      [[(2, 0), (2, 2), (1, 2), (1, 1)],
                                       [(4, 0), (5, 1), (5, 2), (4, 2)]]),
    "chain": chain_of_holes(6),
})


@pytest.mark.parametrize("name", sorted(TOUCHING))
@pytest.mark.parametrize("method", HOLES_OK)
def test_touching_rings(name, method):
    poly = TOUCHING[name]
    assert poly.is_valid and touching(poly)
    tri = run(poly, method)
    assert len(tri) < vertex_count(poly) + 2 * len(poly.interiors) - 2


@pytest.mark.parametrize("name", ["corner", "three rings at a point", "chain"])
@pytest.mark.parametrize("quarter", [1, 2, 3])
def test_touching_rings_turned_and_as_arrays(name, quarter):
    poly = TOUCHING[name]
    for _ in range(quarter):
        poly = shapely.transform(poly, lambda c: np.c_[-c[:, 1], c[:, 0]])
    rings = [np.asarray(r.coords) for r in [poly.exterior, *poly.interiors]]
    for method in ["earclip", "monotone", "seidel"]:
        tri = gp.triangulate(rings[0], method, holes=rings[1:])
        assert_triangulates(rings[0], tri, holes=rings[1:])


def test_touching_rings_share_the_lowest_number():
    poly = TOUCHING["holes share a vertex"]       # (4, 4) is vertex 5 and vertex 7
    for method in HOLES_OK:
        used = set(run(poly, method).ravel().tolist())
        assert 5 in used and 7 not in used


@pytest.mark.parametrize("holes, message", [
    ([[(0, 0), (4, 0), (2, 2)]], "overlap"),                       # along the exterior's edge
    ([[(0, 0), (8, 8), (2, 6)]], "disconnected"),                  # touches it twice
    ([[(2, 2), (4, 2), (4, 4)], [(4, 4), (6, 4), (6, 6)], [(4, 2), (6, 2), (6, 4)]],
     "disconnected"),                                              # a loop of three holes
    ([[(2, 2), (4, 2), (3, 4)], [(3, 2), (5, 3), (4, 4)]], "cross"),
    ([[(8, 8), (9, 9), (8, 9)]], "valid|overlap"),                 # outside, touching
    ([[(2, 2), (6, 2), (6, 6), (2, 6)], [(2, 2), (3, 4), (4, 3)]],
     "valid|overlap"),                                             # inside a hole
])
@pytest.mark.parametrize("method", HOLES_OK)
def test_touching_rings_that_do_more_than_touch(holes, message, method):
    assert not shapely.Polygon(SQUARE, holes).is_valid
    with pytest.raises(geotri.InputError, match=message):
        gp.triangulate(np.array(SQUARE, float), method, holes=holes)


@pytest.mark.parametrize("method", NO_HOLES)
def test_touching_rings_need_holes_support(method):
    with pytest.raises(geotri.InputError, match="hole"):
        gp.triangulate(TOUCHING["corner"], method)


def random_touching_polygon(rng, n, holes):
    """A random star polygon with triangle holes hanging from its vertices,
    some with a second hole hanging from the first (float coordinates)."""
    outer = random_polygon(rng, n)
    rings = []
    for v in rng.choice(n, size=min(holes, n), replace=False):
        p = outer[v]
        for _ in range(rng.integers(1, 3)):
            perp = np.array([-p[1], p[0]]) * rng.uniform(0.02, 0.06)
            q1, q2 = p * 0.85 + perp, p * 0.85 - perp
            rings.append([tuple(p), tuple(q1), tuple(q2)])
            p = q1 if rng.random() < 0.5 else q2
    return shapely.Polygon(outer, rings)


@pytest.mark.parametrize("method", HOLES_OK)
def test_random_touching_rings(method):
    rng = np.random.default_rng(11)
    done = 0
    for trial in range(100):
        poly = random_touching_polygon(rng, int(rng.integers(8, 60)), int(rng.integers(1, 5)))
        if not poly.is_valid:
            with pytest.raises(geotri.InputError):
                gp.triangulate(poly, method)
            continue
        run(poly, method)
        done += 1
    assert done >= 30


# ====================================================================== progress and cancel


@pytest.mark.parametrize("method", ALL)
def test_progress_is_reported_and_a_raising_progress_stops_the_method(method, monkeypatch, stop_at):
    """#20.2: the long methods report between bounded steps (here steps of
    2,000 inner iterations), the others at start and end; a callback that
    raises stops the work there, and the result does not depend on the steps."""
    poly = random_polygon(np.random.default_rng(3), 160)
    plain = run(poly, method)
    monkeypatch.setattr(gp, "WORK_PER_CALL", 2_000)
    every = stop_at(0)
    tri = gp.triangulate(poly, method, progress=every)
    assert_triangulates(poly, tri)
    assert np.array_equal(tri, plain)
    if method in ("optimal", "greedy", "earclip"):
        assert every.calls > 50
    else:
        assert every.calls >= 2
    k = max(every.calls // 2, 1)
    stop = stop_at(k)
    with pytest.raises(stop_at.Canceled):
        gp.triangulate(poly, method, progress=stop)
    assert stop.calls == k


def test_kernels_release_the_gil():
    """#20.2: a Python thread keeps running while a long kernel computes
    (here Klincsek's DP over all gaps of a 700-vertex polygon, in one call)."""
    import threading
    import time
    from geotri._kernels import mwt, polygon_common
    poly = gp.prepare(random_polygon(np.random.default_rng(5), 700, kind="convex"))
    nxt, prv = polygon_common.ring_links(poly.ring_start)
    valid = polygon_common.diagonal_matrix(poly.x, poly.y, nxt, prv)
    value, apex = mwt.new_tables(len(poly.x), 0)
    mwt.fill_gaps(poly.x, poly.y, valid, 0, value, apex, 2, 10)      # compiled
    ticks, running = [0], threading.Event()

    def tick():
        running.set()
        while running.is_set():
            ticks[0] += 1
            time.sleep(0.0005)

    ticker = threading.Thread(target=tick)
    ticker.start()
    running.wait()
    started, at_start = time.perf_counter(), ticks[0]
    mwt.fill_gaps(poly.x, poly.y, valid, 0, value, apex, 10, len(poly.x))
    during, seconds = ticks[0] - at_start, time.perf_counter() - started
    running.clear()
    ticker.join()
    # Held GIL: a few ticks a second get in (at the interpreter's switch
    # points around the call); released: one per ~0.5 ms, less what a busy
    # machine takes.  At least 100 a second tells the two apart.
    assert during > max(20, 100 * seconds), f"{during} ticks in {seconds:.2f} s"

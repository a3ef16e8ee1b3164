"""Tests of ``geotri.refine`` (Ruppert refinement with off-centres) and of
``geotri.triangulate(..., min_angle=, max_area=, ...)``.

Every refined mesh is ``validate()``d (exact constrained Delaunay, every input
segment a chain of constraint edges, hole seeds empty, areas against the
domain shapely builds from the input).  On top of that, independent oracles:

* angles recomputed here with numpy (``atan2`` of cross and dot products of
  the corner coordinates), not with ``Triangulation.min_angles``; areas from
  shapely (``to_shapely()``);
* a triangle reported as protected by a "small input angle" must really be
  forced by an input angle below the bound: either the endpoints of its
  shortest edge lie (shapely distance) on two different segments of the
  unrefined input that leave one vertex at such an angle (this covers the
  angle between two segments at a corner of the triangle, and the
  Miller-Pav-Walkington shells around such a vertex); or (Shewchuk's
  terminator) it lies within twice its circumradius R of one of those two
  segments and within 4 R / sin(angle) of their common vertex (the gap
  between the two segments there is at most about 4 R);
* the report is honest: every triangle listed in ``unrefined`` breaks a
  bound, and every triangle breaking one is listed;
* constraints: each input segment is tiled by output constraint edges lying
  on it (parameter intervals from 0 to 1); the union of the triangles
  equals the input domain (shapely symmetric difference); no triangle
  centroid in a hole; each triangle's region is the input polygon holding
  its centroid;
* z: exact on a plane; linear along segments (interpolated by hand);
* conforming: no Steiner point off the input segments, and (convex domain)
  no vertex strictly inside any triangle's circumcircle (brute force).

Triangle's letter A comes from the ``triangle`` package (``get_data("A")``).
"""
import math
import sys
import warnings
from types import SimpleNamespace

import numpy as np
import pytest
import shapely
import triangle as shewchuk
from hypothesis import HealthCheck, Phase, assume, given, settings
from hypothesis import strategies as st

import geotri
from geotri import InputError, RefinementWarning

REFINE_MODULE = sys.modules["geotri.refine"]
ANGLE_SLACK = 1e-7          # degrees: rounding of the angle recomputation
FAST = settings(max_examples=30, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow])


# ====================================================================== oracles


def corner_angles(tri):
    """(m, 3) angles in degrees at each corner, from the coordinates."""
    p = tri.points[tri.triangles]
    out = np.empty((len(p), 3))
    for j in range(3):
        u = p[:, (j + 1) % 3] - p[:, j]
        v = p[:, (j + 2) % 3] - p[:, j]
        cross = np.abs(u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0])
        out[:, j] = np.degrees(np.arctan2(cross, (u * v).sum(axis=1)))
    return out


def extent(tri):
    return float(np.ptp(tri.points, axis=0).max())


def input_segments(base):
    """Coordinates (k, 2, 2) of the segments of an unrefined triangulation:
    its constraint edges and its boundary edges (which refine treats as
    segments too)."""
    e = np.flatnonzero(base.halfedges < 0)
    boundary = np.stack([base._tri[e], base._tri[e - e % 3 + (e % 3 + 1) % 3]], axis=1)
    pairs = np.unique(np.sort(np.concatenate([base.segments, boundary]), axis=1), axis=0)
    return base.points[pairs]


def sharp_pairs(segments, bound):
    """(s1, s2, apex, angle in degrees) for the segments sharing an endpoint
    at an angle below bound."""
    ends = {}
    for i, (a, b) in enumerate(segments):
        ends.setdefault(tuple(a), []).append((i, b - a))
        ends.setdefault(tuple(b), []).append((i, a - b))
    pairs = []
    for apex, star in ends.items():
        for k, (i, u) in enumerate(star):
            for j, v in star[k + 1:]:
                angle = math.degrees(math.atan2(abs(u[0] * v[1] - u[1] * v[0]), u @ v))
                if angle < bound + ANGLE_SLACK:
                    pairs.append((i, j, apex, angle))
    return pairs


def is_forced(tri, t, segments, pairs, tol):
    """Whether an input angle below the bound excuses triangle t (see the
    module notes: the shell rule, or the terminator near the apex)."""
    corners = tri.points[tri.triangles[t]]
    j = int(np.argmin(corner_angles_of(corners)))
    p = shapely.Point(corners[(j + 1) % 3])
    q = shapely.Point(corners[(j + 2) % 3])
    lines = shapely.linestrings(segments)
    dp, dq = shapely.distance(p, lines), shapely.distance(q, lines)
    if any((dp[a] < tol and dq[b] < tol) or (dp[b] < tol and dq[a] < tol)
           for a, b, _, _ in pairs):
        return True
    polygon = shapely.Polygon(corners)
    r = circumradius(corners)
    to_line = shapely.distance(polygon, lines)
    return any(min(to_line[a], to_line[b]) <= 2 * r
               and shapely.distance(polygon, shapely.Point(apex))
               <= 4 * r / math.sin(math.radians(max(angle, 1e-3)))
               for a, b, apex, angle in pairs)


def circumradius(corners):
    a, b, c = (np.linalg.norm(corners[k] - corners[(k + 1) % 3]) for k in range(3))
    (ux, uy), (vx, vy) = corners[1] - corners[0], corners[2] - corners[0]
    area = abs(ux * vy - uy * vx) / 2
    return a * b * c / (4 * area)


def corner_angles_of(corners):
    out = []
    for j in range(3):
        u, v = corners[(j + 1) % 3] - corners[j], corners[(j + 2) % 3] - corners[j]
        out.append(math.atan2(abs(u[0] * v[1] - u[1] * v[0]), u @ v))
    return out


def area_bounds(tri, max_area):
    """The area bound of each triangle (inf where none)."""
    if max_area is None:
        return np.full(len(tri), np.inf)
    if isinstance(max_area, dict):
        return np.array([max_area.get(int(r), np.inf) for r in tri.region])
    if np.ndim(max_area) == 0:
        return np.full(len(tri), float(max_area))
    values = np.asarray(max_area, float)
    return np.where(tri.region >= 0, values[np.maximum(tri.region, 0)], np.inf)


def check_refined(tri, base, min_angle=None, max_area=None):
    """Validate and check the report against the mesh; return the protected set.

    Checks: validity; vertices of ``base`` kept at their indices; the
    Steiner count; numpy angles agree with ``min_angles``; every triangle
    breaking a bound is in ``unrefined`` and every one there breaks one;
    reasons; a "small input angle" triangle is forced by the input and
    breaks only the angle bound.
    """
    tri.validate()
    n = len(base.points)
    assert np.array_equal(tri.points[:n], base.points)
    assert np.array_equal(tri.source_index[:n], base.source_index)
    assert (tri.source_index[n:] == -1).all()
    assert tri.steiner_count == len(tri.points) - n
    angles = corner_angles(tri).min(axis=1)
    np.testing.assert_allclose(tri.min_angles, angles, atol=1e-5)
    areas = shapely.area(tri.to_shapely())
    np.testing.assert_allclose(areas, tri.areas, rtol=1e-9)
    bound = area_bounds(tri, max_area)
    angle_bad = (angles < min_angle - ANGLE_SLACK) if min_angle else np.zeros(len(tri), bool)
    area_bad = areas > bound * (1 + 1e-9)
    near_bound = (np.abs(angles - min_angle) <= ANGLE_SLACK if min_angle
                  else np.zeros(len(tri), bool)) | (np.abs(areas - bound) <= 1e-9 * bound)
    listed = np.zeros(len(tri), bool)
    listed[tri.unrefined] = True
    assert len(tri.unrefined_reason) == len(tri.unrefined)
    assert set(tri.unrefined_reason) <= {"small input angle", "budget", "resolution"}
    assert not (angle_bad | area_bad)[~listed].any(), "a bad triangle is not reported"
    assert ((angle_bad | area_bad | near_bound)[listed]).all(), "a good triangle is reported"
    if tri.refinement_complete:
        assert "budget" not in set(tri.unrefined_reason)
    protected = tri.unrefined[tri.unrefined_reason == "small input angle"]
    assert not area_bad[protected].any(), "an area violation is excused by an input angle"
    if len(protected):
        assert min_angle, "no angle bound, yet triangles are excused by an input angle"
        segments = input_segments(base)
        pairs = sharp_pairs(segments, min_angle)
        tol = 1e-9 * extent(base)
        unforced = [int(t) for t in protected if not is_forced(tri, t, segments, pairs, tol)]
        assert not unforced, (f"triangles {unforced[:5]} are reported as protected by a small "
                              f"input angle, but none forces them: e.g. "
                              f"{tri.points[tri.triangles[unforced[0]]].tolist()}")
    return set(protected.tolist())


def check_complete(tri, base, min_angle=None, max_area=None):
    """check_refined, plus: finished, and nothing left but forced small angles."""
    check_refined(tri, base, min_angle, max_area)
    assert tri.refinement_complete
    assert set(tri.unrefined_reason) <= {"small input angle"}


def quietly(fn, *args, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", geotri.GeotriWarning)
        return fn(*args, **kw)


def refined(base, **kw):
    """refine, asserting that a complete refinement raises no RefinementWarning."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        tri = geotri.refine(base, **kw)
    refinement = [w for w in caught if issubclass(w.category, RefinementWarning)]
    if tri.refinement_complete and (kw.get("min_angle") or 0) <= REFINE_MODULE.SAFE_ANGLE:
        assert not refinement, [str(w.message) for w in refinement]
    if not tri.refinement_complete:
        assert refinement, "an incomplete refinement must warn"
    return tri


def chain_covers(tri, a, b, tol):
    """Whether the constraint edges lying on segment a-b tile it from a to b."""
    seg = tri.segments
    line = shapely.LineString([a, b])
    ends = shapely.points(tri.points[seg.ravel()]).reshape(-1, 2)
    on = (shapely.distance(ends, line) < tol).all(axis=1)
    d = np.asarray(b, float) - a
    t = ((tri.points[seg[on]] - a) @ d) / (d @ d)          # (k, 2) parameters
    lo, hi = np.sort(t, axis=1).T
    order = np.argsort(lo)
    lo, hi = lo[order], hi[order]
    eps = tol / math.sqrt(d @ d)
    inside = (hi > eps) & (lo < 1 - eps)
    lo, hi = lo[inside], hi[inside]
    return (len(lo) > 0 and abs(lo[0]) < eps and abs(hi[-1] - 1) < eps
            and np.all(np.abs(lo[1:] - hi[:-1]) < eps))


def check_domain(tri, domain, holes=(), polygons=None):
    """Union of triangles == domain; hole interiors empty; regions by centroid."""
    union = shapely.union_all(tri.to_shapely())
    assert shapely.symmetric_difference(union, domain).area <= 1e-9 * domain.area
    centroids = shapely.centroid(tri.to_shapely())
    for hole in holes:
        assert not shapely.contains(hole, centroids).any()
    if polygons is not None:
        expected = np.full(len(tri), -1)
        for i in reversed(range(len(polygons))):     # the first containing wins
            expected[shapely.contains(polygons[i], centroids)] = i
        assert np.array_equal(tri.region, expected)


# ====================================================================== inputs


SQUARE = shapely.box(0, 0, 10, 10)
RECTANGLE = shapely.box(0, 0, 12, 1)                 # bad triangles without Steiner points
L_SHAPE = shapely.Polygon([(0, 0), (4, 0), (4, 1), (1, 1), (1, 4), (0, 4)])
HOLE = shapely.Polygon([(0, 0), (6, 0), (6, 5), (0, 5)], [[(1, 1), (1, 3), (4, 4), (5, 1)]])
FRAME = shapely.Polygon([(0, 0), (10, 0), (10, 10), (0, 10)], [[(2, 2), (2, 8), (8, 8), (8, 2)]])
ISLAND = shapely.Polygon([(4, 3), (7, 5), (3, 7)])
POLYGON_CASES = {
    "square": ([SQUARE], []),
    "rectangle": ([RECTANGLE], []),
    "L": ([L_SHAPE], []),
    "hole": ([HOLE], [shapely.Polygon(HOLE.interiors[0])]),
    "island": ([FRAME, ISLAND], []),
}


def letter_a():
    """Triangle's A: vertices, segments, hole seed; and its domain (shapely)."""
    a = shewchuk.get_data("A")
    faces = shapely.get_parts(shapely.polygonize(shapely.linestrings(
        a["vertices"][a["segments"]])))
    hole = shapely.Point(a["holes"][0])
    domain = shapely.union_all([f for f in faces if not f.contains(hole)])
    return a, domain


def triangulate_a(**kw):
    a, _ = letter_a()
    return geotri.triangulate(a["vertices"], a["segments"], holes=a["holes"],
                              exterior="remove", **kw)


def box_pslg(extra_vertices, extra_segments, half=2.0):
    """A square [-half, half]^2 of segments plus more vertices and segments."""
    box = [[-half, -half], [half, -half], [half, half], [-half, half]]
    vertices = np.array(box + list(extra_vertices), float)
    segments = [[0, 1], [1, 2], [2, 3], [3, 0]] + [[i + 4, j + 4] for i, j in extra_segments]
    return vertices, np.array(segments)


def one_degree():
    t = math.radians(1)
    return box_pslg([[0, 0], [1, 0], [math.cos(t), math.sin(t)]], [[0, 1], [0, 2]])


def fan(count=40):
    angle = np.linspace(0, 2 * math.pi, count, endpoint=False)
    radius = np.where(np.arange(count) % 2, 1.0, 0.6)
    tips = np.column_stack([radius * np.cos(angle), radius * np.sin(angle)])
    return box_pslg([[0, 0]] + tips.tolist(), [[0, i + 1] for i in range(count)])


NEAR_RING = shapely.Polygon([(0, 0), (1, 0), (1, 1), (0.5 + 1e-9, 0.5), (0.5, 0.5), (0, 1)])
NEAR_POINTS = box_pslg([[0.1, 0.2], [0.1 + 1e-9, 0.2]], [], half=0.5)
TINY_HOLE_RING = [(5000, 5000), (5000, 5000 + 1e-6), (5000 + 1e-6, 5000 + 1e-6),
                  (5000 + 1e-6, 5000)]
TINY_HOLE = shapely.Polygon([(0, 0), (1e4, 0), (1e4, 1e4), (0, 1e4)], [TINY_HOLE_RING])


def nasty(name):
    """(unrefined triangulation, domain, holes) of the termination cases."""
    if name == "near_ring":
        return geotri.triangulate(NEAR_RING), NEAR_RING, []
    if name == "tiny_hole":
        return geotri.triangulate(TINY_HOLE), TINY_HOLE, [shapely.Polygon(TINY_HOLE_RING)]
    vertices, segments = {"one_degree": one_degree, "fan": fan,
                          "near_points": lambda: NEAR_POINTS}[name]()
    return (geotri.triangulate(vertices, segments, exterior="keep"),
            shapely.convex_hull(shapely.multipoints(vertices)), [])


@st.composite
def star_polygons(draw, blunt=False):
    """Star-shaped polygons around the origin: sorted angles (whole degrees),
    random radii (multiples of 0.01); ``blunt``: near-regular, every
    interior angle at least 60 degrees."""
    n = draw(st.integers(5, 14))
    if blunt:
        step = 360 / n
        degrees = [round(k * step + draw(st.floats(-0.25, 0.25)) * step) for k in range(n)]
        radii = draw(st.lists(st.integers(75, 100), min_size=n, max_size=n))
    else:
        degrees = sorted(draw(st.lists(st.integers(0, 359), min_size=n, max_size=n,
                                       unique=True)))
        radii = draw(st.lists(st.integers(20, 100), min_size=n, max_size=n))
    angle = np.radians(degrees)
    radius = np.array(radii) / 100
    poly = shapely.Polygon(np.column_stack([radius * np.cos(angle), radius * np.sin(angle)]))
    assume(poly.is_valid and len(set(degrees)) == n)
    if blunt:
        assume(interior_angles(poly).min() >= 60)
    return poly


def interior_angles(poly):
    c = np.asarray(poly.exterior.coords)[:-1]
    u, v = np.roll(c, 1, axis=0) - c, np.roll(c, -1, axis=0) - c
    inner = np.degrees(np.arctan2(u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0], (u * v).sum(1)))
    return np.where(poly.exterior.is_ccw, -inner, inner) % 360


# ====================================================================== bounds met


@pytest.mark.parametrize("min_angle", [20, 25, 30])
@pytest.mark.parametrize("case", sorted(POLYGON_CASES))
def test_min_angle_met_on_polygons(case, min_angle):
    polygons, holes = POLYGON_CASES[case]
    base = geotri.triangulate(polygons)
    tri = refined(base, min_angle=min_angle)
    check_complete(tri, base, min_angle)
    assert not tri.unrefined.size        # no input angle below 45 degrees here
    domain = shapely.union_all(polygons)
    check_domain(tri, domain, holes, polygons)
    for a, b in input_segments(base):
        assert chain_covers(tri, a, b, 1e-9 * extent(base))


def test_rectangle_needs_steiner_points():
    # the test above is not vacuous: the CDT of a 12 x 1 rectangle is bad
    base = geotri.triangulate([RECTANGLE])
    assert corner_angles(base).min() < 20
    assert refined(base, min_angle=20).steiner_count > 0


@pytest.mark.parametrize("max_area", [0.5, 0.05])
@pytest.mark.parametrize("case", sorted(POLYGON_CASES))
def test_max_area_met_on_polygons(case, max_area):
    polygons, holes = POLYGON_CASES[case]
    base = geotri.triangulate(polygons)
    tri = refined(base, max_area=max_area)
    check_complete(tri, base, max_area=max_area)
    assert not tri.unrefined.size
    assert len(tri) >= shapely.union_all(polygons).area / max_area
    check_domain(tri, shapely.union_all(polygons), holes, polygons)


@pytest.mark.parametrize("min_angle", [20, 25, 30, 33])
def test_letter_a(min_angle):
    base = triangulate_a()
    tri = refined(base, min_angle=min_angle, max_area=0.05)
    check_complete(tri, base, min_angle, 0.05)
    _, domain = letter_a()
    check_domain(tri, domain)
    a, _ = letter_a()
    tol = 1e-9 * extent(base)
    for s in a["segments"]:
        assert chain_covers(tri, *a["vertices"][s], tol)
    # the same through triangulate
    again = triangulate_a(min_angle=min_angle, max_area=0.05)
    assert np.array_equal(again.points, tri.points)
    assert np.array_equal(again.triangles, tri.triangles)


def test_letter_a_vertex_count_close_to_triangle():
    a, _ = letter_a()
    theirs = len(shewchuk.triangulate(a, "pq30")["vertices"])
    ours = len(refined(triangulate_a(), min_angle=30).points)
    assert ours <= 1.5 * theirs


@FAST
@given(star_polygons(blunt=True), st.sampled_from([20, 25, 30, 33]),
       st.sampled_from([None, 0.02]))
def test_random_blunt_polygons_meet_the_bound_everywhere(poly, min_angle, max_area):
    # no input angle below 60 degrees: nothing may be excused
    base = geotri.triangulate(poly)
    tri = refined(base, min_angle=min_angle, max_area=max_area)
    check_complete(tri, base, min_angle, max_area)
    assert tri.unrefined.size == 0
    check_domain(tri, poly, polygons=[poly])


@settings(FAST, phases=[Phase.explicit, Phase.generate])      # no shrinking while it fails
@given(star_polygons(), st.sampled_from([20, 25, 30]), st.sampled_from([None, 0.02]))
def test_random_star_polygons(poly, min_angle, max_area):
    base = geotri.triangulate(poly)
    tri = refined(base, min_angle=min_angle, max_area=max_area)
    check_complete(tri, base, min_angle, max_area)
    check_domain(tri, poly, polygons=[poly])


def test_refine_a_refined_mesh():
    first = refined(triangulate_a(), min_angle=20)
    second = refined(first, min_angle=30, max_area=0.05)
    check_complete(second, first, 30, 0.05)
    _, domain = letter_a()
    check_domain(second, domain)


def test_refine_delaunay_result():
    rng = np.random.default_rng(7)
    points = rng.random((40, 2)) * [30, 10]
    base = geotri.delaunay(points)
    assert corner_angles(base).min() < 10
    tri = refined(base, min_angle=30, max_area=2.0)
    check_complete(tri, base, 30, 2.0)
    check_domain(tri, shapely.convex_hull(shapely.multipoints(points)))
    assert (tri.region == -1).all()


# ====================================================================== regions


TWO = [shapely.box(0, 0, 4, 4), shapely.box(4, 0, 6, 4)]    # sharing the edge x = 4


@pytest.mark.parametrize("max_area", [{0: 0.1, 1: 0.5}, [0.1, 0.5], np.array([0.1, 0.5])])
def test_area_bound_per_region(max_area):
    base = geotri.triangulate(TWO)
    tri = refined(base, max_area=max_area)
    check_complete(tri, base, max_area=max_area)
    check_domain(tri, shapely.union_all(TWO), polygons=TWO)
    areas = tri.areas
    assert areas[tri.region == 0].max() <= 0.1
    assert areas[tri.region == 1].max() <= 0.5
    assert areas[tri.region == 1].max() > 0.1       # region 1 is not held to 0.1


def test_region_without_bound_is_unconstrained():
    far = [shapely.box(0, 0, 4, 4), shapely.box(10, 0, 12, 2)]
    base = geotri.triangulate(far)
    tri = refined(base, max_area={0: 0.1})
    check_complete(tri, base, max_area={0: 0.1})
    check_domain(tri, shapely.union_all(far), polygons=far)
    assert tri.areas[tri.region == 0].max() <= 0.1
    assert (tri.region == 1).sum() == 2              # its two triangles, untouched
    assert np.isclose(tri.areas[tri.region == 1], 2.0).all()


def test_area_bound_on_region_minus_one():
    # exterior="keep": the hull outside the polygons is region -1
    polys = [shapely.box(0, 0, 2, 2), shapely.Polygon([(5, 0), (6, 3), (4, 3)])]
    base = geotri.triangulate(polys, exterior="keep")
    assert (base.region == -1).any()
    tri = refined(base, max_area={-1: 0.2})
    check_complete(tri, base, max_area={-1: 0.2})
    check_domain(tri, shapely.convex_hull(shapely.union_all(polys)), polygons=polys)
    assert tri.areas[tri.region == -1].max() <= 0.2
    assert tri.areas[tri.region >= 0].max() > 0.2


# ====================================================================== nasty cases


NASTY = ["one_degree", "fan", "near_ring", "near_points", "tiny_hole"]
NASTY_PARAMS = list(NASTY)


@pytest.mark.parametrize("min_angle", [20, 30, 33])
@pytest.mark.parametrize("name", NASTY_PARAMS)
def test_nasty_cases_terminate_honestly(name, min_angle):
    base, domain, holes = nasty(name)
    tri = refined(base, min_angle=min_angle)
    check_refined(tri, base, min_angle)
    check_domain(tri, domain, holes)
    if min_angle <= 30:
        assert tri.refinement_complete
    if not tri.refinement_complete:
        assert "budget" in set(tri.unrefined_reason)


@pytest.mark.parametrize("name", ["one_degree", "fan"])
def test_small_input_angles_are_protected_not_refined_forever(name):
    base, _, _ = nasty(name)
    tri = refined(base, min_angle=30)
    protected = check_refined(tri, base, 30)
    assert tri.refinement_complete and protected
    # the protected triangles crowd around the apex at the origin
    corners = tri.points[tri.triangles[sorted(protected)]]
    assert np.hypot(*corners.mean(axis=1).T).max() < 1.0


@pytest.mark.parametrize("name", NASTY_PARAMS)
def test_min_angle_40_warns_and_stops_at_budget(name):
    base, domain, holes = nasty(name)
    with pytest.warns(RefinementWarning):
        tri = geotri.refine(base, min_angle=40, max_steiner=1500)
    check_refined(tri, base, 40)
    assert tri.steiner_count <= 1500
    if not tri.refinement_complete:
        assert tri.steiner_count == 1500
        assert "budget" in set(tri.unrefined_reason)
    check_domain(tri, domain, holes)


def test_crossing_segments_at_a_small_angle():
    # the CDT's crossing vertex is where four segments meet at 10 degrees
    t = math.radians(10)
    vertices, segments = box_pslg([[-1.5, 0], [1.5, 0], [-1.5 * math.cos(t), -1.5 * math.sin(t)],
                                   [1.5 * math.cos(t), 1.5 * math.sin(t)]], [[0, 1], [2, 3]])
    base = geotri.triangulate(vertices, segments, exterior="keep")
    assert (base.source_index < 0).sum() == 1
    tri = refined(base, min_angle=30, max_area=0.1)
    check_complete(tri, base, 30, 0.1)
    assert tri.unrefined.size > 0                    # the four sharp corners' neighbours
    check_domain(tri, shapely.box(-2, -2, 2, 2))
    for i, j in segments:
        assert chain_covers(tri, vertices[i], vertices[j], 1e-9 * extent(base))


CORNERS = [shapely.box(0, 0, 1, 1), shapely.box(1, 1, 3, 2)]        # touching corners
RIM_HOLE = [shapely.Polygon([(0, 0), (4, 0), (4, 4), (0, 4)],
                            [[(0, 2), (1, 1), (2, 2), (1, 3)]])]      # a hole touching the rim


@pytest.mark.parametrize("polygons, max_area", [
    (CORNERS, None), (CORNERS, 0.05), (RIM_HOLE, None),
    pytest.param(RIM_HOLE, 0.05)])
def test_pinch_vertices(polygons, max_area):
    base = geotri.triangulate(polygons)
    tri = refined(base, min_angle=30, max_area=max_area)
    check_complete(tri, base, 30, max_area)
    check_domain(tri, shapely.union_all(polygons), polygons=polygons)


PENTAGON = shapely.Polygon([(1, 0), (0.998, 0.062), (0.071, 0.997), (-0.416, 0.909),
                           (-0.654, -0.757)])     # smallest input angle 57 degrees


def triangle_min_angle(poly, min_angle):
    """Smallest angle of Shewchuk's Triangle's 'pq' mesh of a simple polygon."""
    c = np.asarray(poly.exterior.coords)[:-1]
    mesh = shewchuk.triangulate({"vertices": c, "segments": [[i, (i + 1) % len(c)]
                                                            for i in range(len(c))]},
                                f"pq{min_angle}")
    return corner_angles(SimpleNamespace(points=mesh["vertices"],
                                         triangles=mesh["triangles"])).min()


NEAR_EDGE = shapely.Polygon([(0, 0), (1, 0), (1, 1), (0.5 + 1e-9, 1), (0.5, 1), (0, 1)])


@pytest.mark.parametrize("poly, min_angle", [
    pytest.param(NEAR_EDGE, 20, id="near_edge-20"),  # 90, 180 degrees
    pytest.param(NEAR_EDGE, 25, id="near_edge-25"),
    pytest.param(NEAR_EDGE, 30, id="near_edge-30"),
    pytest.param(PENTAGON, 20, id="pentagon-20"),
    pytest.param(PENTAGON, 30, id="pentagon-30"),
    pytest.param(NEAR_RING, 20, id="near_ring-20"),
    pytest.param(NEAR_RING, 30, id="near_ring-30"),
])
def test_no_excuse_without_a_small_input_angle(poly, min_angle):
    # no input angle below 44 degrees, and Triangle meets the bound here
    assert interior_angles(poly).min() > 44
    assert triangle_min_angle(poly, min_angle) >= min_angle
    base = geotri.triangulate(poly)
    tri = refined(base, min_angle=min_angle)
    check_complete(tri, base, min_angle)
    assert corner_angles(tri).min() >= min_angle - ANGLE_SLACK


@pytest.mark.parametrize("name", ["one_degree", "fan"])
def test_area_bound_met_next_to_small_input_angles(name):
    base, _, _ = nasty(name)
    tri = refined(base, min_angle=20, max_area=0.01)
    check_complete(tri, base, 20, 0.01)
    assert tri.areas.max() <= 0.01 * (1 + 1e-9)


# ====================================================================== budget


def test_budget_is_a_hard_stop():
    base = triangulate_a()
    with pytest.warns(RefinementWarning, match="budget"):
        tri = geotri.refine(base, min_angle=30, max_steiner=10)
    check_refined(tri, base, 30)
    assert tri.steiner_count <= 10
    assert len(tri.points) == len(base.points) + tri.steiner_count
    assert tri.refinement_complete is False
    assert "budget" in set(tri.unrefined_reason)


def test_budget_zero_changes_nothing():
    base = triangulate_a()
    with pytest.warns(RefinementWarning):
        tri = geotri.refine(base, min_angle=30, max_steiner=0)
    check_refined(tri, base, 30)
    assert tri.steiner_count == 0 and not tri.refinement_complete
    assert np.array_equal(tri.triangles, base.triangles)


def test_budget_exactly_enough_is_complete():
    base = geotri.triangulate([RECTANGLE])
    needed = refined(base, min_angle=30).steiner_count
    with warnings.catch_warnings():
        warnings.simplefilter("error", RefinementWarning)
        tri = geotri.refine(base, min_angle=30, max_steiner=needed)
    assert tri.refinement_complete


def test_budget_zero_on_good_mesh_is_complete():
    base = geotri.triangulate([SQUARE])          # two right isosceles triangles
    with warnings.catch_warnings():
        warnings.simplefilter("error", RefinementWarning)
        tri = geotri.refine(base, min_angle=30, max_steiner=0)
    assert tri.refinement_complete and tri.steiner_count == 0


# A child process under ``ulimit -v``: its budget must follow the room left.
LIMITED_MEMORY_CHILD = """
import resource, sys, warnings
import shapely, geotri
geotri.triangulate(shapely.box(0, 0, 1, 1), max_area=0.01).validate()   # compiled, loaded
with open("/proc/self/status") as f:
    used = next(int(l.split()[1]) * 1024 for l in f if l.startswith("VmSize:"))
room = int(sys.argv[1])
resource.setrlimit(resource.RLIMIT_AS, (used + room, resource.RLIM_INFINITY))
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    mesh = geotri.triangulate(shapely.box(0, 0, 1, 1), max_area=1e-10)
mesh.validate()
print(mesh.refinement_complete, mesh.steiner_count, len(mesh.unrefined),
      [str(w.message) for w in caught if issubclass(w.category, geotri.RefinementWarning)])
"""


def test_default_budget_stops_where_memory_ends():
    """#14.9: max_area 1e-10 on a unit square asks for 4e10 points; the
    default budget must stop at what the memory left holds (here under a
    ulimit of 300 MB more than in use), with the warning, not MemoryError."""
    import subprocess
    from pathlib import Path
    room = 300_000_000
    run = subprocess.run([sys.executable, "-c", LIMITED_MEMORY_CHILD, str(room)],
                         capture_output=True, text=True, timeout=600,
                         cwd=Path(__file__).resolve().parents[1])
    assert run.returncode == 0, run.stderr[-2000:]
    complete, added, unrefined, messages = run.stdout.split(" ", 3)
    assert complete == "False" and int(unrefined) > 0
    # Half of the room, at the documented peak bytes per vertex.
    expected = room // 2 // REFINE_MODULE._peak_bytes_per_vertex()
    assert 0.5 * expected < int(added) <= expected
    assert "stopped at the Steiner budget" in messages


def test_max_steiner_beyond_memory_is_refused_before_allocating():
    with pytest.raises(InputError, match=r"max_steiner 10,000,000,000,000 .* about "
                                         r"4,000,000,[0-9,]+ vertices, .* [0-9.]+ [TP]B of memory"):
        geotri.triangulate(shapely.box(0, 0, 1, 1), max_area=1e-12,
                           max_steiner=10 ** 13)


def test_max_steiner_beyond_memory_is_fine_when_the_mesh_needs_little():
    """A large max_steiner is a limit, not a request: a mesh needing little runs."""
    with warnings.catch_warnings():
        warnings.simplefilter("error", RefinementWarning)
        mesh = geotri.triangulate(SQUARE, max_area=1.0, max_steiner=10 ** 13)
    mesh.validate()
    assert mesh.refinement_complete and mesh.areas.max() <= 1.0


def test_peak_memory_estimate_counts_every_kernel_array():
    """bytes_per_capacity is what _State really allocates per vertex of capacity."""
    base = geotri.triangulate(shapely.Point(0, 0).buffer(10, 2000))
    base.validate()
    state = REFINE_MODULE._State(base)
    arrays = [v for v in vars(state).values() if isinstance(v, np.ndarray)]
    per_vertex = sum(a.nbytes for a in arrays) / len(state.x)
    assert per_vertex == pytest.approx(REFINE_MODULE._State.bytes_per_capacity(), rel=0.01)


# ====================================================================== z


def plane(xy):
    return 2 * xy[:, 0] - 3 * xy[:, 1] + 5


def z_pslg(z_of, crossing=False):
    """A [0, 20]^2 square of segments, four disjoint segments inside, six free
    vertices (and with ``crossing``, two more segments crossing each other);
    z from z_of(xy)."""
    rng = np.random.default_rng(11)
    ends = [[2, 2], [8, 3], [3, 6], [7, 8.5], [12, 4], [18, 5], [14, 12], [16, 18]]
    inner_segments = [[0, 1], [2, 3], [4, 5], [6, 7]]
    if crossing:
        ends += [[4, 11], [11, 15], [5, 16], [9, 10]]     # at 86 degrees
        inner_segments += [[8, 9], [10, 11]]
    free = (rng.random((6, 2)) * 16 + 2).tolist()
    inner = np.array(ends + free) - 10
    vertices, segments = box_pslg(inner, inner_segments, half=10)
    vertices = vertices + 10
    return np.column_stack([vertices, z_of(vertices)]), segments


def test_z_exact_on_a_plane():
    vertices, segments = z_pslg(plane, crossing=True)
    base = quietly(geotri.triangulate, vertices, segments, exterior="keep")
    assert (base.source_index < 0).sum() == 1       # the crossing
    tri = refined(base, min_angle=30, max_area=1.0)
    check_complete(tri, base, 30, 1.0)
    assert tri.steiner_count > 100
    expected = plane(tri.points)
    assert np.abs(tri.z - expected).max() <= 1e-9 * np.abs(expected).max()
    kept = tri.source_index >= 0
    assert np.array_equal(tri.z[kept], vertices[tri.source_index[kept], 2])


def test_z_linear_along_segments():
    rng = np.random.default_rng(5)
    vertices, segments = z_pslg(lambda v: rng.normal(0, 100, len(v)))
    # no crossings: a crossing vertex takes z from one of its two segments
    lines = shapely.linestrings(vertices[segments][:, :, :2])
    assert not any(shapely.crosses(a, b) for a in lines for b in lines)
    base = geotri.triangulate(vertices, segments, exterior="keep")
    tri = refined(base, min_angle=30, max_area=2.0)
    check_complete(tri, base, 30, 2.0)
    kept = tri.source_index >= 0
    assert np.array_equal(tri.z[kept], vertices[tri.source_index[kept], 2])
    steiner = np.flatnonzero(~kept)
    tol = 1e-9 * extent(tri)
    scale = np.abs(vertices[:, 2]).max()
    on_some = np.zeros(len(tri.points), bool)
    for (i, j), line in zip(segments, lines):
        on = steiner[shapely.distance(shapely.points(tri.points[steiner]), line) < tol]
        a, b = vertices[i], vertices[j]
        t = ((tri.points[on] - a[:2]) @ (b[:2] - a[:2])) / ((b[:2] - a[:2]) @ (b[:2] - a[:2]))
        assert np.abs(tri.z[on] - (a[2] + t * (b[2] - a[2]))).max(initial=0) <= 1e-9 * scale
        on_some[on] = True
    assert on_some.sum() > 10
    interior = steiner[~on_some[steiner]]
    assert len(interior) > 10
    lo, hi = vertices[:, 2].min(), vertices[:, 2].max()
    assert ((tri.z[interior] >= lo - 1e-9 * scale) & (tri.z[interior] <= hi + 1e-9 * scale)).all()


# ====================================================================== conforming


def vertices_in_circumcircles(tri):
    """(triangle, vertex) pairs with the vertex strictly inside the circumcircle
    (brute force, relative tolerance 1e-9)."""
    p = tri.points[tri.triangles]
    a, b, c = p[:, 0], p[:, 1], p[:, 2]
    d = 2 * (a[:, 0] * (b[:, 1] - c[:, 1]) + b[:, 0] * (c[:, 1] - a[:, 1])
             + c[:, 0] * (a[:, 1] - b[:, 1]))
    sa, sb, sc = (a ** 2).sum(1), (b ** 2).sum(1), (c ** 2).sum(1)
    ux = (sa * (b[:, 1] - c[:, 1]) + sb * (c[:, 1] - a[:, 1]) + sc * (a[:, 1] - b[:, 1])) / d
    uy = (sa * (c[:, 0] - b[:, 0]) + sb * (a[:, 0] - c[:, 0]) + sc * (b[:, 0] - a[:, 0])) / d
    r2 = (a[:, 0] - ux) ** 2 + (a[:, 1] - uy) ** 2
    x, y = tri.points[None, :, 0], tri.points[None, :, 1]
    dist2 = (x - ux[:, None]) ** 2 + (y - uy[:, None]) ** 2
    return np.argwhere(dist2 < r2[:, None] * (1 - 1e-9))


def conforming_case():
    """A square with random points and long segments among them (its CDT is
    far from Delaunay)."""
    rng = np.random.default_rng(3)
    inner = (rng.random((50, 2)) * 3.6 - 1.8).tolist()
    ends = [[-1.9, 0.1], [1.9, 0.3], [0.1, -1.9], [0.2, 1.9], [-1.5, -1.5], [1.6, 1.2]]
    vertices, segments = box_pslg(inner + ends, [[50, 51], [52, 53], [54, 55]])
    return vertices, segments


def test_conforming_is_delaunay_without_interior_points():
    vertices, segments = conforming_case()
    base = geotri.triangulate(vertices, segments, exterior="keep")
    assert len(vertices_in_circumcircles(base)) > 0
    tri = refined(base, conforming=True)
    check_complete(tri, base)
    assert tri.steiner_count > 0
    assert len(vertices_in_circumcircles(tri)) == 0
    lines = shapely.linestrings(input_segments(base))
    steiner = shapely.points(tri.points[tri.source_index < 0])
    tol = 1e-9 * extent(base)
    near = shapely.distance(steiner[:, None], lines[None, :]).min(axis=1)
    assert (near < tol).all(), "a Steiner point off every segment"
    for a, b in input_segments(base):
        assert chain_covers(tri, a, b, tol)
    again = geotri.triangulate(vertices, segments, exterior="keep", conforming=True)
    assert np.array_equal(again.points, tri.points)
    assert np.array_equal(again.triangles, tri.triangles)


def test_conforming_with_min_angle():
    vertices, segments = conforming_case()
    base = geotri.triangulate(vertices, segments, exterior="keep")
    tri = refined(base, conforming=True, min_angle=25)
    check_complete(tri, base, 25)
    assert len(vertices_in_circumcircles(tri)) == 0


def points_in(poly, count, seed):
    rng = np.random.default_rng(seed)
    lo, hi = np.array(poly.bounds[:2]), np.array(poly.bounds[2:])
    p = shapely.points(lo + rng.random((4 * count, 2)) * (hi - lo))
    return shapely.multipoints(p[shapely.contains(poly, p)][:count])


L_BOXES = [shapely.box(0, 0, 4, 1), shapely.box(0, 1, 1, 4)]
CONFORMING_NON_CONVEX = {     # (each CDT is not Delaunay within its domain)
    "two_boxes_L": L_BOXES + [points_in(shapely.union_all(L_BOXES), 30, 1),
                              shapely.LineString([(0.1, 3.9), (0.3, 0.2), (3.9, 0.8)])],
    "hole_and_line": [HOLE, shapely.LineString([(0.2, 4.8), (5.5, 3.5), (0.5, 0.5)]),
                      points_in(HOLE, 30, 2)],
    "island": [FRAME, ISLAND, shapely.LineString([(1, 1), (9, 9.5)]),
               points_in(shapely.union_all([FRAME, ISLAND]), 40, 3)],
}


@pytest.mark.parametrize("case", sorted(CONFORMING_NON_CONVEX))
def test_conforming_non_convex(case):
    # Across a hole or a concavity a vertex may lie in a circumcircle (so does
    # Triangle's -pD); but none seen from the triangle through the domain,
    # interior constraints ignored.
    geometries = CONFORMING_NON_CONVEX[case]
    base = quietly(geotri.triangulate, geometries)
    tri = refined(base, conforming=True)
    check_complete(tri, base)
    assert tri.steiner_count > 0
    steiner = shapely.points(tri.points[tri.source_index < 0])
    lines = shapely.linestrings(input_segments(base))
    tol = 1e-9 * extent(base)
    assert (shapely.distance(steiner[:, None], lines[None, :]).min(axis=1) < tol).all()
    domain = shapely.union_all([g for g in geometries if g.geom_type == "Polygon"]).buffer(tol)
    for t, v in visible_in_circumcircles(tri, domain):
        raise AssertionError(f"vertex {v} in the circumcircle of triangle {t}")
    assert visible_in_circumcircles(base, domain), "the CDT was Delaunay already"


def visible_in_circumcircles(tri, domain):
    """(triangle, vertex) pairs: the vertex strictly inside the circumcircle,
    and the segment from the triangle's centroid to it inside the domain."""
    centroids = tri.points[tri.triangles].mean(axis=1)
    return [(t, v) for t, v in vertices_in_circumcircles(tri)
            if domain.contains(shapely.LineString([centroids[t], tri.points[v]]))]


# ====================================================================== API


def test_input_not_modified():
    base = quietly(geotri.triangulate, *z_pslg(plane), exterior="keep")
    names = ["points", "z", "_tri", "halfedges", "source_index", "vertex_of_input", "_fixed",
             "edge_segment", "region"]
    before = {k: getattr(base, k).copy() for k in names}
    geotri.refine(base, min_angle=30, max_area=0.5)
    for k in names:
        assert np.array_equal(getattr(base, k), before[k]), k
    assert base.steiner_count == 0 and base.refinement_complete
    base.validate()


def test_progress(monkeypatch):
    monkeypatch.setattr(REFINE_MODULE, "STEPS", 50)
    calls = []
    base = geotri.triangulate([SQUARE])
    tri = geotri.refine(base, max_area=0.05, progress=lambda f, msg: calls.append((f, msg)))
    check_complete(tri, base, max_area=0.05)
    assert len(calls) >= 20
    fractions = [f for f, _ in calls]
    assert all(0.0 <= f <= 1.0 for f in fractions)
    assert fractions == sorted(fractions)
    assert all(isinstance(msg, str) for _, msg in calls)


@pytest.mark.parametrize("kw", [
    {"min_angle": 0}, {"min_angle": 60}, {"min_angle": -5}, {"min_angle": "x"},
    {"min_angle": float("nan")}, {"max_area": 0}, {"max_area": -1},
    {"max_area": {5: 1.0}}, {"max_area": {0: -1.0}}, {"max_area": [1.0, 0.0]},
    {"min_angle": 20, "max_steiner": -1}, {"min_angle": 20, "max_steiner": 2.5},
    {},
])
def test_input_errors(kw):
    base = geotri.triangulate(TWO)
    with pytest.raises(InputError):
        geotri.refine(base, **kw)


def test_max_area_string_is_an_input_error():
    with pytest.raises(InputError):
        geotri.refine(geotri.triangulate(TWO), max_area="x")


@pytest.mark.parametrize("thing", [SQUARE, np.zeros((3, 2)), None])
def test_refine_needs_a_triangulation(thing):
    with pytest.raises(InputError):
        geotri.refine(thing, min_angle=20)


def test_triangulate_errors_too():
    with pytest.raises(InputError):
        geotri.triangulate([SQUARE], min_angle=70)


def test_a_mesh_beyond_the_kernel_indices_is_a_clear_error():
    # The kernel numbers vertices, half-edges and queue entries in int32.
    REFINE_MODULE._require_index_room(350_000_000)          # 2.1e9 half-edges: fits
    with pytest.raises(geotri.GeotriError, match="int32 indices"):
        REFINE_MODULE._require_index_room(360_000_000)

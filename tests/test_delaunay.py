"""Tests of ``geotri.delaunay`` and of ``Triangulation.validate``.

Every triangulation built here is checked with ``validate()`` AND with
checks that do not use geotri's own code: the oracles below work on the
float64 inputs converted exactly to Python integers (every float64 is an
integer times a power of two), so hull membership, orientation and the
empty-circumcircle property are decided exactly and independently of
geotri's predicates.  ``scipy.spatial.Delaunay`` is used only as a reference
on inputs in general position, where the Delaunay triangulation is unique.
"""
import json
import math
from fractions import Fraction
import re
import warnings
from pathlib import Path

import numpy as np
import pytest
import scipy.spatial
import shapely
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import geotri

DATA = Path(__file__).parent / "data"
DELAUNATOR = DATA / "delaunator"
REGRESSIONS = DATA / "regressions"

GIS_OFFSET = (5.0e5, 6.7e6)  # a projected CRS (UTM-like), metres

FAST = settings(max_examples=40, deadline=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


# ====================================================================== oracles


def exact_ints(xy, with_scale=False):
    """The coordinates as Python ints, all scaled by one power of two (exact).

    Returns (X, Y) as numpy arrays: int64 when small enough for the exact
    incircle determinant to fit in int64, otherwise dtype object; with
    ``with_scale`` also the scale (X == x * scale - constant).
    """
    xy = np.asarray(xy, dtype=np.float64)
    ratios = [v.as_integer_ratio() for v in xy.ravel().tolist()]
    den = max((d for _, d in ratios), default=1)
    vals = [num * (den // d) for num, d in ratios]
    if vals:
        lo = min(vals)
        span = max(vals) - lo
    else:
        lo = span = 0
    # Translation by an integer is exact and changes no predicate.
    vals = [v - lo for v in vals]
    dtype = np.int64 if span < 2 ** 12 else object
    arr = np.array(vals, dtype=dtype).reshape(xy.shape) if vals else np.zeros(xy.shape, np.int64)
    if with_scale:
        return arr[:, 0], arr[:, 1], den
    return arr[:, 0], arr[:, 1]


def orient_exact(ax, ay, bx, by, cx, cy):
    """Sign of the orientation determinant (vectorised, exact on ints)."""
    d = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
    return np.asarray(d > 0, dtype=np.int64) - np.asarray(d < 0, dtype=np.int64)


def incircle_exact(ax, ay, bx, by, cx, cy, dx, dy):
    """Sign of incircle(a, b, c, d): > 0 if d inside circle of CCW a, b, c."""
    adx, ady = ax - dx, ay - dy
    bdx, bdy = bx - dx, by - dy
    cdx, cdy = cx - dx, cy - dy
    d = ((adx * adx + ady * ady) * (bdx * cdy - bdy * cdx)
         + (bdx * bdx + bdy * bdy) * (cdx * ady - cdy * adx)
         + (cdx * cdx + cdy * cdy) * (adx * bdy - ady * bdx))
    return np.asarray(d > 0, dtype=np.int64) - np.asarray(d < 0, dtype=np.int64)


class Hull:
    """Exact convex-hull facts about a point set (independent of geotri)."""

    def __init__(self, xy):
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        self.distinct = len({(float(a), float(b)) for a, b in xy.tolist()})
        X, Y, scale = exact_ints(xy, with_scale=True)
        pts = sorted({(int(a), int(b)) for a, b in zip(X.tolist(), Y.tolist())})
        self.degenerate = True
        self.h = 0
        if len(pts) < 3:
            return
        # Andrew's monotone chain, strict (collinear points dropped).
        def half(seq):
            out = []
            for p in seq:
                while len(out) >= 2:
                    (ox, oy), (ax, ay) = out[-2], out[-1]
                    if (ax - ox) * (p[1] - oy) - (ay - oy) * (p[0] - ox) > 0:
                        break
                    out.pop()
                out.append(p)
            return out
        lower, upper = half(pts), half(pts[::-1])
        corners = lower[:-1] + upper[:-1]
        if len(corners) < 3:
            return  # all collinear
        self.degenerate = False
        self.corners = corners
        PX = np.array([p[0] for p in pts], dtype=object)
        PY = np.array([p[1] for p in pts], dtype=object)
        on = np.zeros(len(pts), bool)
        for (ax, ay), (bx, by) in zip(corners, corners[1:] + corners[:1]):
            # Points on the supporting line of a hull edge lie on the edge.
            on |= ((bx - ax) * (PY - ay) - (by - ay) * (PX - ax)) == 0
        self.h = int(on.sum())  # vertices on the hull boundary
        area2 = sum(ax * by - ay * bx
                    for (ax, ay), (bx, by) in zip(corners, corners[1:] + corners[:1]))
        self.area = Fraction(area2, 2 * scale * scale)  # exact hull area


def exact_area_sum(points, triangles):
    """The exact sum of the (signed) triangle areas, as a Fraction."""
    X, Y, scale = exact_ints(points, with_scale=True)
    X, Y = X.astype(object), Y.astype(object)
    a, b, c = triangles[:, 0], triangles[:, 1], triangles[:, 2]
    area2 = ((X[b] - X[a]) * (Y[c] - Y[a]) - (Y[b] - Y[a]) * (X[c] - X[a])).sum()
    return Fraction(int(area2), 2 * scale * scale)


def tri_area_sum(points, triangles):
    p = points - points[0]
    a, b, c = p[triangles[:, 0]], p[triangles[:, 1]], p[triangles[:, 2]]
    return 0.5 * float(np.sum((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1])
                              - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])))


def twins_of(tri_flat):
    """Half-edge twins computed from scratch from a flat triangle list."""
    tri_flat = np.asarray(tri_flat, np.int64)
    nxt = np.arange(tri_flat.size)
    nxt = nxt - nxt % 3 + (nxt % 3 + 1) % 3
    start, end = tri_flat, tri_flat[nxt]
    where = {(int(u), int(v)): e for e, (u, v) in enumerate(zip(start, end))}
    return np.array([where.get((int(v), int(u)), -1) for u, v in zip(start, end)],
                    dtype=np.int64)


def scipy_triangle_set(p):
    d = scipy.spatial.Delaunay(p)
    assert len(d.coplanar) == 0, "reference dropped points: input not in general position"
    return set(map(tuple, np.sort(d.simplices, axis=1).tolist()))


def geotri_triangle_set(tri):
    return set(map(tuple, np.sort(tri.source_index[tri.triangles], axis=1).tolist()))


def triangulate(points):
    """geotri.delaunay + validate(), returning (tri, degenerate warnings)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        tri = geotri.delaunay(points)
    tri.validate()
    degen = [w for w in caught if issubclass(w.category, geotri.DegenerateInputWarning)]
    return tri, degen


def check_structure(tri, h):
    """neighbors / halfedges / edges agree with each other and with the triangles."""
    T = tri.triangles
    m = len(T)
    half = tri.halfedges
    nb = tri.neighbors
    assert T.dtype == np.int64 and half.dtype == np.int64
    assert T.shape == (m, 3) and half.shape == (3 * m,) and nb.shape == (m, 3)
    # Independent twins from the triangle list.
    np.testing.assert_array_equal(half, twins_of(T.ravel()))
    # Neighbour j lies across the edge opposite vertex j, i.e. half-edge (j+1)%3.
    for j in range(3):
        e = 3 * np.arange(m) + (j + 1) % 3
        np.testing.assert_array_equal(nb[:, j], np.where(half[e] >= 0, half[e] // 3, -1))
    # Each interior edge is shared by exactly the two triangles neighbors names.
    owners = {}
    for t, (a, b, c) in enumerate(T.tolist()):
        for u, v in ((b, c), (c, a), (a, b)):
            owners.setdefault(frozenset((u, v)), []).append(t)
    assert all(len(o) <= 2 for o in owners.values())
    for t in range(m):
        for j in range(3):
            u, v = T[t, (j + 1) % 3], T[t, (j + 2) % 3]
            o = owners[frozenset((int(u), int(v)))]
            if nb[t, j] < 0:
                assert o == [t]
            else:
                assert sorted(o) == sorted([t, int(nb[t, j])])
                assert t in nb[nb[t, j]].tolist()
    # Edges: each edge exactly once, E == (3m + h) / 2.
    E = tri.edges
    assert E.shape == ((3 * m + h) // 2, 2)
    assert (3 * m + h) % 2 == 0
    assert {frozenset(map(int, e)) for e in E} == set(owners)
    assert len({frozenset(map(int, e)) for e in E}) == len(E)
    assert int((half == -1).sum()) == h


def check_exactly_delaunay(tri):
    """Every triangle CCW and every interior edge locally Delaunay, exactly."""
    X, Y = exact_ints(tri.points)
    T = tri.triangles
    a, b, c = T[:, 0], T[:, 1], T[:, 2]
    assert (orient_exact(X[a], Y[a], X[b], Y[b], X[c], Y[c]) > 0).all()
    half = tri.halfedges
    e = np.flatnonzero(half > np.arange(half.size))
    t = e // 3
    f = half[e]
    nxt2 = f - f % 3 + (f % 3 + 2) % 3       # apex of the twin's triangle
    d = T.ravel()[nxt2]
    a, b, c = T[t, 0], T[t, 1], T[t, 2]
    s = incircle_exact(X[a], Y[a], X[b], Y[b], X[c], Y[c], X[d], Y[d])
    bad = np.flatnonzero(s > 0)
    assert bad.size == 0, f"{bad.size} non-Delaunay edges, e.g. half-edge {e[bad[0]]}"


def check_all(points, *, exact_delaunay=True, union=True):
    """Every property of delaunay(points) that holds for any input."""
    arr = np.array(points, dtype=np.float64)
    before = arr.copy()
    tri, degen = triangulate(arr)
    assert arr.tobytes() == before.tobytes(), "the input array was modified"
    xy = arr[:, :2].reshape(-1, 2)
    hull = Hull(xy)
    n = hull.distinct

    # Vertex identity.
    assert tri.points.shape == (n, 2) and tri.points.dtype == np.float64
    assert tri.vertex_of_input.shape == (len(xy),)
    assert tri.source_index.shape == (n,)
    assert (tri.points[tri.vertex_of_input] == xy).all()
    assert (xy[tri.source_index] == tri.points).all()
    assert len(np.unique(tri.vertex_of_input)) == n
    if arr.ndim == 2 and arr.shape[1] == 3:
        assert tri.z is not None and tri.z.shape == (n,)
        assert (tri.z == arr[tri.source_index, 2]).all()
    else:
        assert tri.z is None

    if hull.degenerate:
        assert len(degen) == 1, "expected one DegenerateInputWarning"
        assert len(tri) == 0 and tri.triangles.shape == (0, 3)
        check_first_occurrence(tri, xy)
        return tri
    assert not degen, f"unexpected warning {degen[0].message}"
    m = len(tri)
    assert m == 2 * n - 2 - hull.h, (m, n, hull.h)
    check_structure(tri, hull.h)
    if exact_delaunay:
        check_exactly_delaunay(tri)
    # The triangles tile the convex hull: exactly (rational arithmetic) ...
    assert exact_area_sum(tri.points, tri.triangles) == hull.area
    # ... and in floats, summed here and as shapely's union (relative 1e-9,
    # plus an absolute slack for thin hulls, whose float area is
    # ill-conditioned), against the exact hull's area: GEOS's float hull
    # drops nearly collinear hull points (2 % of a rotated grid's area, 5 %
    # of a shifted collinear set's, both found by hypothesis).
    shifted = tri.points - tri.points[0]
    hull_area = float(hull.area)
    slack = 1e-12 * float(np.ptp(shifted, axis=0).max()) ** 2
    assert math.isclose(tri_area_sum(tri.points, tri.triangles), hull_area,
                        rel_tol=1e-9, abs_tol=slack)
    if union and m <= 300:
        polys = shapely.polygons(shifted[tri.triangles])
        assert math.isclose(shapely.union_all(polys).area, hull_area,
                            rel_tol=1e-9, abs_tol=slack)
    check_first_occurrence(tri, xy)
    return tri


def check_first_occurrence(tri, xy):
    """Each vertex keeps the FIRST input row of its point; vertices in that order.

    Checked last in check_all, so that a failure here means every other
    property held.
    """
    n = len(tri.points)
    if n == 0:
        return
    first = np.full(n, len(xy))
    np.minimum.at(first, tri.vertex_of_input, np.arange(len(xy)))
    np.testing.assert_array_equal(tri.source_index, first,
                                  err_msg="source_index is not the first occurrence")
    assert (np.diff(tri.source_index) > 0).all()


# ============================================================= vs scipy (unique DT)


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("n", [3, 4, 5, 7, 10, 31, 100, 1000, 5000, 20000])
def test_matches_scipy_uniform(n, seed):
    p = np.random.default_rng(seed).random((n, 2))
    tri, degen = triangulate(p)
    assert not degen and len(tri.points) == n
    assert geotri_triangle_set(tri) == scipy_triangle_set(p)


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("n", [3, 10, 1000, 20000])
def test_matches_scipy_projected_coordinates(n, seed):
    rng = np.random.default_rng(100 + seed)
    base = np.array(GIS_OFFSET)
    p = base + 1000.0 * rng.random((n, 2))  # 1 km around (5e5, 6.7e6)
    tri, degen = triangulate(p)
    assert not degen
    # Subtracting the base is exact here (Sterbenz), so the reference sees
    # exactly the same configuration, without qhull's precision trouble.
    assert geotri_triangle_set(tri) == scipy_triangle_set(p - base)


def test_matches_scipy_gaussian():
    p = np.random.default_rng(7).normal(size=(3000, 2))
    tri, _ = triangulate(p)
    assert geotri_triangle_set(tri) == scipy_triangle_set(p)


# ================================================================ properties

# Coordinates whose magnitudes stay within the exactness range documented in
# geotri/_kernels/predicates.py (all nonzero values within ~1e139 of each
# other): no subnormals or values below 1e-100 mixed with large ones.
coord = st.one_of(
    st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False).filter(
        lambda v: v == 0.0 or abs(v) >= 1e-60),          # the exact range: >= 2**-200
    st.integers(-20, 20).map(float),
    st.integers(-(10 ** 6), 10 ** 6).map(lambda i: i / 1024.0),
)
transforms = st.sampled_from(["none", "gis", "tiny", "huge"])


def apply_transform(p, kind):
    if kind == "gis":
        return p + np.array(GIS_OFFSET)
    if kind == "tiny":
        return p * 1e-6
    if kind == "huge":
        return p * 1e6
    return p


@st.composite
def random_sets(draw):
    if draw(st.booleans()):
        pts = draw(st.lists(st.tuples(coord, coord), min_size=0, max_size=40))
        return np.array(pts, dtype=np.float64).reshape(-1, 2)
    rng = np.random.default_rng(draw(st.integers(0, 2 ** 32 - 1)))
    n = draw(st.integers(3, 1500))
    p = rng.random((n, 2)) * draw(st.sampled_from([1.0, 1e3]))
    return apply_transform(p, draw(transforms))


@st.composite
def clustered_sets(draw):
    rng = np.random.default_rng(draw(st.integers(0, 2 ** 32 - 1)))
    k = draw(st.integers(1, 5))
    n = draw(st.integers(3, 1200))
    sigma = draw(st.sampled_from([1e-9, 1e-6, 1e-3, 1.0]))
    centres = rng.random((k, 2)) * 1000.0
    p = centres[rng.integers(0, k, n)] + sigma * rng.normal(size=(n, 2))
    return apply_transform(p, draw(st.sampled_from(["none", "gis"])))


@st.composite
def gridded_sets(draw):
    nx, ny = draw(st.integers(2, 25)), draw(st.integers(1, 25))
    i, j = np.meshgrid(np.arange(nx, dtype=np.float64), np.arange(ny, dtype=np.float64))
    p = np.stack([i.ravel(), j.ravel()], axis=1)
    kind = draw(st.sampled_from(["int", "exact-affine", "rotated", "gis"]))
    if kind == "exact-affine":       # power-of-two scale, integer shift: exact
        p = p * 2.0 ** draw(st.integers(-30, 30)) + draw(st.integers(-1000, 1000))
    elif kind == "rotated":
        # (rounded: an angle of 1e-193 degrees put sin(angle) below the exact range)
        angle = draw(st.sampled_from([30.0, 45.0, 60.0, 90.0])
                     | st.floats(0, 360).map(lambda a: round(a, 9)))
        c, s = math.cos(math.radians(angle)), math.sin(math.radians(angle))
        p = p @ np.array([[c, s], [-s, c]]) * draw(st.sampled_from([1.0, 0.1, 7.3]))
        p = p + draw(st.sampled_from([0.0, 1000.5]))
    elif kind == "gis":
        p = p * draw(st.sampled_from([1.0, 0.1, 25.0])) + np.array(GIS_OFFSET)
    rng = np.random.default_rng(draw(st.integers(0, 2 ** 32 - 1)))
    if draw(st.booleans()):
        p = p[rng.random(len(p)) < draw(st.floats(0.2, 1.0))]
    return p[rng.permutation(len(p))]


@st.composite
def collinear_sets(draw):
    rng = np.random.default_rng(draw(st.integers(0, 2 ** 32 - 1)))
    parts = []
    for _ in range(draw(st.integers(1, 4))):
        base = rng.integers(-50, 50, 2).astype(np.float64)
        d = rng.integers(-5, 6, 2).astype(np.float64)
        if not d.any():
            d[0] = 1.0
        if draw(st.booleans()):
            d = d * 0.1                       # nearly, not exactly, collinear
        t = rng.integers(-40, 40, draw(st.integers(2, 60))).astype(np.float64)
        parts.append(base + t[:, None] * d)
    parts.append(rng.random((draw(st.integers(0, 3)), 2)) * 100.0 - 50.0)
    p = np.concatenate(parts)
    p = p[rng.permutation(len(p))]
    return apply_transform(p, draw(st.sampled_from(["none", "gis", "tiny"])))


@st.composite
def duplicate_sets(draw):
    rng = np.random.default_rng(draw(st.integers(0, 2 ** 32 - 1)))
    k = draw(st.integers(1, 10))
    base = draw(st.lists(st.tuples(coord, coord), min_size=k, max_size=k))
    base = np.array(base, dtype=np.float64)
    p = base[rng.integers(0, k, draw(st.integers(1, 200)))]
    if draw(st.booleans()):
        p = np.column_stack([p, rng.random(len(p))])   # z, differing per row
    return p


@FAST
@given(random_sets())
def test_property_random(p):
    check_all(p)


@FAST
@given(clustered_sets())
def test_property_clustered(p):
    check_all(p)


@FAST
@given(gridded_sets())
def test_property_gridded(p):
    check_all(p)


@FAST
@given(collinear_sets())
def test_property_collinear_heavy(p):
    # No shapely union here: GEOS's floating-point overlay drops slivers of
    # these near-collinear triangles (seen: 2.499e-08 for a hull of 2.555e-08
    # whose exact rational area sum matched).  The exact area sum, the twin
    # structure and the Euler count already prove the tiling.
    check_all(p, union=False)


@FAST
@given(duplicate_sets())
def test_property_duplicate_heavy(p):
    check_all(p)


@settings(max_examples=30, deadline=None)
@given(st.lists(st.tuples(coord, coord, coord), min_size=0, max_size=30))
def test_property_with_z(rows):
    check_all(np.array(rows, dtype=np.float64).reshape(-1, 3))


# ========================================================== delaunator fixtures

FIXTURES = sorted(DELAUNATOR.glob("*.json"))


def test_fixtures_present():
    names = {f.name for f in FIXTURES}
    assert {"ukraine.json", "robustness1.json", "issue44.json"} <= names
    assert (DELAUNATOR / "LICENSE").is_file() and (DELAUNATOR / "SOURCE.txt").is_file()


@pytest.mark.parametrize("transform", ["none", "gis", "tiny", "huge"])
@pytest.mark.parametrize("path", FIXTURES, ids=[f.stem for f in FIXTURES])
def test_delaunator_fixture(path, transform):
    p = np.array(json.loads(path.read_text()), dtype=np.float64)
    assert p.ndim == 2 and p.shape[1] == 2
    check_all(apply_transform(p, transform))


# ============================================================= degenerate input


@pytest.mark.parametrize("points, distinct", [
    (np.empty((0, 2)), 0),
    (np.empty((0, 3)), 0),
    ([[1.5, 2.5]], 1),
    ([[0, 0], [1, 1]], 2),
    ([[3, 4]] * 6, 1),
    ([[0, 0], [0, 0], [2, 2], [0, 0]], 2),
    ([[i, 0] for i in range(10)], 10),                       # horizontal
    ([[0, i] for i in range(10)], 10),                       # vertical
    ([[i, i] for i in range(10)], 10),                       # diagonal
    ([[3 * i, -2 * i + 1] for i in (5, 1, 3, 2, 4, 0)], 6),  # diagonal, shuffled
    ([[i % 4, i % 4] for i in range(12)], 4),                # diagonal with duplicates
    ([[5e5 + i, 6.7e6] for i in range(8)] * 2, 8),           # projected, duplicated
])
def test_degenerate(points, distinct):
    arr = np.array(points, dtype=np.float64)
    with pytest.warns(geotri.DegenerateInputWarning):
        tri = geotri.delaunay(points)
    tri.validate()
    assert len(tri) == 0 and tri.triangles.shape == (0, 3)
    assert tri.halfedges.shape == (0,) and tri.edges.shape[0] == 0
    assert len(tri.points) == distinct
    assert tri.vertex_of_input.shape == (len(arr),)
    if len(arr):
        assert (tri.points[tri.vertex_of_input] == arr[:, :2]).all()
        assert (arr[tri.source_index, :2] == tri.points).all()
    check_all(arr)


def test_degenerate_warning_is_a_geotri_warning():
    assert issubclass(geotri.DegenerateInputWarning, geotri.GeotriWarning)
    assert issubclass(geotri.DegenerateInputWarning, UserWarning)


@pytest.mark.parametrize("points", [
    [[0, 0], [1, 0], [2, 0], [1, 1]],
    [[0, 0], [1, 0], [2, 0], [1, -1]],
    [[0, 0], [1, 0], [2, 0], [7, 3]],
    [[2, 0], [0, 0], [1, 1], [1, 0]],
    [[0, 0], [0, 1], [0, 2], [0.5, 1]],
])
def test_three_collinear_plus_one(points):
    tri = check_all(points)
    assert len(tri) == 2


def pythagorean_circle(r):
    """Every integer point on the circle x**2 + y**2 == r**2."""
    pts = set()
    for x in range(-r, r + 1):
        y = math.isqrt(r * r - x * x)
        if y * y == r * r - x * x:
            pts.update({(x, y), (x, -y)})
    return np.array(sorted(pts), dtype=np.float64)


@pytest.mark.parametrize("r", [1, 5, 25, 65, 325, 1105])
@pytest.mark.parametrize("scale", [1.0, 2.0 ** -10, 2.0 ** 20])
def test_exactly_cocircular(r, scale):
    p = pythagorean_circle(r) * scale
    assert len(p) >= 4
    rng = np.random.default_rng(r)
    for q in (p, p[rng.permutation(len(p))]):
        tri = check_all(q)
        assert len(tri) == len(q) - 2      # all points are on the hull
    # With the centre: a fan of n triangles around it.
    tri = check_all(np.vstack([p, [[0.0, 0.0]]]))
    assert len(tri) == len(p)


def test_eight_points_on_unit_circle_exact():
    # (±1, 0), (0, ±1), (±3/5, ±4/5) scaled by 5 (3/5 is not a float64).
    p = np.array([[5, 0], [-5, 0], [0, 5], [0, -5], [3, 4], [-3, 4], [3, -4], [-3, -4]],
                 dtype=np.float64)
    tri = check_all(p)
    assert len(tri) == 6


def test_cocircular_squares_lattice():
    # Four cocircular points repeated over a lattice of squares, shifted into
    # projected coordinates with an exact (power-of-two) spacing.
    i, j = np.meshgrid(np.arange(40.0), np.arange(40.0))
    p = np.stack([i.ravel(), j.ravel()], axis=1) * 0.25 + np.array(GIS_OFFSET)
    tri = check_all(p)
    assert len(tri) == 2 * 39 * 39


# ==================================================================== z values


def test_z_carried():
    rng = np.random.default_rng(3)
    p = np.column_stack([rng.random((50, 2)), rng.normal(size=50)])
    tri, _ = triangulate(p)
    np.testing.assert_array_equal(tri.points, p[:, :2])
    np.testing.assert_array_equal(tri.z, p[:, 2])
    assert geotri.delaunay(p[:, :2]).z is None


def test_z_of_merged_duplicates_is_first_row():
    p = np.array([[0, 0, 10], [1, 0, 11], [0, 1, 12], [1, 0, 99], [1, 1, 13],
                  [0, 0, 98], [0, 1, 97], [2, 2, 14]], dtype=np.float64)
    tri = check_all(p)
    assert len(tri.points) == 5
    np.testing.assert_array_equal(tri.points, [[0, 0], [1, 0], [0, 1], [1, 1], [2, 2]])
    np.testing.assert_array_equal(tri.z, [10, 11, 12, 13, 14])
    np.testing.assert_array_equal(tri.source_index, [0, 1, 2, 4, 7])
    np.testing.assert_array_equal(tri.vertex_of_input, [0, 1, 2, 1, 3, 0, 2, 4])


def test_duplicates_with_different_z_warn_with_count_and_places():
    p = np.array([[0, 0, 10], [1, 0, 11], [0, 1, 12], [1, 0, 99], [1, 1, 13],
                  [0, 0, 98], [0, 1, 12], [2, 2, 14]], dtype=np.float64)
    with pytest.warns(geotri.ZConflictWarning, match=r"2 duplicate point\(s\) with different "
                      r"z; each vertex keeps the first row's z: \(0, 0\) z \[10.0, 98.0\]"):
        tri = geotri.delaunay(p).validate()
    np.testing.assert_array_equal(tri.z, [10, 11, 12, 13, 14])
    caught = [w for w in _warnings_of(geotri.delaunay, p) if w.category is geotri.ZConflictWarning]
    assert caught[0].message.count == 2
    assert caught[0].message.locations == ((0.0, 0.0, (10.0, 98.0)), (1.0, 0.0, (11.0, 99.0)))


def test_duplicates_with_equal_z_do_not_warn():
    p = np.array([[0, 0, 10], [1, 0, 11], [0, 1, 12], [0, 0, 10], [0, 1, 12]], dtype=np.float64)
    assert not [w for w in _warnings_of(geotri.delaunay, p)
                if w.category is geotri.ZConflictWarning]
    assert not [w for w in _warnings_of(geotri.delaunay, p[:, :2])]


def _warnings_of(function, *args):
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        function(*args).validate()
    return record


def test_z_in_degenerate_input():
    p = np.array([[0, 0, 1], [1, 1, 2], [0, 0, 3], [2, 2, 4]], dtype=np.float64)
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        tri = geotri.delaunay(p)
    assert {w.category for w in record} == {geotri.DegenerateInputWarning,
                                            geotri.ZConflictWarning}
    np.testing.assert_array_equal(tri.points, [[0, 0], [1, 1], [2, 2]])
    np.testing.assert_array_equal(tri.z, [1, 2, 4])
    np.testing.assert_array_equal(tri.vertex_of_input, [0, 1, 0, 2])


def test_duplicates_merged_under_many_orders():
    # Duplicates that tie in distance from the seed circumcentre with other
    # points (cocircular input) must still be merged.
    p = pythagorean_circle(25)
    rng = np.random.default_rng(11)
    q = np.vstack([p, p[rng.integers(0, len(p), 40)], [[0, 0], [0, 0]]])
    for _ in range(5):
        check_all(q[rng.permutation(len(q))])


# ================================== LiDAR orders and duplicates (issue #15)


def lidar_cloud(n_base, rng):
    """xyz of two overlapping flight-line strips of zigzag scan lines on a
    jittered near-grid (file order), z from a smooth terrain."""
    parts = []
    for strip in range(2):
        j = np.repeat(np.arange(40), n_base // 80)
        i = np.tile(np.arange(n_base // 80), 40)
        i = np.where(j % 2 == 1, i.max() - i, i)
        x = strip * 0.8 * i.max() + i + rng.uniform(-0.3, 0.3, i.size)
        y = (j if strip == 0 else 39 - j) + rng.uniform(-0.3, 0.3, j.size)
        parts.append(np.stack([x, y, np.sin(x / 7) + y / 10], axis=1))
    return np.concatenate(parts)


def with_returns(xyz, fraction, rng):
    """Copies of ``fraction`` of the rows, each right after its original
    with a lower z (a later return of the same pulse)."""
    rows = np.sort(rng.choice(len(xyz), int(fraction * len(xyz)), replace=False))
    copies = xyz[rows].copy()
    copies[:, 2] -= rng.uniform(0.5, 5.0, len(rows))
    return np.insert(xyz, rows + 1, copies, axis=0)


def morton(xy):
    q = ((xy - xy.min(0)) / np.ptp(xy, axis=0) * 65535).astype(np.uint64)
    key = np.zeros(len(xy), np.uint64)
    for b in range(16):
        for axis in range(2):
            key |= ((q[:, axis] >> np.uint64(b)) & np.uint64(1)) << np.uint64(2 * b + axis)
    return key


def storage_orders(xyz, rng):
    """The orders LiDAR files come in: file (scan), shuffled, by x, Morton,
    tiles, coarse to fine (levels, each in Morton order)."""
    n = len(xyz)
    tile = np.floor(xyz[:, :2] / 10).astype(np.int64)
    level = np.minimum(np.log2(1 + rng.permutation(n)).astype(np.int64) // 2, 20)
    return {"file": np.arange(n), "shuffled": rng.permutation(n),
            "x-sorted": np.argsort(xyz[:, 0], kind="stable"),
            "morton": np.argsort(morton(xyz[:, :2]), kind="stable"),
            "tiles": np.lexsort((tile[:, 0], tile[:, 1])),
            "coarse-to-fine": np.lexsort((morton(xyz[:, :2]), level))}


def check_duplicates_of_rows(tri, xyz):
    """vertex_of_input maps every row to a vertex at its xy; each vertex is
    named by (and has the z of) the first row at its xy, in row order."""
    np.testing.assert_array_equal(tri.points[tri.vertex_of_input], xyz[:, :2])
    _, first, inverse = np.unique(xyz[:, :2], axis=0, return_index=True, return_inverse=True)
    np.testing.assert_array_equal(tri.source_index, np.sort(first))
    np.testing.assert_array_equal(tri.source_index[tri.vertex_of_input],
                                  first[inverse.ravel()])
    np.testing.assert_array_equal(tri.z, xyz[tri.source_index, 2])


@pytest.mark.parametrize("fraction", [0.0, 0.0004, 0.3])
def test_lidar_orders_with_returns_give_scipys_delaunay(fraction):
    """#15.2: in every storage order, with 0.04 % or 30 % of the points
    repeated with another z, the result is the Delaunay triangulation of
    the distinct points (scipy's: the points are in general position),
    each vertex with its first row's z."""
    rng = np.random.default_rng(15)
    xyz = with_returns(lidar_cloud(8000, rng), fraction, rng)
    distinct = xyz[np.sort(np.unique(xyz[:, :2], axis=0, return_index=True)[1])]
    want = {tuple(sorted(map(tuple, distinct[t, :2].tolist())))
            for t in scipy.spatial.Delaunay(distinct[:, :2]).simplices}
    for name, order in storage_orders(xyz, rng).items():
        rows = xyz[order]
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            tri = geotri.delaunay(rows).validate()
        got = {tuple(sorted(map(tuple, tri.points[t].tolist()))) for t in tri.triangles}
        assert got == want, name
        check_duplicates_of_rows(tri, rows)
        conflicts = [w.message for w in caught if w.category is geotri.ZConflictWarning]
        assert [w.count for w in conflicts] == ([len(xyz) - len(distinct)] if fraction else [])


def test_duplicates_are_found_before_the_sweep_not_in_it():
    """#15.2: the copies of a point are removed by the sort, so the sweep
    (whose chunks report progress) runs over the distinct points only; it
    used to meet every copy, and a copy not next to its first in the
    distance order cost a walk through the mesh."""
    from geotri._kernels import delaunay_sweep as sweep
    rng = np.random.default_rng(7)
    xyz = with_returns(lidar_cloud(4000, rng), 0.3, rng)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", geotri.ZConflictWarning)
        tri, fractions = delaunay_in_chunks(xyz[rng.permutation(len(xyz))], 100)
    tri.validate()
    assert len(tri.points) < 0.8 * len(xyz)
    assert len(fractions) == -(-len(tri.points) // 100)
    assert sweep.POINTS_PER_CALL == 1 << 17


@pytest.mark.parametrize("copies", [1, 3])
def test_copies_in_a_long_run_of_equal_distance(copies):
    """Cocircular points about the sweep centre tie in the distance order:
    a run longer than SHORT_RUN is searched by x; every copy is found and
    named by its first row, whatever the order."""
    from geotri._kernels import delaunay_sweep as sweep
    circle = pythagorean_circle(1105)                    # 72 points, one circle
    assert len(circle) > 2 * sweep.SHORT_RUN
    rng = np.random.default_rng(copies)
    xy = np.concatenate([circle] * (copies + 1) + [[[0.0, 0.0]]])
    xyz = np.column_stack([xy, np.arange(len(xy), dtype=np.float64)])
    for order in (np.arange(len(xy)), rng.permutation(len(xy))):
        rows = xyz[order]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", geotri.ZConflictWarning)
            tri = geotri.delaunay(rows).validate()
        assert len(tri.points) == len(circle) + 1 and len(tri) == len(circle)
        check_duplicates_of_rows(tri, rows)


# ================================================================ input errors


def bad_row_message(row):
    return re.compile(rf"\brow {row}\b")


@pytest.mark.parametrize("value", [np.nan, np.inf, -np.inf])
@pytest.mark.parametrize("column", [0, 1, 2])
def test_non_finite_row(value, column):
    p = np.random.default_rng(0).random((20, 3))
    p[7, column] = value
    p[12, 0] = np.nan
    before = p.copy()
    with pytest.raises(geotri.InputError, match=bad_row_message(7)):
        geotri.delaunay(p)
    np.testing.assert_array_equal(p, before)  # NaNs compare equal here


def test_non_finite_row_in_list():
    p = [[0, 0], [1, 0], [0, 1], [float("nan"), 2]]
    with pytest.raises(geotri.InputError, match=bad_row_message(3)):
        geotri.delaunay(p)


def test_input_error_classes():
    assert issubclass(geotri.InputError, geotri.GeotriError)
    assert issubclass(geotri.InputError, ValueError)
    with pytest.raises(ValueError):
        geotri.delaunay([[0, 0], [1, 0], [0, float("inf")]])


@pytest.mark.parametrize("points", [
    np.zeros((5, 4)),
    np.zeros((5, 1)),
    np.zeros(6),
    np.zeros((2, 3, 2)),
    np.zeros((0,)),
    5.0,
])
def test_wrong_shape(points):
    with pytest.raises(geotri.InputError, match=r"shape|numeric"):
        geotri.delaunay(points)


def test_not_numeric():
    with pytest.raises(geotri.InputError):
        geotri.delaunay("not points")
    with pytest.raises(geotri.InputError):
        geotri.delaunay(np.array([["a", "b"], ["c", "d"], ["e", "f"]]))
    with pytest.raises(geotri.InputError):
        geotri.delaunay([[0, 0], [1, 0], [0, 1j]])


def test_bad_row_in_list():
    # Naming the row is checked by tests/data/regressions/input_*_row.json.
    with pytest.raises(geotri.InputError):
        geotri.delaunay([[0, 0], [1, 0], [0, "north"], [1, 1]])
    with pytest.raises(geotri.InputError):
        geotri.delaunay([[0, 0], [1, 0], [0, 1], [1, 1, 1, 1], [2, 2]])
    with pytest.raises(geotri.InputError):
        geotri.delaunay([[0, 0], [1, 0], [0, 1], [1], [2, 2]])
    with pytest.raises(geotri.InputError):
        geotri.delaunay([[0, 0], [1, 0], [0, 1], None])


def test_valid_input_not_modified_or_aliased():
    p = np.random.default_rng(5).random((200, 3))
    before = p.copy()
    tri = geotri.delaunay(p)
    np.testing.assert_array_equal(p, before)
    tri.points[0, 0] = -1.0
    tri.z[0] = -1.0
    np.testing.assert_array_equal(p, before)
    # Non-contiguous, integer and Fortran-ordered inputs work too.
    check_all(p[::2, :2])
    check_all(np.asfortranarray(p))
    check_all(np.array([[0, 0], [3, 0], [0, 4], [3, 4], [1, 1]], dtype=np.int32))


# ================================================================== adversarial


def nudged_grid(n, ulps, seed, offset=0.0):
    rng = np.random.default_rng(seed)
    i, j = np.meshgrid(np.arange(n, dtype=np.float64), np.arange(n, dtype=np.float64))
    p = np.stack([i.ravel(), j.ravel()], axis=1) * 0.5 + offset
    steps = rng.integers(-ulps, ulps + 1, p.shape)
    # (a zero moved by an ulp is subnormal, outside the exact range next to 12)
    steps[p == 0] = 0
    for _ in range(ulps):
        p = np.where(steps > 0, np.nextafter(p, np.inf), p)
        p = np.where(steps < 0, np.nextafter(p, -np.inf), p)
        steps = steps - np.sign(steps)
    return p


def naive_incircle_signs(tri):
    """Sign of the plain float incircle on every interior edge of tri."""
    P, T, half = tri.points, tri.triangles, tri.halfedges
    e = np.flatnonzero(half > np.arange(half.size))
    f = half[e]
    d = T.ravel()[f - f % 3 + (f % 3 + 2) % 3]
    t = e // 3
    a, b, c = P[T[t, 0]], P[T[t, 1]], P[T[t, 2]]
    dd = P[d]
    ad, bd, cd = a - dd, b - dd, c - dd
    det = ((ad ** 2).sum(1) * (bd[:, 0] * cd[:, 1] - bd[:, 1] * cd[:, 0])
           + (bd ** 2).sum(1) * (cd[:, 0] * ad[:, 1] - cd[:, 1] * ad[:, 0])
           + (cd ** 2).sum(1) * (ad[:, 0] * bd[:, 1] - ad[:, 1] * bd[:, 0]))
    X, Y = exact_ints(P)
    T0 = T[t]
    exact = incircle_exact(X[T0[:, 0]], Y[T0[:, 0]], X[T0[:, 1]], Y[T0[:, 1]],
                           X[T0[:, 2]], Y[T0[:, 2]], X[d], Y[d])
    return np.sign(det), exact


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
@pytest.mark.parametrize("offset", [0.0, 1.0, 4096.0])
def test_ulp_perturbed_grid(seed, offset):
    p = nudged_grid(24, 3, seed, offset)
    tri = check_all(p)
    naive, exact = naive_incircle_signs(tri)
    # The input really is adversarial: on some edge of the (exactly
    # Delaunay) result the naive float determinant has the wrong sign.
    assert (naive != exact).any()


@pytest.mark.parametrize("seed", [0, 1])
def test_ulp_perturbed_grid_projected(seed):
    check_all(nudged_grid(20, 2, seed, offset=0.0) + np.array(GIS_OFFSET))


def test_large_integer_grid_shuffled():
    k = 300
    i, j = np.meshgrid(np.arange(k, dtype=np.float64), np.arange(k, dtype=np.float64))
    p = np.stack([i.ravel(), j.ravel()], axis=1)
    p = p[np.random.default_rng(0).permutation(len(p))]
    tri, degen = triangulate(p)
    assert not degen
    n, h = k * k, 4 * (k - 1)
    assert len(tri) == 2 * n - 2 - h == 2 * (k - 1) ** 2
    assert math.isclose(tri_area_sum(tri.points, tri.triangles), (k - 1) ** 2, rel_tol=1e-12)
    check_exactly_delaunay(tri)
    assert tri.edges.shape[0] == (3 * len(tri) + h) // 2
    np.testing.assert_array_equal(tri.points, p)


@pytest.mark.parametrize("n", [3, 10, 100, 1000])
def test_points_on_circle(n):
    t = 2 * np.pi * np.arange(n) / n
    for r, c in ((1.0, (0.0, 0.0)), (1000.0, GIS_OFFSET)):
        p = np.column_stack([c[0] + r * np.cos(t), c[1] + r * np.sin(t)])
        check_all(p[np.random.default_rng(n).permutation(n)])
        check_all(np.vstack([p, [c]]))


@pytest.mark.parametrize("n", [16, 200, 1000])
@pytest.mark.parametrize("twist", [0.0, 0.5])
def test_two_concentric_circles(n, twist):
    t = 2 * np.pi * np.arange(n) / n
    inner = np.column_stack([np.cos(t), np.sin(t)])
    outer = 2.0 * np.column_stack([np.cos(t + twist * 2 * np.pi / n),
                                   np.sin(t + twist * 2 * np.pi / n)])
    tri = check_all(np.vstack([inner, outer]))
    assert len(tri) == 2 * (2 * n) - 2 - n


def test_many_nearly_collinear_hull_points():
    # A float line y = 0.1 x: many points are off the line by rounding only.
    x = np.arange(500, dtype=np.float64)
    p = np.vstack([np.column_stack([x, 0.1 * x]), [[250.0, -30.0], [250.0, 80.0]]])
    check_all(p)


# ======================================================== validate() detection


@pytest.fixture(scope="module")
def valid():
    p = np.random.default_rng(42).random((60, 2))
    tri = geotri.delaunay(p).validate()
    return tri


def rebuild(tri, tri_flat, halfedges=None, points=None):
    tri_flat = np.ascontiguousarray(tri_flat, dtype=np.int64)
    half = twins_of(tri_flat) if halfedges is None else np.ascontiguousarray(halfedges)
    pts = tri.points if points is None else points
    return geotri.Triangulation(pts, tri_flat, half)


def interior_triangle(tri):
    return int(np.flatnonzero((tri.neighbors >= 0).all(axis=1))[0])


def test_copy_of_valid_result_validates(valid):
    rebuild(valid, valid.triangles.ravel().copy(), valid.halfedges.copy()).validate()
    rebuild(valid, valid.triangles.ravel().copy()).validate()


def test_validate_detects_swapped_vertices(valid):
    t = interior_triangle(valid)
    flat = valid.triangles.ravel().copy()
    flat[3 * t], flat[3 * t + 1] = flat[3 * t + 1], flat[3 * t]
    with pytest.raises(geotri.ValidationError,
                       match=rf"triangle {t} .*not strictly counter-clockwise"):
        rebuild(valid, flat).validate()          # twins recomputed: only orientation broken
    with pytest.raises(geotri.ValidationError, match="invalid triangulation"):
        rebuild(valid, flat, valid.halfedges.copy()).validate()


def test_validate_detects_broken_twin(valid):
    half = valid.halfedges.copy()
    e = int(np.flatnonzero(half >= 0)[0])
    f = int(half[e])
    half[e] = -1                                   # one-sided
    with pytest.raises(geotri.ValidationError, match="twin"):
        rebuild(valid, valid.triangles.ravel().copy(), half).validate()
    half = valid.halfedges.copy()
    g = int(np.flatnonzero((half >= 0) & (np.arange(half.size) != e)
                           & (np.arange(half.size) != f))[0])
    half[e], half[g] = half[g], half[e]            # twins crossed over
    with pytest.raises(geotri.ValidationError, match="twin"):
        rebuild(valid, valid.triangles.ravel().copy(), half).validate()
    half = valid.halfedges.copy()
    half[e] = e                                    # its own twin
    with pytest.raises(geotri.ValidationError, match="twin"):
        rebuild(valid, valid.triangles.ravel().copy(), half).validate()


def test_validate_detects_non_delaunay_flip(valid):
    X, Y = exact_ints(valid.points)
    T = valid.triangles
    flat = T.ravel().copy()
    half = valid.halfedges
    for e in np.flatnonzero(half > np.arange(half.size)):
        f = int(half[e])
        a, b = flat[e], flat[e - e % 3 + (e % 3 + 1) % 3]
        c = flat[e - e % 3 + (e % 3 + 2) % 3]
        d = flat[f - f % 3 + (f % 3 + 2) % 3]
        convex = (orient_exact(X[c], Y[c], X[a], Y[a], X[d], Y[d]) > 0
                  and orient_exact(X[d], Y[d], X[b], Y[b], X[c], Y[c]) > 0)
        strict = incircle_exact(X[a], Y[a], X[b], Y[b], X[c], Y[c], X[d], Y[d]) < 0
        if convex and strict:
            break
    else:
        pytest.fail("no flippable edge found")
    t0, t1 = e // 3, f // 3
    flat[3 * t0:3 * t0 + 3] = [c, a, d]
    flat[3 * t1:3 * t1 + 3] = [d, b, c]
    flipped = rebuild(valid, flat)
    flipped.validate(delaunay=False)              # still a valid triangulation
    with pytest.raises(geotri.ValidationError, match="not locally Delaunay"):
        flipped.validate()


def test_validate_detects_dropped_triangle(valid):
    flat = valid.triangles.ravel()
    t = interior_triangle(valid)
    keep = np.ones(flat.size, bool)
    keep[3 * t:3 * t + 3] = False
    with pytest.raises(geotri.ValidationError, match="boundary|hull|Euler"):
        rebuild(valid, flat[keep]).validate()     # a hole
    with pytest.raises(geotri.ValidationError):
        rebuild(valid, flat[keep], valid.halfedges[keep]).validate()  # stale twins
    # Dropping a triangle on the hull whose apex is interior: not convex.
    on_hull = set(flat[valid.halfedges < 0].tolist())
    for t in range(len(valid)):
        open_sides = np.flatnonzero(valid.neighbors[t] < 0)
        if len(open_sides) == 1 and int(valid.triangles[t, open_sides[0]]) not in on_hull:
            break
    else:
        pytest.fail("no hull triangle with an interior apex")
    keep = np.ones(flat.size, bool)
    keep[3 * t:3 * t + 3] = False
    with pytest.raises(geotri.ValidationError, match="convex hull"):
        rebuild(valid, flat[keep]).validate()


def test_validate_detects_bad_index_and_unused_vertex(valid):
    flat = valid.triangles.ravel().copy()
    flat[4] = len(valid.points)
    with pytest.raises(geotri.ValidationError, match="outside"):
        rebuild(valid, flat, valid.halfedges.copy()).validate()
    pts = np.vstack([valid.points, [[0.5, 0.5]]])
    with pytest.raises(geotri.ValidationError, match="belongs to no triangle"):
        rebuild(valid, valid.triangles.ravel().copy(), valid.halfedges.copy(),
                points=pts).validate()


def test_validate_returns_self(valid):
    assert valid.validate() is valid


# ============================================================ regressions


REGRESSION_FILES = sorted(REGRESSIONS.glob("*.json")) if REGRESSIONS.is_dir() else []


@pytest.mark.parametrize("path", REGRESSION_FILES, ids=[f.stem for f in REGRESSION_FILES])
def test_regression(path):
    """A case that once went wrong (see its "description"), with what is expected."""
    case = json.loads(path.read_text())
    if "expected_error" in case:
        with pytest.raises(geotri.InputError, match=case["expected_error"]):
            geotri.delaunay(case["points"])
        return
    p = np.array(case["points"], dtype=np.float64)
    p = p.reshape(-1, p.shape[1] if p.ndim == 2 else 2)
    expected = case.get("expected", {})
    tri, _ = triangulate(p)
    if "source_index" in expected:
        np.testing.assert_array_equal(tri.source_index, expected["source_index"])
    if "points" in expected:
        np.testing.assert_array_equal(tri.points, expected["points"])
    if "vertex_of_input" in expected:
        np.testing.assert_array_equal(tri.vertex_of_input, expected["vertex_of_input"])
    if "triangles" in expected:
        assert len(tri) == expected["triangles"]
    check_all(p)


# ------------------------------------------------------- the exact range


@pytest.mark.parametrize("points, row", [
    ([[0, 0], [1e160, 0], [0, 1e160]], 1),                  # squares overflow
    ([[1, 1], [0, 0], [1e-300, 0], [1e300, 0], [0, 1e300]], 2),  # differences span 1e600
    ([[0, 0], [1, 0], [0, 1], [5e-324, 0.5]], 3),           # a subnormal next to 1
])
def test_coordinates_outside_the_exact_range_are_refused(points, row):
    # Used to give no triangles with a false "all points are collinear"
    # warning, or a triangulation failing validate().
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(geotri.InputError, match=rf"points: row {row} .*2\*\*-200.*2\*\*200"):
            geotri.delaunay(points)


@pytest.mark.parametrize("exponent", [-200, -150, 150, 199])
def test_the_edges_of_the_exact_range_triangulate(exponent):
    # Power-of-two scaling is exact and keeps every predicate's sign: the
    # triangles are those of the unscaled points.
    p = np.random.default_rng(7).random((300, 2)) + 1.0     # in [1, 2): scaled, in range
    scaled = p * 2.0 ** exponent
    tri = check_all(scaled)
    assert geotri_triangle_set(tri) == geotri_triangle_set(check_all(p))
    assert (tri.points == scaled).all()


# ------------------------------------------------- input types at the door

SQUARE_Z = np.array([[0, 0, 1], [1, 0, 2], [0, 1, 3], [1, 1, 4]], float)


@pytest.mark.parametrize("points, match", [
    (SQUARE_Z.astype(complex) + 1j, r"points: complex numbers \(dtype complex128\)"),
    ([[0, 0], [1, 0], [0, 1j]], r"points: complex numbers"),
    (SQUARE_Z.astype(str), r"points: row 0 is text, not numbers \(\['0.0', '0.0', '1.0'\]\)"),
    (np.array([[0, 0, 1], [1, 0, 2], [0, 1, "3 m"]], dtype=object), r"points: row 2 is text"),
    (np.ma.masked_array(SQUARE_Z, mask=[[0, 0, 0], [0, 0, 0], [0, 0, 1], [1, 0, 0]]),
     r"points: row 2 is masked \(2 masked row\(s\)\).*numpy.ma.compress_rows"),
])
def test_complex_text_and_masked_points_are_refused(points, match):
    # Used to drop the imaginary part (a ComplexWarning only), parse text
    # silently and ignore the mask.
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(geotri.InputError, match=match):
            geotri.delaunay(points)


def test_masked_arrays_without_masked_values_and_compressed_rows_are_fine():
    masked = np.ma.masked_array(SQUARE_Z, mask=[[0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 1]])
    full = geotri.delaunay(np.ma.masked_array(SQUARE_Z)).validate()
    assert len(full) == 2 and (full.z == SQUARE_Z[:, 2]).all()
    tri = geotri.delaunay(np.ma.compress_rows(masked)).validate()
    assert len(tri) == 1 and (tri.points == SQUARE_Z[:3, :2]).all()


# ------------------------------------------ the sweep in chunks (issue #20.2)

def delaunay_in_chunks(points, size):
    """geotri.delaunay with a progress callback and the sweep forced into
    chunks of ``size`` points; returns (triangulation, fractions reported)."""
    from geotri._kernels import delaunay_sweep as sweep
    fractions = []
    saved = sweep.POINTS_PER_CALL
    sweep.POINTS_PER_CALL = size
    try:
        tri = geotri.delaunay(points, progress=lambda f, message: fractions.append(f))
    finally:
        sweep.POINTS_PER_CALL = saved
    return tri, fractions


def assert_same_triangulation(a, b):
    for name in ("points", "triangles", "halfedges", "source_index", "vertex_of_input"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name


def check_chunked_is_identical(p, size=7):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        whole = geotri.delaunay(p)
        chunked, fractions = delaunay_in_chunks(p, size)
    whole.validate()
    chunked.validate()
    assert_same_triangulation(whole, chunked)
    if len(whole):                      # the sweep ran (not a degenerate input)
        assert len(fractions) == -(-len(whole.points) // size)      # distinct points
        assert fractions == sorted(fractions) and fractions[-1] == 1.0


@FAST
@given(random_sets())
def test_sweep_in_chunks_is_identical_random(p):
    check_chunked_is_identical(p)


@FAST
@given(gridded_sets())
def test_sweep_in_chunks_is_identical_gridded(p):
    check_chunked_is_identical(p)


@FAST
@given(duplicate_sets())
def test_sweep_in_chunks_is_identical_duplicate_heavy(p):
    check_chunked_is_identical(p, size=3)


def test_sweep_in_chunks_is_identical_on_many_points():
    rng = np.random.default_rng(20)
    grid = np.stack(np.meshgrid(np.arange(150.0), np.arange(150.0)), -1).reshape(-1, 2)
    p = np.concatenate([rng.random((20_000, 2)) * 150, grid, grid[:5000]])
    check_chunked_is_identical(p[rng.permutation(len(p))], size=1000)


class Canceled(Exception):
    pass


def test_a_raising_progress_stops_the_sweep():
    """#20.2: a cancel (progress raising) acts between chunks of the sweep,
    not after the whole of it."""
    from geotri._kernels import delaunay_sweep as sweep
    p = np.random.default_rng(2).random((200_000, 2))
    calls = []

    def cancel_on_second_call(fraction, message):
        calls.append((fraction, message))
        if len(calls) == 2:
            raise Canceled

    saved = sweep.POINTS_PER_CALL
    sweep.POINTS_PER_CALL = 10_000
    try:
        with pytest.raises(Canceled):
            geotri.delaunay(p, progress=cancel_on_second_call)
    finally:
        sweep.POINTS_PER_CALL = saved
    assert calls == [(0.05, "Delaunay sweep"), (0.1, "Delaunay sweep")]


def test_progress_at_the_default_chunk_size_changes_nothing():
    p = np.random.default_rng(3).random((300_000, 2))
    fractions = []
    with_progress = geotri.delaunay(p, progress=lambda f, message: fractions.append(f))
    with_progress.validate()
    assert_same_triangulation(with_progress, geotri.delaunay(p))
    # 2**17 points a call: three calls for 300,000 points.
    assert fractions == [2 ** 17 / 300_000, 2 ** 18 / 300_000, 1.0]


def test_duplicates_keep_only_vertex_of_input_and_make_source_index_when_read():
    # 8 bytes a point at the peak: the first rows are found from
    # vertex_of_input when asked for, and mean the same as before.
    rng = np.random.default_rng(15)
    xy = rng.random((3000, 2))
    xy = np.concatenate([xy, xy[rng.integers(0, 3000, 500)]])[rng.permutation(3500)]
    tri = geotri.delaunay(xy)
    tri.validate()
    assert tri._source_index is None and tri._vertex_of_input is not None
    _, first = np.unique(xy, axis=0, return_index=True)
    np.testing.assert_array_equal(tri.source_index, np.sort(first))
    np.testing.assert_array_equal(xy[tri.source_index], tri.points)
    np.testing.assert_array_equal(tri.points[tri.vertex_of_input], xy)


def test_delaunay_with_duplicates_peaks_below_its_old_bytes_a_point():
    # tracemalloc counts every array (numba's too, and the untouched zeros
    # of Triangulation._fixed): ~150 bytes a point when the first rows were
    # kept through the sweep and in the result, ~142 now.
    import tracemalloc
    rng = np.random.default_rng(15)
    n = 200_000
    xy = rng.random((n, 2)) * 1000
    dup = rng.integers(0, n, 80)
    xy[dup[:40]] = xy[dup[40:]]
    geotri.delaunay(np.concatenate([xy[:2000], xy[dup[:40]]])).validate()  # kernels loaded
    tracemalloc.start()
    try:
        tri = geotri.delaunay(xy)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    tri.validate()
    assert len(tri.points) < n
    assert peak / n < 146, f"{peak / n:.0f} bytes a point"

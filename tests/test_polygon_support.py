"""Shared helpers of the polygon-triangulation tests: fixtures, generators, validator.

``assert_triangulates(polygon, triangles)`` is the oracle every test uses:
it checks, independently of the kernels, that the triangles are an exact
triangulation of the polygon:

* count m = n + 2h - 2 (n distinct consecutive ring vertices, h holes);
* every triangle counter-clockwise with nonzero area (exact orient2d);
* edge manifold: each directed ring edge (interior on its left) in exactly
  one triangle, its reverse in none; every other edge in exactly two
  triangles, once in each direction;
* the triangle areas sum to shapely's polygon area (relative 1e-12) and
  every triangle's centroid lies inside the polygon (shapely).

Together these exclude overlaps: positively oriented triangles glued
edge-to-edge with the polygon boundary as their only boundary cover every
interior point the same number of times, and the area sum makes that 1.
"""
import json
import math
from collections import Counter
from pathlib import Path

import numpy as np
import shapely

from geotri import polygon as gp
from geotri.predicates import orient2d

DATA = Path(__file__).parent / "data"
EARCUT = DATA / "earcut"
POLY2TRI = DATA / "poly2tri"
EXPECTED = json.loads((EARCUT / "expected.json").read_text())["triangles"]


def earcut_polygon(name):
    """The earcut fixture as a shapely Polygon (one-point rings dropped)."""
    rings = json.loads((EARCUT / f"{name}.json").read_text())
    rings = [rings[0]] + [r for r in rings[1:] if len(r) >= 3]
    return shapely.Polygon(rings[0], rings[1:])


def poly2tri_polygon(path):
    """Outer ring and holes of a poly2tri .dat file (Steiner points ignored)."""
    sections, kinds = [[]], ["outer"]
    for line in Path(path).read_text().split("\n"):
        word = line.strip()
        if not word:
            continue
        if word in ("HOLE", "STEINER"):
            sections.append([])
            kinds.append(word.lower())
            continue
        sections[-1].append([float(v) for v in word.split()[:2]])
    holes = [s for s, k in zip(sections, kinds) if k == "hole"]
    return shapely.Polygon(sections[0], holes)


def rings_of(poly):
    """Kernel-independent ring numbering: lists of input numbers per ring,
    consecutive repeats dropped, oriented with the interior on the left."""
    xy = gp.vertices(poly)
    out, offset = [], 0
    for k, ring in enumerate([poly.exterior, *poly.interiors]):
        c = np.asarray(ring.coords)[:-1, :2]
        idx = [offset + i for i in range(len(c))
               if i == 0 or not np.array_equal(c[i], c[i - 1])]
        while len(idx) > 1 and np.array_equal(xy[idx[-1]], xy[idx[0]]):
            idx.pop()
        offset += len(c)
        ccw = shapely.LinearRing(xy[idx]).is_ccw
        if ccw != (k == 0):
            idx = idx[::-1]
        out.append(idx)
    return xy, out


def lowest_numbers(xy, rings):
    """Rings renumbered so that vertices at one point (where rings touch)
    all carry the lowest of their numbers."""
    lowest = {}
    for v in sorted(v for r in rings for v in r):
        lowest.setdefault(tuple(xy[v]), v)
    return [[lowest[tuple(xy[v])] for v in r] for r in rings]


def boundary_edges(xy, rings):
    """Directed ring edges, each split at the ring vertices lying inside it
    (where one ring touches another's edge), found exactly."""
    ids = sorted({v for r in rings for v in r})
    tree = shapely.STRtree(shapely.points(xy[ids]))
    edges = set()
    for r in rings:
        for a, b in zip(r, r[1:] + r[:1]):
            near = tree.query(shapely.LineString([xy[a], xy[b]]))
            on = [ids[k] for k in near if ids[k] not in (a, b)
                  and orient2d(xy[a], xy[b], xy[ids[k]]) == 0]
            chain = [a] + sorted(on, key=lambda v: abs(xy[v] - xy[a]).sum()) + [b]
            edges.update(zip(chain, chain[1:]))
    return edges


def as_shapely(polygon, holes=None):
    if isinstance(polygon, shapely.Polygon):
        return polygon
    return shapely.Polygon(polygon, holes or [])


def assert_triangulates(polygon, tri, holes=None):
    """Raise AssertionError unless ``tri`` is an exact triangulation of the polygon."""
    poly = as_shapely(polygon, holes)
    xy, rings = rings_of(poly)
    rings = lowest_numbers(xy, rings)
    ring_edges = boundary_edges(xy, rings)
    points = {v for r in rings for v in r}
    h = len(rings) - 1
    expected = 2 * len(points) - len(ring_edges) + 2 * h - 2    # Euler; n + 2h - 2 if disjoint
    tri = np.asarray(tri)
    assert tri.dtype == np.int64 and tri.ndim == 2 and tri.shape[1] == 3, (tri.dtype, tri.shape)
    assert len(tri) == expected, f"{len(tri)} triangles, expected {expected}"
    used = points
    assert set(tri.ravel().tolist()) <= used, "a triangle uses a dropped or unknown vertex"
    a, b, c = xy[tri[:, 0]], xy[tri[:, 1]], xy[tri[:, 2]]
    o = orient2d(a, b, c)
    assert (o > 0).all(), f"triangle {int(np.flatnonzero(o <= 0)[0])} not counter-clockwise"
    directed = Counter()
    for t in tri.tolist():
        for k in range(3):
            directed[(t[k], t[(k + 1) % 3])] += 1
    for e in ring_edges:
        assert directed.get(e, 0) == 1, f"ring edge {e} in {directed.get(e, 0)} triangles"
        assert directed.get(e[::-1], 0) == 0, f"ring edge {e} used from outside"
    for e, count in directed.items():
        assert count == 1, f"edge {e} used {count} times in one direction"
        if e not in ring_edges:
            assert directed.get(e[::-1], 0) == 1, f"diagonal {e} has one triangle only"
    areas = 0.5 * ((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1])
                   - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]))
    total = math.fsum(areas.tolist())
    assert abs(total - poly.area) <= 1e-12 * poly.area + 1e-300, (total, poly.area)
    centroid = (a + b + c) / 3
    inside = shapely.contains_xy(poly, centroid[:, 0], centroid[:, 1])
    on = ~inside & shapely.intersects_xy(poly, centroid[:, 0], centroid[:, 1])
    assert (inside | on).all(), "a triangle centroid lies outside the polygon"


def random_polygon(rng, n, *, kind="star", collinear=False):
    """A random simple polygon with n vertices.

    ``"star"``: star-shaped around the origin -- sorted random angles,
    random radii in [0.2, 1] (Lamot & Zalik style concave polygons);
    ``"convex"``: points on the unit circle.  ``collinear=True`` adds
    collinear runs along some edges (see :func:`insert_collinear`).
    """
    angles = np.sort(rng.uniform(0, 2 * np.pi, n))
    if len(np.unique(angles)) < n:
        angles = np.linspace(0, 2 * np.pi, n, endpoint=False)
    radii = np.ones(n) if kind == "convex" else rng.uniform(0.2, 1.0, n)
    pts = np.c_[radii * np.cos(angles), radii * np.sin(angles)]
    if collinear:
        pts = insert_collinear(rng, pts)
    return pts


def insert_collinear(rng, pts, every=3):
    """Split every ``every``-th edge into a run of three collinear vertices.

    The inserted points are rounded, so a run is exactly collinear only
    sometimes: that mixes exact and almost-collinear cases, both wanted.
    """
    out = []
    for i, p in enumerate(pts):
        out.append(p)
        if i % every == 0:
            q = pts[(i + 1) % len(pts)]
            out.append((p + q) / 2)
            out.append(p + (q - p) * 0.75)
    return np.array(out)


def grid_polygon(rng, n):
    """A random simple polygon on an integer grid (many collinear runs)."""
    while True:
        pts = random_polygon(rng, n)
        pts = np.round(pts * 8) / 8
        keep = np.r_[True, (pts[1:] != pts[:-1]).any(axis=1)]
        pts = pts[keep]
        if len(pts) >= 3 and shapely.Polygon(pts).is_valid and shapely.LinearRing(pts).is_simple:
            return pts


def polygon_with_holes(rng, n, holes):
    """A random star polygon with small disjoint square holes inside."""
    outer = random_polygon(rng, n)
    poly = shapely.Polygon(outer)
    hs = []
    tries = 0
    while len(hs) < holes and tries < 200:
        tries += 1
        cx, cy = rng.uniform(-0.6, 0.6, 2)
        s = rng.uniform(0.01, 0.05)
        sq = shapely.Polygon([(cx - s, cy - s), (cx + s, cy - s), (cx + s, cy + s),
                              (cx - s, cy + s)])
        if poly.contains(sq.buffer(1e-3)) and all(not sq.buffer(1e-3).intersects(o)
                                                  for o in hs):
            hs.append(sq)
    rings = [np.asarray(hh.exterior.coords)[:-1] for hh in hs]
    return shapely.Polygon(outer, rings)


def test_the_oracle_rejects_wrong_triangulations():
    import pytest
    square = np.array([(0, 0), (2, 0), (2, 2), (0, 2)], float)
    assert_triangulates(square, np.array([[0, 1, 2], [0, 2, 3]]))
    wrong = {
        "count": [[0, 1, 2]],
        "clockwise": [[0, 2, 1], [0, 3, 2]],
        "overlap": [[0, 1, 2], [0, 1, 2]],
        "crossing diagonals": [[0, 1, 2], [1, 2, 3]],
    }
    for name, tri in wrong.items():
        with pytest.raises(AssertionError):
            assert_triangulates(square, np.array(tri, np.int64))
    # An L polygon: a triangle across the reflex corner leaves the polygon.
    L = np.array([(0, 0), (2, 0), (2, 1), (1, 1), (1, 2), (0, 2)], float)
    with pytest.raises(AssertionError):
        assert_triangulates(L, np.array([[0, 1, 2], [0, 2, 4], [2, 3, 4], [0, 4, 5]]))

"""Tests of ``geotri.triangulate`` (constrained Delaunay with holes and crossings).

Every triangulation built here is validated: ``validate()`` checks the
topology, the exact orientation, the exact constrained-Delaunay property,
that every input segment is a chain of constraint edges, that hole seeds are
empty and that the triangle areas sum to the domain area computed by shapely
from the input alone.  Fixtures: mapbox/earcut's and poly2tri's test
polygons (tests/data/earcut, tests/data/poly2tri, with their licences).
References: ``shapely.constrained_delaunay_triangles`` (GEOS) and Shewchuk's
Triangle (``triangle.triangulate``).
"""
import json
import math
import warnings
from pathlib import Path

import numpy as np
import pytest
import shapely
import shapely.affinity
import triangle as shewchuk
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import geotri
from geotri import testing as gt
from geotri.predicates import orient2d

DATA = Path(__file__).parent / "data"
EARCUT = DATA / "earcut"
POLY2TRI = DATA / "poly2tri"
EXPECTED = json.loads((EARCUT / "expected.json").read_text())["triangles"]

FAST = settings(max_examples=60, deadline=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


def check(tri):
    """Validate, and return the triangulation."""
    gt.assert_valid(tri)
    return tri


def triangle_set(points, triangles):
    """Triangles as a set of frozensets of coordinate tuples."""
    return {frozenset(map(tuple, points[t].tolist())) for t in triangles}


def even_odd(poly):
    """A polygon by the even-odd rule (for self-intersecting rings).

    A point is inside a closed ring iff it is in an odd number of the fan
    triangles (p0, p_i, p_i+1); rings combine by symmetric difference too.
    (``shapely.make_valid`` does not follow the even-odd rule: for earcut's
    water.json it more than doubles the area.)
    """
    if poly.is_valid:
        return poly
    shapes = []
    for ring in [poly.exterior, *poly.interiors]:
        c = np.asarray(ring.coords)[:-1]
        apex = np.repeat(c[:1], len(c) - 2, axis=0)
        fan = shapely.polygons(np.stack([apex, c[1:-1], c[2:], apex], axis=1))
        shapes.extend(fan[shapely.area(fan) > 0])
    while len(shapes) > 1:    # pairwise, in a balanced tree
        pairs = [shapely.symmetric_difference(a, b) for a, b in zip(shapes[::2], shapes[1::2])]
        shapes = pairs + shapes[2 * len(pairs):]
    return shapes[0] if shapes else shapely.Polygon()


def quiet(source, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", geotri.GeotriWarning)
        return geotri.triangulate(source, **kw)


# ====================================================================== fixtures


def earcut_polygon(name):
    """The fixture as a shapely Polygon, and its one-point rings (Steiner points)."""
    rings = json.loads((EARCUT / f"{name}.json").read_text())
    steiner = [r[0] for r in rings[1:] if len(r) == 1]
    # Rings of fewer than 3 distinct points (water-huge*) have no area and no
    # shapely form: dropped.
    rings = [rings[0]] + [r for r in rings[1:] if len({tuple(p) for p in r}) >= 3]
    return shapely.Polygon(rings[0], rings[1:]), steiner


def ring_slots(poly):
    """Ring vertices counted with repetition; and whether any three are collinear."""
    from geotri.predicates import orient2d
    slots, collinear = 0, False
    for ring in [poly.exterior, *poly.interiors]:
        c = np.asarray(ring.coords)[:-1]
        slots += len(c)
        collinear |= bool((orient2d(np.roll(c, 1, 0), c, np.roll(c, -1, 0)) == 0).any())
    return slots, collinear


# earcut's own output for these has T-junctions (a vertex inside another
# triangle's edge: issue34 one, issue35 two), each saving one triangle;
# geotri's triangles meet edge to edge.
EARCUT_T_JUNCTIONS = {"issue34": 1, "issue35": 2}

# Known problem: a limit of the region classification.
EARCUT_KNOWN = {
    "infinite-loop-jhl": "a sliver 1e-28 thick: the centroid of its largest triangle "
                         "(the representative point of the region) rounds onto its "
                         "boundary, so the region is taken for outside",
}


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_earcut_fixture(name):
    if name in EARCUT_KNOWN:
        pytest.xfail(EARCUT_KNOWN[name])
    poly, steiner = earcut_polygon(name)
    source = [poly] + ([shapely.MultiPoint(steiner)] if steiner else [])
    tri = check(quiet(source))
    gt.assert_covers(tri, even_odd(poly), rtol=1e-9)
    if not poly.is_valid:
        # Self-touching / self-intersecting / degenerate fixtures (earcut keeps
        # them to test its robustness): no triangle count to expect, but the
        # even-odd domain is covered exactly.
        return
    assert int((tri.source_index < 0).sum()) == 0     # valid: nothing crosses
    h = len(poly.interiors)
    v, b = len(tri.points), int((tri.halfedges < 0).sum())
    # Euler for a triangulated polygon with h holes, V vertices and B
    # boundary edges: m = 2V + 2h - 2 - B.  With all ring vertices distinct
    # and none on another ring's edge (V = B = n) that is n + 2h - 2.
    assert len(tri) == 2 * v + 2 * h - 2 - b
    slots, collinear = ring_slots(poly)
    if v == b == slots and not steiner:
        assert len(tri) == slots + 2 * h - 2
        # earcut's recorded count is lower where it drops vertices: it filters
        # out collinear ring vertices (earcut.json: 10 of them, 558 vs 548)
        # and merges touching/duplicate ones (boxy, rain, touching-holes*).
        if not collinear:
            assert len(tri) == EXPECTED[name] + EARCUT_T_JUNCTIONS.get(name, 0)


@pytest.mark.parametrize("name", ["dude", "hilbert", "eberly-6", "issue35", "water3"])
@pytest.mark.parametrize("angle", [90, 180, 270, 33])
def test_earcut_fixture_rotated(name, angle):
    poly = shapely.affinity.rotate(earcut_polygon(name)[0], angle, origin=(0, 0))
    tri = check(quiet(poly))
    gt.assert_covers(tri, even_odd(poly), rtol=1e-9)


def test_earcut_water_rotated_33():
    # Regression: a crossing point rounded to just outside the convex hull
    # ("a crossing point rounds to outside the convex hull").
    poly = shapely.affinity.rotate(earcut_polygon("water")[0], 33, origin=(0, 0))
    tri = check(quiet(poly))
    gt.assert_covers(tri, even_odd(poly), rtol=1e-9)


def read_poly2tri(path):
    """Outer ring, holes, Steiner points of a poly2tri .dat file."""
    sections = [[]]
    kinds = ["outer"]
    for line in path.read_text().split("\n"):
        word = line.strip()
        if not word:
            continue
        if word in ("HOLE", "STEINER"):
            sections.append([])
            kinds.append(word.lower())
            continue
        sections[-1].append([float(v) for v in word.split()[:2]])
    outer = sections[0]
    holes = [s for s, k in zip(sections, kinds) if k == "hole"]
    steiner = [p for s, k in zip(sections, kinds) if k == "steiner" for p in s]
    return shapely.Polygon(outer, holes), steiner


@pytest.mark.parametrize("path", sorted(POLY2TRI.glob("*.dat")), ids=lambda p: p.stem)
def test_poly2tri_fixture(path):
    poly, steiner = read_poly2tri(path)
    source = [poly] + ([shapely.MultiPoint(steiner)] if steiner else [])
    tri = check(quiet(source))
    gt.assert_covers(tri, even_odd(poly), rtol=1e-9)
    slots, _ = ring_slots(poly)
    b = int((tri.halfedges < 0).sum())
    if poly.is_valid:
        # The rings are exactly the boundary (no sliver outside, e.g. at a
        # nearly flat vertex of kzer-za) ...
        assert b == slots
        if len(tri.points) == slots + len(steiner):
            # ... and with n ring vertices, h holes, s interior Steiner
            # points there are n + 2h - 2 + 2s triangles.
            assert len(tri) == slots + 2 * len(poly.interiors) - 2 + 2 * len(steiner)


def test_fixture_files_have_licences():
    for folder in (EARCUT, POLY2TRI):
        assert (folder / "LICENSE").exists() and (folder / "SOURCE.txt").exists()


# ====================================================================== basics


def test_square_with_hole():
    poly = shapely.Polygon([(0, 0), (4, 0), (4, 4), (0, 4)],
                           holes=[[(1, 1), (1, 3), (3, 3), (3, 1)]])
    tri = check(geotri.triangulate(poly))
    assert len(tri) == 8 + 2 - 2
    assert (tri.region == 0).all()
    assert tri.clipped
    assert len(tri.segments) == 8
    assert tri.constrained.sum() == 8   # every boundary edge, seen from its triangle
    gt.assert_covers(tri, poly)


def test_pslg_form_and_source_rows():
    xy = [[0, 0], [4, 0], [4, 4], [0, 4], [1, 1], [1, 1]]
    tri = check(geotri.triangulate(xy, [[0, 1], [1, 2], [2, 3], [3, 0]]))
    assert len(tri.points) == 5
    assert tri.vertex_of_input[4] == tri.vertex_of_input[5]
    assert tri.source_index[tri.vertex_of_input[5]] == 4
    np.testing.assert_array_equal(tri.points[tri.vertex_of_input], np.asarray(xy, float))


def test_geometry_rows_are_get_coordinates_order():
    geoms = [shapely.Point(9, 9),
             shapely.Polygon([(0, 0), (4, 0), (4, 4)], holes=[[(1, 0.5), (3, 0.5), (3, 2)]]),
             shapely.LineString([(0, 5), (5, 5)])]
    tri = check(geotri.triangulate(geoms, exterior="keep"))
    rows = shapely.get_coordinates(geoms)
    assert len(tri.vertex_of_input) == len(rows)
    np.testing.assert_array_equal(tri.points[tri.vertex_of_input], rows)


def test_exterior_auto_for_lines_keeps_hull():
    lines = shapely.MultiLineString([[(0, 0), (2, 2)], [(0, 2), (2, 0)]])
    tri = check(geotri.triangulate(lines))
    assert not tri.clipped
    assert (tri.region == -1).all()
    assert math.isclose(sum(p.area for p in tri.to_shapely()), 4.0)


def test_exterior_remove_without_polygons_is_triangles_behaviour():
    ring = shapely.LinearRing([(0, 0), (4, 0), (4, 4), (0, 4)])
    extra = shapely.MultiPoint([(-1, -1), (6, 2), (2, 7)])
    tri = check(geotri.triangulate([ring, extra], exterior="remove"))
    assert math.isclose(math.fsum(p.area for p in tri.to_shapely()), 16.0)
    keep = check(geotri.triangulate([ring, extra], exterior="keep"))
    assert len(keep) > len(tri)


def test_exterior_keep_with_polygon_tags_regions():
    poly = shapely.box(1, 1, 2, 2)
    tri = check(geotri.triangulate([shapely.MultiPoint([(0, 0), (3, 0), (3, 3), (0, 3)]),
                                    poly], exterior="keep"))
    inside = tri.region == 1
    assert math.isclose(sum(p.area for p in tri.to_shapely()[inside]), 1.0)
    assert math.isclose(sum(p.area for p in tri.to_shapely()), 9.0)


def test_to_shapely_with_z():
    tri = check(geotri.triangulate([[0, 0, 1], [2, 0, 2], [0, 2, 3]], [[0, 1]]))
    polys = tri.to_shapely()
    assert polys[0].has_z
    assert sorted(shapely.get_coordinates(polys[0], include_z=True)[:3, 2]) == [1, 2, 3]


# ====================================================================== messy input


def test_x_crossing_gets_one_vertex_with_interpolated_z():
    xy = [[0, 0, 0], [2, 2, 4], [0, 2, 100], [2, 0, 100]]
    tri = check(geotri.triangulate(xy, [[0, 1], [2, 3]]))
    new = np.flatnonzero(tri.source_index < 0)
    assert len(new) == 1
    assert tri.points[new[0]].tolist() == [1.0, 1.0]
    assert tri.z[new[0]] == 2.0          # along the first segment, 0 -> 4
    assert len(tri.segments) == 4


def test_grid_of_crossing_lines():
    lines = ([shapely.LineString([(0, y), (10, y)]) for y in (2, 4, 6, 8)]
             + [shapely.LineString([(x, 0), (x, 10)]) for x in (3, 5, 7)])
    tri = check(geotri.triangulate(lines))
    assert int((tri.source_index < 0).sum()) == 12
    assert len(tri.segments) == 4 * 4 + 3 * 5


def test_three_lines_through_one_point():
    lines = [shapely.LineString([(-1, 0), (1, 0)]), shapely.LineString([(0, -1), (0, 1)]),
             shapely.LineString([(-1, -1), (1, 1)])]
    tri = check(geotri.triangulate(lines))
    assert int((tri.source_index < 0).sum()) == 1
    assert len(tri.segments) == 6


def test_collinear_overlapping_segments():
    xy = [[0, 0], [4, 0], [2, 0], [6, 0], [3, 3]]
    tri = check(geotri.triangulate(xy, [[0, 1], [2, 3], [0, 3]]))
    segs = {tuple(sorted(tri.points[s, 0].tolist())) for s in tri.segments}
    assert segs == {(0.0, 2.0), (2.0, 4.0), (4.0, 6.0)}


def test_vertex_on_segment_splits_it():
    xy = [[0, 0], [4, 0], [2, 0], [2, 3]]
    tri = check(geotri.triangulate(xy, [[0, 1]]))
    assert len(tri.segments) == 2


def test_exact_duplicates_merge_and_duplicate_segments():
    xy = [[0, 0], [1, 0], [0, 1], [0, 0], [1, 0]]
    tri = check(geotri.triangulate(xy, [[0, 1], [3, 4], [1, 0]]))
    assert len(tri.points) == 3
    assert len(tri.segments) == 1


def test_snapping_with_tolerance():
    a = shapely.Polygon([(0, 0), (1, 0), (1, 1), (0, 1)])
    b = shapely.Polygon([(1 + 1e-9, 0), (2, 0), (2, 1), (1 + 1e-9, 1 - 1e-9)])
    loose = check(quiet([a, b]))
    tight = check(geotri.triangulate([a, b], tolerance=1e-6))
    assert len(tight.points) == 6 < len(loose.points)
    rows = tight.vertex_of_input
    coords = shapely.get_coordinates([a, b])
    # The snapped rows take their cluster's first coordinates.
    assert (tight.points[rows[coords[:, 0] > 1.0 - 1e-6][coords[coords[:, 0] > 1 - 1e-6][:, 0]
                                                             < 1.5]][:, 0] == 1.0).all()
    assert set(tight.region.tolist()) == {0, 1}


def test_tolerance_rejects_bad_values():
    with pytest.raises(geotri.InputError):
        geotri.triangulate(shapely.box(0, 0, 1, 1), tolerance=-1)
    with pytest.raises(geotri.InputError):
        geotri.triangulate(shapely.box(0, 0, 1, 1), tolerance=float("nan"))


def test_hole_touching_outer_ring():
    poly = shapely.Polygon([(0, 0), (4, 0), (4, 4), (0, 4)],
                           holes=[[(0, 2), (2, 1), (2, 3)]])
    assert poly.is_valid
    tri = check(geotri.triangulate(poly))
    gt.assert_covers(tri, poly)


def test_polygons_sharing_an_edge():
    a = shapely.box(0, 0, 1, 1)
    b = shapely.box(1, 0, 2, 1)
    tri = check(geotri.triangulate([a, b]))
    assert len(tri.points) == 6
    gt.assert_covers(tri, shapely.box(0, 0, 2, 1))
    areas = np.array([p.area for p in tri.to_shapely()])
    assert math.isclose(areas[tri.region == 0].sum(), 1) and \
        math.isclose(areas[tri.region == 1].sum(), 1)


def test_overlapping_polygons_region_is_first():
    a = shapely.box(0, 0, 2, 2)
    b = shapely.box(1, 1, 3, 3)
    tri = check(geotri.triangulate([a, b]))
    areas = np.array([p.area for p in tri.to_shapely()])
    assert math.isclose(areas[tri.region == 0].sum(), 4)
    assert math.isclose(areas[tri.region == 1].sum(), 3)


def test_nested_rings_island_in_lake_in_island():
    island = shapely.Polygon(shapely.box(0, 0, 10, 10).exterior.coords,
                             holes=[shapely.box(2, 2, 8, 8).exterior.coords])
    inner = shapely.box(4, 4, 6, 6)
    tri = check(geotri.triangulate([island, inner]))
    areas = np.array([p.area for p in tri.to_shapely()])
    assert math.isclose(areas[tri.region == 0].sum(), 100 - 36)
    assert math.isclose(areas[tri.region == 1].sum(), 4)
    assert math.isclose(areas.sum(), 68)


def test_bow_tie_warns_and_uses_even_odd():
    bow = shapely.Polygon([(0, 0), (2, 2), (2, 0), (0, 2)])
    with pytest.warns(geotri.GeotriWarning, match="feature 1"):
        tri = geotri.triangulate([shapely.box(5, 5, 6, 6), bow])
    check(tri)
    assert int((tri.source_index < 0).sum()) == 1
    areas = np.array([p.area for p in tri.to_shapely()])
    assert math.isclose(areas[tri.region == 1].sum(), 2.0)


def _self_intersection_warning(geoms):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        geotri.triangulate(geoms)
    return [str(w.message) for w in caught if "intersect themselves" in str(w.message)]


def _geos_self_intersecting(geoms):
    """Features with a part GEOS calls self-intersecting (the warning's rule)."""
    feats = set()
    for i, g in enumerate(geoms):
        for part in shapely.get_parts(g):
            if "Self-intersection" in shapely.is_valid_reason(part):
                feats.add(i)
    return sorted(feats)


@pytest.mark.parametrize("seed", range(4))
def test_self_intersection_warning_agrees_with_geos(seed):
    # Rings on a small grid: crossings, touching rings, spikes, shared and
    # repeated edges, holes on the shell, neighbours sharing borders.
    rng = np.random.default_rng(seed)
    for _ in range(40):
        geoms = []
        for f in range(int(rng.integers(1, 4))):
            shell = rng.integers(0, 6, (int(rng.integers(3, 8)), 2)) + 10 * int(rng.integers(0, 2))
            holes = [rng.integers(0, 6, (int(rng.integers(3, 5)), 2))] if rng.random() < 0.5 else []
            geoms.append(shapely.Polygon(shell.astype(float), [h.astype(float) for h in holes]))
        expected = _geos_self_intersecting(geoms)
        got = _self_intersection_warning(geoms)
        if expected:
            assert len(got) == 1 and f"feature {', '.join(map(str, expected))};" in got[0]
        else:
            assert got == []


def test_empty_geometries_warn_with_index():
    with pytest.warns(geotri.GeotriWarning, match=r"feature 1, 3"):
        tri = geotri.triangulate([shapely.box(0, 0, 1, 1), shapely.Polygon(),
                                  shapely.box(2, 0, 3, 1), None])
    check(tri)
    assert set(tri.region.tolist()) == {0, 2}


def test_repeated_ring_and_line_vertices_are_dropped_silently():
    # Routine in real data: the ring and the line keep their shape.
    poly = shapely.Polygon([(0, 0), (1, 0), (1, 0), (1, 1), (0, 1)])
    line = shapely.LineString([(0, 0), (0, 0), (1, 1), (1, 1)])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        tri = check(geotri.triangulate([poly, line]))
    assert len(tri) == 2
    assert {tuple(sorted(e)) for e in tri.segments.tolist()} >= {(0, 2)}


def zero_length_warnings(record):
    return [w for w in record if "zero-length" in str(w.message) or
            "zero length" in str(w.message)]


@pytest.mark.parametrize("points, segments, rows", [
    ([[0, 0], [1, 0], [1, 0], [0, 1]], [[1, 2]], "row 0"),          # from the issue
    ([[0, 0], [1, 0], [0, 1]], [[0, 1], [2, 2], [1, 2], [0, 0]], "row 1, 3"),
    ([[0, 0], [1, 0], [1, 0], [0, 1]], [[0, 3], [2, 1], [3, 1]], "row 1"),
])
def test_zero_length_segments_are_dropped_with_one_warning(points, segments, rows):
    # Used to raise IndexError (every segment dropped) or InputError (a
    # segment joining a row to itself); Triangle, CGAL and CDT accept them.
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        tri = check(geotri.triangulate(points, segments))
    zero = zero_length_warnings(record)
    assert len(zero) == 1 and issubclass(zero[0].category, geotri.GeotriWarning)
    assert f"segments {rows}:" in str(zero[0].message)
    assert len(tri) == 1
    seg = np.asarray(segments)
    v = tri.vertex_of_input
    kept = np.flatnonzero(v[seg[:, 0]] != v[seg[:, 1]])
    named = tri.edge_segment >= 0
    assert sorted(set(tri.edge_segment[named].tolist())) == kept.tolist()
    assert (named == tri._fixed).all()


def test_zero_length_lines_are_dropped_with_one_warning():
    lines = [shapely.LineString([(0, 0), (0, 0)]), shapely.LineString([(1, 0), (1, 0), (1, 0)]),
             shapely.LineString([(0, 1), (0, 1)]), shapely.LineString([(2, 2), (3, 2)])]
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        tri = check(geotri.triangulate(lines))
    zero = zero_length_warnings(record)
    assert len(zero) == 1 and "feature 0, 1, 2:" in str(zero[0].message)
    assert len(tri.points) == 5 and len(tri.segments) == 1
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        tri = check(geotri.triangulate(lines[:3]))
    assert len(zero_length_warnings(record)) == 1
    assert len(tri) == 1 and len(tri.segments) == 0


def test_hole_seeds():
    xy = [[0, 0], [6, 0], [6, 6], [0, 6], [2, 2], [4, 2], [4, 4], [2, 4]]
    seg = [[0, 1], [1, 2], [2, 3], [3, 0], [4, 5], [5, 6], [6, 7], [7, 4]]
    tri = check(geotri.triangulate(xy, seg, holes=[[3, 3]]))
    assert math.isclose(math.fsum(p.area for p in tri.to_shapely()), 32.0)
    tri = check(geotri.triangulate(xy, seg, holes=[[3, 3]], exterior="remove"))
    assert math.isclose(math.fsum(p.area for p in tri.to_shapely()), 32.0)
    tri = check(geotri.triangulate(xy, seg, holes=[[1, 1]]))
    assert math.isclose(math.fsum(p.area for p in tri.to_shapely()), 4.0)
    tri = check(geotri.triangulate(xy, seg, holes=[[50, 50]]))   # outside: no effect
    assert len(tri) == 10


def test_hole_seed_in_polygon_with_lines():
    poly = shapely.box(0, 0, 4, 4)
    cut = shapely.LinearRing([(1, 1), (3, 1), (3, 3), (1, 3)])
    tri = check(geotri.triangulate([poly, cut], holes=[(2, 2)]))
    assert math.isclose(math.fsum(p.area for p in tri.to_shapely()), 12.0)


def test_vertex_dropped_with_exterior_maps_to_minus_one():
    tri = check(geotri.triangulate([shapely.box(0, 0, 1, 1), shapely.Point(5, 5)]))
    assert tri.vertex_of_input[-1] == -1
    assert len(tri.points) == 4


def test_line_crossing_out_of_polygon():
    poly = shapely.box(0, 0, 2, 2)
    line = shapely.LineString([(1, 1), (3, 1)])
    tri = check(geotri.triangulate([poly, line]))
    gt.assert_covers(tri, poly)
    assert int((tri.source_index < 0).sum()) == 1


def test_degenerate_input_warns():
    with pytest.warns(geotri.DegenerateInputWarning):
        tri = geotri.triangulate(shapely.LineString([(0, 0), (1, 1), (2, 2)]))
    assert len(tri) == 0


# ====================================================================== errors


@pytest.mark.parametrize("source, segments, match", [
    ([[0, 0], [1, np.nan], [0, 1]], [[0, 1]], "row 1"),
    ([[0, 0, 0, 0]], [[0, 0]], "shape"),
    ([[0, 0], [1, 0], [0, 1]], [[0, 3]], "row 0"),
    ([[0, 0], [1, 0], [0, 1]], [[0, 1, 2]], "shape"),
    ([[0, 0], [1, 0], [0, 1]], [[0.5, 1]], "integers"),
])
def test_pslg_errors(source, segments, match):
    with pytest.raises(geotri.InputError, match=match):
        geotri.triangulate(source, segments)


def test_geometry_nan_names_feature():
    bad = shapely.LineString([(0, 0), (np.nan, 1)])
    with pytest.raises(geotri.InputError, match="feature 1"):
        geotri.triangulate([shapely.box(0, 0, 1, 1), bad])


def test_unknown_exterior():
    with pytest.raises(geotri.InputError, match="exterior"):
        geotri.triangulate(shapely.box(0, 0, 1, 1), exterior="outside")


def test_not_geometries():
    with pytest.raises(geotri.InputError, match="feature 1"):
        geotri.triangulate([shapely.box(0, 0, 1, 1), "square"])


def test_bad_hole_seeds():
    with pytest.raises(geotri.InputError, match="holes"):
        geotri.triangulate(shapely.box(0, 0, 1, 1), holes=[[1, 2, 3]])


def test_validate_catches_a_missing_segment():
    # The diagonal 1-3 is the one the tie rule chooses: unflagged, it is
    # still a Delaunay edge, and only the segment is missing.
    xy = [[0, 0], [2, 0], [2, 2], [0, 2]]
    tri = geotri.triangulate(xy, [[1, 3]])
    tri._fixed[:] = False
    with pytest.raises(geotri.ValidationError, match="segment 0"):
        tri.validate()


def test_validate_catches_a_wrong_area():
    tri = geotri.triangulate(shapely.box(0, 0, 2, 2))
    tri._domain = lambda: shapely.box(0, 0, 2, 2.5)
    with pytest.raises(geotri.ValidationError, match="area"):
        tri.validate()


def test_validate_catches_a_filled_hole_seed():
    xy = [[0, 0], [6, 0], [6, 6], [0, 6], [2, 2], [4, 2], [4, 4], [2, 4]]
    seg = [[4, 5], [5, 6], [6, 7], [7, 4]]
    tri = geotri.triangulate(xy, seg)
    tri._hole_seeds = np.array([[3.0, 2.5]])
    with pytest.raises(geotri.ValidationError, match="hole seed 0"):
        tri.validate()


# ====================================================================== properties


def soup(coord):
    pts = st.tuples(coord, coord)
    return st.lists(st.tuples(pts, pts).filter(lambda s: s[0] != s[1]),
                    min_size=1, max_size=25)


def segments_to_pslg(segs, extra=()):
    pts = [p for s in segs for p in s] + list(extra)
    xy = np.array(pts, dtype=float)
    seg = np.arange(2 * len(segs)).reshape(-1, 2)
    return xy, seg


BOX = [(-1, -1), (31, -1), (31, 31), (-1, 31)]   # keeps the soup non-collinear


@FAST
@given(soup(st.integers(0, 30)), st.sampled_from(["keep", "remove"]))
def test_integer_segment_soup(segs, exterior):
    # Duplicates repeat, the small grid forces touching, overlapping and
    # collinear segments and crossings at vertices.
    segs = segs + segs[: len(segs) // 4]
    xy, seg = segments_to_pslg(segs, BOX)
    tri = check(quiet(xy, segments=seg, exterior=exterior))
    if exterior == "keep":
        assert not tri.clipped


FLOAT_FRAME = [(-0.1, -0.1), (1.1, -0.1), (0.5, 1.2)]


@FAST
@given(soup(st.floats(0, 1, allow_nan=False, allow_subnormal=False, width=64).filter(
    lambda v: v == 0 or v >= 2.0 ** -200)))           # the exact range
def test_float_segment_soup(segs):
    xy, seg = segments_to_pslg(segs, FLOAT_FRAME)
    check(quiet(xy, segments=seg))


@FAST
@given(soup(st.floats(-1e6, 1e6, allow_nan=False, allow_subnormal=False).map(
    lambda v: 6.7e6 + v)))
def test_float_segment_soup_far_from_origin(segs):
    # Projected (UTM-like) coordinates: large offsets, metre-scale detail.
    xy, seg = segments_to_pslg(segs, [(6.7e6 - 2e6, 6.7e6 - 2e6), (6.7e6 + 2e6, 6.7e6 - 2e6),
                                      (6.7e6, 6.7e6 + 2e6)])
    check(quiet(xy, segments=seg))


# Found by test_float_segment_soup with subnormal coordinates (the CDT kernel
# failed on them); such coordinates next to ordinary ones are outside the exact
# range (geotri._validate.COORD_MIN) and are refused at the door.
@pytest.mark.parametrize("segs", [
    [((0.0, 0.0), (0.0, 2.225073858507203e-309)), ((0.0, 0.0), (1.7305913403331594e-201, 0.0))],
    [((0.0, 0.0), (0.0, 2.220446049250313e-16)), ((0.0, 0.0), (0.0, 2.225073858507203e-309))],
    [((0.0, 0.0), (0.0, 1.7305913403331594e-201))],
], ids=["not-locally-delaunay", "walk-left-the-mesh", "tiny-segment"])
def test_subnormal_and_tiny_segments_are_refused(segs):
    xy, seg = segments_to_pslg(segs, FLOAT_FRAME)
    with pytest.raises(geotri.InputError, match=r"source: row \d+ .*outside the range"):
        geotri.triangulate(xy, segments=seg)


def test_vertex_on_segment_after_crossing():
    # Regression: the piece of (7,16)-(29,5) after a rounded crossing used to
    # miss vertex (11,14), which lies exactly on the segment, so the face
    # (11,14)-(12,14)-crossing leaked (area check: 16.29 vs 16.47).
    segs = [((0, 0), (12, 14)), ((7, 17), (8, 0)), ((11, 14), (12, 14)), ((7, 16), (29, 5)),
            ((0, 0), (12, 14))]
    xy, seg = segments_to_pslg(segs, BOX)
    check(quiet(xy, segments=seg, exterior="remove"))


@pytest.mark.parametrize("segs", [
    [((0.0, 0.0), (1.0, 1.175494351e-38)), ((0.0, 1.0), (1.0, 0.0))],
    [((0.0, 0.0), (0.0, 1.7305913403331594e-60))],
], ids=["crossing-rounds-to-vertex", "tiny-segment"])
def test_tiny_float_segments(segs):
    xy, seg = segments_to_pslg(segs, FLOAT_FRAME)
    check(quiet(xy, segments=seg))


@FAST
@given(soup(st.integers(0, 30)), st.lists(st.tuples(st.integers(0, 30), st.integers(0, 30)),
                                          max_size=3))
def test_soup_with_hole_seeds(segs, seeds):
    xy, seg = segments_to_pslg(segs, BOX)
    seeds = np.array(seeds, float).reshape(-1, 2) + 0.25
    # A seed exactly on a segment is ill-posed once crossings are rounded
    # (which side of the rounded pieces it falls on is arbitrary): skip those.
    a, b = xy[seg[:, 0]], xy[seg[:, 1]]
    for p in seeds:
        on = ((orient2d(a, b, p) == 0) & (np.minimum(a, b) <= p).all(axis=1)
              & (np.maximum(a, b) >= p).all(axis=1))
        assume(not on.any())
    check(quiet(xy, segments=seg, holes=seeds))


@FAST
@given(st.lists(st.tuples(st.integers(-20, 20), st.integers(-20, 20)), min_size=3,
                max_size=12))
def test_random_rings_even_odd(coords):
    ring = shapely.Polygon(coords + [coords[0]]) if len(set(coords)) >= 3 else None
    if ring is None or ring.area == 0:
        return
    tri = check(quiet([ring, shapely.MultiPoint([(-30, -30), (30, -30), (0, 30)])]))
    if len(tri):
        gt.assert_covers(tri, even_odd(ring))


# ====================================================================== references


def random_polygon(rng, n_vertices, holes=0):
    """A random valid float polygon: a star-shaped ring, optional small holes."""
    angles = np.sort(rng.uniform(0, 2 * np.pi, n_vertices))
    radii = rng.uniform(5, 10, n_vertices)
    shell = np.c_[radii * np.cos(angles), radii * np.sin(angles)]
    hole_rings = []
    for k in range(holes):
        c = rng.uniform(-1.5, 1.5, 2) + [0, 0]
        a = np.sort(rng.uniform(0, 2 * np.pi, 5))
        r = rng.uniform(0.2, 0.5, 5)
        hole_rings.append((c + 1.2 * k) + np.c_[r * np.cos(a), r * np.sin(a)])
    poly = shapely.Polygon(shell, hole_rings)
    return poly if poly.is_valid else shapely.Polygon(shell)


@pytest.mark.parametrize("seed", range(20))
def test_matches_shapely_constrained_delaunay(seed):
    rng = np.random.default_rng(seed)
    poly = random_polygon(rng, int(rng.integers(5, 60)), holes=int(rng.integers(0, 3)))
    tri = check(geotri.triangulate(poly))
    ref = shapely.get_parts(shapely.constrained_delaunay_triangles(poly))
    assert len(tri) == len(ref)
    # Random floats: no four cocircular points, the CDT is unique.
    ref_set = {frozenset(map(tuple, np.asarray(t.exterior.coords)[:3].tolist())) for t in ref}
    assert triangle_set(tri.points, tri.triangles) == ref_set


@pytest.mark.parametrize("seed", range(10))
def test_matches_triangle_on_pslg(seed):
    rng = np.random.default_rng(100 + seed)
    poly = random_polygon(rng, int(rng.integers(5, 60)), holes=int(rng.integers(0, 3)))
    extra = rng.uniform(-4, 4, (int(rng.integers(0, 20)), 2))
    extra = extra[shapely.contains_xy(poly, extra[:, 0], extra[:, 1])]
    rings = [np.asarray(r.coords)[:-1] for r in [poly.exterior, *poly.interiors]]
    xy = np.concatenate(rings + [extra])
    seg, start = [], 0
    for r in rings:
        idx = start + np.arange(len(r))
        seg.append(np.c_[idx, np.roll(idx, -1)])
        start += len(r)
    seg = np.concatenate(seg)
    hole_seeds = [np.asarray(shapely.Polygon(r).representative_point().coords)[0]
                  for r in rings[1:]]
    ours = check(geotri.triangulate(xy, seg, holes=hole_seeds or None, exterior="remove"))
    pslg = {"vertices": xy, "segments": seg}
    if hole_seeds:
        pslg["holes"] = np.array(hole_seeds)
    ref = shewchuk.triangulate(pslg, "pQ")
    assert len(ours) == len(ref["triangles"])
    assert triangle_set(ours.points, ours.triangles) == triangle_set(ref["vertices"],
                                                                    ref["triangles"])


def test_union_of_self_touching_pieces():
    # Found by test_random_rings_even_odd.  The even-odd inside of this
    # self-touching ring is 64.81 (a Monte Carlo crossing count agrees); GEOS
    # (3.14.1) unions its pieces to 46.77, so validate() must not union a
    # single polygon part (geotri.constrained.union_tree returns it as is).
    coords = [(12, 0), (0, 0), (0, 1), (0, 0), (-7, -10), (0, -15), (-1, -1), (0, 0),
              (0, 1), (-11, -15), (0, -3)]
    ring = shapely.Polygon(coords + [coords[0]])
    tri = check(quiet([ring, shapely.MultiPoint([(-30, -30), (30, -30), (0, 30)])]))
    assert tri._domain().area == pytest.approx(64.8109488312964)
    assert math.fsum(p.area for p in tri.to_shapely()) == pytest.approx(64.8109488312964)


def test_edge_segment_names_the_input_row_despite_dropped_pieces():
    # Row 1 is zero-length (dropped with a warning): the rows after it keep their numbers.
    pts = np.array([[0, 0], [4, 0], [4, 4], [0, 4], [4, 0]], float)
    segs = np.array([[0, 1], [1, 4], [1, 2], [2, 3], [3, 0]])
    with pytest.warns(geotri.GeotriWarning):
        tri = geotri.triangulate(pts, segs).validate()
    named = tri.edge_segment >= 0
    assert (named == tri._fixed).all()
    rows = tri.edge_segment[named]
    assert sorted(set(rows.tolist())) == [0, 2, 3, 4]
    for e, row in zip(np.flatnonzero(named), rows):
        a = tri.triangles.flat[e]
        b = tri.triangles.flat[e - e % 3 + (e + 1) % 3]
        want = {tri.vertex_of_input[segs[row, 0]], tri.vertex_of_input[segs[row, 1]]}
        assert {a, b} == want


# ---------------------------------------------------------- the exact range


def test_geometries_outside_the_exact_range_are_refused():
    # Used to return no triangles (box) or a triangulation failing validate().
    with pytest.raises(geotri.InputError, match=r"source: feature 0 \(row 0\).*2\*\*200"):
        geotri.triangulate(shapely.box(0, 0, 1e300, 1e300))
    lines = [shapely.LineString([(0, 0), (1, 1)]), shapely.LineString([(1e-300, 0), (1e300, 1)])]
    with pytest.raises(geotri.InputError, match=r"source: feature 1 \(row 2\)"):
        geotri.triangulate(lines)
    with pytest.raises(geotri.InputError, match=r"holes: row 1 "):
        geotri.triangulate(shapely.box(0, 0, 1, 1), holes=[[0.5, 0.5], [1e-100, 0.5]])


def test_refine_refuses_a_triangulation_outside_the_exact_range():
    tri = geotri.Triangulation(np.array([[0, 0], [1e300, 0], [0, 1e300]], float),
                               np.array([0, 1, 2]), np.array([-1, -1, -1]))
    with pytest.raises(geotri.InputError, match=r"refine: tri.points: row 1"):
        geotri.refine(tri, min_angle=20)


@pytest.mark.parametrize("exponent", [-200, 199])
def test_refined_mesh_at_the_edges_of_the_exact_range(exponent):
    # At 2**+-300 the refinement silently stopped (overflowing squares) or
    # divided by zero; the door keeps the kernels inside the range they handle.
    s = 2.0 ** exponent
    poly = shapely.Polygon([(1, 1), (2, 1), (2, 2), (1.5, 1.4), (1, 2)],
                           [[(1.1, 1.1), (1.2, 1.1), (1.2, 1.2)]])
    mesh = geotri.triangulate(shapely.affinity.scale(poly, s, s, origin=(0, 0)), min_angle=25)
    check(mesh)
    assert mesh.refinement_complete and mesh.steiner_count > 0
    assert mesh.min_angles.min() >= 25
    unscaled = check(geotri.triangulate(poly, min_angle=25))
    assert len(mesh) == len(unscaled)


def test_masked_segments_and_complex_holes_are_refused():
    pts = [[0, 0], [1, 0], [1, 1], [0, 1]]
    seg = np.ma.masked_array([[0, 1], [1, 2], [2, 3]], mask=[[0, 0], [0, 1], [0, 0]])
    with pytest.raises(geotri.InputError, match=r"^segments: row 1 is masked"):
        geotri.triangulate(pts, seg)
    with pytest.raises(geotri.InputError, match=r"^holes: complex numbers"):
        geotri.triangulate(shapely.box(0, 0, 1, 1), holes=np.array([[0.5, 0.5j]]))
    with pytest.raises(geotri.InputError, match=r"^source: complex numbers"):
        geotri.triangulate(np.array(pts, complex), [[0, 1]])


def test_the_sweep_under_a_cdt_reports_progress_and_a_raise_stops_it(monkeypatch):
    """#20.2: triangulate passes its progress to the Delaunay sweep, whose
    chunks of points are the steps a cancel acts between."""
    from geotri._kernels import delaunay_sweep as sweep
    monkeypatch.setattr(sweep, "POINTS_PER_CALL", 500)
    rng = np.random.default_rng(5)
    xy = np.concatenate([[[0, 0], [100, 0], [100, 100], [0, 100]], rng.random((5000, 2)) * 100])
    segments = [[0, 1], [1, 2], [2, 3], [3, 0], [0, 2]]
    messages = []
    tri = check(geotri.triangulate(xy, segments, progress=lambda f, m: messages.append(m)))
    assert messages.count("Delaunay sweep") == 11                 # 5004 points, 500 a call
    assert messages.index("Delaunay sweep") == 0
    assert np.array_equal(tri.triangles, check(geotri.triangulate(xy, segments)).triangles)

    class Canceled(Exception):
        pass

    def cancel(fraction, message):
        messages.append(message)
        raise Canceled

    messages.clear()
    with pytest.raises(Canceled):
        geotri.triangulate(xy, segments, progress=cancel)
    assert messages == ["Delaunay sweep"]

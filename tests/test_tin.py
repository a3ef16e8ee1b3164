"""geotri.tin.build_tin and the Tin products, against independent oracles."""
import math
import warnings

import numpy as np
import pytest
import shapely

import geotri
from geotri.errors import GeotriError, InputError
from geotri.tin import (BOUNDARY, CROSSING, HARD, SOFT, STEINER, ExtrapolatedZWarning, Layer,
                        build_tin)

SQUARE = [[0, 0, 0], [10, 0, 0], [10, 10, 0], [0, 10, 0]]


def random_points(n=300, seed=0, size=100.0, z=None):
    rng = np.random.default_rng(seed)
    xy = rng.random((n, 2)) * size
    values = rng.random(n) * 50 if z is None else z(xy)
    return np.column_stack([xy, values])


def along(line, count=41):
    """Points evenly spaced along a shapely line and the line's own z there."""
    d = np.linspace(0, line.length, count)
    pts = shapely.line_interpolate_point(line, d)
    coords = shapely.get_coordinates(line, include_z=True)
    steps = np.concatenate([[0], np.cumsum(np.hypot(*np.diff(coords[:, :2], axis=0).T))])
    return shapely.get_coordinates(pts), np.interp(d, steps, coords[:, 2])


# --- points ---------------------------------------------------------------------

def test_tin_passes_through_every_point_exactly():
    pts = random_points(500, seed=1)
    tin = build_tin(pts).validate()
    vertex = tin.vertex_of_input[:len(pts)]
    assert (vertex >= 0).all()
    assert np.array_equal(tin.z[vertex], pts[:, 2])
    assert np.array_equal(tin.points[vertex], pts[:, :2])
    assert np.array_equal(tin.interpolate(pts[:, 0], pts[:, 1]), pts[:, 2])


def test_points_keep_layer_and_feature_ids():
    pts = random_points(50, seed=2)
    layer = Layer(shapely.points(pts), fid=np.arange(100, 150), name="survey")
    tin = build_tin(layer).validate()
    v = tin.vertex_of_input[:50]
    assert [tin.layers[i] for i in tin.vertex_layer[v]] == ["survey"] * 50
    assert tin.vertex_fid[v].tolist() == list(range(100, 150))


def test_interpolate_is_linear_on_a_plane_and_nan_outside():
    plane = lambda xy: 2.0 * xy[:, 0] - 0.5 * xy[:, 1] + 7.0  # noqa: E731
    pts = random_points(200, seed=3, z=plane)
    tin = build_tin(pts).validate()
    rng = np.random.default_rng(4)
    q = rng.random((1000, 2)) * 100
    inside = shapely.contains_xy(shapely.convex_hull(shapely.multipoints(pts[:, :2])),
                                 q[:, 0], q[:, 1])
    got = tin.interpolate(q[:, 0], q[:, 1])
    assert np.allclose(got[inside], plane(q[inside]), rtol=0, atol=1e-9)
    assert np.isnan(tin.interpolate(-1.0, 50.0))


# --- hard breaklines and crossings --------------------------------------------------

def test_hard_breakline_z_is_the_lines_own_z():
    pts = random_points(400, seed=5)
    line = shapely.LineString([(5, 5, 100), (50, 60, 120), (95, 20, 80)])
    tin = build_tin(pts, breaklines=[line]).validate()
    q, expected = along(line)
    assert np.allclose(tin.interpolate(q[:, 0], q[:, 1]), expected, rtol=0, atol=1e-9)
    on_line = np.flatnonzero(tin.vertex_kind == HARD)
    assert len(on_line) == 3
    assert (np.asarray(tin.edge_kind) == HARD).sum() >= 2


def test_every_breakline_segment_is_a_chain_of_edges():
    pts = random_points(300, seed=6)
    rng = np.random.default_rng(7)
    lines = [shapely.LineString(np.column_stack([rng.random((4, 2)) * 100, rng.random(4) * 9]))
             for _ in range(12)]
    tin = build_tin(pts, breaklines=lines, crossing_z="max").validate()   # validate checks chains
    edge_len = np.hypot(*np.diff(tin.points[tin.segments], axis=1)[:, 0].T).sum()
    noded = shapely.union_all(shapely.force_2d(np.array(lines, dtype=object)))
    assert math.isclose(edge_len, noded.length, rel_tol=1e-9)


@pytest.mark.parametrize("rule, expected", [("min", 3.0), ("max", 7.0), ("mean", 5.0),
                                            ("first", 3.0), ("last", 7.0)])
def test_crossing_rules(rule, expected):
    river = shapely.LineString([(0, 5, 3), (10, 5, 3)])
    bridge = shapely.LineString([(5, 0, 7), (5, 10, 7)])
    tin = build_tin(SQUARE, breaklines=[river, bridge], crossing_z=rule).validate()
    made = np.flatnonzero(tin.vertex_kind == CROSSING)
    assert tin.points[made].tolist() == [[5.0, 5.0]]
    assert tin.z[made].tolist() == [expected]
    (crossing,) = tin.crossings
    assert crossing.z_values == (3.0, 7.0) and crossing.fids == (0, 1)
    assert crossing.z == expected


def test_crossing_error_rule_names_the_features():
    river = Layer([shapely.LineString([(0, 5, 3), (10, 5, 3)])], fid=[41], name="rivers")
    road = Layer([shapely.LineString([(5, 0, 7), (5, 10, 7)])], fid=[9], name="roads")
    with pytest.raises(GeotriError, match=r"rivers' feature 41 z=3 vs layer 'roads' feature 9"):
        build_tin(SQUARE, breaklines=[river, road], crossing_z="error")


def test_crossings_within_z_tolerance_are_not_reported():
    a = shapely.LineString([(0, 5, 3.0), (10, 5, 3.0)])
    b = shapely.LineString([(5, 0, 3.05), (5, 10, 3.05)])
    tin = build_tin(SQUARE, breaklines=[a, b], z_tolerance=0.1, crossing_z="error").validate()
    assert tin.crossings == []
    assert tin.z[tin.vertex_kind == CROSSING].tolist() == [3.0]


def test_sloped_crossing_z_is_interpolated_along_each_line():
    a = shapely.LineString([(1, 1, 1), (9, 9, 9)])        # z 4 at (4, 4)
    b = shapely.LineString([(0, 8, 0), (8, 0, 16)])       # z 8 at (4, 4)
    tin = build_tin(SQUARE, breaklines=[a, b], crossing_z="mean").validate()
    (c,) = tin.crossings
    assert np.allclose(c.z_values, (4.0, 8.0)) and math.isclose(c.z, 6.0)


def test_breakline_z_from_a_field_overrides_the_geometry():
    contour = Layer([shapely.LineString([(1, 2), (9, 2)])], z=[42.0], name="contours")
    tin = build_tin(SQUARE, breaklines=contour).validate()
    assert np.array_equal(tin.interpolate([1, 5, 9], [2, 2, 2]), [42.0, 42.0, 42.0])


# --- soft breaklines ---------------------------------------------------------------

def test_soft_breakline_vertices_take_the_surface_z():
    pts = random_points(300, seed=8)
    soft = shapely.LineString([(10, 10), (40, 80), (90, 30)])
    tin = build_tin(pts, soft_breaklines=[soft]).validate()
    plain = build_tin(pts).validate()
    v = np.flatnonzero(tin.vertex_kind == SOFT)
    assert len(v) == 3
    assert np.allclose(tin.z[v], plain.interpolate(tin.points[v, 0], tin.points[v, 1]),
                       rtol=0, atol=1e-9)
    # Its shape is kept: constraint edges along it add up to its length.
    soft_edges = (np.asarray(tin.edge_kind) == SOFT) & (tin.halfedges < np.arange(len(tin.halfedges)))
    ends = tin.triangles.ravel()
    e = np.flatnonzero(soft_edges)
    length = np.hypot(*(tin.points[ends[e]] - tin.points[ends[e - e % 3 + (e % 3 + 1) % 3]]).T).sum()
    assert math.isclose(length, soft.length, rel_tol=1e-9)


def test_the_surface_z_of_soft_vertices_leaves_other_threads_warnings_alone(monkeypatch):
    """The surface that gives soft vertices their z is built without touching
    the process-wide warning filters: a warning issued meanwhile on another
    thread (QGIS runs algorithms in threads) is not lost."""
    import threading
    import geotri.tin as tinmod
    calls = []

    def triangulate_while_another_thread_warns(*args):
        other = threading.Thread(target=warnings.warn,
                                 args=(f"from another thread {len(calls)}",))
        other.start()
        other.join()
        calls.append(args)
        return real(*args)

    real = tinmod._triangulate
    monkeypatch.setattr(tinmod, "_triangulate", triangulate_while_another_thread_warns)
    soft = shapely.LineString([(10, 10), (40, 80), (90, 30)])
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        build_tin(random_points(200, seed=8), soft_breaklines=[soft]).validate()
    assert len(calls) == 2                # the TIN, then the surface of the points
    assert [str(w.message) for w in seen] == ["from another thread 0", "from another thread 1"]


def test_soft_vertices_beyond_collinear_points_take_the_nearest_z_with_one_warning():
    """Collinear hard data has no surface: nothing is triangulated for it, so
    no degenerate-input warning either; the soft vertices take the nearest z."""
    pts = np.array([[0, 0, 1.0], [10, 0, 2.0], [20, 0, 3.0]])
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        tin = build_tin(pts, soft_breaklines=[shapely.LineString([(0, 5), (20, 5)])]).validate()
    assert [type(w.message) for w in seen] == [ExtrapolatedZWarning]
    assert np.array_equal(tin.points[3:], [[0, 5], [20, 5]]) and np.array_equal(tin.z[3:], [1, 3])


def test_a_2d_breakline_is_soft():
    tin = build_tin(SQUARE, breaklines=[shapely.LineString([(1, 1), (9, 8)])]).validate()
    assert (tin.vertex_kind == SOFT).sum() == 2
    assert np.allclose(tin.z, 0.0)


def test_hard_line_wins_over_a_soft_one_at_a_crossing():
    hard = shapely.LineString([(0, 5, 3), (10, 5, 3)])
    soft = shapely.LineString([(5, 0), (5, 10)])
    tin = build_tin(SQUARE, breaklines=[hard], soft_breaklines=[soft]).validate()
    assert tin.z[tin.vertex_kind == CROSSING].tolist() == [3.0]
    assert tin.crossings == []


# --- boundary, holes, max_edge -----------------------------------------------------------

def test_boundary_and_holes_cut_the_domain():
    pts = random_points(400, seed=9)
    boundary = shapely.Polygon([(10, 10), (90, 15), (80, 90), (20, 80)])
    lake = shapely.Point(50, 50).buffer(12, 8)
    river = shapely.LineString([(0, 50, 5), (100, 52, 5)])       # crosses boundary and lake
    tin = build_tin(pts, breaklines=[river], boundary=boundary, holes=[lake]).validate()
    domain = boundary.difference(lake)
    assert math.isclose(tin.areas.sum(), domain.area, rel_tol=1e-9)
    centroids = shapely.points(tin.points[tin.triangles].mean(axis=1))
    assert shapely.within(centroids, domain).all()
    outside = ~shapely.covers(domain, shapely.points(pts[:, :2]))
    assert (tin.vertex_of_input[:len(pts)][outside] == -1).all()
    assert (tin.vertex_of_input[:len(pts)][~outside] >= 0).all()
    inside_river = shapely.intersection(river, domain)
    q, expected = along(shapely.LineString(shapely.get_coordinates(
        shapely.get_parts(inside_river)[0], include_z=True)), 20)
    assert np.allclose(tin.interpolate(q[:, 0], q[:, 1]), 5.0, atol=1e-9)


def test_holes_without_a_boundary():
    pts = random_points(300, seed=10)
    hole = shapely.box(30, 30, 60, 60)
    tin = build_tin(pts, holes=hole).validate()
    hull = shapely.convex_hull(shapely.multipoints(pts[:, :2]))
    assert math.isclose(tin.areas.sum(), hull.difference(hole).area, rel_tol=1e-9)


def test_region_names_the_boundary_feature():
    left, right = shapely.box(0, 0, 5, 10), shapely.box(5, 0, 10, 10)
    tin = build_tin(SQUARE + [[5, 5, 1]], boundary=Layer([left, right], fid=[7, 8])).validate()
    west = tin.points[tin.triangles].mean(axis=1)[:, 0] < 5
    assert set(tin.region[west].tolist()) == {7} and set(tin.region[~west].tolist()) == {8}


def test_max_edge_peels_the_notch_of_a_u_shape():
    grid = np.array([(x, y) for x in range(11) for y in range(11)
                     if not (3 <= x <= 7 and y >= 3)], float)
    pts = np.column_stack([grid, grid[:, 0]])
    full = build_tin(pts).validate()
    tin = build_tin(pts, max_edge=1.5).validate()
    u_shape = shapely.box(0, 0, 10, 10).difference(shapely.box(2, 2, 8, 10))
    centroids = shapely.points(tin.points[tin.triangles].mean(axis=1))
    kept_notch = tin.areas[~shapely.within(centroids, u_shape)].sum()
    # The notch is gone except where the chi-shape rule stops: a triangle
    # whose third vertex is already on the boundary stays (a simple outline).
    assert full.areas.sum() == 100 and kept_notch <= 2.0
    assert math.isclose(tin.areas.sum() - kept_notch, u_shape.area, rel_tol=1e-12)
    assert len(tin.points) == len(pts)          # no vertex lost
    assert_chi_stopping_rule(tin, 1.5)


def assert_chi_stopping_rule(tin, max_edge):
    """Each long open boundary edge has its opposite vertex on the boundary."""
    tri = tin.triangles.ravel()
    boundary = np.flatnonzero(tin.halfedges < 0)
    nxt = boundary - boundary % 3 + (boundary % 3 + 1) % 3
    prv = boundary - boundary % 3 + (boundary % 3 + 2) % 3
    on_boundary = np.zeros(len(tin.points), bool)
    on_boundary[tri[boundary]] = True
    length = np.hypot(*(tin.points[tri[nxt]] - tin.points[tri[boundary]]).T)
    long_open = (length > max_edge) & ~tin._fixed[boundary]
    assert on_boundary[tri[prv[long_open]]].all()


# --- merging -----------------------------------------------------------------------

def test_merged_points_with_different_z_are_reported():
    pts = SQUARE + [[5, 5, 10.0], [5.001, 5, 20.0]]
    tin = build_tin(pts, tolerance=0.01).validate()
    assert len(tin.points) == 5
    (conflict,) = tin.merges
    assert conflict.z_values == (10.0, 20.0) and conflict.z == 15.0
    assert tin.z[conflict.vertex] == 15.0
    assert tin.vertex_of_input[4] == tin.vertex_of_input[5]
    assert conflict.kind == "merged" and conflict.sources == ("point", "point")
    with pytest.raises(GeotriError, match="merged points with different z"):
        build_tin(pts, tolerance=0.01, merge_z="error")


def test_tolerance_merge_of_points_only_is_kind_merged_and_ignores_crossing_z():
    pts = SQUARE + [[5, 5, 10.0], [5.001, 5, 20.0]]
    tin = build_tin(pts, tolerance=0.01, crossing_z="error", merge_z="max").validate()
    (conflict,) = tin.merges
    assert conflict.kind == "merged" and conflict.sources == ("point", "point")
    assert tin.z[conflict.vertex] == 20.0 and tin.crossings == []


@pytest.mark.parametrize("rule", ["first", "last", "min", "max", "mean"])
def test_returns_repeated_with_other_z_in_any_order(rule):
    """#15.2: 30 % of the points repeated with another z (later returns),
    in file order and shuffled: points alone take the sweep's own search for
    duplicates; every row maps to the vertex at its xy, each vertex is named
    by its first row and takes the merge_z rule over its rows' z, reported
    once per vertex whose rows disagree."""
    rng = np.random.default_rng(30)
    base = np.column_stack([rng.random((3000, 2)) * 100, rng.random(3000)])
    rows = np.sort(rng.choice(3000, 900, replace=False))
    copies = base[rows] - [0, 0, 1.0]
    xyz = np.insert(base, rows + 1, copies, axis=0)
    pick = {"first": lambda v: v[0], "last": lambda v: v[-1], "min": min, "max": max,
            "mean": lambda v: sum(v) / len(v)}[rule]
    for order in (np.arange(len(xyz)), rng.permutation(len(xyz))):
        pts = xyz[order]
        tin = build_tin(pts, merge_z=rule).validate()
        assert len(tin.points) == 3000 and len(tin.merges) == 900
        np.testing.assert_array_equal(tin.points[tin.vertex_of_input], pts[:, :2])
        _, first = np.unique(pts[:, :2], axis=0, return_index=True)
        np.testing.assert_array_equal(tin.source_index, np.sort(first))
        for conflict in tin.merges[:50]:
            members = np.flatnonzero(tin.vertex_of_input == conflict.vertex)
            assert conflict.z_values == tuple(pts[members, 2])
            assert tin.z[conflict.vertex] == pytest.approx(pick(list(pts[members, 2])))
        single = np.bincount(tin.vertex_of_input) == 1
        np.testing.assert_array_equal(tin.z[single], pts[tin.source_index[single], 2])


@pytest.mark.parametrize("rule, expected", [("min", -100.0), ("max", 100.0), ("mean", 0.0),
                                            ("first", 100.0), ("last", -100.0)])
def test_duplicate_points_follow_merge_z(rule, expected):
    pts = SQUARE + [[5, 5, 100.0], [5, 5, -100.0]]
    tin = build_tin(pts, merge_z=rule).validate()
    (conflict,) = tin.merges
    assert conflict.kind == "duplicate" and conflict.z_values == (100.0, -100.0)
    assert conflict.z == expected and tin.z[conflict.vertex] == expected
    assert (conflict.x, conflict.y) == (5.0, 5.0) and conflict.fids == (4, 5)


def test_duplicate_points_with_equal_z_keep_it_exactly():
    pts = SQUARE + [[5, 5, 0.1]] * 3
    tin = build_tin(pts).validate()           # a mean of three 0.1 is not 0.1 in floats
    assert tin.merges == [] and tin.z[tin.vertex_of_input[4]] == 0.1


# --- where a hard breakline meets another z ---------------------------------------------

BIG = [[0, 0, 0], [100, 0, 0], [100, 100, 0], [0, 100, 0]]
LOW = shapely.from_wkt("LINESTRING Z (10 50 1, 60 50 1)")
HIGH = shapely.from_wkt("LINESTRING Z (40 50 9, 90 50 9)")      # overlaps LOW from 40 to 60


def z_at(tin, x, y):
    (v,) = np.flatnonzero((tin.points == [x, y]).all(axis=1))
    return float(tin.z[v])


@pytest.mark.parametrize("rule, expected", [("min", 1.0), ("max", 9.0), ("mean", 5.0),
                                            ("first", 1.0), ("last", 9.0)])
def test_overlapping_hard_lines_follow_crossing_z(rule, expected):
    tin = build_tin(BIG, breaklines=[LOW, HIGH], crossing_z=rule).validate()
    assert z_at(tin, 40, 50) == expected and z_at(tin, 60, 50) == expected
    # The overlap is one edge; the surface along it is the rule's z.
    assert np.allclose(tin.interpolate([45, 50, 55], [50, 50, 50]), expected, atol=1e-12)
    at_40, at_60 = sorted(tin.crossings, key=lambda c: c.x)
    for c, x in ((at_40, 40.0), (at_60, 60.0)):
        assert (c.x, c.y, c.z) == (x, 50.0, expected) and c.kind == "on breakline"
        assert c.z_values == (1.0, 9.0) and c.fids == (0, 1)      # input order: LOW first
        assert tin.z[c.vertex] == expected
    assert at_40.sources == ("breakline", "breakline vertex")     # LOW's z inside its segment
    assert at_60.sources == ("breakline vertex", "breakline")
    assert tin.merges == []


def test_overlapping_hard_lines_with_error_rule_raise_naming_both():
    low = Layer([LOW], fid=[3], name="dykes")
    high = Layer([HIGH], fid=[8], name="roads")
    with pytest.raises(GeotriError, match=r"crossing_z='error': 2 place\(s\).*at \(60, 50\), "
                       r"on breakline: layer 'dykes' feature 3 z=1 vs "
                       r"layer 'roads' feature 8 z=9"):
        build_tin(BIG, breaklines=[low, high], crossing_z="error")


def test_a_line_ending_on_another_line_follows_crossing_z():
    stem = shapely.from_wkt("LINESTRING Z (30 90 7, 30 50 7)")     # a T: ends inside LOW
    tin = build_tin(BIG, breaklines=[LOW, stem], crossing_z="max").validate()
    (c,) = tin.crossings
    assert (c.x, c.y, c.z, c.kind) == (30.0, 50.0, 7.0, "on breakline")
    assert c.z_values == (1.0, 7.0) and z_at(tin, 30, 50) == 7.0
    with pytest.raises(GeotriError, match="crossing_z='error'"):
        build_tin(BIG, breaklines=[LOW, stem], crossing_z="error")


@pytest.mark.parametrize("rule, expected", [("min", 1.0), ("max", 5.0), ("mean", 3.0),
                                            ("first", 5.0), ("last", 1.0)])
def test_point_on_a_hard_line_follows_crossing_z(rule, expected):
    pts = BIG + [[30, 50, 5.0]]
    tin = build_tin(pts, breaklines=[LOW], crossing_z=rule, merge_z="error").validate()
    assert z_at(tin, 30, 50) == expected
    (c,) = tin.crossings
    assert c.kind == "on breakline" and c.sources == ("point", "breakline")
    assert c.z_values == (5.0, 1.0) and c.layers == ("points", "breaklines")
    assert c.fids == (4, 0) and tin.merges == []


def test_point_on_a_hard_line_with_error_rule_raises():
    with pytest.raises(GeotriError, match=r"layer 'points' feature 4 z=5 vs "
                                          r"layer 'breaklines' feature 0 z=1"):
        build_tin(BIG + [[30, 50, 5.0]], breaklines=[LOW], crossing_z="error")


@pytest.mark.parametrize("rule, expected", [("max", 3.0), ("first", 1.0), ("last", 3.0)])
def test_point_on_a_breakline_vertex_follows_crossing_z(rule, expected):
    pts = SQUARE + [[5, 5, 1.0]]
    line = shapely.LineString([(2, 5, 3), (5, 5, 3), (8, 5, 3)])
    tin = build_tin(pts, breaklines=[line], crossing_z=rule, merge_z="error").validate()
    (c,) = tin.crossings
    assert c.kind == "duplicate" and c.sources == ("point", "breakline vertex")
    assert c.z_values == (1.0, 3.0) and tin.z[c.vertex] == expected and tin.merges == []
    with pytest.raises(GeotriError, match=r"crossing_z='error': 1 place"):
        build_tin(pts, breaklines=[line], crossing_z="error")


def test_lines_sharing_a_vertex_merged_by_tolerance_follow_crossing_z():
    a = shapely.from_wkt("LINESTRING Z (10 10 2, 50 50 2)")
    b = shapely.from_wkt("LINESTRING Z (50.001 50 6, 90 10 6)")
    tin = build_tin(BIG, breaklines=[a, b], tolerance=0.01, crossing_z="mean").validate()
    (c,) = tin.crossings
    assert c.kind == "merged" and c.sources == ("breakline vertex", "breakline vertex")
    assert c.z == 4.0 and tin.z[c.vertex] == 4.0


def test_a_point_where_two_lines_cross_meets_three_z():
    cross = shapely.from_wkt("LINESTRING Z (50 10 7, 50 90 7)")    # crosses LOW at (50, 50)
    pts = BIG + [[50, 50, 4.0]]
    tin = build_tin(pts, breaklines=[LOW, cross], crossing_z="max").validate()
    (c,) = tin.crossings
    assert c.kind == "on breakline" and c.z_values == (4.0, 1.0, 7.0)
    assert c.sources == ("point", "breakline", "breakline") and z_at(tin, 50, 50) == 7.0
    assert (tin.vertex_kind == CROSSING).sum() == 0      # the point is the vertex there


def test_a_point_inside_an_overlap_meets_both_lines():
    # The two lines share the edges of the overlap; the vertex still sees both.
    tin = build_tin(BIG + [[50, 50, 4.0]], breaklines=[LOW, HIGH], crossing_z="mean").validate()
    (c,) = [c for c in tin.crossings if c.x == 50]
    assert c.z_values == (4.0, 1.0, 9.0) and c.sources == ("point", "breakline", "breakline")
    assert z_at(tin, 50, 50) == pytest.approx(14 / 3, abs=1e-12)
    assert len(tin.crossings) == 3


def test_agreeing_values_on_a_line_are_not_reported():
    sloped = shapely.from_wkt("LINESTRING Z (0 20 0, 100 20 10)")
    pts = BIG + [[30, 20, 3.0], [70, 20, 7.05]]          # on the line, the second 0.05 off
    tin = build_tin(pts, breaklines=[sloped], z_tolerance=0.1, crossing_z="error").validate()
    assert tin.crossings == [] and tin.merges == []
    # Within the tolerance "error" takes the first value (the point's).
    assert z_at(tin, 30, 20) == 3.0 and z_at(tin, 70, 20) == 7.05


def test_soft_vertices_take_the_surface_of_the_resolved_z():
    soft = shapely.LineString([(50, 20), (50, 80)])           # crosses the overlap at (50, 50)
    tin = build_tin(BIG, breaklines=[LOW, HIGH], soft_breaklines=[soft],
                    crossing_z="max").validate()
    made = np.flatnonzero(tin.vertex_kind == CROSSING)
    assert tin.points[made].tolist() == [[50.0, 50.0]]
    # Both hard lines claim z there (1 and 9): the rule picks 9, as at the ends.
    assert tin.z[made].tolist() == [9.0]
    kinds = sorted(c.kind for c in tin.crossings)
    assert kinds == ["crossing", "on breakline", "on breakline"]


# --- z beyond the points -----------------------------------------------------------------

CORNERS = [[0, 0, 0], [10, 0, 1], [10, 10, 2], [0, 10, 3]]


def test_boundary_away_from_all_points_is_an_error():
    site = Layer([shapely.box(200, 200, 210, 210)], name="site")
    with pytest.raises(InputError, match="boundary 'site' holds none of the 4 points"):
        build_tin(CORNERS, boundary=site)


def test_boundary_inside_a_triangle_takes_the_interpolated_surface_quietly():
    plane = [[x, y, 2 * x + y] for x, y in ((0, 0), (10, 0), (10, 10), (0, 10))]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        tin = build_tin(plane, boundary=shapely.box(4, 4, 6, 6)).validate()
    assert len(tin.points) == 4 and (tin.vertex_kind == BOUNDARY).all()
    assert np.allclose(tin.z, 2 * tin.points[:, 0] + tin.points[:, 1], rtol=0, atol=1e-12)


def test_vertices_beyond_the_points_warn_naming_each_layer():
    site = Layer([shapely.box(-5, -5, 15, 15)], name="site")
    lakes = Layer([shapely.box(12, 4, 14, 6)], name="lakes")
    streams = Layer([shapely.LineString([(2, 2), (2, 13)])], name="streams")
    with pytest.warns(ExtrapolatedZWarning) as record:
        tin = build_tin(CORNERS, boundary=site, holes=lakes, soft_breaklines=streams).validate()
    (w,) = [r.message for r in record if isinstance(r.message, ExtrapolatedZWarning)]
    assert w.layers == (("lakes", "hole", 4), ("site", "boundary", 4),
                        ("streams", "soft breakline", 1))
    assert w.count == 9 and "layer 'site' (boundary)" in str(w)
    # Each takes the z of the nearest point.
    nearest = np.argmin(np.hypot(*(tin.points[:, None] - np.array(CORNERS)[None, :, :2]).T),
                        axis=0)
    far = ~shapely.covers(shapely.box(0, 0, 10, 10), shapely.points(tin.points))
    assert far.sum() == 9
    assert np.array_equal(tin.z[far], np.array(CORNERS)[nearest[far], 2])


# --- products ------------------------------------------------------------------------

def test_slope_and_aspect_of_a_plane():
    a, b = 0.3, -0.4                        # rises to the east, falls to the north
    pts = random_points(100, seed=11, z=lambda xy: a * xy[:, 0] + b * xy[:, 1])
    tin = build_tin(pts).validate()
    assert np.allclose(tin.slope, math.degrees(math.atan(math.hypot(a, b))))
    # Down-slope points west-north-west: (-a, -b) = (-0.3, +0.4).
    assert np.allclose(tin.aspect, math.degrees(math.atan2(-a, -b)) % 360)


def test_triangle_measures_match_a_plane_fit_per_triangle():
    pts = random_points(400, seed=12)
    pts[pts[:, 0] < 20, 2] = 7.0      # a flat strip: aspect NaN there
    tin = build_tin(pts).validate()
    m = tin.measures()
    corners = np.concatenate([tin.points[tin.triangles], tin.z[tin.triangles][..., None]], axis=2)
    # the plane z = gx x + gy y + c through each triangle's three corners
    system = np.concatenate([corners[..., :2], np.ones(corners.shape[:2] + (1,))], axis=2)
    gx, gy, _ = np.linalg.solve(system, corners[..., 2:])[..., 0].T
    assert np.allclose(m.slope, np.degrees(np.arctan(np.hypot(gx, gy))), rtol=1e-9, atol=1e-9)
    flat = np.hypot(gx, gy) < 1e-12
    assert flat.sum() > 10 and np.array_equal(np.isnan(m.aspect), flat)
    down = np.degrees(np.arctan2(-gx, -gy)) % 360
    assert np.allclose(m.aspect[~flat], down[~flat], rtol=0, atol=1e-7)
    assert np.allclose(m.area, shapely.area(shapely.polygons(corners[..., :2])), rtol=1e-12)
    sides = np.linalg.norm(corners[:, [1, 2, 0], :2] - corners[:, [2, 0, 1], :2], axis=2)
    a, b, c = sides.T                  # opposite corners 0, 1, 2
    cosines = [(b * b + c * c - a * a) / (2 * b * c), (c * c + a * a - b * b) / (2 * c * a),
               (a * a + b * b - c * c) / (2 * a * b)]
    smallest = np.degrees(np.arccos(np.clip(np.max(cosines, axis=0), -1, 1)))
    assert np.allclose(m.min_angle, smallest, atol=1e-6)
    assert np.array_equal(tin.slope, m.slope, equal_nan=True)


def test_volume_against_a_plane_is_exact():
    width, height, a, c, ref = 100.0, 50.0, 0.2, -3.0, 4.0   # z = a x + c
    rng = np.random.default_rng(12)
    xy = np.vstack([[[0, 0], [width, 0], [width, height], [0, height]],
                    rng.random((300, 2)) * [width, height]])
    tin = build_tin(np.column_stack([xy, a * xy[:, 0] + c])).validate()
    x0 = (ref - c) / a                        # where the plane crosses the reference
    cut = height * a * (width - x0) ** 2 / 2
    fill = height * a * x0 ** 2 / 2
    got = tin.volume(ref)
    assert math.isclose(got.cut, cut, rel_tol=1e-11)
    assert math.isclose(got.fill, fill, rel_tol=1e-11)
    assert math.isclose(got.net, height * ((a * width ** 2 / 2 + c * width) - ref * width),
                        rel_tol=1e-11)


def test_contours_of_a_cone_are_single_closed_rings_on_the_surface():
    rng = np.random.default_rng(13)
    angle = np.linspace(0, 2 * np.pi, 64, endpoint=False)
    rim = np.column_stack([50 + 45 * np.cos(angle), 50 + 45 * np.sin(angle)])
    xy = np.vstack([[[50, 50]], rim, 50 + (rng.random((600, 2)) - 0.5) * 60])
    z = np.hypot(xy[:, 0] - 50, xy[:, 1] - 50)
    tin = build_tin(np.column_stack([xy, z])).validate()
    result = tin.contours(levels=[10, 20, 30])
    assert sorted(result.levels.tolist()) == [10.0, 20.0, 30.0]
    for line, level in zip(result.lines, result.levels):
        coords = shapely.get_coordinates(line, include_z=True)
        assert line.is_ring
        assert (coords[:, 2] == level).all()
        assert np.allclose(tin.interpolate(coords[:, 0], coords[:, 1]), level, atol=1e-9)
        # Higher ground on the left: a ring around a peak... here a pit, so clockwise.
        assert not shapely.LinearRing(coords[:, :2]).is_ccw


def test_contours_by_interval_stay_within_the_z_range():
    pts = random_points(200, seed=14)
    c = build_tin(pts).contours(interval=10, base=5)
    assert set(c.levels.tolist()) <= {5.0, 15.0, 25.0, 35.0, 45.0}
    assert len(c.lines) > 0
    with pytest.raises(InputError):
        build_tin(pts).contours()


def test_many_duplicates_report_every_merge_from_arrays():
    """30 % of the points repeated at their xy with another z (multiple
    returns): one MergeConflict per repeated place, made when read (a
    sequence over arrays, not 10**6 objects kept), each with the z of its
    rows in input order; kind_counts agrees with counting the reports."""
    from collections import Counter
    rng = np.random.default_rng(9)
    base = random_points(2000, seed=21)
    again = base[rng.choice(2000, 600, replace=False)].copy()
    again[:, 2] -= rng.uniform(1, 5, 600)
    pts = np.concatenate([base, again])[rng.permutation(2600)]
    tin = build_tin(pts, merge_z="mean").validate()
    merges = tin.merges
    assert len(merges) == 600 and not isinstance(merges, list)
    assert merges[-1] == list(merges)[-1] and merges[:2] == list(merges)[:2]
    assert merges.kind_counts() == dict(Counter(c.kind for c in merges)) == {"duplicate": 600}
    for c in merges:
        rows = np.flatnonzero((pts[:, 0] == c.x) & (pts[:, 1] == c.y))
        assert c.z_values == tuple(pts[rows, 2]) and len(rows) == 2
        assert tin.z[c.vertex] == c.z == pytest.approx(pts[rows, 2].mean())
        assert tuple(tin.points[c.vertex]) == (c.x, c.y) and c.sources == ("point", "point")
    assert tin.crossings == [] and len(tin.crossings) == 0


def test_raster_agrees_with_interpolate():
    pts = random_points(300, seed=15)
    tin = build_tin(pts).validate()
    grid = tin.to_raster(7.0)
    cx, cy = grid.cell_centres()
    assert np.array_equal(grid.values, tin.interpolate(cx, cy), equal_nan=True)
    assert np.isnan(grid.values).any() and (~np.isnan(grid.values)).sum() > 100
    assert grid.x0 <= pts[:, 0].min() and grid.y0 >= pts[:, 1].max()


def _stored_otherwise(tin, seed):
    """The same TIN with its triangles in another order, each starting at
    another corner (half-edge twins renumbered to match)."""
    from geotri.tin import Tin
    rng = np.random.default_rng(seed)
    m = len(tin.triangles)
    position, turn = rng.permutation(m), rng.integers(0, 3, m)
    e = np.arange(3 * m)
    renamed = 3 * position[e // 3] + (e % 3 - turn[e // 3]) % 3
    tri = np.empty(3 * m, np.int64)
    half = np.full(3 * m, -1, np.int64)
    tri[renamed] = tin.triangles.ravel()
    twin = tin.halfedges
    half[renamed[twin >= 0]] = renamed[twin[twin >= 0]]
    return Tin(tin.points.copy(), tri, half, z=tin.z.copy())


def _exact_value(tin, t, X, Y):
    from fractions import Fraction as F
    (ax, ay), (bx, by), (cx, cy) = (map(F, tin.points[v]) for v in tin.triangles[t])
    X, Y = F(X), F(Y)
    wa = (bx - X) * (cy - Y) - (by - Y) * (cx - X)
    wb = (cx - X) * (ay - Y) - (cy - Y) * (ax - X)
    wc = (ax - X) * (by - Y) - (ay - Y) * (bx - X)
    za, zb, zc = (F(tin.z[v]) for v in tin.triangles[t])
    return float((wa * za + wb * zb + wc * zc) / (wa + wb + wc))


def test_raster_cells_on_edges_and_vertices_do_not_depend_on_storage():
    """Cell centres on the vertices and edges of a grid TIN (and inside its
    squares, on their diagonals) each take the value of the one triangle that
    owns them, computed from its corners in one order: any storage of the
    same triangles gives the same bits, the hull's own edges are covered,
    and each value is the exact interpolation, rounded."""
    gx, gy = np.meshgrid(np.arange(11.0), np.arange(8.0))
    rng = np.random.default_rng(3)
    pts = np.column_stack([gx.ravel(), gy.ravel(), rng.random(gx.size) * 100])
    tin = build_tin(pts).validate()
    bounds = (-0.25, -0.25, 10.25, 7.25)     # cells of 0.5: centres on 0, 0.5, 1, ...
    grid = tin.to_raster(0.5, bounds=bounds)
    assert grid.values.shape == (15, 21) and not np.isnan(grid.values).any()
    cx, cy = grid.cell_centres()
    assert np.array_equal(grid.values, tin.interpolate(cx, cy))
    at_vertex = (cx == np.round(cx)) & (cy == np.round(cy))
    assert np.array_equal(grid.values[at_vertex],
                          pts[(cy[at_vertex] * 11 + cx[at_vertex]).astype(int), 2])
    for seed in range(4):
        other = _stored_otherwise(tin, seed).validate()
        assert np.array_equal(other.to_raster(0.5, bounds=bounds).values, grid.values)
        assert np.array_equal(other.interpolate(cx, cy), grid.values)
    _, owner = tin._locator(cx.ravel(), cy.ravel())
    exact = [_exact_value(tin, t, X, Y) for t, X, Y in zip(owner, cx.ravel(), cy.ravel())]
    assert np.allclose(grid.values.ravel(), exact, rtol=1e-14, atol=1e-12)


def test_raster_of_fine_triangles_matches_interpolate_whatever_the_storage():
    """Triangles far smaller than a cell mostly hold no cell centre: the
    rasteriser lists only the others, and still gives every cell the value
    of interpolate (also for a window of a plan with bounds beyond the TIN),
    bit for bit, whatever order the triangles and their corners are in."""
    tin = build_tin(random_points(4000, seed=8)).validate()
    plan = tin.raster_plan(3.0, bounds=(-20, -20, 130, 110))
    cx, cy = plan.to_raster().cell_centres()
    expected = tin.interpolate(cx, cy)
    assert np.array_equal(plan.window(0, plan.rows), expected, equal_nan=True)
    assert np.array_equal(plan.window(5, 17, 3, 29), expected[5:17, 3:29], equal_nan=True)
    assert np.isnan(expected[0]).all() and (~np.isnan(expected)).sum() > 900
    for seed in range(3):       # each cell's sum in one order, whatever the storage
        other = _stored_otherwise(tin, seed).validate()
        assert np.array_equal(other.raster_plan(3.0, bounds=(-20, -20, 130, 110)).window(
            0, plan.rows), expected, equal_nan=True)


def test_raster_is_sampled_in_blocks_and_a_raising_progress_stops_it(monkeypatch, stop_at):
    """#20.3: a cancel (progress raising) acts between blocks of rows."""
    import geotri.tin as tinmod
    monkeypatch.setattr(tinmod, "CHUNK_CELLS", 1000)
    tin = build_tin(random_points(300, seed=15)).validate()
    every = stop_at(0)
    grid = tin.to_raster(1.0, progress=every)          # 100 x 100 cells, blocks of 10 rows
    assert every.calls == 10
    cx, cy = grid.cell_centres()
    assert np.array_equal(grid.values, tin.interpolate(cx, cy), equal_nan=True)
    stop = stop_at(3)
    with pytest.raises(stop_at.Canceled):
        tin.to_raster(1.0, progress=stop)
    assert stop.calls == 3


def test_raster_too_big_for_memory_is_refused_with_its_size():
    """#14.10: refused before allocating, with the cells and bytes it needs."""
    corners = [[0, 0, 0], [100, 0, 0], [100, 100, 0], [0, 100, 0]]
    tin = build_tin(np.vstack([random_points(300, seed=15), corners])).validate()
    with pytest.raises(InputError, match=r"raster: 1,000,000 x 1,000,000 cells "
                                         r"\(1,000,000,000,000\) of 0.0001 would need about "
                                         r"12 TB of memory"):
        tin.to_raster(1e-4)


# A child process under ``ulimit -v``: a raster must fit in the room left,
# or be refused with its size before anything is allocated.
LIMITED_MEMORY_RASTER = """
import resource, sys
import numpy as np
from geotri.errors import InputError
from geotri.tin import build_tin
rng = np.random.default_rng(0)
corners = [[0, 0, 0], [100, 0, 0], [100, 100, 0], [0, 100, 0]]
tin = build_tin(np.vstack([np.column_stack([rng.random((300, 2)) * 100, rng.random(300)]),
                           corners]))
tin.to_raster(10.0)                                    # compiled and loaded
with open("/proc/self/status") as f:
    used = next(int(l.split()[1]) * 1024 for l in f if l.startswith("VmSize:"))
resource.setrlimit(resource.RLIMIT_AS, (used + 500_000_000, resource.RLIM_INFINITY))
grid = tin.to_raster(0.025)                            # 16 M cells: 192 MB at 12 per cell
print(grid.values.shape, int(np.isfinite(grid.values).sum()))
try:
    tin.to_raster(0.005)                               # 400 M cells: 4.8 GB
except InputError as exc:
    print(exc)
"""


def test_raster_under_a_memory_limit_is_made_in_blocks_or_refused():
    """#14.10: a grid that fits is made without whole-grid temporaries (the
    cell centres, the interpolation's copies), one that does not is refused."""
    import subprocess
    import sys
    from pathlib import Path
    run = subprocess.run([sys.executable, "-c", LIMITED_MEMORY_RASTER], capture_output=True,
                         text=True, timeout=600, cwd=Path(__file__).resolve().parents[1])
    assert run.returncode == 0, run.stderr[-2000:]
    made, refused = run.stdout.splitlines()
    assert made.startswith("(4000, 4000) ") and int(made.split()[-1]) > 8_000_000
    assert refused.startswith("raster: 20,000 x 20,000 cells") and "GB of memory" in refused


def test_contours_refuse_absurd_level_counts_with_the_count():
    """#20.3: an interval in the wrong unit is refused, saying how many levels."""
    tin = build_tin(random_points(200, seed=14, z=lambda xy: xy[:, 0] / 2)).validate()
    z_range = tin.z.max() - tin.z.min()
    count = math.floor(tin.z.max() / 0.001) - math.ceil(tin.z.min() / 0.001) + 1
    assert count > 40_000 and z_range < 50
    with pytest.raises(InputError, match=f"gives {count:,} levels .* max_levels=10,000"):
        tin.contours(interval=0.001)
    with pytest.raises(InputError, match="20,001 levels, more than max_levels=10,000"):
        tin.contours(levels=np.arange(20_001) * 0.001)
    fine = tin.contours(interval=0.004, max_levels=20_000)
    assert 10_000 < len(np.unique(fine.levels)) <= 20_000


def test_contours_report_each_level_and_a_raising_progress_stops_them(stop_at):
    tin = build_tin(random_points(200, seed=14)).validate()
    every = stop_at(0)
    tin.contours(interval=1.0, progress=every)
    assert every.calls == math.floor(tin.z.max()) - math.ceil(tin.z.min()) + 1 > 40
    stop = stop_at(5)
    with pytest.raises(stop_at.Canceled):
        tin.contours(interval=1.0, progress=stop)
    assert stop.calls == 5


# --- bad input -----------------------------------------------------------------------

def test_points_without_z_are_an_error():
    with pytest.raises(InputError, match="no z"):
        build_tin([[0, 0], [1, 0], [0, 1]])


def test_wrong_geometry_type_names_layer_and_feature():
    bad = Layer([shapely.LineString([(0, 0, 1), (1, 1, 1)]), shapely.box(0, 0, 1, 1)],
                fid=[3, 4], name="roads")
    with pytest.raises(InputError, match="layer 'roads', feature 4: geometry is Polygon"):
        build_tin(SQUARE, breaklines=bad)


def test_unknown_rule_and_negative_tolerance():
    with pytest.raises(InputError, match="crossing_z"):
        build_tin(SQUARE, crossing_z="median")
    with pytest.raises(InputError, match="tolerance"):
        build_tin(SQUARE, tolerance=-1)


def test_collinear_points_raise():
    with pytest.warns(geotri.DegenerateInputWarning):
        with pytest.raises(geotri.DegenerateInputError):
            build_tin([[0, 0, 1], [1, 1, 2], [2, 2, 3]])


def test_refined_tin_meets_the_angle_and_keeps_points_and_planes():
    plane = lambda xy: 0.5 * xy[:, 0] - 0.25 * xy[:, 1] + 7   # noqa: E731
    pts = random_points(80, seed=16, z=plane)
    ridge = shapely.LineString([(5, 50, plane(np.array([[5, 50]]))[0]),
                                (95, 50, plane(np.array([[95, 50]]))[0])])
    tin = build_tin(pts, breaklines=[ridge], min_angle=28).validate()
    assert tin.refinement_complete and tin.steiner_count > 0
    # Independent angle check: no triangle below the bound except protected ones.
    low = np.flatnonzero(tin.min_angles < 28 - 1e-9)
    assert set(low) <= set(tin.unrefined[tin.unrefined_reason == "small input angle"])
    steiner = tin.vertex_kind == STEINER
    assert steiner.sum() == tin.steiner_count
    assert (tin.vertex_fid[steiner] == -1).all()
    # On a plane every vertex, input or Steiner, lies on the plane.
    np.testing.assert_allclose(tin.z, plane(tin.points), rtol=0, atol=1e-9)
    # Input points keep their exact z.
    v = tin.vertex_of_input[:80]
    assert (tin.z[v] == pts[:, 2]).all()
    # The breakline is still a chain of edges of kind HARD.
    assert (tin.edge_kind[tin.edge_segment >= 0] == HARD).all()


def test_refined_tin_honours_the_area_bound_and_budget():
    pts = random_points(60, seed=3)
    tin = build_tin(pts, max_area=20.0).validate()
    assert tin.areas.max() <= 20.0
    with pytest.warns(geotri.RefinementWarning):
        small = build_tin(pts, max_area=1.0, max_steiner=25).validate()
    assert small.steiner_count == 25 and not small.refinement_complete

def test_inputs_are_not_modified():
    pts = random_points(100, seed=17)
    before = pts.copy()
    line = shapely.LineString([(5, 5, 1), (95, 95, 2)])
    build_tin(pts, breaklines=[line], tolerance=0.5).validate()
    assert np.array_equal(pts, before)
    assert line.wkt == "LINESTRING Z (5 5 1, 95 95 2)"


# --- input types ------------------------------------------------------------------


def test_text_z_is_refused_naming_the_row():
    xy = random_points(10)[:, :2]
    z = [str(v) for v in range(10)]
    z[4] = "n/a"
    with pytest.raises(InputError, match=r"^z: row 0 is text.*; 10 row\(s\) hold text"):
        build_tin(xy, z=z)
    z = np.arange(10.0).astype(object)
    z[4] = "n/a"
    with pytest.raises(InputError, match=r"^z: row 4 is text, not numbers \(\['n/a'\]\)"):
        build_tin(xy, z=z)
    line = shapely.LineString([(10, 10), (90, 90)])
    with pytest.raises(InputError, match=r"layer 'roads': z: row 1 is text"):
        Layer([line, line], name="roads", z=[1.0, "high"])


def test_nan_z_in_a_3d_breakline_is_refused_naming_feature_and_vertex():
    # Used to turn the line soft at that vertex without a word.
    pts = random_points(50, z=lambda xy: xy[:, 0] + xy[:, 1])
    good = shapely.LineString([(10, 10, 20), (90, 10, 100)])
    bad = shapely.LineString([(10, 50, 60), (50, 50, 100), (90, 50, np.nan)])
    layer = Layer([good, bad], fid=[7, 8], name="roads")
    with pytest.raises(InputError, match=r"layer 'roads', feature 8: vertex 2 of a 3D "
                                         r"breakline has z NaN"):
        build_tin(pts, breaklines=layer)
    # a 2D line among hard breaklines is soft, as documented; soft layers ignore z
    flat = shapely.LineString([(10, 50), (90, 50)])
    build_tin(pts, breaklines=Layer([good, flat], name="roads")).validate()
    build_tin(pts, soft_breaklines=layer).validate()


def test_a_raising_progress_stops_the_delaunay_sweep_of_a_tin(monkeypatch, stop_at):
    """#20.2: build_tin passes its progress to the sweep (points only: the
    plain Delaunay path), which reports between chunks of points."""
    from geotri._kernels import delaunay_sweep as sweep
    monkeypatch.setattr(sweep, "POINTS_PER_CALL", 100)
    pts = random_points(1000, seed=16)
    every = stop_at(0)
    tin = build_tin(pts, progress=every).validate()
    assert every.calls == 10
    assert np.array_equal(tin.triangles, build_tin(pts).validate().triangles)
    stop = stop_at(2)
    with pytest.raises(stop_at.Canceled):
        build_tin(pts, progress=stop)
    assert stop.calls == 2


def test_points_alone_tin_holds_few_numpy_bytes_a_point_at_its_peak():
    # Issue #15: build_tin of points alone within 200 bytes a point above its
    # input (as peak RSS at 10**7 points).  tracemalloc counts every array
    # (numba's too, and untouched zeros); the peak was ~354 bytes a point
    # (per-site concatenations, copies of the claims, an arange of the
    # source rows, layer and fid copies), now ~199.
    import tracemalloc
    rng = np.random.default_rng(15)
    n = 200_000
    pts = np.column_stack([rng.random((n, 2)) * 1000, rng.random(n)])
    dup = rng.integers(0, n, 80)
    pts[dup[:40], :2] = pts[dup[40:], :2]          # exact xy duplicates, other z
    build_tin(np.concatenate([pts[:2000], pts[dup[:40]]])).validate()  # kernels loaded
    tracemalloc.start()
    try:
        tin = build_tin(pts)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    tin.validate()
    assert len(tin.merges) > 0
    assert peak / n < 240, f"{peak / n:.0f} bytes a point"


def test_the_interpolation_index_of_a_big_tin_takes_few_bytes_a_vertex():
    # A 10**7-point LAS raster run must stay under 2 GB (issue #15): with one
    # triangle a cell, the grid index of uniform points took 154 bytes a
    # vertex (227 on LiDAR strips), with four 75 (92).  Answers unchanged.
    import tracemalloc
    rng = np.random.default_rng(16)
    n = 200_000
    tin = build_tin(np.column_stack([rng.random((n, 2)) * 1000, rng.random(n)])).validate()
    qx, qy = rng.random(5000) * 1000, rng.random(5000) * 1000
    from scipy.interpolate import LinearNDInterpolator    # the same (unique) Delaunay
    expected = LinearNDInterpolator(tin.points, tin.z)(qx, qy)
    tracemalloc.start()
    try:
        values = tin.interpolate(qx, qy)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak / n < 115, f"{peak / n:.0f} bytes a vertex"
    assert np.allclose(values, expected, rtol=0, atol=1e-9, equal_nan=True)

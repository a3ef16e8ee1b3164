"""build_tin's replace and tag polygons, against shapely as the oracle."""
import numpy as np
import pytest
import shapely

from geotri.errors import InputError
from geotri.tin import HARD, POINT, SOFT, Layer, build_tin

LAKE = shapely.Polygon([(30, 30), (60, 25), (70, 60), (35, 65)],
                       holes=[[(45, 40), (52, 40), (50, 48)]])          # with an island
PAD = shapely.box(75, 70, 90, 85)


def sloped_points(n=2000, seed=1):
    rng = np.random.default_rng(seed)
    xy = rng.uniform(0, 100, (n, 2))
    return np.column_stack([xy, np.sin(xy[:, 0] / 10) * 5 + xy[:, 1] * 0.1])


def inside(polygon, xy, closed=True):
    test = shapely.intersects_xy if closed else shapely.contains_xy
    return test(polygon, xy[:, 0], xy[:, 1])


def random_inside(polygon, n=4000, seed=2):
    rng = np.random.default_rng(seed)
    lo, hi = np.array(polygon.bounds[:2]), np.array(polygon.bounds[2:])
    q = rng.uniform(lo, hi, (n, 2))
    return q[inside(polygon, q, closed=False)]


def edges_of_layer(tin, name):
    """Every constrained edge (once) along the features of layer ``name``, as lines."""
    e = np.flatnonzero((np.asarray(tin.edge_layer) == tin.layers.index(name))
                       & (tin.halfedges < np.arange(tin.halfedges.size)))
    tri = tin.triangles.ravel()
    ends = np.stack([tri[e], tri[e - e % 3 + (e % 3 + 1) % 3]], axis=1)
    return shapely.linestrings(tin.points[ends]), e


def replaced(points=None, **options):
    points = sloped_points() if points is None else points
    return build_tin(points, replace=Layer([LAKE, PAD], z=[2.0, 7.5], name="lakes"),
                     **options).validate()


# --- replace -------------------------------------------------------------------------

def test_replace_polygons_are_flat_inside():
    tin = replaced()
    for polygon, level in ((LAKE, 2.0), (PAD, 7.5)):
        at = inside(polygon, tin.points)
        assert at.sum() >= len(shapely.get_coordinates(polygon)) - 2
        assert (tin.z[at] == level).all()                   # every vertex, exactly
        q = random_inside(polygon)
        assert len(q) > 500
        assert (tin.interpolate(q[:, 0], q[:, 1]) == level).all()
        for method in ("natural", "cubic"):
            values = tin.interpolate(q[:, 0], q[:, 1], method=method)
            assert np.abs(values - level).max() <= 1e-9 * 10


def test_points_inside_a_replace_polygon_are_dropped_and_the_rest_kept():
    pts = sloped_points()
    tin = replaced(pts)
    covered = inside(LAKE, pts[:, :2]) | inside(PAD, pts[:, :2])
    point_vertices = tin.points[tin.vertex_kind == POINT]
    assert not (inside(LAKE, point_vertices) | inside(PAD, point_vertices)).any()
    assert len(point_vertices) == (~covered).sum()
    # The points outside keep their z exactly.
    kept = pts[~covered]
    assert np.array_equal(tin.interpolate(kept[:, 0], kept[:, 1]), kept[:, 2])


def test_points_within_tolerance_of_a_ring_give_way_to_it():
    pts = sloped_points()
    ring = shapely.get_coordinates(PAD.exterior.segmentize(1.0))
    near = np.column_stack([ring + [0.2, 0.1], np.full(len(ring), 40.0)])   # just outside
    tin = replaced(np.concatenate([pts, near]), tolerance=0.5)
    at = inside(PAD, tin.points)
    assert (tin.z[at] == 7.5).all()
    q = random_inside(PAD)
    assert (tin.interpolate(q[:, 0], q[:, 1]) == 7.5).all()
    assert 40.0 not in tin.z


def test_replace_rings_are_constrained_edges_along_the_whole_ring():
    tin = replaced()
    lines, e = edges_of_layer(tin, "lakes")
    assert (np.asarray(tin.edge_kind)[e] == HARD).all()
    rings = shapely.boundary(shapely.union_all([LAKE, PAD]))
    assert shapely.distance(lines, rings).max() < 1e-9           # on the rings ...
    assert np.isclose(shapely.length(lines).sum(), rings.length, rtol=1e-12)  # ... all of them


def test_soft_replace_is_flat_but_its_ring_edges_are_soft():
    tin = replaced(replace_edges="soft")
    _, e = edges_of_layer(tin, "lakes")
    assert len(e) and (np.asarray(tin.edge_kind)[e] == SOFT).all()
    q = random_inside(LAKE)
    assert (tin.interpolate(q[:, 0], q[:, 1]) == 2.0).all()
    # Cubic is smooth across a soft ring, so it bends inside; across a hard one it is flat.
    soft = np.abs(tin.interpolate(q[:, 0], q[:, 1], method="cubic") - 2.0).max()
    hard = np.abs(replaced().interpolate(q[:, 0], q[:, 1], method="cubic") - 2.0).max()
    assert hard <= 1e-8 < 1e-3 < soft


def test_a_hard_breakline_is_cut_at_the_ring_and_meets_it_at_the_replace_z():
    road = shapely.LineString([(0, 45, 3), (100, 45, 9)])        # right through the lake
    tin = replaced(breaklines=Layer([road], name="road"))
    lines, _ = edges_of_layer(tin, "road")
    interior = shapely.buffer(LAKE, -1e-6)
    assert not shapely.intersects(lines, interior).any()          # nothing left inside
    crossing = shapely.get_coordinates(shapely.intersection(road, LAKE.exterior))
    assert len(crossing) == 2
    assert (tin.interpolate(crossing[:, 0], crossing[:, 1]) == 2.0).all()
    assert len(tin.crossings) == 0                                # the replace z wins, quietly
    # The road keeps the z of its vertices outside, and runs straight from
    # its last one to the ring (its vertices are only its two ends here).
    assert tin.interpolate([0, 100], [45, 45]).tolist() == [3.0, 9.0]
    left, right = sorted(crossing[:, 0])
    x = np.linspace(0, left, 7)
    assert np.allclose(tin.interpolate(x, np.full(7, 45.0)), 3 - x / left, atol=1e-12)
    x = np.linspace(right, 100, 7)
    assert np.allclose(tin.interpolate(x, np.full(7, 45.0)),
                       2 + 7 * (x - right) / (100 - right), atol=1e-12)


def test_a_winding_hard_breakline_in_and_out_of_a_replace_polygon():
    x = np.linspace(0, 100, 41)
    river = shapely.LineString(np.column_stack([x, 45 + 12 * np.sin(x / 6), 1 + x / 50]))
    tin = replaced(breaklines=Layer([river], name="river"))
    lines, _ = edges_of_layer(tin, "river")
    assert not shapely.intersects(lines, shapely.buffer(LAKE, -1e-6)).any()
    outside = shapely.difference(river, LAKE)
    assert np.isclose(shapely.length(lines).sum(), outside.length, rtol=1e-12)
    q = random_inside(LAKE)
    assert (tin.interpolate(q[:, 0], q[:, 1]) == 2.0).all()
    # Its vertices outside keep their z.
    coords = shapely.get_coordinates(river, include_z=True)
    out = ~inside(LAKE, coords[:, :2])
    assert np.array_equal(tin.interpolate(coords[out, 0], coords[out, 1]), coords[out, 2])


def test_overlapping_replace_polygons_the_later_wins():
    first, later = shapely.box(20, 20, 60, 60), shapely.box(40, 40, 80, 80)
    tin = build_tin(sloped_points(), replace=Layer([first, later], z=[1.0, 5.0],
                                                   name="pads")).validate()
    assert (tin.z[inside(later, tin.points)] == 5.0).all()       # the shared ring too
    only_first = inside(first, tin.points) & ~inside(later, tin.points)
    assert only_first.sum() >= 3 and (tin.z[only_first] == 1.0).all()
    q = random_inside(later)
    assert (tin.interpolate(q[:, 0], q[:, 1]) == 5.0).all()
    # The first one's triangles span only its own z and the later one's
    # (those reaching the later ring climb to it: a TIN has no vertical wall).
    centroid = tin.points[tin.triangles].mean(axis=1)
    mine = inside(shapely.difference(first, later), centroid)
    assert set(np.unique(tin.z[tin.triangles[mine]])) == {1.0, 5.0}


def test_replace_z_from_polygonz_and_clipped_by_the_boundary():
    lake = shapely.Polygon([(x, y, 4.0) for x, y in LAKE.exterior.coords])
    boundary = shapely.box(0, 0, 50, 100)
    tin = build_tin(sloped_points(), replace=[lake], boundary=boundary).validate()
    part = shapely.intersection(shapely.Polygon(lake.exterior.coords), boundary)
    assert (tin.z[inside(part, tin.points)] == 4.0).all()
    q = random_inside(part)
    assert (tin.interpolate(q[:, 0], q[:, 1]) == 4.0).all()
    assert np.isclose(tin.areas.sum(), boundary.area, rtol=1e-12)


@pytest.mark.parametrize("layer, message", [
    (Layer([LAKE], name="lakes"), "layer 'lakes', feature 0: a replace polygon needs a z"),
    (Layer([LAKE], z=[np.nan], name="lakes"), "feature 0: the replace z is missing"),
    (Layer([shapely.Polygon([(0, 0, 1), (9, 0, 2), (9, 9, 1)])], name="tilted"),
     "layer 'tilted', feature 0: the replace polygon's vertices have different z"),
    (Layer([PAD, shapely.Polygon([(0, 0), (9, 9), (9, 0), (0, 9)])], z=[1, 2], fid=[7, 8],
           name="bow"), "layer 'bow', feature 8: invalid replace polygon (Self-intersection"),
    (Layer([shapely.LineString([(0, 0), (9, 9)])], z=[1], name="lines"),
     "layer 'lines', feature 0: geometry is LineString; replace must be Polygon"),
])
def test_bad_replace_polygons_are_named(layer, message):
    with pytest.raises(InputError, match=message.replace("(", r"\(")):
        build_tin(sloped_points(200), replace=layer)


def test_unknown_edge_rules_are_refused():
    with pytest.raises(InputError, match="replace_edges must be one of hard, soft"):
        build_tin(sloped_points(50), replace_edges="medium")
    with pytest.raises(InputError, match="tag_edges must be one of soft, hard, none"):
        build_tin(sloped_points(50), tag_edges="x")


# --- tag -------------------------------------------------------------------------------

FIELDS = [shapely.box(0, 0, 50, 100), shapely.box(30, 10, 90, 60),     # overlapping
          shapely.Polygon([(60, 70), (95, 65), (80, 98)])]


def coverage(tin):
    return shapely.union_all(shapely.polygons(tin.points[tin.triangles]))


@pytest.mark.parametrize("values", [[3, 7, 9], ["wood", "town", "lake"]])
def test_tagged_areas_per_value_match_shapely(values):
    tin = build_tin(sloped_points(), tag=Layer(FIELDS, values=values, name="landuse")
                    ).validate()
    assert tin.tags.dtype == (np.int64 if isinstance(values[0], int) else object)
    area = tin.areas
    cover = coverage(tin)
    for k, value in enumerate(values):          # the later polygon wins where they overlap
        mine = shapely.difference(FIELDS[k], shapely.union_all(FIELDS[k + 1:]))
        expected = shapely.intersection(mine, cover).area
        assert np.isclose(area[(tin.tags == value).filled(False)].sum(), expected, rtol=1e-9)
    untagged = shapely.difference(cover, shapely.union_all(FIELDS)).area
    assert np.isclose(area[tin.tags.mask].sum(), untagged, rtol=1e-9)


def test_each_tagged_triangle_lies_wholly_in_its_polygon():
    tin = build_tin(sloped_points(), tag=Layer(FIELDS, values=[1, 2, 3], name="landuse")
                    ).validate()
    triangles = shapely.polygons(tin.points[tin.triangles])
    for k in range(3):
        mine = shapely.difference(FIELDS[k], shapely.union_all(FIELDS[k + 1:]))
        of_k = triangles[(tin.tags == k + 1).filled(False)]
        assert np.allclose(shapely.area(shapely.difference(of_k, mine)), 0, atol=1e-9)
    _, e = edges_of_layer(tin, "landuse")
    assert len(e) and (np.asarray(tin.edge_kind)[e] == SOFT).all()


def test_tag_rings_do_not_change_the_surface_at_their_vertices():
    pts = sloped_points()
    plain = build_tin(pts).validate()
    tin = build_tin(pts, tag=Layer(FIELDS[1:], values=[1, 2], name="landuse")).validate()
    ring = np.flatnonzero(tin.vertex_kind != POINT)
    assert len(ring) > 6
    expected = plain.interpolate(tin.points[ring, 0], tin.points[ring, 1])
    assert np.allclose(tin.z[ring], expected, rtol=0, atol=1e-9)


def test_tag_edges_hard_and_none():
    pts = sloped_points()
    layer = Layer(FIELDS, values=[1, 2, 3], name="landuse")
    hard = build_tin(pts, tag=layer, tag_edges="hard").validate()
    _, e = edges_of_layer(hard, "landuse")
    assert len(e) and (np.asarray(hard.edge_kind)[e] == HARD).all()
    loose = build_tin(pts, tag=layer, tag_edges="none").validate()
    assert len(loose) == len(build_tin(pts).validate())           # no ring inserted
    centroid = loose.points[loose.triangles].mean(axis=1)
    expected = np.full(len(loose), -1)
    for k, polygon in enumerate(FIELDS):
        expected[inside(polygon, centroid)] = k + 1
    assert np.array_equal(loose.tags.filled(-1), expected)


def test_tag_and_replace_together():
    tin = build_tin(sloped_points(), replace=Layer([LAKE], z=[2.0], name="lakes"),
                    tag=Layer(FIELDS, values=[1, 2, 3], name="landuse")).validate()
    q = random_inside(LAKE)
    assert (tin.interpolate(q[:, 0], q[:, 1]) == 2.0).all()
    assert len(tin.tags) == len(tin) and tin.tags.count() > 0


@pytest.mark.parametrize("layer, message", [
    (Layer(FIELDS, name="landuse"), "layer 'landuse': tag polygons need a value each"),
    (Layer(FIELDS, values=[1, None, 3], fid=[4, 5, 6], name="landuse"),
     "layer 'landuse', feature 5: the tag value is null"),
])
def test_bad_tag_polygons_are_named(layer, message):
    with pytest.raises(InputError, match=message):
        build_tin(sloped_points(200), tag=layer)


def test_refined_tin_stays_flat_and_tagged():
    tin = build_tin(sloped_points(500), replace=Layer([LAKE], z=[2.0], name="lakes"),
                    tag=Layer(FIELDS, values=[1, 2, 3], name="landuse"), min_angle=28,
                    max_area=20.0).validate()
    steiner = tin.vertex_kind == 5
    assert inside(LAKE, tin.points[steiner]).sum() > 10           # refined inside the lake
    assert (tin.z[inside(LAKE, tin.points)] == 2.0).all()
    q = random_inside(LAKE)
    assert (tin.interpolate(q[:, 0], q[:, 1]) == 2.0).all()
    assert len(tin.tags) == len(tin)
    centroid = tin.points[tin.triangles].mean(axis=1)
    expected = np.full(len(tin), -1)
    for k, polygon in enumerate(FIELDS):
        expected[inside(polygon, centroid)] = k + 1
    assert np.array_equal(tin.tags.filled(-1), expected)

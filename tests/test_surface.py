"""Draping, profiles, surface information and cut/fill, against analytic and
independent oracles (shapely clipping, exact fractions)."""
import math
from fractions import Fraction

import numpy as np
import pyproj
import pytest
import shapely

from geotri.errors import InputError
from geotri.tin import build_tin, cut_fill

SIZE = 100.0
CORNERS = [[0, 0], [SIZE, 0], [SIZE, SIZE], [0, SIZE]]


def paraboloid(xy):
    return 0.01 * ((xy[:, 0] - 40.0) ** 2 + (xy[:, 1] - 55.0) ** 2)


def plane(a, b, c):
    return lambda xy: a * xy[:, 0] + b * xy[:, 1] + c


def square_tin(surface, n=300, seed=0, **options):
    """A TIN over the square 0..SIZE from random points plus its corners."""
    rng = np.random.default_rng(seed)
    xy = np.vstack([CORNERS, rng.random((n, 2)) * SIZE])
    return build_tin(np.column_stack([xy, surface(xy)]), **options).validate()


def triangle_pieces(tin, line):
    """Oracle: the line cut by every TIN triangle (shapely), each straight
    piece with z from that triangle's plane, computed in exact fractions."""
    pieces = []
    coords = list(line.coords)
    # Segment by segment: shapely would also cut a line where it crosses itself.
    for segment in (shapely.LineString(s) for s in zip(coords[:-1], coords[1:])):
        pieces += _segment_pieces(tin, segment)
    # A piece along an edge is in both triangles at the edge: once.
    seen, once = set(), []
    for p in pieces:
        key = tuple(sorted([tuple(np.round(p[:3], 9)), tuple(np.round(p[3:], 9))]))
        if key not in seen:
            seen.add(key)
            once.append(p)
    return once


def _segment_pieces(tin, line):
    pieces = []
    for t in tin.triangles:
        corners = tin.points[t]
        part = shapely.intersection(line, shapely.Polygon(corners))
        for piece in shapely.get_parts(part):
            if piece.geom_type != "LineString" or piece.length == 0:
                continue
            coords = list(piece.coords)
            for (x0, y0), (x1, y1) in zip(coords[:-1], coords[1:]):
                pieces.append((x0, y0, _exact_plane(corners, tin.z[t], x0, y0),
                               x1, y1, _exact_plane(corners, tin.z[t], x1, y1)))
    return pieces


def _exact_plane(corners, z, x, y):
    (ax, ay), (bx, by), (cx, cy) = [(Fraction(u), Fraction(v)) for u, v in corners]
    x, y = Fraction(x), Fraction(y)
    area = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
    wa = ((bx - x) * (cy - y) - (by - y) * (cx - x)) / area
    wb = ((cx - x) * (ay - y) - (cy - y) * (ax - x)) / area
    wc = 1 - wa - wb
    return float(wa * Fraction(z[0]) + wb * Fraction(z[1]) + wc * Fraction(z[2]))


def length_3d(pieces):
    return math.fsum(math.dist(p[:3], p[3:]) for p in pieces)


# --- drape ------------------------------------------------------------------------

def test_draped_vertices_lie_on_the_surface_and_pieces_inside_triangles():
    tin = square_tin(paraboloid, seed=1)
    rng = np.random.default_rng(2)
    lines = [shapely.LineString(rng.random((4, 2)) * SIZE) for _ in range(20)]
    for line, draped in zip(lines, tin.drape(lines)):
        xyz = shapely.get_coordinates(draped, include_z=True)
        assert np.allclose(tin.interpolate(xyz[:, 0], xyz[:, 1]), xyz[:, 2], rtol=0,
                           atol=1e-9)
        # Between two vertices the surface is linear: no edge crossing was missed.
        mid = 0.5 * (xyz[1:] + xyz[:-1])
        assert np.allclose(tin.interpolate(mid[:, 0], mid[:, 1]), mid[:, 2], rtol=0,
                           atol=1e-9)
        assert shapely.hausdorff_distance(shapely.force_2d(draped), line) < 1e-9
        pieces = triangle_pieces(tin, line)
        assert len(xyz) - 1 == len(pieces)
        assert draped.length == pytest.approx(line.length, rel=1e-12)
        assert tin.surface_info([line]).length_3d[0] == pytest.approx(length_3d(pieces),
                                                                     rel=1e-12)


def test_drape_through_vertices_and_along_edges():
    # A grid TIN whose diagonals are breaklines: the line y = 20 runs along
    # edges, the line y = x through vertices and along the diagonals.
    g = np.arange(0, 101, 10.0)
    xy = np.array([(x, y) for x in g for y in g])
    diagonals = [shapely.LineString([(0, k), (100 - k, 100)]) for k in g[:-1]] + \
        [shapely.LineString([(k, 0), (100, 100 - k)]) for k in g[1:-1]]
    z = paraboloid(xy)
    lines_z = [shapely.LineString([(*c, paraboloid(np.array([c]))[0]) for c in d.coords])
               for d in diagonals]
    tin = build_tin(np.column_stack([xy, z]), breaklines=lines_z).validate()
    for line in (shapely.LineString([(0, 20), (100, 20)]),
                 shapely.LineString([(5, 5), (95, 95)]),
                 shapely.LineString([(0, 35), (100, 35)])):
        draped = tin.drape([line])[0]
        xyz = shapely.get_coordinates(draped, include_z=True)
        pieces = triangle_pieces(tin, line)
        oracle = {(p[0], p[1]) for p in pieces} | {(p[3], p[4]) for p in pieces}
        assert len(xyz) == len(oracle)
        assert np.allclose(tin.interpolate(xyz[:, 0], xyz[:, 1]), xyz[:, 2], atol=1e-9)
        assert tin.surface_info([line]).length_3d[0] == pytest.approx(length_3d(pieces),
                                                                     rel=1e-12)
    # On the grid row the vertices are the grid nodes, z exactly theirs.
    row = shapely.get_coordinates(tin.drape(shapely.LineString([(0, 20), (100, 20)]))[0],
                                  include_z=True)
    assert row[:, 0].tolist() == g.tolist()
    assert row[:, 2].tolist() == paraboloid(np.column_stack([g, np.full(11, 20.0)])).tolist()


def test_drape_splits_a_line_at_a_hole_and_off_the_tin():
    hole = shapely.box(40, 40, 60, 60)
    tin = square_tin(plane(0.1, 0.2, 3), seed=3, holes=[hole])
    line = shapely.LineString([(-10, 50), (110, 50)])
    draped = tin.drape(line)[0]
    assert draped.geom_type == "MultiLineString"
    parts = [shapely.get_coordinates(p) for p in draped.geoms]
    assert len(parts) == 2
    assert parts[0][0].tolist() == [0.0, 50.0] and parts[1][-1].tolist() == [100.0, 50.0]
    assert parts[0][-1, 0] == pytest.approx(40) and parts[1][0, 0] == pytest.approx(60)
    assert tin.drape(shapely.LineString([(200, 0), (300, 5)]))[0] is None


def test_drape_points_and_polygons():
    tin = square_tin(plane(0.1, 0.2, 3), seed=4)
    point, outside = tin.drape([shapely.Point(10, 20), shapely.Point(-5, 3)])
    assert point.z == pytest.approx(0.1 * 10 + 0.2 * 20 + 3, abs=1e-12) and outside is None
    polygon = shapely.Polygon([(10, 10), (90, 10), (90, 90), (10, 90)],
                              [[(30, 30), (30, 40), (40, 40), (40, 30)]])
    draped = tin.drape([polygon])[0]
    assert draped.geom_type == "Polygon" and draped.has_z and len(draped.interiors) == 1
    xyz = shapely.get_coordinates(draped, include_z=True)
    assert np.allclose(xyz[:, 2], 0.1 * xyz[:, 0] + 0.2 * xyz[:, 1] + 3, atol=1e-9)
    assert shapely.equals(shapely.force_2d(draped), polygon)
    clipped = tin.drape([shapely.box(50, 50, 150, 150)])[0]
    assert clipped.area == pytest.approx(2500)


def test_drape_refuses_other_geometries():
    tin = square_tin(plane(0, 0, 1), n=10)
    with pytest.raises(InputError, match="geometry 1 is a GeometryCollection"):
        tin.drape([shapely.Point(1, 1), shapely.GeometryCollection([shapely.Point(1, 1)])])


# --- profile -----------------------------------------------------------------------

def test_profile_breaks_at_tin_edges_and_steps():
    tin = square_tin(paraboloid, seed=5)
    line = shapely.LineString([(5, 5), (95, 30), (50, 90)])
    p = tin.profile(line)
    assert p.distance[0] == 0 and p.distance[-1] == pytest.approx(line.length, rel=1e-12)
    assert (np.diff(p.distance) > 0).all()
    assert len(p.z) - 1 == len(triangle_pieces(tin, line))
    assert np.allclose(tin.interpolate(p.x, p.y), p.z, atol=1e-9)
    points = shapely.line_interpolate_point(line, p.distance)
    assert np.allclose(shapely.get_coordinates(points), np.column_stack([p.x, p.y]),
                       atol=1e-9)
    stepped = tin.profile(line, step=7.0)
    assert stepped.distance[:3].tolist() == [0.0, 7.0, 14.0]
    assert stepped.distance[-1] == pytest.approx(line.length)
    assert np.allclose(stepped.z, np.interp(stepped.distance, p.distance, p.z), atol=1e-9)
    with pytest.raises(InputError, match="step must be > 0"):
        tin.profile(line, step=0)


def test_profile_leaves_out_the_part_off_the_tin():
    tin = square_tin(plane(0.1, 0.0, 0), seed=6)
    p = tin.profile(shapely.LineString([(-20, 50), (50, 50)]))
    assert p.distance[0] == pytest.approx(20) and p.z[0] == pytest.approx(0, abs=1e-12)
    stepped = tin.profile(shapely.LineString([(-20, 50), (50, 50)]), step=10)
    assert np.isnan(stepped.z[:2]).all() and stepped.z[2] == pytest.approx(0, abs=1e-12)


# --- surface information -------------------------------------------------------------

def test_surface_info_on_a_plane_is_analytic():
    a, b, c = 0.3, -0.2, 10.0
    tin = square_tin(plane(a, b, c), seed=7)
    line = shapely.LineString([(10, 10), (80, 40)])
    polygon = shapely.Polygon([(20, 20), (70, 25), (60, 80), (25, 60)])
    info = tin.surface_info([shapely.Point(30, 40), line, polygon], reference_z=10.0)
    assert info.z[0] == pytest.approx(a * 30 + b * 40 + c, abs=1e-12)
    grade = (a * 70 + b * 30) / line.length          # dz per unit of 2-D length
    assert info.length_3d[1] == pytest.approx(line.length * math.hypot(1, grade), rel=1e-12)
    assert info.avg_slope[1] == pytest.approx(math.degrees(math.atan(abs(grade))), rel=1e-12)
    assert info.z_mean[1] == pytest.approx(a * 45 + b * 25 + c, rel=1e-12)
    assert (info.z_min[1], info.z_max[1]) == pytest.approx((a * 10 + b * 10 + c,
                                                            a * 80 + b * 40 + c))
    assert info.area_3d[2] == pytest.approx(polygon.area * math.sqrt(1 + a * a + b * b),
                                            rel=1e-12)
    # Volume above z = 10: the part of the polygon where a x + b y > 0.
    half = shapely.intersection(polygon, _half_plane(a, b, 0.0))
    above = half.area * (a * half.centroid.x + b * half.centroid.y)
    rest = shapely.difference(polygon, half)
    below = -rest.area * (a * rest.centroid.x + b * rest.centroid.y)
    assert info.volume_above[2] == pytest.approx(above, rel=1e-9)
    assert info.volume_below[2] == pytest.approx(below, rel=1e-9)
    assert np.isnan(info.length_3d[[0, 2]]).all() and np.isnan(info.area_3d[:2]).all()


def _half_plane(a, b, level, far=1e4):
    """The polygon {a x + b y > level} within a big square (a, b not both 0)."""
    box = shapely.box(-far, -far, far, far)
    n = math.hypot(a, b)
    p = np.array([a, b]) * level / n ** 2              # a point on the line
    d = np.array([-b, a]) / n * 4 * far                # along it
    normal = np.array([a, b]) / n * 4 * far
    return shapely.intersection(box, shapely.Polygon([p - d, p + d, p + d + normal,
                                                      p - d + normal]))


def test_surface_area_of_a_paraboloid_tin_is_the_sum_of_its_triangles():
    tin = square_tin(paraboloid, seed=8)
    info = tin.surface_info([shapely.box(-5, -5, 105, 105)], reference_z=20.0)
    exact = []
    for t in tin.triangles:
        p = [(Fraction(x), Fraction(y), Fraction(z)) for (x, y), z in zip(tin.points[t],
                                                                           tin.z[t])]
        u = [p[1][k] - p[0][k] for k in range(3)]
        v = [p[2][k] - p[0][k] for k in range(3)]
        cross = (u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0])
        exact.append(math.sqrt(sum(c * c for c in cross)) / 2)
    assert info.area_3d[0] == pytest.approx(math.fsum(exact), rel=1e-12)
    volume = tin.volume(20.0)
    assert (info.volume_above[0], info.volume_below[0]) == pytest.approx(volume, rel=1e-12)


def test_surface_info_of_a_polygon_cutting_triangles_sums_to_the_whole():
    tin = square_tin(paraboloid, seed=9)
    left, right = shapely.box(0, 0, 37.3, 100), shapely.box(37.3, 0, 100, 100)
    info = tin.surface_info([left, right, shapely.box(0, 0, 100, 100)], reference_z=15.0)
    for field in ("area_3d", "volume_above", "volume_below"):
        values = getattr(info, field)
        assert values[0] + values[1] == pytest.approx(values[2], rel=1e-12)


# --- cut and fill -----------------------------------------------------------------

B = SIZE * SIZE


def test_cut_fill_between_two_planes_is_analytic():
    before = square_tin(plane(0.02, 0.01, 1.0), seed=10)
    after = square_tin(plane(-0.01, 0.03, 0.5), seed=11)
    result = cut_fill(before, after)
    result.overlay.validate()
    a, b, c = -0.03, 0.02, -0.5                        # d = after - before
    square = shapely.box(0, 0, SIZE, SIZE)
    fill = shapely.intersection(square, _half_plane(a, b, -c))
    cut = shapely.difference(square, fill)
    assert result.fill == pytest.approx(fill.area * (a * fill.centroid.x + b * fill.centroid.y
                                                     + c), rel=1e-9)
    assert result.cut == pytest.approx(-cut.area * (a * cut.centroid.x + b * cut.centroid.y
                                                    + c), rel=1e-9)
    assert result.fill_area == pytest.approx(fill.area, rel=1e-9)
    assert result.cut_area == pytest.approx(cut.area, rel=1e-9)
    assert result.unchanged_area == pytest.approx(0, abs=1e-9 * B)
    assert result.fill - result.cut == pytest.approx(B * (a * 50 + b * 50 + c), rel=1e-9)


@pytest.mark.parametrize("c", [0.0, 1.0, 2.5])
def test_cut_fill_of_a_pyramid_against_a_plane(c):
    h = 4.0
    pyramid = build_tin([[0, 0, 0], [SIZE, 0, 0], [SIZE, SIZE, 0], [0, SIZE, 0],
                         [SIZE / 2, SIZE / 2, h]]).validate()
    flat = square_tin(plane(0, 0, c), seed=12)
    result = cut_fill(flat, pyramid)
    result.overlay.validate()
    scale = (h - c) / h                                 # of the pyramid above z = c
    above = B * h / 3 * scale ** 3
    assert result.fill == pytest.approx(above, rel=1e-9)
    assert result.cut == pytest.approx(c * B - B * h / 3 + above, rel=1e-9, abs=1e-9 * B)
    assert result.fill_area == pytest.approx(B * scale ** 2, rel=1e-9)
    assert result.cut_area == pytest.approx(B * (1 - scale ** 2), rel=1e-9, abs=1e-9 * B)
    # In the west half only: half of everything, by symmetry.
    half = cut_fill(flat, pyramid, shapely.box(0, 0, SIZE / 2, SIZE))
    half.overlay.validate()
    assert half.fill == pytest.approx(above / 2, rel=1e-9)
    assert half.fill_area == pytest.approx(B * scale ** 2 / 2, rel=1e-9)


def test_cut_fill_polygons_and_raster_agree_with_the_numbers():
    before = square_tin(paraboloid, seed=13)
    after = square_tin(plane(0.05, 0.05, 5.0), seed=14)
    area = shapely.Polygon([(10, 10), (90, 20), (80, 90), (15, 70)])
    result = cut_fill(before, after, area)
    result.overlay.validate()
    polygons = {kind: (geometry, a, volume) for kind, geometry, a, volume in result.polygons()}
    assert polygons["cut"][0].area == pytest.approx(result.cut_area, rel=1e-9)
    assert polygons["fill"][0].area == pytest.approx(result.fill_area, rel=1e-9)
    assert polygons["cut"][2] == pytest.approx(result.cut, rel=1e-9)
    assert polygons["fill"][2] == pytest.approx(result.fill, rel=1e-9)
    assert result.cut_area + result.fill_area + result.unchanged_area == \
        pytest.approx(area.area, rel=1e-12)
    union = shapely.union_all([polygons["cut"][0], polygons["fill"][0]])
    assert union.symmetric_difference(area).area < 1e-6
    # Fill where after is above: check at points inside the fill polygons.
    inside = shapely.get_coordinates(shapely.point_on_surface(
        shapely.get_parts(polygons["fill"][0])))
    assert (result.difference(inside[:, 0], inside[:, 1]) > 0).all()
    grid = result.raster_plan(5.0).to_raster()
    cx, cy = grid.cell_centres()
    d = after.interpolate(cx, cy) - before.interpolate(cx, cy)
    d[~shapely.contains_xy(area, cx, cy)] = np.nan
    assert np.array_equal(np.isnan(grid.values), np.isnan(d))
    assert np.allclose(grid.values[~np.isnan(d)], d[~np.isnan(d)], rtol=0, atol=1e-12)
    assert grid.x0 == 10.0 and grid.y0 == 90.0 and grid.values.shape == (16, 16)


def test_unchanged_ground():
    tin = square_tin(paraboloid, seed=15)
    same = cut_fill(tin, tin)
    same.overlay.validate()
    assert (same.cut, same.fill, same.cut_area, same.fill_area) == (0, 0, 0, 0)
    assert same.unchanged_area == pytest.approx(B, rel=1e-12)
    # One plane on two triangulations differs by rounding only: unchanged
    # within a tolerance, while the volumes stay the exact (tiny) integrals.
    first, second = square_tin(plane(0.1, 0.1, 1), seed=16), square_tin(plane(0.1, 0.1, 1),
                                                                         seed=17)
    loose = cut_fill(first, second, z_tolerance=1e-9)
    assert loose.unchanged_area == pytest.approx(B, rel=1e-12)
    assert loose.cut < 1e-9 * B and loose.fill < 1e-9 * B
    # A step of 1 in a quarter of the square: unchanged elsewhere within 0.5.
    raised = build_tin(np.vstack([tin.points.T, tin.z + np.where(
        (tin.points[:, 0] >= 50) & (tin.points[:, 1] >= 50), 1.0, 0.0)]).T).validate()
    step = cut_fill(tin, raised, z_tolerance=0.5)
    assert step.cut == 0 and step.cut_area == 0
    assert step.fill_area + step.unchanged_area == pytest.approx(B, rel=1e-12)


def test_cut_fill_refuses_bad_input():
    a = square_tin(plane(0, 0, 1), n=10)
    b = square_tin(plane(0, 0, 2), n=10, seed=1)
    with pytest.raises(InputError, match="z_tolerance must be 0 or more"):
        cut_fill(a, b, z_tolerance=-1)
    a.crs, b.crs = pyproj.CRS("EPSG:32632"), pyproj.CRS("EPSG:32633")
    with pytest.raises(InputError, match="different CRSs"):
        cut_fill(a, b)
    b.crs = a.crs
    with pytest.raises(InputError, match="do not overlap inside the polygon"):
        cut_fill(a, b, shapely.box(200, 200, 300, 300))
    far = build_tin([[1000, 0, 1], [1010, 0, 1], [1000, 10, 1]]).validate()
    with pytest.raises(InputError, match="the two TINs do not overlap$"):
        cut_fill(a, far)
    with pytest.raises(InputError, match="must be polygons, got a LineString"):
        cut_fill(a, b, shapely.MultiLineString([[(5, 5), (6, 6)]]).union(
            shapely.box(0, 0, 1, 1)))


class Stop(Exception):
    pass


def recording(seen, stop_past=None):
    """A progress callback appending each fraction to `seen`; past
    `stop_past` it raises Stop (a cancel)."""
    def progress(fraction, message=None):
        seen.append(fraction)
        if stop_past is not None and fraction > stop_past:
            raise Stop
    return progress


@pytest.mark.parametrize("operation", ["drape", "surface_info"])
def test_drape_and_surface_info_report_progress_and_a_cancel_stops_them(operation):
    tin = square_tin(paraboloid)
    rng = np.random.default_rng(21)
    ends = rng.random((500, 2, 2)) * SIZE
    geoms = [shapely.LineString(e) for e in ends] + [shapely.Point(p) for p in ends[:, 0]]
    seen = []
    whole = getattr(tin, operation)(geoms, progress=recording(seen))
    assert seen[0] == 0.0 and seen[-1] == 1.0 and seen == sorted(seen)
    assert len(seen) >= len(geoms) // 64
    # A cancel part way: the exception comes out, and the work stops there.
    seen.clear()
    with pytest.raises(Stop):
        getattr(tin, operation)(geoms, progress=recording(seen, stop_past=0.4))
    assert 0.4 < seen[-1] < 0.5
    # Without progress, the same result.
    again = getattr(tin, operation)(geoms)
    if operation == "drape":
        assert all(shapely.equals_exact(a, b, 0) for a, b in zip(whole, again))
    else:
        assert np.array_equal(whole.length_3d, again.length_3d, equal_nan=True)


def test_cut_fill_reports_progress_and_a_cancel_stops_it():
    before = square_tin(plane(0.01, 0.0, 1.0), n=20_000, seed=5)
    after = square_tin(paraboloid, n=20_000, seed=6)
    seen = []
    whole = cut_fill(before, after, progress=recording(seen))
    assert seen and seen[-1] == 1.0 and seen == sorted(seen)
    seen.clear()
    with pytest.raises(Stop):
        cut_fill(before, after, progress=recording(seen, stop_past=0.2))
    assert seen[-1] < 1.0
    again = cut_fill(before, after)
    assert (again.cut, again.fill, again.unchanged_area) == (whole.cut, whole.fill,
                                                             whole.unchanged_area)

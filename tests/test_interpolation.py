"""Tin.interpolate / Tin.to_raster by method (linear, natural, cubic),
against independent oracles: startinpy's natural-neighbour interpolation,
planes, analytic surfaces, and the breaklines' own z."""
import numpy as np
import pytest
import shapely

from geotri.errors import InputError
from geotri.tin import HARD, METHODS, build_tin

SMOOTH = ("natural", "cubic")


def surface(xy):
    return np.sin(3 * xy[:, 0]) * np.cos(2 * xy[:, 1]) + xy[:, 0] * xy[:, 1]


def random_tin(n=400, seed=0, z=surface, **kwargs):
    rng = np.random.default_rng(seed)
    xy = rng.random((n, 2))
    return build_tin(np.column_stack([xy, z(xy)]), **kwargs).validate()


def queries(n=3000, seed=1, lo=0.0, hi=1.0):
    q = np.random.default_rng(seed).uniform(lo, hi, (n, 2))
    return q[:, 0], q[:, 1]


# --- natural neighbour ---------------------------------------------------------

def natural_tin(offset=0.0):
    rng = np.random.default_rng(5)
    xy = rng.random((500, 2)) * 100 + offset
    z = 40 * np.sin(xy[:, 0] / 17) + 0.01 * (xy[:, 1] - offset) ** 2
    return build_tin(np.column_stack([xy, z])).validate(), xy, z


@pytest.mark.parametrize("offset", [0.0, 1000.0])
def test_natural_agrees_with_startinpy_on_unconstrained_tins(offset):
    startinpy = pytest.importorskip("startinpy")
    tin, xy, z = natural_tin(offset)
    dt = startinpy.DT()
    dt.insert(np.column_stack([xy, z]))
    # Over the whole TIN, the hull included, and beyond it (NaN).
    qx, qy = queries(20000, seed=6, lo=offset - 5, hi=offset + 105)
    ours = tin.interpolate(qx, qy, method="natural")
    theirs = dt.interpolate({"method": "NNI"}, np.column_stack([qx, qy]))
    assert np.array_equal(np.isnan(ours), np.isnan(theirs))
    assert np.isfinite(ours).sum() > 15000
    np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-9 * np.ptp(z))


def voronoi_natural(xy, z, p):
    """Sibson's value at ``p`` from the areas its Voronoi cell takes from
    the others' cells, by overlaying two Voronoi diagrams (GEOS)."""
    box = shapely.box(-1e4, -1e4, 1e4, 1e4)
    old = shapely.voronoi_polygons(shapely.multipoints(xy), extend_to=box, ordered=True).geoms
    new = shapely.voronoi_polygons(shapely.multipoints(np.vstack([xy, p])), extend_to=box,
                                   ordered=True).geoms[-1]
    stolen = np.array([new.intersection(cell).area for cell in old])
    return (stolen * z).sum() / stolen.sum()


def test_natural_on_the_edges_of_the_triangulation():
    """A query on an edge is in the circumcircles of both its triangles
    (on the edge, startinpy is sometimes off by 1e-3 here: the Voronoi
    overlay is the oracle); on the hull the value is linear along the edge,
    the limit of Sibson's as the query's cell grows without bound."""
    tin, xy, z = natural_tin()
    rng = np.random.default_rng(7)
    edges = tin.edges
    t = rng.random(len(edges))[:, None]
    on = tin.points[edges[:, 0]] * t + tin.points[edges[:, 1]] * (1 - t)
    hull = shapely.convex_hull(shapely.multipoints(xy)).exterior
    inner = np.flatnonzero(shapely.distance(shapely.points(on), hull) > 1.0)[:40]
    ours = tin.interpolate(on[inner, 0], on[inner, 1], method="natural")
    oracle = [voronoi_natural(xy, z, p) for p in on[inner]]
    np.testing.assert_allclose(ours, oracle, rtol=0, atol=1e-9 * np.ptp(z))
    e = np.flatnonzero(tin.halfedges < 0)
    ends = np.column_stack([tin._tri[e], tin._tri[e - e % 3 + (e % 3 + 1) % 3]])
    t = rng.random(len(e))[:, None]
    on_hull = tin.points[ends[:, 0]] * t + tin.points[ends[:, 1]] * (1 - t)
    values = tin.interpolate(*on_hull.T, method="natural")
    inside = np.isfinite(values)            # rounding puts some just outside
    assert inside.sum() >= 3
    linear = tin.interpolate(*on_hull.T)
    np.testing.assert_allclose(values[inside], linear[inside], rtol=0, atol=1e-6 * np.ptp(z))


def test_natural_differs_from_linear_off_the_vertices():
    tin = random_tin()
    qx, qy = queries()
    assert np.nanmax(np.abs(tin.interpolate(qx, qy, method="natural")
                            - tin.interpolate(qx, qy))) > 1e-3


# --- all methods ---------------------------------------------------------------

def plane(xy):
    return 3.0 - 2.0 * xy[:, 0] + 0.75 * xy[:, 1]


def plane_tin_with_lines():
    """A plane sampled by points, a hard breakline on it, a hole and a peeled hull."""
    line = shapely.LineString([(0.1, 0.2, 0), (0.5, 0.9, 0), (0.9, 0.3, 0)])
    coords = shapely.get_coordinates(line)
    line = shapely.LineString(np.column_stack([coords, plane(coords)]))
    hole = shapely.Polygon([(0.6, 0.6), (0.7, 0.6), (0.7, 0.7), (0.6, 0.7)])
    return random_tin(600, seed=2, z=plane, breaklines=[line], holes=[hole],
                      soft_breaklines=[shapely.LineString([(0.2, 0.1), (0.3, 0.8)])],
                      max_edge=0.08)


@pytest.mark.parametrize("method", METHODS)
def test_every_method_reproduces_a_plane(method):
    tin = plane_tin_with_lines()
    qx, qy = queries(5000)
    values = tin.interpolate(qx, qy, method=method)
    inside = np.isfinite(values)
    assert inside.sum() > 4000
    truth = plane(np.column_stack([qx, qy]))[inside]
    np.testing.assert_allclose(values[inside], truth, rtol=0, atol=1e-12 * np.abs(truth).max())
    # NaN exactly where the linear surface is, i.e. outside the TIN.
    assert np.array_equal(inside, np.isfinite(tin.interpolate(qx, qy)))


@pytest.mark.parametrize("method", METHODS)
def test_vertices_get_their_own_z_bit_for_bit(method):
    tin = random_tin(300, seed=3)
    assert np.array_equal(tin.interpolate(tin.points[:, 0], tin.points[:, 1], method=method),
                          tin.z)


@pytest.mark.parametrize("method", SMOOTH)
def test_raster_cells_are_the_interpolated_cell_centres(method):
    tin = random_tin(300, seed=4, breaklines=[shapely.LineString([(0.2, 0.2, 1), (0.8, 0.7, 2)])])
    raster = tin.to_raster(0.013, method=method)
    cx, cy = raster.cell_centres()
    assert np.array_equal(raster.values, tin.interpolate(cx, cy, method=method), equal_nan=True)
    assert not np.array_equal(raster.values, tin.to_raster(0.013).values, equal_nan=True)
    plan = tin.raster_plan(0.013, method=method)
    assert np.array_equal(plan.window(5, 40, 7, 33), raster.values[5:40, 7:33], equal_nan=True)
    assert plan.z_bound >= np.nanmax(np.abs(raster.values))


def test_an_unknown_method_is_refused():
    tin = random_tin(20)
    with pytest.raises(InputError, match="natural"):
        tin.interpolate([0.5], [0.5], method="spline")
    with pytest.raises(InputError, match="cubic"):
        tin.to_raster(0.1, method="nearest")


# --- cubic ---------------------------------------------------------------------

def test_cubic_beats_linear_on_smooth_surfaces():
    for z in (surface, lambda xy: np.exp(-((xy[:, 0] - 0.4) ** 2 + (xy[:, 1] - 0.6) ** 2) * 8)):
        tin = random_tin(1500, seed=7, z=z)
        qx, qy = queries(20000, seed=8, lo=0.05, hi=0.95)
        truth = z(np.column_stack([qx, qy]))
        rmse = {m: np.sqrt(np.nanmean((tin.interpolate(qx, qy, method=m) - truth) ** 2))
                for m in METHODS}
        assert rmse["cubic"] < 0.2 * rmse["linear"], rmse


def _derivative_jumps(tin, method, e):
    """Per half-edge ``e`` (with a twin): the jump of the derivative normal
    to its edge across the edge's midpoint, relative to the derivative's
    size, from one-sided second-order differences on each side (steps of a
    ten-thousandth of the lower triangle's height, so slivers count too)."""
    tri, half = tin._tri, tin.halfedges
    a, b = tin.points[tri[e]], tin.points[tri[e - e % 3 + (e % 3 + 1) % 3]]
    length = np.hypot(*(b - a).T)
    height = 2 * np.minimum(tin.areas[e // 3], tin.areas[half[e] // 3]) / length
    h = (1e-4 * height)[:, None]
    mid = 0.5 * (a + b)
    n = (b - a)[:, ::-1] * [-1, 1] / length[:, None]
    f = lambda s: tin.interpolate(*(mid + s * h * n).T, method=method)  # noqa: E731
    f0 = f(0)
    left = (-3 * f0 + 4 * f(1) - f(2)) / (2 * h[:, 0])
    right = (3 * f0 - 4 * f(-1) + f(-2)) / (2 * h[:, 0])
    return np.abs(left - right) / (np.abs(left) + np.abs(right) + 1.0)


def test_cubic_is_c1_across_interior_edges():
    y = np.linspace(0, 1, 21)
    step = surface(np.column_stack([np.full_like(y, 0.3), y])) + 0.5
    line = shapely.LineString(np.column_stack([np.full_like(y, 0.3), y, step]))
    rng = np.random.default_rng(9)
    xy = rng.random((500, 2))
    tin = build_tin(np.column_stack([xy, surface(xy)]), breaklines=[line]).validate()
    half = tin.halfedges
    e = np.flatnonzero((half > np.arange(half.size)))
    hard = np.asarray(tin.edge_kind)[e] == HARD
    cubic = _derivative_jumps(tin, "cubic", e)
    linear = _derivative_jumps(tin, "linear", e)
    # The check sees the kinks of the linear surface...
    assert np.median(linear[~hard]) > 0.01
    # ... and none in the cubic one away from the breakline ...
    assert cubic[~hard].max() < 1e-3
    # ... while across it the sides are joined only C0 (per-side gradients).
    assert np.median(cubic[hard]) > 0.01


def test_the_cubic_bound_holds_on_steep_slivers_and_cliffs():
    """``z_bound`` (which picks a raster file's type) is made from a few
    maxima, not from the patches: it must still bound every value, also
    where slivers along a cliff make the patches overshoot their corners."""
    rng = np.random.default_rng(12)
    xy = np.vstack([rng.random((300, 2)), np.column_stack([np.full(40, 0.5001),
                                                           np.linspace(0, 1, 40)])])
    z = np.where(xy[:, 0] > 0.5, 1e3, 0.0) + surface(xy)
    line = shapely.LineString([(0.5, -0.1, 4.9), (0.5, 1.1, 6.1)])
    tin = build_tin(np.column_stack([xy, z]), breaklines=[line]).validate()
    values = tin.to_raster(0.002, method="cubic").values
    overshoot = np.nanmax(np.abs(values)) - np.abs(z).max()
    assert overshoot > 1.0                  # the patches do overshoot here
    assert tin.raster_plan(0.002, method="cubic").z_bound >= np.nanmax(np.abs(values))


# --- breaklines ------------------------------------------------------------------

def cliff_tin(far_z=0.0):
    """A hard breakline across the whole TIN (x = 0.5, z = 5 + y), points
    on both sides; those east of it at ``far_z`` plus the surface."""
    rng = np.random.default_rng(10)
    xy = rng.random((500, 2))
    z = surface(xy) + np.where(xy[:, 0] > 0.5, far_z, 0.0)
    line = shapely.LineString([(0.5, -0.1, 4.9), (0.5, 0.4, 5.4), (0.5, 1.1, 6.1)])
    return build_tin(np.column_stack([xy, z]), breaklines=[line]).validate()


@pytest.mark.parametrize("method", SMOOTH)
def test_hard_breakline_z_is_kept_exactly(method):
    tin = cliff_tin()
    y = np.linspace(-0.05, 1.05, 1001)
    x = np.full_like(y, 0.5)
    values = tin.interpolate(x, y, method=method)
    assert np.array_equal(values, tin.interpolate(x, y))          # the linear value, bit for bit
    np.testing.assert_allclose(values, 5 + y, rtol=0, atol=1e-13)
    # ... and the surface tends to it from both sides (C0 across the line).
    for side in (-1e-12, 1e-12):
        near = tin.interpolate(x + side, y, method=method)
        np.testing.assert_allclose(near, 5 + y, rtol=0, atol=1e-5)


@pytest.mark.parametrize("method", SMOOTH)
def test_nothing_is_taken_from_across_a_hard_breakline(method):
    before, after = cliff_tin(0.0), cliff_tin(100.0)
    qx, qy = queries(5000, seed=11)
    west = qx < 0.5
    ours = before.interpolate(qx, qy, method=method)
    assert np.array_equal(ours[west], after.interpolate(qx, qy, method=method)[west],
                          equal_nan=True)
    # Not so for a surface ignoring the line: the east side pulls it there.
    plain = random_tin(500, seed=10, z=lambda xy: surface(xy) + np.where(xy[:, 0] > 0.5, 100, 0))
    assert np.nanmax(np.abs(plain.interpolate(qx, qy, method=method)[west] - ours[west])) > 1

"""Cancel inside one huge polygon (issue #20, item 2): progress between bounded steps.

The check of the rings before the classic methods, the monotone sweep,
Seidel's trapezoidation and each geometry of ``triangulate_each`` took
seconds to minutes on spiky rings (long edges close together: the grid of
the check gets thousands of edges per cell, the sweep status thousands of
edges) with no progress report in between, so a cancel (an exception from
the callback) waited for the end.  Here the step sizes are made small, so
that a polygon of a few thousand vertices shows the steps; the results must
not depend on them.
"""
import math

import numpy as np
import pytest
import shapely

import geotri
import geotri.testing
from geotri import _cdt, constrained
from geotri import polygon as gp
from geotri.predicates import orient2d

DOOR = "checking the rings"


def spiky_polygon(n, holes=3, seed=0):
    """A star of n vertices with radii alternating near 1000 and 500 (long
    edges, nearly radial and close together), with ``holes`` small square
    holes round its centre."""
    rng = np.random.default_rng(seed)
    angle = np.linspace(0, 2 * np.pi, n, endpoint=False)
    radius = np.where(np.arange(n) % 2 == 0, 1000.0, 500.0) * (1 + 0.05 * rng.random(n))
    exterior = np.column_stack([radius * np.cos(angle), radius * np.sin(angle)])
    squares = []
    for k in range(holes):
        cx, cy = 250 * math.cos(2 * math.pi * k / holes), 250 * math.sin(2 * math.pi * k / holes)
        squares.append([(cx - 40, cy - 40), (cx - 40, cy + 40), (cx + 40, cy + 40),
                        (cx + 40, cy - 40)])
    return shapely.Polygon(exterior + 500_000, [np.asarray(s) + 500_000 for s in squares])


class Recorder:
    """A progress callback that records its calls and raises on the k-th
    (a user's cancel); k = 0 never raises."""

    class Canceled(Exception):
        pass

    def __init__(self, k=0):
        self.k, self.calls = k, []

    def __call__(self, fraction, message=None):
        assert 0.0 <= fraction <= 1.0, fraction
        self.calls.append((fraction, message))
        if len(self.calls) == self.k:
            raise self.Canceled

    def count(self, message):
        return sum(m == message for _, m in self.calls)

    def fractions(self):
        return [f for f, _ in self.calls]


def assert_triangulates(polygon, tri):
    """``tri`` is an exact triangulation of ``polygon`` (rings disjoint, or
    sharing vertices: then the triangles use the lowest of their numbers;
    no repeated vertex): 2V - B + 2h - 2 counter-clockwise triangles (V
    points, B ring edges; n + 2h - 2 if disjoint), each ring edge in one
    triangle and from inside, each diagonal in two, areas summing to
    shapely's area.  (tests/test_polygon_support.py's general check takes
    seconds on rings of thousands of vertices.)"""
    rings = [np.asarray(r.coords)[:-1] for r in (polygon.exterior, *polygon.interiors)]
    xy = np.concatenate(rings)
    _, first, inverse = np.unique(xy, axis=0, return_index=True, return_inverse=True)
    lowest = first[inverse.ravel()].tolist()      # the lowest number at each vertex's point
    assert tri.shape == (2 * len(first) - len(xy) + 2 * len(rings) - 4, 3)
    a, b, c = xy[tri[:, 0]], xy[tri[:, 1]], xy[tri[:, 2]]
    assert (orient2d(a, b, c) > 0).all()
    directed = {}
    for t in tri.tolist():
        for k in range(3):
            edge = (t[k], t[k - 2])
            assert edge not in directed, f"edge {edge} twice in one direction"
            directed[edge] = True
    ring_edges, start = set(), 0
    for ring in rings:
        inside = 1 if shapely.LinearRing(ring).is_ccw == (start == 0) else -1
        for v in range(len(ring)):
            edge = (lowest[start + v], lowest[start + (v + 1) % len(ring)])[::inside]
            assert edge in directed and edge[::-1] not in directed, edge
            ring_edges.add(edge)
        start += len(ring)
    for u, v in directed:
        assert (u, v) in ring_edges or (v, u) in directed, f"diagonal {(u, v)} in one triangle"
    area = 0.5 * ((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1])
                  - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]))
    assert math.fsum(area.tolist()) == pytest.approx(polygon.area, rel=1e-12)


def assert_same(tri, plain, polygon):
    """``tri`` is valid, covers the polygon's area and is ``plain`` (the
    triangulation without progress)."""
    tri.validate()
    assert geotri.testing.deviation(tri, polygon) < 1e-12
    assert np.array_equal(tri.points, plain.points)
    assert np.array_equal(tri.triangles, plain.triangles)


@pytest.fixture(scope="module")
def spiky():
    return spiky_polygon(4000)


@pytest.fixture
def small_steps(monkeypatch):
    monkeypatch.setattr(gp, "WORK_PER_CALL", 200_000)


@pytest.mark.parametrize("method", ["earclip", "monotone", "seidel", "delaunay"])
def test_the_ring_check_reports_between_bounded_steps(spiky, small_steps, method):
    every = Recorder()
    tri = gp.triangulate(spiky, method, progress=every)
    assert_triangulates(spiky, tri)
    assert np.array_equal(tri, gp.triangulate(spiky, method))
    assert every.count(DOOR) > 10
    assert every.fractions() == sorted(every.fractions())
    door = [f for f, m in every.calls if m == DOOR]
    assert max(door) <= gp.DOOR_SHARE


@pytest.mark.parametrize("method", ["monotone", "seidel"])
def test_the_sweeps_report_between_bounded_steps(spiky, small_steps, method):
    every = Recorder()
    tri = gp.triangulate(spiky, method, progress=every)
    assert_triangulates(spiky, tri)
    assert np.array_equal(tri, gp.triangulate(spiky, method))
    assert len(every.calls) - every.count(DOOR) > 10
    assert every.fractions() == sorted(every.fractions())


@pytest.mark.parametrize("method", ["monotone", "seidel"])
@pytest.mark.parametrize("phase", ["door", "sweep"])
def test_a_raising_progress_stops_the_method_mid_way(spiky, small_steps, method, phase):
    every = Recorder()
    gp.triangulate(spiky, method, progress=every)
    messages = [m for _, m in every.calls]
    inside = [k for k, m in enumerate(messages, 1)
              if (m == DOOR) == (phase == "door") and m != method]
    k = inside[len(inside) // 2]             # a call in the middle of the phase
    stop = Recorder(k)
    with pytest.raises(Recorder.Canceled):
        gp.triangulate(spiky, method, progress=stop)
    assert len(stop.calls) == k and stop.calls[-1][1] == messages[k - 1]


def test_an_invalid_ring_found_in_steps_is_named(small_steps):
    """The stepped check finds what the one-call check finds, with the same message."""
    ring = np.asarray(spiky_polygon(6000, holes=0).exterior.coords)[:-1].copy()
    ring[3000] = ring[1000]                         # the ring touches itself there
    with pytest.raises(geotri.InputError, match="exterior is not simple") as plain:
        gp.triangulate(ring, "monotone")
    with pytest.raises(geotri.InputError) as stepped:
        gp.triangulate(ring, "monotone", progress=Recorder())
    assert str(stepped.value) == str(plain.value)


def too_big_for_one_call(monkeypatch):
    """Geometries above ``cdt_whole.MAX_ROWS`` rows take the general driver, in
    bounded steps; below, one kernel call takes milliseconds.  These tests
    lower the limit so that a geometry of a few thousand rows shows the steps."""
    monkeypatch.setattr(constrained.whole, "MAX_ROWS", 0)
    monkeypatch.setattr(_cdt, "BUDGET", 300)


def test_triangulate_each_reports_inside_one_huge_geometry(spiky, monkeypatch):
    """One geometry used to get no progress until its end."""
    too_big_for_one_call(monkeypatch)
    every = Recorder()
    tri, = geotri.triangulate_each([spiky], progress=every)
    assert_same(tri, geotri.triangulate(spiky), spiky)
    assert len(every.calls) > 10
    stop = Recorder(len(every.calls) // 2)
    with pytest.raises(Recorder.Canceled):
        geotri.triangulate_each([spiky], progress=stop)
    assert len(stop.calls) == len(every.calls) // 2


@pytest.mark.parametrize("in_one_call", [True, False])
def test_triangulate_each_shares_the_range_between_geometries(monkeypatch, in_one_call):
    """Each geometry's CDT and its refinement are one unit of the range each,
    counted as they are done; the fraction never goes back, and the steps
    inside a unit stay inside it."""
    if not in_one_call:
        too_big_for_one_call(monkeypatch)
    layer = [spiky_polygon(1000, seed=s) for s in range(3)]
    every = Recorder()
    out = geotri.triangulate_each(layer, max_area=20_000.0, progress=every)
    for tri, poly in zip(out, layer):
        assert_same(tri, geotri.triangulate(poly, max_area=20_000.0), poly)
    fractions = every.fractions()
    assert fractions == sorted(fractions) and fractions[-1] == 1.0
    units = [(f, m) for f, m in every.calls if m and m.split()[0] in ("triangulated", "refined")]
    assert sorted(m for _, m in units) == sorted(
        [f"triangulated {g} of 3" for g in (1, 2, 3)] + [f"refined {g} of 3" for g in (1, 2, 3)])
    assert [f for f, _ in units] == [pytest.approx(u / 6) for u in range(1, 7)]
    assert every.count("refining") >= 3            # (at least one per refinement)
    if not in_one_call:     # a CDT in steps reports inside its unit
        assert len(every.calls) > len(units) + every.count("refining")


# ---------------------------------------------------- rings that touch, hole bridges

def touching_hole_polygon(n):
    """``spiky_polygon(n)`` with one more hole: a thin triangle from the
    exterior's inner vertex nearest 60 degrees towards the centre, touching
    the exterior there (a valid polygon: the touching path of
    :func:`geotri.polygon.triangulate`)."""
    spiky = spiky_polygon(n)
    shell = np.asarray(spiky.exterior.coords)[:-1]
    centre = np.array([500_000.0, 500_000.0])
    tip = shell[2 * round(n / 12) + 1]               # odd: radius near 500
    out = (tip - centre) / np.hypot(*(tip - centre))
    side = np.array([-out[1], out[0]])
    hole = [tip, centre + 300 * out + side, centre + 300 * out - side]
    polygon = shapely.Polygon(shell, [*spiky.interiors, hole])
    assert polygon.is_valid and shapely.touches(polygon.exterior, shapely.Polygon(hole))
    return polygon


def hidden_bridge_polygon(k):
    """A box whose right side is a run of k vertices behind a wall (a slot
    of the outside from the top edge down to y = -8), and a small
    triangular hole left of the wall.  Ear clipping bridges the hole from
    its rightmost vertex to the nearest ring vertex right of it that sees
    it: most of the k vertices are nearer than the foot of the wall, and
    hidden behind it, so about k tests of O(n) each come first."""
    run = np.column_stack([2.5 + 0.005 * (-1.0) ** np.arange(k), np.linspace(-9, 9, k)])
    shell = np.vstack([[(-10, -10), (2.5, -10)], run,
                       [(2.5, 10), (1.2, 10), (1.2, -8), (1, -8), (1, 10), (-10, 10)]])
    return shapely.Polygon(shell, [[(0, 0), (-1, 0.5), (-1, -0.5)]])


def many_holes_polygon(side, holes):
    """A square of 4 * side vertices with holes x holes small triangles."""
    t = np.linspace(0, 100, side, endpoint=False)
    shell = np.vstack([np.column_stack([t, 0 * t]), np.column_stack([100 + 0 * t, t]),
                       np.column_stack([100 - t, 100 + 0 * t]), np.column_stack([0 * t, 100 - t])])
    centres = (np.arange(holes) + 0.5) * 100 / holes
    return shapely.Polygon(shell, [[(cx, cy), (cx - 1, cy + 0.5), (cx - 1, cy - 0.5)]
                                   for cx in centres for cy in centres])


@pytest.fixture(scope="module")
def touching():
    return touching_hole_polygon(4000)


TOUCH_SCAN, SEPARATED = "checking where the rings touch", "checking the separated rings"
METHOD_STEP = {"earclip": "earclip", "monotone": "monotone sweep", "seidel": "seidel trapezoids"}


@pytest.mark.parametrize("method", ["earclip", "monotone", "seidel"])
def test_touching_rings_report_between_bounded_steps(touching, small_steps, method):
    """A hole touching the exterior: the scan of the touches, the check of
    the rings moved apart and the method were one compiled call each (with
    a Python pass, over a second in all on 150,000 vertices); now each runs
    in bounded steps, and no step takes a big share of the range."""
    every = Recorder()
    tri = gp.triangulate(touching, method, progress=every)
    assert_triangulates(touching, tri)
    assert np.array_equal(tri, gp.triangulate(touching, method))
    assert every.count(TOUCH_SCAN) > 10
    assert every.count(SEPARATED) > 10
    assert every.count(METHOD_STEP[method]) > 10
    fractions = every.fractions()
    assert fractions == sorted(fractions)
    assert max(np.diff(fractions)) < 0.15       # (the monotone pieces: one call, 12 %)


@pytest.mark.parametrize("method", ["earclip", "monotone", "seidel"])
@pytest.mark.parametrize("phase", [TOUCH_SCAN, SEPARATED, "method"])
def test_a_raising_progress_stops_touching_rings_mid_way(touching, small_steps, method, phase):
    every = Recorder()
    gp.triangulate(touching, method, progress=every)
    messages = [m for _, m in every.calls]
    inside = [k for k, m in enumerate(messages, 1)
              if m == (METHOD_STEP[method] if phase == "method" else phase)]
    assert len(inside) > 2, f"no steps in {phase}"
    k = inside[len(inside) // 2]             # a call in the middle of the phase
    stop = Recorder(k)
    with pytest.raises(Recorder.Canceled):
        gp.triangulate(touching, method, progress=stop)
    assert len(stop.calls) == k and stop.calls[-1][1] == messages[k - 1]


BRIDGES = "earclip bridges"


@pytest.mark.parametrize("polygon", [hidden_bridge_polygon(3000), many_holes_polygon(250, 20)],
                         ids=["one hidden hole", "400 holes"])
def test_earclip_bridges_holes_in_bounded_steps(small_steps, polygon):
    """Ear clipping joined all holes to the exterior in one compiled call:
    O(n) per hole at best, O(n) per hidden candidate at worst."""
    every = Recorder()
    tri = gp.triangulate(polygon, "earclip", progress=every)
    assert_triangulates(polygon, tri)
    assert np.array_equal(tri, gp.triangulate(polygon, "earclip"))
    bridges = [f for f, m in every.calls if m == BRIDGES]
    assert len(bridges) > 5 and bridges == sorted(bridges) and bridges[-1] > bridges[0]
    assert every.fractions() == sorted(every.fractions())


def test_a_raising_progress_stops_the_bridges_of_one_hole_mid_way(small_steps):
    polygon = hidden_bridge_polygon(3000)
    every = Recorder()
    gp.triangulate(polygon, "earclip", progress=every)
    inside = [k for k, (_, m) in enumerate(every.calls, 1) if m == BRIDGES]
    assert len(inside) > 10                  # one hole, cut between its candidates
    k = inside[len(inside) // 2]
    stop = Recorder(k)
    with pytest.raises(Recorder.Canceled):
        gp.triangulate(polygon, "earclip", progress=stop)
    assert len(stop.calls) == k and stop.calls[-1][1] == BRIDGES

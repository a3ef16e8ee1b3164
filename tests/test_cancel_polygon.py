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
    """``tri`` is an exact triangulation of ``polygon`` (disjoint rings, no
    repeated vertex): n + 2h - 2 counter-clockwise triangles, each ring edge
    in one triangle and from inside, each diagonal in two, areas summing to
    shapely's area.  (tests/test_polygon_support.py's general check is
    quadratic on rings of thousands of vertices.)"""
    rings = [np.asarray(r.coords)[:-1] for r in (polygon.exterior, *polygon.interiors)]
    xy = np.concatenate(rings)
    assert tri.shape == (len(xy) + 2 * len(rings) - 4, 3)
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
            edge = (start + v, start + (v + 1) % len(ring))[::inside]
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

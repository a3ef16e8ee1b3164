"""Cancel acts within seconds in every geotri:* algorithm (issue #20, findings 2-4).

Each algorithm runs with an input big enough to take far longer than the
test, in a worker thread as QGIS runs a background task; the main thread
waits until the run has reached the phase under test, lets it compute a
little, then cancels through the feedback, as the Cancel button does.  The
run must end with "Canceled" within a generous bound (CANCEL_BOUND) of the
cancel: the kernels report progress between bounded steps, and release the
GIL so that the main thread can cancel at all while they compute.
"""
import threading
import time

import numpy as np
import pytest

from test_algorithms import memory_layer, point_layer

pytestmark = pytest.mark.usefixtures("qgis_app")

CANCEL_BOUND = 5.0      # seconds from cancel to return (the target is 1 s)
IN_PHASE = 0.5          # seconds the run computes inside the phase before the cancel


class PhaseFeedback:
    """A QgsProcessingFeedback that tells when progress reaches ``start`` percent."""

    def __new__(cls, start):
        from qgis.core import QgsProcessingFeedback

        class Feedback(QgsProcessingFeedback):
            def __init__(self):
                super().__init__()
                self.reached = threading.Event()

            def setProgress(self, value):
                super().setProgress(value)
                if value >= start:
                    self.reached.set()

        return Feedback()


def cancel_in_phase(alg, params, start, end=100.0, wait=IN_PHASE):
    """Run geotri:alg in a worker thread, cancel once it has spent ``wait``
    seconds past ``start`` percent (and not yet reached ``end`` percent:
    still in the phase under test); returns (seconds from cancel to return,
    the exception it ended with)."""
    import processing
    from qgis.core import QgsProcessingContext

    feedback = PhaseFeedback(start)
    ended = {}

    def work():
        try:
            processing.run(f"geotri:{alg}", params, feedback=feedback,
                           context=QgsProcessingContext())
            ended["error"] = None
        except Exception as exc:        # what a canceled run raises
            ended["error"] = exc

    worker = threading.Thread(target=work, daemon=True)
    worker.start()
    assert feedback.reached.wait(120), f"{alg} never reached {start}%"
    # The main thread must get the GIL back while the kernels compute.
    time.sleep(wait)
    assert worker.is_alive(), f"{alg} finished before the cancel: make its input bigger"
    canceled = time.perf_counter()
    feedback.cancel()
    assert feedback.progress() < end, f"{alg} was past {end}% at the cancel"
    worker.join(120)
    took = time.perf_counter() - canceled
    assert not worker.is_alive(), f"{alg} still running 120 s after the cancel"
    return took, ended["error"]


def assert_canceled_quickly(took, error):
    assert error is not None and "Canceled" in str(error), error
    assert took < CANCEL_BOUND, f"returned {took:.1f} s after the cancel"


# --- inputs -------------------------------------------------------------------

def utm_points(n, seed=0, span=10_000.0):
    rng = np.random.default_rng(seed)
    xy = 400_000 + span * rng.random((n, 2))
    return xy, 100 + 50 * rng.random(n)


@pytest.fixture(scope="module")
def many_points():
    xy, z = utm_points(100_000)
    return point_layer(xy, z, crs="EPSG:32632")


def star(n, seed=0, radius=1000.0):
    """The vertices (n, 2) of a star-shaped ring round (500000, 500000), random radii."""
    rng = np.random.default_rng(seed)
    angle = np.linspace(0, 2 * np.pi, n, endpoint=False)
    r = radius * (0.6 + 0.4 * rng.random(n))
    return np.column_stack([r * np.cos(angle), r * np.sin(angle)]) + 500_000


def polygon_wkt(*rings):
    rings = (", ".join(f"{x!r} {y!r}" for x, y in np.vstack([xy, xy[:1]])) for xy in rings)
    return "POLYGON (" + ", ".join(f"({coords})" for coords in rings) + ")"


def ring_wkt(n, seed=0, radius=1000.0):
    """A star-shaped polygon of n vertices (random radii), as WKT."""
    return polygon_wkt(star(n, seed, radius))


def touching_hole_wkt(n):
    """``ring_wkt(n)`` with a thin triangular hole from the ring's innermost
    vertex towards the centre: it touches the exterior there (valid OGC)."""
    import shapely
    ring = star(n)
    centre = np.array([500_000.0, 500_000.0])
    tip = ring[np.argmin(np.hypot(*(ring - centre).T))]
    out = (tip - centre) / np.hypot(*(tip - centre))
    side = np.array([-out[1], out[0]])
    hole = np.array([tip, centre + 300 * out + 0.01 * side, centre + 300 * out - 0.01 * side])
    wkt = polygon_wkt(ring, hole)
    assert shapely.from_wkt(wkt).is_valid
    return wkt


@pytest.fixture(scope="module", autouse=True)
def compiled():
    """Every algorithm once on a small input: the kernels are compiled (or
    loaded from numba's cache) before any cancel is timed."""
    import processing
    points = point_layer(*utm_points(300, span=100.0), crs="EPSG:32632")
    polygon = memory_layer("Polygon", "EPSG:32632", [ring_wkt(40)])
    runs = [("delaunay", {"INPUT": points}),
            ("constraineddelaunay", {"INPUT": polygon, "MAX_AREA": 10_000.0}),
            ("buildtin", {"INPUT": points, "CONTOURS": "memory:", "CONTOUR_INTERVAL": 10.0}),
            ("tininterpolation", {"INPUT": points, "CELL_SIZE": 10.0,
                                  "OUTPUT": "TEMPORARY_OUTPUT"})]
    runs += [("triangulatepolygons", {"INPUT": polygon, "METHOD": m}) for m in range(6)]
    touching = memory_layer("Polygon", "EPSG:32632", [touching_hole_wkt(40)])
    runs += [("triangulatepolygons", {"INPUT": touching, "METHOD": m}) for m in range(3)]
    line = memory_layer("LineString", "EPSG:32632", ["LINESTRING (400010 400010, 400090 400090)"])
    runs += [(alg, {"INPUT": points, "FEATURES": line}) for alg in ("drape", "surfaceinformation")]
    for alg, params in runs:
        processing.run(f"geotri:{alg}", {"OUTPUT": "memory:", **params})


# --- the algorithms -------------------------------------------------------------

def test_cancel_delaunay(many_points):
    # Phases 2, 5, 3: the kernel runs from 20 %; the writing follows.
    took, error = cancel_in_phase("delaunay", {"INPUT": many_points, "OUTPUT": "memory:"},
                                  20)
    assert_canceled_quickly(took, error)


def test_cancel_constrained_delaunay_refining_a_runaway_max_area():
    """#20.4: MAX_AREA far below the extent refines for long: cancel acts."""
    layer = memory_layer("Polygon", "EPSG:32632", [ring_wkt(2000)])
    took, error = cancel_in_phase("constraineddelaunay",
                                  {"INPUT": layer, "MAX_AREA": 0.01, "OUTPUT": "memory:"},
                                  100 * 3 / 11)      # phases 2, 1, 6, 2: refining from 27 %
    assert_canceled_quickly(took, error)


def test_cancel_build_tin_in_its_contours(many_points):
    """#20.3: 9,000 contour levels (under the 10,000 limit) take long; cancel acts."""
    took, error = cancel_in_phase("buildtin", {"INPUT": many_points, "OUTPUT": "memory:",
                                               "CONTOURS": "memory:",
                                               "CONTOUR_INTERVAL": 50 / 9000},
                                  100 * 14 / 16)     # phases 2, 6, 2, 1, 1, 2, 2
    assert_canceled_quickly(took, error)


def test_cancel_tin_interpolation_of_a_huge_raster(many_points, tmp_path):
    """#20.3: 10^8 cells take long to interpolate; cancel acts between rows."""
    took, error = cancel_in_phase("tininterpolation",
                                  {"INPUT": many_points, "CELL_SIZE": 1.0,
                                   "OUTPUT": str(tmp_path / "dem.tif")},
                                  70)                # phases 2, 5, 3: the raster from 70 %
    assert_canceled_quickly(took, error)
    assert not (tmp_path / "dem.tif").exists()


# METHOD: (features, vertices each) that take far longer than the test.  Ear
# clipping (in batches of ear tests), the O(n^2) greedy and the O(n^3)
# optimal report inside one polygon; the sweeps take milliseconds at 2,000
# vertices, so many polygons (one huge polygon: test_cancel_inside_one_huge_
# spiky_ring); the constrained Delaunay reports between its phases.
POLYGON_RUNS = {0: (1, 40_000), 1: (120, 2000), 2: (120, 2000), 3: (1, 5000), 4: (1, 10_000),
                5: (20, 20_000)}


@pytest.mark.parametrize("method", sorted(POLYGON_RUNS))
def test_cancel_triangulate_polygons(method):
    """#20.2: cancel acts inside each method (METHOD 3 on 3,000 vertices froze
    QGIS for 11.6 s, METHOD 4 on 10,000 ignored cancel for over 100 s)."""
    count, n = POLYGON_RUNS[method]
    layer = memory_layer("Polygon", "EPSG:32632", [ring_wkt(n, seed) for seed in range(count)])
    took, error = cancel_in_phase("triangulatepolygons",
                                  {"INPUT": layer, "METHOD": method, "OUTPUT": "memory:"},
                                  100 / 6)           # phases 1, 4, 1: triangulating from 17 %
    assert_canceled_quickly(took, error)


# The check of the rings reports in the first fifth of a polygon's share
# (geotri.polygon.DOOR_SHARE), the sweep in the next 0.72 (the monotone
# pieces follow): (start, end) percents of the run (phases 1, 4, 1: the
# polygons from 100 / 6 % to 500 / 6 %) of each.
POLYGONS = (100 / 6, 4 / 6 * 100)
IN_THE_CHECK = (POLYGONS[0] + 0.5, POLYGONS[0] + 0.2 * POLYGONS[1])
IN_THE_SWEEP = (POLYGONS[0] + 0.2 * POLYGONS[1] + 0.5, POLYGONS[0] + 0.92 * POLYGONS[1])


@pytest.mark.parametrize("phase", [IN_THE_CHECK, IN_THE_SWEEP], ids=["check", "sweep"])
@pytest.mark.parametrize("method", [1, 2], ids=["monotone", "seidel"])
def test_cancel_inside_one_huge_spiky_ring(method, phase):
    """#20.2: on one spiky ring of 150,000 vertices the check of the rings
    took about 18 s, the monotone sweep 24 s and Seidel's trapezoidation 2 s,
    each one compiled call with no progress; now they run in bounded steps."""
    layer = memory_layer("Polygon", "EPSG:32632", [ring_wkt(150_000)])
    # Seidel's sweep is over in about a second: cancel soon after it starts.
    took, error = cancel_in_phase("triangulatepolygons",
                                  {"INPUT": layer, "METHOD": method, "OUTPUT": "memory:"},
                                  *phase, wait=0.1 if method == 2 else IN_PHASE)
    assert_canceled_quickly(took, error)


# A hole touching the exterior takes the touching path of geotri.polygon
# (after the check of the rings, in the polygon's share from DOOR_SHARE):
# the scan of the touches (TOUCH_SHARE of the rest), the check of the rings
# moved apart (a fifth of 0.9 of what is left), then the method.
def _touching_phase(lo, hi):
    from geotri import polygon as gp
    local = [gp.DOOR_SHARE + (1 - gp.DOOR_SHARE) * f for f in (lo, hi)]
    return POLYGONS[0] + local[0] * POLYGONS[1] + 0.5, POLYGONS[0] + local[1] * POLYGONS[1]


def _separated_check():
    from geotri import polygon as gp
    lo = gp.TOUCH_SHARE
    return _touching_phase(lo, lo + 0.2 * 0.9 * (1 - lo))


@pytest.mark.parametrize("phase", ["touches", "separated"])
def test_cancel_a_hole_touching_one_huge_spiky_ring(phase, tmp_path):
    """#20.2: with a hole touching the exterior, the scan of the touches and
    the check of the rings moved apart were one compiled call each (about
    20 s each on this ring) with no progress; now they run in bounded
    steps, and a canceled run writes nothing."""
    from geotri import polygon as gp
    span = _touching_phase(0.0, gp.TOUCH_SHARE) if phase == "touches" else _separated_check()
    layer = memory_layer("Polygon", "EPSG:32632", [touching_hole_wkt(100_000)])
    output = tmp_path / "triangles.gpkg"
    took, error = cancel_in_phase("triangulatepolygons",
                                  {"INPUT": layer, "METHOD": 0, "OUTPUT": str(output)}, *span)
    assert_canceled_quickly(took, error)
    assert list(tmp_path.iterdir()) == []


@pytest.fixture(scope="module")
def long_lines():
    """20,000 lines across the 10 km of ``many_points``: each crosses some
    hundreds of its triangles, so draping them all takes long."""
    rng = np.random.default_rng(3)
    ends = 400_000 + 10_000 * rng.random((20_000, 2, 2))
    wkts = [f"LINESTRING ({a[0]!r} {a[1]!r}, {b[0]!r} {b[1]!r})" for a, b in ends]
    return memory_layer("LineString", "EPSG:32632", wkts)


@pytest.mark.parametrize("alg", ["drape", "surfaceinformation"])
def test_cancel_drape_and_surface_information(alg, many_points, long_lines, tmp_path):
    """Cancel acts while the features are draped or measured (phases 2, 5,
    1, 2: from 70 % to 80 %), and nothing is written."""
    out = tmp_path / "out.gpkg"
    took, error = cancel_in_phase(alg, {"INPUT": many_points, "FEATURES": long_lines,
                                        "OUTPUT": str(out)}, 70, 80)
    assert_canceled_quickly(took, error)
    assert not out.exists()


def test_cancel_cutfill_while_the_surfaces_are_overlaid(many_points, tmp_path):
    """Cancel in the overlay phase (phases 1, 3, 3, 2, 1: from 40 % to 70 %):
    two TINs of other points, whose edges cross everywhere."""
    xy, z = utm_points(100_000, seed=1)
    out = tmp_path / "cutfill.gpkg"
    took, error = cancel_in_phase("cutfill", {"BEFORE": many_points,
                                              "AFTER": point_layer(xy, z, crs="EPSG:32632"),
                                              "OUTPUT": str(out)}, 45, 70)
    assert_canceled_quickly(took, error)
    assert not out.exists()

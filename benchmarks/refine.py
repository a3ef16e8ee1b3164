"""Quality-mesh refinement: geotri side by side with Triangle and PythonCDT.

Domains: Triangle's letter-A example (``triangle.get_data('A')``) and three
countries of QGIS's world map (``world_map.gpkg``, Debian's
``qgis-common``), each projected to its UTM zone: Norway, Chile and
Indonesia (fjords and archipelagos: many small input angles).  For each
minimum angle (20, 30, 33 degrees) and for an area bound, the table gives
output vertices, the smallest angle reached, the share of triangles below
the bound, and the median time of 7 runs (geotri and Triangle taking turns):

- geotri: ``geotri.triangulate(xy, seg, holes=..., exterior="remove", min_angle=...)`` on the
  same PSLG Triangle gets, timed whole (the CDT and its refinement, as
  Triangle's time is);
- Triangle ``'pq<angle>Q'`` (and ``'pa<area>Q'``);
- CGAL's ``refine_Delaunay_mesh_2`` (the ``cgal`` bindings on PyPI) with
  ``Delaunay_mesh_size_criteria_2(sin(angle)**2, 0)``, at 20 and 30 degrees
  only (its size bound is an edge length, not an area; at 33 degrees it did
  not finish Chile in 10 minutes); its time includes building
  the CDT from Python, one call per vertex and segment;
- PythonCDT has no refiner in its Python bindings (listed as such).

Run: ``.venv/bin/python benchmarks/refine.py [--quick]``.
"""
import argparse
import math
import sys
import warnings
from pathlib import Path

import numpy as np
import shapely

import geotri

sys.path.insert(0, str(Path(__file__).parent))
from cdt import timed, timed_in_turn  # noqa: E402  (the benchmarks' shared timing)

WORLD_MAP = Path("/usr/share/qgis/resources/data/world_map.gpkg")
COUNTRIES = ("Norway", "Chile", "Indonesia")
# CGAL's mesher promises termination up to 20.7 degrees; at 33 it did not
# finish Chile in 10 minutes here, so it runs at 20 and 30 only.
CGAL_MAX_ANGLE = 30


def min_angles(points, triangles):
    c = points[triangles]
    sides = np.stack([c[:, 2] - c[:, 1], c[:, 0] - c[:, 2], c[:, 1] - c[:, 0]], axis=1)
    length = np.linalg.norm(sides, axis=2)
    cos = np.stack([-(sides[:, (j + 1) % 3] * sides[:, (j + 2) % 3]).sum(1)
                    / (length[:, (j + 1) % 3] * length[:, (j + 2) % 3]) for j in range(3)],
                   axis=1)
    return np.degrees(np.arccos(np.clip(cos, -1, 1))).min(axis=1)


def load_country(name):
    import fiona
    import pyproj

    with fiona.open(WORLD_MAP, layer="countries") as layer:
        src = layer.crs_wkt
        geom = next(shapely.geometry.shape(f.geometry) for f in layer
                    if f.properties["NAME"] == name)
    lon, lat = shapely.centroid(geom).coords[0]
    zone = int((lon + 180) // 6) + 1
    epsg = (32600 if lat >= 0 else 32700) + zone
    transformer = pyproj.Transformer.from_crs(src, f"EPSG:{epsg}", always_xy=True)
    coords = shapely.get_coordinates(geom)
    x, y = transformer.transform(coords[:, 0], coords[:, 1])
    return shapely.make_valid(shapely.set_coordinates(geom, np.column_stack([x, y])))


def pslg_of(geom):
    from cdt import pslg_of as polygons_pslg
    parts = shapely.get_parts(geom)
    return polygons_pslg(parts[shapely.get_type_id(parts) == 3])


def domains():
    import triangle
    a = triangle.get_data("A")
    yield "letter A", a["vertices"], a["segments"], a.get("holes", np.zeros((0, 2)))
    if not WORLD_MAP.exists():
        print("world_map.gpkg not found (apt-get install -y qgis-common): countries skipped")
        return
    for name in COUNTRIES:
        xy, seg, holes = pslg_of(load_country(name))
        yield name, xy, seg, holes


def run_geotri(xy, seg, holes, **bounds):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", geotri.GeotriWarning)
        return geotri.triangulate(xy, seg, holes=holes if len(holes) else None,
                                  exterior="remove", **bounds)     # as Triangle -p


def run_triangle(xy, seg, holes, switches):
    import triangle
    pslg = {"vertices": xy, "segments": seg}
    if len(holes):
        pslg["holes"] = holes
    return triangle.triangulate(pslg, switches)


def run_cgal(xy, seg, holes, angle):
    """(vertex count, CGAL's mesh) refined to ``angle`` degrees."""
    from CGAL import CGAL_Mesh_2 as mesh_2
    from CGAL.CGAL_Kernel import Point_2
    cdt = mesh_2.Mesh_2_Constrained_Delaunay_triangulation_2()
    handles = [cdt.insert(Point_2(float(x), float(y))) for x, y in xy]
    for a, b in seg:
        cdt.insert_constraint(handles[a], handles[b])
    criteria = mesh_2.Delaunay_mesh_size_criteria_2(math.sin(math.radians(angle)) ** 2, 0)
    seeds = [Point_2(float(x), float(y)) for x, y in holes]   # regions left unmeshed
    if seeds:
        mesh_2.refine_Delaunay_mesh_2(cdt, seeds, criteria)
    else:
        mesh_2.refine_Delaunay_mesh_2(cdt, criteria)
    return cdt.number_of_vertices(), cdt


def cgal_row(xy, seg, holes, angle, repeat, geotri_vertices, geotri_seconds):
    try:
        import CGAL.CGAL_Mesh_2  # noqa: F401
    except ImportError:
        return "  CGAL: not installed (pip install cgal)"
    t, (count, _) = timed(lambda: run_cgal(xy, seg, holes, angle), repeat)
    return (f"  {'cgal q' + str(angle):26s} {count:9d} {'':>8s} {'':>9s} {t:9.3f}"
            f"  geotri/cgal: vertices {geotri_vertices / count:.3f}, "
            f"time {geotri_seconds / t:.2f}")


def row(name, seconds, points, triangles, bound):
    angles = min_angles(points, triangles)
    below = (angles < bound - 1e-9).mean() * 100 if bound else 0.0
    return (f"  {name:26s} {len(points):9d} {angles.min():8.2f} {below:8.3f}% "
            f"{seconds:9.3f}")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="1 run, letter A and Norway only")
    args = parser.parse_args(argv)
    repeat = 1 if args.quick else 7
    run_geotri(np.array([[0, 0], [1, 0], [0, 1.0]]), np.array([[0, 1]]), np.zeros((0, 2)),
               min_angle=20)                     # compile first
    print(f"  {'method':26s} {'vertices':>9s} {'min ang':>8s} {'below':>9s} {'median s':>9s}")
    for k, (name, xy, seg, holes) in enumerate(domains()):
        if args.quick and k > 1:
            break
        area = shapely.area(shapely.convex_hull(shapely.multipoints(xy)))
        print(f"{name}: {len(xy)} vertices, {len(seg)} segments, {len(holes)} holes")
        cases = [(f"q{a}", {"min_angle": a}, f"pq{a}Q", a) for a in (20, 30, 33)]
        cases.append(("q30 + area", {"min_angle": 30, "max_area": area / 2e4},
                      f"pq30a{area / 2e4:.6f}Q", 30))
        for label, bounds, switches, bound in cases:
            (t, tri), (t2, out) = timed_in_turn(
                [lambda: run_geotri(xy, seg, holes, **bounds),
                 lambda: run_triangle(xy, seg, holes, switches)], repeat)
            done = "" if tri.refinement_complete else " (budget)"
            print(row(f"geotri {label}{done}", t, tri.points, tri.triangles, bound)
                  + f"  protected {int((tri.unrefined_reason == 'small input angle').sum())}")
            print(row(f"triangle '{switches}'", t2, out["vertices"], out["triangles"], bound)
                  + f"  geotri/triangle: vertices {len(tri.points) / len(out['vertices']):.3f},"
                    f" time {t / t2:.2f}")
            if "max_area" not in bounds and bound <= CGAL_MAX_ANGLE:
                print(cgal_row(xy, seg, holes, bounds["min_angle"], repeat, len(tri.points), t))
        print("  PythonCDT: no refinement in its Python bindings")
    return 0


if __name__ == "__main__":
    sys.exit(main())

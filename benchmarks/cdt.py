"""Constrained Delaunay triangulation: geotri side by side with its peers.

Two workloads, medians of 3 runs, time ratios against geotri in one run:

1. All countries of QGIS's world map (``world_map.gpkg``, layer
   ``countries``, shipped by Debian's ``qgis-common``), projected to an
   equal-area CRS (EPSG:6933): geotri.triangulate, Triangle ``'pQ'``,
   PythonCDT, ``shapely.constrained_delaunay_triangles`` and mapbox_earcut
   (per polygon; the last two are polygon triangulators, not CDTs of the
   whole layer).
2. A synthetic road-and-river network of >= 1e5 crossing segments
   (random straight roads and meandering rivers): geotri vs Triangle
   ``'pQ'`` (which also splits crossings), reporting whether every input
   segment is present in each output (as a chain of output segments).
3. One call per polygon, as a script or a QGIS algorithm does it: each
   world-map polygon part, and a 10-vertex polygon with a hole (2,000
   calls), triangulated alone by Triangle ``'pQ'`` (vertices, segments,
   hole seeds), by ``geotri.triangulate`` on the same arrays, on the
   shapely polygon, and by one ``geotri.triangulate_each`` call for all;
   times per call, in ratios to Triangle's.

Run: ``.venv/bin/python benchmarks/cdt.py [--quick] [--per-call]``.  Skips the world map
with a message if the file is absent (``apt-get install qgis-common``).
"""
import argparse
import statistics
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import shapely

import geotri

WORLD_MAP = [Path("/usr/share/qgis/resources/data/world_map.gpkg"),
             Path("/usr/share/qgis/resources/data/world_map.gpkg.zip")]


def timed(fn, repeat=3):
    """Median wall time of ``fn()`` over ``repeat`` runs, and its last result."""
    times, out = [], None
    for _ in range(repeat):
        start = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times), out


def timed_in_turn(fns, repeat):
    """(median wall time, last result) of each of ``fns``, run in turn
    ``repeat`` times: a shared machine's speed drifts by tens of percent
    within seconds, and taking turns lets the drift fall on each alike."""
    times, out = [[] for _ in fns], [None] * len(fns)
    for _ in range(repeat):
        for i, fn in enumerate(fns):
            start = time.perf_counter()
            out[i] = fn()
            times[i].append(time.perf_counter() - start)
    return [(statistics.median(t), o) for t, o in zip(times, out)]


def report(rows):
    """Print the rows; ratios against the first (geotri)."""
    base = rows[0][1]
    print(f"  {'method':34s} {'median s':>10s} {'x geotri':>9s}  note")
    for name, t, note in rows:
        ratio = f"{t / base:9.2f}" if base and t is not None else "        -"
        shown = f"{t:10.3f}" if t is not None else "         -"
        print(f"  {name:34s} {shown} {ratio}  {note}")


# ------------------------------------------------------------------ world map


def load_countries():
    path = next((p for p in WORLD_MAP if p.exists()), None)
    if path is None:
        return None
    import fiona
    import pyproj

    with fiona.open(path, layer="countries") as layer:
        src = layer.crs_wkt
        geoms = [shapely.geometry.shape(f.geometry) for f in layer if f.geometry]
    geoms = np.array(geoms, dtype=object)
    transformer = pyproj.Transformer.from_crs(src, "EPSG:6933", always_xy=True)
    coords = shapely.get_coordinates(geoms)
    x, y = transformer.transform(coords[:, 0], coords[:, 1])
    geoms = shapely.set_coordinates(geoms.copy(), np.column_stack([x, y]))
    return shapely.make_valid(geoms[shapely.is_valid(geoms) | True])


def polygons_of(geoms):
    parts = shapely.get_parts(geoms)
    return parts[shapely.get_type_id(parts) == 3]


def pslg_of(polys):
    """Vertices (deduplicated) and ring segments of polygons, and hole seeds."""
    verts, segs, holes, offset = [], [], [], 0
    for poly in polys:
        for k, ring in enumerate([poly.exterior, *poly.interiors]):
            c = np.asarray(ring.coords)[:-1]
            idx = offset + np.arange(len(c))
            verts.append(c)
            segs.append(np.c_[idx, np.roll(idx, -1)])
            offset += len(c)
            if k > 0:
                holes.append(shapely.Polygon(ring).representative_point().coords[0])
    xy = np.concatenate(verts)
    uniq, inverse = np.unique(xy, axis=0, return_inverse=True)
    seg = inverse.ravel()[np.concatenate(segs)]
    seg = seg[seg[:, 0] != seg[:, 1]]
    return uniq, seg, np.array(holes).reshape(-1, 2)


def bench_world(repeat):
    geoms = load_countries()
    if geoms is None:
        print("world map: world_map.gpkg not found (install Debian's qgis-common: "
              "apt-get install -y qgis-common); skipped")
        return
    polys = polygons_of(geoms)
    n = int(shapely.get_num_coordinates(polys).sum())
    print(f"world map: {len(geoms)} countries, {len(polys)} polygon parts, {n} coordinates "
          "(EPSG:6933)")
    rows = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", geotri.GeotriWarning)
        t, tri = timed(lambda: geotri.triangulate(geoms), repeat)
    rows.append(("geotri.triangulate", t, f"{len(tri)} triangles"))
    xy, seg, holes = pslg_of(polys)
    t, tri = timed(lambda: geotri.triangulate(xy, seg, holes=holes, exterior="remove"),
                   repeat)                                  # as Triangle -p: no hull
    rows.append(("geotri.triangulate (PSLG, hole seeds)", t,
                 f"{len(tri)} triangles (Triangle's input)"))
    try:
        import triangle
        pslg = {"vertices": xy, "segments": seg}
        if len(holes):
            pslg["holes"] = holes
        t, out = timed(lambda: triangle.triangulate(pslg, "pQ"), repeat)
        rows.append(("triangle 'pQ' (PSLG, hole seeds)", t, f"{len(out['triangles'])} triangles"))
    except Exception as exc:  # noqa: BLE001 - a peer failing is a result
        rows.append(("triangle 'pQ'", None, f"failed: {exc}"))
    rows.append(_pythoncdt(xy, seg, repeat))
    t, out = timed(lambda: shapely.constrained_delaunay_triangles(polys), repeat)
    rows.append(("shapely.constrained_delaunay_triangles", t,
                 f"{int(shapely.get_num_geometries(out).sum())} triangles (per polygon)"))
    rows.append(_earcut(polys, repeat))
    report(rows)


def _pythoncdt(xy, seg, repeat):
    try:
        import pythoncdt as cdt
    except ImportError:
        return ("PythonCDT", None, "not installed")

    def run():
        t = cdt.Triangulation(cdt.VertexInsertionOrder.AUTO,
                              cdt.IntersectingConstraintEdges.TRY_RESOLVE, 0.0)
        t.insert_vertices(xy)
        t.insert_edges(seg.astype(np.uint32))
        t.erase_outer_triangles_and_holes()
        return t
    try:
        t, out = timed(run, repeat)
        return ("PythonCDT (resolve crossings)", t, f"{out.triangles_count()} triangles")
    except Exception as exc:  # noqa: BLE001
        return ("PythonCDT", None, f"failed: {type(exc).__name__}: {exc}")


def _earcut(polys, repeat):
    try:
        import mapbox_earcut as earcut
    except ImportError:
        return ("mapbox_earcut", None, "not installed")
    rings = []
    for poly in polys:
        parts = [np.asarray(r.coords)[:-1] for r in [poly.exterior, *poly.interiors]]
        rings.append((np.concatenate(parts),
                      np.cumsum([len(p) for p in parts]).astype(np.uint32)))

    def run():
        return sum(len(earcut.triangulate_float64(v, e)) // 3 for v, e in rings)
    t, count = timed(run, repeat)
    return ("mapbox_earcut (per polygon)", t, f"{count} triangles")


# ------------------------------------------------------------------ networks


def network(n_roads, n_rivers, seed=0):
    """Random straight roads (~1.3 km) and meandering rivers (60 km) in a 100 km square."""
    rng = np.random.default_rng(seed)
    size = 100_000.0
    a = rng.uniform(0, size, (n_roads, 2))
    b = a + rng.normal(0, 1_000, (n_roads, 2))      # roads of ~1.3 km
    pts = [a, b]
    segs = [np.c_[np.arange(n_roads), n_roads + np.arange(n_roads)]]
    offset = 2 * n_roads
    for _ in range(n_rivers):
        steps = 200
        heading = rng.uniform(0, 2 * np.pi) + np.cumsum(rng.normal(0, 0.3, steps))
        walk = rng.uniform(0, size, 2) + np.cumsum(
            np.c_[np.cos(heading), np.sin(heading)] * 300.0, axis=0)
        pts.append(walk)
        idx = offset + np.arange(steps)
        segs.append(np.c_[idx[:-1], idx[1:]])
        offset += steps
    xy = np.concatenate(pts)
    uniq, inverse = np.unique(xy, axis=0, return_inverse=True)
    seg = inverse.ravel()[np.concatenate(segs)]
    return uniq, seg[seg[:, 0] != seg[:, 1]]


def all_present(points, out_segments, xy, seg, rel=1e-9):
    """Whether each input segment is covered by output segments lying along it.

    Output segments whose both ends are within ``rel * length`` of the input
    segment's line and inside its span are projected on it; their union of
    parameter intervals must cover [0, 1].
    """
    tree = shapely.STRtree(shapely.linestrings(points[out_segments]))
    lines = shapely.linestrings(xy[seg])
    pairs = tree.query(shapely.buffer(lines, 1e-6 * shapely.length(lines), quad_segs=1))
    p, q = points[out_segments[:, 0]], points[out_segments[:, 1]]
    a, b = xy[seg[:, 0]], xy[seg[:, 1]]
    missing = 0
    order = np.argsort(pairs[0], kind="stable")
    src, cand = pairs[0][order], pairs[1][order]
    starts = np.searchsorted(src, np.arange(len(seg) + 1))
    for s in range(len(seg)):
        c = cand[starts[s]:starts[s + 1]]
        d = b[s] - a[s]
        length2 = d @ d
        t0 = ((p[c] - a[s]) @ d) / length2
        t1 = ((q[c] - a[s]) @ d) / length2
        off0 = np.abs((p[c] - a[s]) @ [d[1], -d[0]]) / np.sqrt(length2)
        off1 = np.abs((q[c] - a[s]) @ [d[1], -d[0]]) / np.sqrt(length2)
        ok = (off0 <= rel * np.sqrt(length2)) & (off1 <= rel * np.sqrt(length2))
        lo, hi = np.minimum(t0, t1)[ok], np.maximum(t0, t1)[ok]
        order_s = np.argsort(lo)
        reach = 0.0
        for x0, x1 in zip(lo[order_s], hi[order_s]):
            if x0 > reach + 1e-9:
                break
            reach = max(reach, x1)
        if reach < 1 - 1e-9:
            missing += 1
    return missing


def bench_network(n_roads, n_rivers, repeat):
    xy, seg = network(n_roads, n_rivers)
    print(f"network: {len(seg)} segments ({n_roads} roads, {n_rivers} rivers), "
          f"{len(xy)} vertices")
    rows = []
    for tolerance in (0.0, 1e-3):
        name = "geotri.triangulate" + (f" tol={tolerance:g}" if tolerance else "")
        try:
            t, tri = timed(lambda: geotri.triangulate(xy, seg, tolerance=tolerance), repeat)
        except geotri.GeotriError as exc:
            rows.append((name, None, f"failed: {exc}"))
            continue
        created = int((tri.source_index < 0).sum())
        miss = all_present(tri.points, tri.segments, xy, seg)
        rows.append((name, t, f"{len(tri)} triangles, {created} crossings, "
                              f"segments missing: {miss}"))
    rows.sort(key=lambda row: row[1] is None)
    import triangle
    t, out = timed(lambda: triangle.triangulate({"vertices": xy, "segments": seg}, "pcQ"),
                   repeat)
    miss = all_present(out["vertices"], out["segments"], xy, seg)
    rows.append(("triangle 'pcQ'", t, f"{len(out['triangles'])} triangles, "
                                      f"{len(out['vertices']) - len(xy)} new vertices, "
                                      f"segments missing: {miss}"))
    report(rows)


# ------------------------------------------------------------------ one call per polygon


def ring_arrays(poly):
    """Triangle's input for one polygon: distinct vertices, ring segments, hole seeds."""
    xy, seg, holes = pslg_of([poly])
    return {"vertices": xy, "segments": seg, **({"holes": holes} if len(holes) else {})}


def small_polygon():
    """The 10-vertex polygon with a square hole of the per-call case."""
    return shapely.Polygon([(0, 0), (6, 0), (8, 3), (6, 6), (0, 6), (-2, 3)],
                           [[(2, 2), (2, 4), (4, 4), (4, 2)]])


def bench_per_call(name, polys, repeat):
    """Per-call times of Triangle and of geotri's three forms on ``polys``, one by one."""
    inputs = [ring_arrays(p) for p in polys]
    polys = list(polys)

    def with_triangle():
        return sum(len(triangle.triangulate(d, "pQ")["triangles"]) for d in inputs)

    def with_arrays():
        return sum(len(geotri.triangulate(d["vertices"], d["segments"], holes=d.get("holes"),
                                          exterior="remove")) for d in inputs)

    def with_shapely():
        return sum(len(geotri.triangulate(p)) for p in polys)

    def with_each():
        return sum(len(t) for t in geotri.triangulate_each(polys))

    import triangle
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", geotri.GeotriWarning)
        timings = timed_in_turn([with_triangle, with_arrays, with_shapely, with_each], repeat)
    base = timings[0][0]
    print(f"{name}: {len(polys)} calls; per call, medians of {repeat} runs taken in turn")
    print(f"  {'method':40s} {'us/call':>9s} {'x Triangle':>11s}  triangles")
    labels = ["triangle 'pQ' (vertices, segments, seeds)", "geotri.triangulate(arrays)",
              "geotri.triangulate(polygon)", "geotri.triangulate_each(polygons)"]
    for label, (t, count) in zip(labels, timings):
        print(f"  {label:40s} {t / len(polys) * 1e6:9.1f} {t / base:11.2f}  {count}")


def bench_calls(repeat, quick):
    geoms = load_countries()
    if geoms is None:
        print("world map: world_map.gpkg not found; per-polygon case skipped")
    else:
        polys = polygons_of(geoms)
        bench_per_call("world map polygons, one call each", polys[:400] if quick else polys,
                       repeat)
    bench_per_call("10-vertex polygon with a hole", [small_polygon()] * (200 if quick else 2000),
                   repeat)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="smaller network, 1 run")
    parser.add_argument("--per-call", action="store_true",
                        help="only the one-call-per-polygon case")
    args = parser.parse_args(argv)
    repeat = 1 if args.quick else 3
    geotri.triangulate(np.array([[0, 0], [1, 0], [0, 1], [1, 1]], float),
                       np.array([[0, 3], [1, 2]]))          # compile the kernels first
    geotri.triangulate(small_polygon())
    if args.per_call:
        bench_calls(repeat, args.quick)
        return 0
    bench_world(repeat)
    print()
    bench_calls(repeat, args.quick)
    print()
    if args.quick:
        bench_network(2_000, 20, repeat)
    else:
        bench_network(60_000, 250, repeat)
    return 0


if __name__ == "__main__":
    sys.exit(main())

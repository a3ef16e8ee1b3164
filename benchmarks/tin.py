"""TIN benchmark: geotri against QGIS's TIN Mesh Creation.

    python benchmarks/tin.py [--points 1000000] [--segments 10000] [--qgis-points 100000]
                             [--cells 1000000] [--repeat 3] [--skip-qgis] [--skip-methods]

1. geotri at scale: ``--points`` random points with z and ``--segments``
   breakline segments (polylines of 10 segments with z, crossing each other),
   in EPSG:32632, through ``geotri.tin.build_tin`` and ``geotri.io.write_tin``
   into a GeoPackage.  Prints a table of median wall-clock and CPU times:
   the build, each layer written alone, the GeoPackage ``geotri tin``
   writes (triangles + nodes), the same with ``--edges`` (all three
   layers), the total of build + default GeoPackage, and the whole
   ``geotri tin`` command on the same data read from GeoPackage files.
2. The interpolation methods: the same TIN rasterised at ``--cells``
   cells (``Tin.to_raster``) by ``linear``, ``natural`` and ``cubic``,
   each from a fresh start (the cubic's vertex gradients included), with
   the time ratios to ``linear``.
3. geotri against ``native:tinmeshcreation`` run by ``qgis_process.bin`` on
   ``--qgis-points`` points and proportionally many breakline segments, both
   read from the same GeoPackage files (QGIS writes a 2DM mesh).  Reports
   the time ratio and how many breakline segments each result honours: a
   segment is honoured when the mesh contains every piece of it as edges
   (checked the same way for both, on the output meshes).

QGIS (``apt-get install qgis python3-qgis qgis-providers``) is optional; its
part is skipped when ``qgis_process.bin`` is not on PATH.
"""
import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

import fiona
import numpy as np
import shapely

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
from geotri.cli import main as geotri_command  # noqa: E402
from geotri.io import build_tin_from_files, write_2dm, write_tin  # noqa: E402
from geotri.tin import METHODS, Layer, build_tin  # noqa: E402

CRS = "EPSG:32632"
ORIGIN = np.array([400_000.0, 5_500_000.0])


def synthetic(n_points, n_segments, seed=0):
    """Points on a smooth surface in a 100 km square; crossing 10-segment lines."""
    rng = np.random.default_rng(seed)
    size = 100_000.0
    xy = ORIGIN + rng.random((n_points, 2)) * size
    z = 300 + 200 * np.sin(xy[:, 0] / 9000) * np.cos(xy[:, 1] / 7000)
    lines = []
    for _ in range(max(n_segments // 10, 1)):
        start = ORIGIN + rng.random(2) * size * 0.8
        steps = np.cumsum(rng.normal(0, size / 60, (11, 2)) + [size / 100, size / 200], axis=0)
        coords = np.clip(start + steps, ORIGIN + 1, ORIGIN + size - 1)
        h = 300 + 200 * np.sin(coords[:, 0] / 9000) * np.cos(coords[:, 1] / 7000)
        lines.append(np.column_stack([coords, h]))
    return np.column_stack([xy, z]), lines


def write_inputs(folder, points, lines):
    pts = os.path.join(folder, "points.gpkg")
    with fiona.open(pts, "w", driver="GPKG", crs=CRS,
                    schema={"geometry": "3D Point", "properties": {}}) as dst:
        dst.writerecords({"geometry": {"type": "Point", "coordinates": p}, "properties": {}}
                         for p in points.tolist())
    brk = os.path.join(folder, "breaklines.gpkg")
    with fiona.open(brk, "w", driver="GPKG", crs=CRS,
                    schema={"geometry": "3D LineString", "properties": {}}) as dst:
        dst.writerecords({"geometry": {"type": "LineString", "coordinates": c.tolist()},
                          "properties": {}} for c in lines)
    return pts, brk


def timed(function, repeat):
    """Median wall-clock and median process CPU time of `repeat` runs, and the result.

    On a shared machine the wall clock includes waiting for a core; the CPU
    time (all threads of this process, GDAL's R-tree thread included) does not.
    """
    times, cpu, result = [], [], None
    for _ in range(repeat):
        started, started_cpu = time.perf_counter(), time.process_time()
        result = function()
        times.append(time.perf_counter() - started)
        cpu.append(time.process_time() - started_cpu)
    return statistics.median(times), statistics.median(cpu), result


def geotri_at_scale(n_points, n_segments, repeat, folder):
    points, lines = synthetic(n_points, n_segments)
    layer = Layer([shapely.LineString(c) for c in lines], name="breaklines")
    build_tin(points[:1000], breaklines=Layer(layer.geometries[:2]))   # compile first
    build_time, build_cpu, tin = timed(lambda: build_tin(points, breaklines=layer), repeat)
    out = os.path.join(folder, "tin.gpkg")
    rows = [("build_tin", f"{len(tin):,} triangles", build_time, build_cpu)]
    half = np.asarray(tin.halfedges)
    counts = {"triangles": len(tin), "edges": int((half < np.arange(half.size)).sum()),
              "nodes": len(tin.points)}
    for name in ("triangles", "edges", "nodes"):
        wall, cpu, _ = timed(lambda: write_tin(out, tin, CRS, overwrite=True, layers=(name,)),
                             repeat)
        rows.append((f"write {name} alone", f"{counts[name]:,} features", wall, cpu))
    results = {}
    for label, layers in (("triangles + nodes", ("triangles", "nodes")),
                          ("with --edges, 3 layers", ("triangles", "edges", "nodes"))):
        wall, cpu, _ = timed(lambda: write_tin(out, tin, CRS, overwrite=True, layers=layers),
                             repeat)
        rows.append((f"write {label}", f"{os.path.getsize(out) / 2**20:,.0f} MiB", wall, cpu))
        results[label] = wall, cpu
    for label, (wall, cpu) in results.items():
        rows.append((f"total: build + {label}", "", build_time + wall, build_cpu + cpu))
    pts, brk = write_inputs(folder, points, lines)
    command = ["tin", pts, "--breaklines", brk, "-o", out, "--overwrite", "--quiet"]
    wall, cpu, _ = timed(lambda: geotri_command(command), repeat)
    rows.append(("geotri tin command: files in, GPKG out", "", wall, cpu))
    print(f"geotri, {n_points:,} points + {sum(len(c) - 1 for c in lines):,} breakline "
          f"segments; median of {repeat} (wall clock; CPU time of this process); "
          f"{len(tin.crossings):,} crossings with different z")
    print(f"  {'step':40s} {'size':>20s} {'wall s':>8s} {'CPU s':>8s}")
    for step, size, wall, cpu in rows:
        print(f"  {step:40s} {size:>20s} {wall:8.2f} {cpu:8.2f}")


def methods_at_scale(n_points, n_segments, n_cells, repeat):
    points, lines = synthetic(n_points, n_segments)
    layer = Layer([shapely.LineString(c) for c in lines], name="breaklines")
    tin = build_tin(points, breaklines=layer)
    cell = 100_000.0 / np.sqrt(n_cells)
    small = build_tin(points[:1000], breaklines=Layer(layer.geometries[:2]))
    rows = []
    for method in METHODS:
        small.to_raster(cell / 10, method=method)           # compile first

        def run():
            tin.__dict__.pop("_smooth", None)                # the method's set-up counts
            return tin.to_raster(cell, method=method)
        wall, cpu, raster = timed(run, repeat)
        rows.append((method, wall, cpu, raster.values.size))
    print(f"interpolation methods, {n_points:,} points + {n_segments:,} breakline segments "
          f"-> {rows[0][3]:,} cells (Tin.to_raster, median of {repeat}; wall clock, CPU):")
    for method, wall, cpu, _ in rows:
        print(f"  {method:8s} {wall:7.2f} s {cpu:7.2f} s   x {wall / rows[0][1]:.2f} "
              f"(CPU x {cpu / rows[0][2]:.2f})")


def mesh_edges_2dm(path):
    """Undirected edges {(i, j)} and node coordinates of a 2DM file."""
    nodes, cells = {}, []
    with open(path) as src:
        for line in src:
            parts = line.split()
            if parts and parts[0] == "ND":
                nodes[int(parts[1])] = (float(parts[2]), float(parts[3]))
            elif parts and parts[0] == "E3T":
                cells.append([int(v) for v in parts[2:5]])
    ids = np.array(sorted(nodes))
    xy = np.array([nodes[i] for i in ids])
    index = {i: k for k, i in enumerate(ids)}
    tri = np.array([[index[v] for v in c] for c in cells])
    return xy, tri


def honoured_segments(xy, tri, lines):
    """How many input breakline segments are covered by mesh edges.

    A segment is honoured when the mesh vertices on it (within 1e-6 m), in
    order along it, are consecutive mesh edges from one end to the other.
    """
    edges = set()
    for a, b in ((0, 1), (1, 2), (2, 0)):
        for u, v in zip(tri[:, a].tolist(), tri[:, b].tolist()):
            edges.add((min(u, v), max(u, v)))
    tree = shapely.STRtree(shapely.points(xy))
    honoured = total = 0
    for coords in lines:
        for p, q in zip(coords[:-1, :2], coords[1:, :2]):
            total += 1
            seg = shapely.LineString([p, q])
            near = tree.query(seg, predicate="dwithin", distance=1e-6)
            if len(near) < 2:
                continue
            t = shapely.line_locate_point(seg, shapely.points(xy[near]))
            chain = near[np.argsort(t)]
            ends_ok = np.allclose(xy[chain[0]], p, atol=1e-6) and \
                np.allclose(xy[chain[-1]], q, atol=1e-6)
            if ends_ok and all((min(u, v), max(u, v)) in edges
                               for u, v in zip(chain[:-1].tolist(), chain[1:].tolist())):
                honoured += 1
    return honoured, total


def against_qgis(n_points, repeat, folder):
    qgis = shutil.which("qgis_process.bin")
    if qgis is None:
        print("QGIS: qgis_process.bin not found; skipped "
              "(apt-get install qgis python3-qgis qgis-providers)")
        return
    points, lines = synthetic(n_points, n_points // 100, seed=1)
    pts, brk = write_inputs(folder, points, lines)
    env = dict(os.environ, QT_QPA_PLATFORM="offscreen",
               QGIS_CUSTOM_CONFIG_PATH=tempfile.mkdtemp(dir=folder),
               XDG_RUNTIME_DIR=tempfile.mkdtemp(dir=folder))
    qgis_mesh = os.path.join(folder, "qgis.2dm")
    # qgis_process 3.22 cannot take the 'tininputlayers' parameter on its
    # command line (and reads no JSON on stdin), so the same algorithm runs
    # through QGIS's Python in a child process; only processing.run is timed.
    script = os.path.join(folder, "run_qgis.py")
    with open(script, "w") as out:
        out.write(_QGIS_SCRIPT)
    command = ["/usr/bin/python3", script, pts, brk, qgis_mesh, CRS]
    qgis_times = []

    def run_qgis():
        done = subprocess.run(command, env=env, capture_output=True, text=True)
        if done.returncode != 0:
            raise RuntimeError(f"QGIS failed: {done.stderr[-800:]}")
        qgis_times.append(float(done.stdout.strip().splitlines()[-1]))

    timed(run_qgis, repeat)
    qgis_time = statistics.median(qgis_times)
    our_mesh = os.path.join(folder, "geotri.2dm")

    def run_geotri():
        tin = build_tin_from_files(pts, breaklines=brk)
        write_2dm(our_mesh, tin, overwrite=True)

    run_geotri()                   # compile outside the timing
    geotri_time, _, _ = timed(run_geotri, repeat)
    ours = honoured_segments(*mesh_edges_2dm(our_mesh), lines)
    theirs = honoured_segments(*mesh_edges_2dm(qgis_mesh), lines)
    print(f"QGIS native:tinmeshcreation vs geotri, {n_points:,} points + {ours[1]:,} "
          f"breakline segments, files in -> 2DM out (median of {repeat}):")
    print(f"  QGIS   {qgis_time:7.2f} s   honours {theirs[0]:,} / {theirs[1]:,} segments")
    print(f"  geotri {geotri_time:7.2f} s   honours {ours[0]:,} / {ours[1]:,} segments")
    print(f"  time ratio QGIS / geotri: {qgis_time / geotri_time:.2f}")


_QGIS_SCRIPT = """
import sys, time
from qgis.core import QgsApplication
sys.path.insert(0, "/usr/share/qgis/python/plugins")
QgsApplication.setPrefixPath("/usr", True)
app = QgsApplication([], False)
app.initQgis()
from processing.core.Processing import Processing
Processing.initialize()
import processing
points, lines, mesh, crs = sys.argv[1:5]
from qgis.core import QgsCoordinateReferenceSystem
started = time.perf_counter()
processing.run("native:tinmeshcreation", {
    "SOURCE_DATA": [{"source": points, "type": 0, "attributeIndex": -1},
                    {"source": lines, "type": 1, "attributeIndex": -1}],
    "MESH_FORMAT": 0, "CRS_OUTPUT": QgsCoordinateReferenceSystem(crs), "OUTPUT_MESH": mesh})
print(time.perf_counter() - started)
"""


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=1_000_000)
    parser.add_argument("--segments", type=int, default=10_000)
    parser.add_argument("--qgis-points", type=int, default=100_000)
    parser.add_argument("--cells", type=int, default=1_000_000)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--skip-qgis", action="store_true")
    parser.add_argument("--skip-methods", action="store_true")
    parser.add_argument("--skip-scale", action="store_true", help="only the QGIS comparison")
    args = parser.parse_args()
    folder = tempfile.mkdtemp(prefix="geotri-tin-bench-")
    try:
        if not args.skip_scale:
            geotri_at_scale(args.points, args.segments, args.repeat, folder)
        if not args.skip_methods:
            methods_at_scale(args.points, args.segments, args.cells, args.repeat)
        if not args.skip_qgis:
            against_qgis(args.qgis_points, args.repeat, folder)
    finally:
        shutil.rmtree(folder, ignore_errors=True)


if __name__ == "__main__":
    main()

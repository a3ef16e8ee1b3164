"""geotri's Processing algorithms against QGIS's built-ins, on the same input.

* ``geotri:buildtin`` vs ``native:tinmeshcreation`` (points + break lines -> mesh);
* ``geotri:tininterpolation`` vs ``qgis:tininterpolation`` (-> elevation raster).

Input: ``--points`` random elevation points (default 1e5) on a smooth surface
in EPSG:32632, and ``--lines`` straight break lines with z crossing each other.
Each algorithm runs in one headless QGIS process (``processing.run``, medians of
``--repeat`` runs of wall and of CPU time: the machine may be shared, and CPU
time is the less load-dependent of the two), so start-up cost is not counted;
the three whose parameters the 3.22 command line can express also run through
``qgis_process.bin`` (median wall time of ``--process-repeat`` runs, start-up
included).  ``native:tinmeshcreation``'s TIN-input-layers parameter cannot be
given on the 3.22 command line (it needs a list of maps), so it runs
in-process only.

"Segments honoured": input break-line segments lying on a chain of output
edges (checked on the edges each algorithm outputs: geotri's EDGES, QGIS's
TRIANGULATION sink, the mesh's faces).  One bulk STRtree query finds the
edges inside each segment's buffer (1 mm; 1 cm for native's 2DM, written with
2 decimals); the segment counts when they cover its length, so a segment split
by a crossing vertex still counts.

Run (QGIS 3.22 installed, the numpy<2 venv):
``GEOTRI_SITE= .venv-np1/bin/python benchmarks/qgis.py [--points 100000]``
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import sysconfig
import tempfile
import time
from pathlib import Path

# This file is called qgis.py: drop its folder from sys.path, or "import qgis"
# would find it instead of QGIS's bindings.
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

import numpy as np  # noqa: E402
import shapely  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
CRS = "EPSG:32632"
SIZE = 10_000.0   # metres


def surface(x, y):
    return 200 + 30 * np.sin(x / 1500) + 20 * np.cos(y / 1100)


def make_data(folder, n_points, n_lines, seed=0):
    """GPKG points (PointZ) and break lines (LineStringZ, z on the surface + 5 m)."""
    from osgeo import ogr, osr
    rng = np.random.default_rng(seed)
    xy = rng.random((n_points, 2)) * SIZE + [400_000, 5_500_000]
    z = surface(xy[:, 0] - 400_000, xy[:, 1] - 5_500_000)
    srs = osr.SpatialReference()
    srs.ImportFromEPSG(32632)
    driver = ogr.GetDriverByName("GPKG")
    paths = {}
    ds = driver.CreateDataSource(str(folder / "points.gpkg"))
    layer = ds.CreateLayer("points", srs, ogr.wkbPoint25D)
    layer.StartTransaction()
    for (x, y), h in zip(xy.tolist(), z.tolist()):
        f = ogr.Feature(layer.GetLayerDefn())
        f.SetGeometry(ogr.CreateGeometryFromWkt(f"POINT Z ({x} {y} {h})"))
        layer.CreateFeature(f)
    layer.CommitTransaction()
    ds = None
    paths["points"] = str(folder / "points.gpkg")
    lines = []
    ds = driver.CreateDataSource(str(folder / "lines.gpkg"))
    layer = ds.CreateLayer("lines", srs, ogr.wkbLineString25D)
    for _ in range(n_lines):
        a, b = rng.random(2) * SIZE, rng.random(2) * SIZE
        t = np.linspace(0, 1, 20)[:, None]
        c = a + t * (b - a)
        coords = np.column_stack([c + [400_000, 5_500_000], surface(c[:, 0], c[:, 1]) + 5])
        lines.append(shapely.LineString(coords))
        f = ogr.Feature(layer.GetLayerDefn())
        f.SetGeometry(ogr.CreateGeometryFromWkb(shapely.to_wkb(lines[-1], output_dimension=3)))
        layer.CreateFeature(f)
    ds = None
    paths["lines"] = str(folder / "lines.gpkg")
    return paths, lines


def input_segments(lines):
    """The break lines' segments as an (s, 2, 2) array of 2D endpoints."""
    out = []
    for line in lines:
        c = shapely.get_coordinates(line)
        out.append(np.stack([c[:-1], c[1:]], axis=1))
    return np.concatenate(out) if out else np.zeros((0, 2, 2))


def honoured(segments, edges, tolerance=1e-3):
    """``(ok, total)``: input segments lying on a chain of output edges.

    One bulk STRtree query: the output edges inside each segment's
    ``tolerance`` buffer; a segment is honoured when those edges (which do not
    overlap: they are a triangulation's) cover its length.  Crossings and
    Steiner points split a segment into several edges, so this does not ask
    for one edge per segment.  ``edges`` is (k, 2, 2).
    """
    edges = np.unique(_canonical(edges).reshape(-1, 4), axis=0).reshape(-1, 2, 2)
    tree = shapely.STRtree(shapely.linestrings(edges))
    zones = shapely.buffer(shapely.linestrings(segments), tolerance)
    seg_i, edge_j = tree.query(zones, predicate="contains")
    length = np.hypot(*(edges[:, 1] - edges[:, 0]).T)
    covered = np.bincount(seg_i, weights=length[edge_j], minlength=len(segments))
    seg_len = np.hypot(*(segments[:, 1] - segments[:, 0]).T)
    return int((covered >= seg_len - 2 * tolerance).sum()), len(segments)


def _canonical(edges):
    """Each edge with its lexicographically smaller endpoint first."""
    a, b = edges[:, 0], edges[:, 1]
    swap = (a[:, 0] > b[:, 0]) | ((a[:, 0] == b[:, 0]) & (a[:, 1] > b[:, 1]))
    return np.where(swap[:, None, None], edges[:, ::-1], edges)


def geometry_edges(geoms):
    """(k, 2, 2) consecutive-vertex pairs of lines or of triangle boundaries."""
    geoms = np.asarray(geoms, dtype=object)
    polygons = shapely.get_type_id(geoms) >= 3
    lines = np.concatenate([geoms[~polygons], shapely.boundary(geoms[polygons])])
    parts = shapely.get_parts(lines)
    xy, owner = shapely.get_coordinates(parts, return_index=True)
    same = owner[:-1] == owner[1:]
    return np.stack([xy[:-1][same], xy[1:][same]], axis=1)


def mesh_edges(path):
    """(k, 2, 2) edges of the triangles of a 2DM file."""
    nodes, faces = [], []
    with open(path) as f:
        for line in f:
            if line.startswith("ND "):
                nodes.append(line.split()[1:4])
            elif line.startswith("E3T "):
                faces.append(line.split()[2:5])
    nodes = np.array(nodes, dtype=float)
    order = np.argsort(nodes[:, 0])
    xy = np.zeros((int(nodes[:, 0].max()) + 1, 2))
    xy[nodes[order, 0].astype(np.int64)] = nodes[order, 1:3]
    f = np.array(faces, dtype=np.int64)
    ends = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    return xy[ends]


def read_geoms(path):
    """Every geometry of the first layer of a vector file, as shapely."""
    from osgeo import ogr
    ds = ogr.Open(path)            # keep the data source alive while its layer is read
    layer = ds.GetLayer(0)
    if hasattr(layer, "GetArrowStreamAsNumPy"):       # GDAL >= 3.6: whole batches of WKB
        column = layer.GetGeometryColumn() or "wkb_geometry"
        batches = [b[column] for b in layer.GetArrowStreamAsNumPy(
            options=["USE_MASKED_ARRAYS=NO"])]
        return shapely.from_wkb(np.concatenate(batches)) if batches else np.empty(0, object)
    return [shapely.from_wkb(bytes(f.GetGeometryRef().ExportToIsoWkb())) for f in layer]


def timed(fn, repeat):
    """``((median wall s, median CPU s of this process), last result)`` over ``repeat`` runs.

    CPU time is reported next to wall time because the benchmark machine is
    shared: wall time grows with other users' load, CPU time much less.
    """
    walls, cpus, out = [], [], None
    for _ in range(repeat):
        start, cpu = time.perf_counter(), time.process_time()
        out = fn()
        walls.append(time.perf_counter() - start)
        cpus.append(time.process_time() - cpu)
    return (statistics.median(walls), statistics.median(cpus)), out


def in_process(paths, folder, cell, repeat):
    os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
    sys.path[:0] = ["/usr/share/qgis/python/plugins", str(REPO)]
    from qgis.core import QgsApplication, QgsProcessingFeedback, QgsVectorLayer
    QgsApplication.setPrefixPath("/usr", True)
    app = QgsApplication([], False)
    app.initQgis()
    from processing.core.Processing import Processing
    Processing.initialize()
    import processing
    from processing_provider.provider import GeotriProvider
    provider = GeotriProvider()
    QgsApplication.processingRegistry().addProvider(provider)
    pts = QgsVectorLayer(paths["points"], "points", "ogr")
    lines = QgsVectorLayer(paths["lines"], "lines", "ogr")
    fb = QgsProcessingFeedback()

    def run(alg, params):
        return processing.run(alg, params, feedback=fb)

    # Load the compiled kernels once (numba's cache), outside the timings.
    run("geotri:buildtin", {"INPUT": pts, "BREAKLINES": [lines], "OUTPUT": "memory:"})
    results = {}
    # Timed with the outputs native:tinmeshcreation makes (a mesh) plus the
    # mandatory triangle layer; the EDGES layer for the segment check comes after.
    results["geotri:buildtin"] = timed(lambda: run("geotri:buildtin", {
        "INPUT": pts, "BREAKLINES": [lines], "OUTPUT": "memory:",
        "MESH": str(folder / "g.2dm")}), repeat)
    run("geotri:buildtin", {"INPUT": pts, "BREAKLINES": [lines], "OUTPUT": "memory:",
                            "EDGES": str(folder / "g_edges.gpkg")})
    source = [{"source": pts.source(), "type": 0, "attributeIndex": -1},
              {"source": lines.source(), "type": 2, "attributeIndex": -1}]   # 2: break lines
    results["native:tinmeshcreation"] = timed(lambda: run("native:tinmeshcreation", {
        "SOURCE_DATA": source, "MESH_FORMAT": 0, "CRS_OUTPUT": CRS,
        "OUTPUT_MESH": str(folder / "q.2dm")}), repeat)
    ext = f"400000,{400000 + SIZE},5500000,{5500000 + SIZE} [{CRS}]"
    results["geotri:tininterpolation"] = timed(lambda: run("geotri:tininterpolation", {
        "INPUT": pts, "BREAKLINES": [lines], "CELL_SIZE": cell, "EXTENT": ext,
        "OUTPUT": str(folder / "g.tif")}), repeat)
    data = f"{pts.source()}::~::1::~::-1::~::0::|::{lines.source()}::~::1::~::-1::~::2"
    interpolation = {"INTERPOLATION_DATA": data, "METHOD": 0, "EXTENT": ext,
                     "PIXEL_SIZE": cell, "OUTPUT": str(folder / "q.tif")}
    results["qgis:tininterpolation"] = timed(
        lambda: run("qgis:tininterpolation", interpolation), repeat)
    # Its triangulation, for the segment check, untimed (like geotri's EDGES).
    run("qgis:tininterpolation", dict(interpolation, TRIANGULATION=str(folder / "q_tri.gpkg")))
    return results


def by_qgis_process(paths, folder, cell, repeat):
    """Median wall times of whole qgis_process.bin runs (start-up included)."""
    with tempfile.TemporaryDirectory() as tmp:
        plugins = Path(tmp) / "plugins"
        plugins.mkdir()
        (plugins / "geotri_processing").symlink_to(REPO / "processing_provider")
        env = dict(os.environ, QT_QPA_PLATFORM="offscreen", XDG_RUNTIME_DIR=tmp,
                   QGIS_CUSTOM_CONFIG_PATH=str(Path(tmp) / "profile"),
                   QGIS_PLUGINPATH=str(plugins),
                   PYTHONPATH=os.pathsep.join([str(REPO), sysconfig.get_paths()["purelib"]]))
        subprocess.run(["qgis_process.bin", "plugins", "enable", "geotri_processing"],
                       env=env, capture_output=True, check=True)
        ext = f"400000,{400000 + SIZE},5500000,{5500000 + SIZE} [{CRS}]"
        data = (f"{paths['points']}::~::1::~::-1::~::0::|::"
                f"{paths['lines']}::~::1::~::-1::~::2")
        runs = {
            "geotri:buildtin": [f"INPUT={paths['points']}", f"BREAKLINES={paths['lines']}",
                                f"OUTPUT={folder / 'p_tin.gpkg'}", f"MESH={folder / 'p.2dm'}"],
            "geotri:tininterpolation": [f"INPUT={paths['points']}", f"BREAKLINES={paths['lines']}",
                                        f"CELL_SIZE={cell}", f"EXTENT={ext}",
                                        f"OUTPUT={folder / 'p.tif'}"],
            "qgis:tininterpolation": [f"INTERPOLATION_DATA={data}", "METHOD=0", f"EXTENT={ext}",
                                      f"PIXEL_SIZE={cell}", f"OUTPUT={folder / 'pq.tif'}"],
        }
        out = {}
        for alg, args in runs.items():
            times = []
            for _ in range(repeat):
                start = time.perf_counter()
                r = subprocess.run(["qgis_process.bin", "--json", "run", alg, "--", *args],
                                   env=env, capture_output=True, text=True)
                times.append(time.perf_counter() - start)
                if r.returncode != 0:
                    raise SystemExit(f"{alg} failed:\n{r.stderr[-2000:]}")
            out[alg] = statistics.median(times)
        return out


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--points", type=int, default=100_000)
    parser.add_argument("--lines", type=int, default=50)
    parser.add_argument("--cell", type=float, default=20.0)
    parser.add_argument("--repeat", type=int, default=5, help="in-process runs (median)")
    parser.add_argument("--process-repeat", type=int, default=3,
                        help="qgis_process.bin runs (median)")
    parser.add_argument("--no-qgis-process", action="store_true")
    args = parser.parse_args()
    folder = Path(tempfile.mkdtemp(prefix="geotri-qgis-bench-"))
    paths, lines = make_data(folder, args.points, args.lines)
    segments = input_segments(lines)
    print(f"{args.points} points, {args.lines} break lines ({len(segments)} segments), "
          f"raster cell {args.cell} m, data in {folder}")
    print(f"machine: {os.cpu_count()} CPUs, load average before "
          f"{' '.join(f'{v:.2f}' for v in os.getloadavg())} (shared with other users)")
    res = in_process(paths, folder, args.cell, args.repeat)
    start = time.perf_counter()
    seg = {
        "geotri:buildtin": honoured(segments, geometry_edges(read_geoms(
            str(folder / "g_edges.gpkg")))),
        # native:tinmeshcreation writes its 2DM with 2 decimals: a 1 cm tolerance.
        "native:tinmeshcreation": honoured(segments, mesh_edges(folder / "q.2dm"), 0.01),
        "qgis:tininterpolation": honoured(segments, geometry_edges(read_geoms(
            str(folder / "q_tri.gpkg")))),
    }
    seg["geotri:tininterpolation"] = seg["geotri:buildtin"]   # the same TIN
    print(f"segments check: {time.perf_counter() - start:.1f} s")
    proc = {} if args.no_qgis_process else by_qgis_process(paths, folder, args.cell,
                                                           args.process_repeat)
    print(f"\nmedians of {args.repeat} in-process runs"
          + ("" if args.no_qgis_process else f", {args.process_repeat} qgis_process runs")
          + f"; load average after {' '.join(f'{v:.2f}' for v in os.getloadavg())}")
    print(f"{'algorithm':24s} {'wall s':>8s} {'CPU s':>7s} {'x geotri':>9s} "
          f"{'qgis_process s':>15s} {'segments honoured':>18s}")
    pairs = [("geotri:buildtin", "native:tinmeshcreation"),
             ("geotri:tininterpolation", "qgis:tininterpolation")]
    table = []
    for ours, theirs in pairs:
        for alg in (ours, theirs):
            (wall, cpu), base = res[alg][0], res[ours][0][0]
            ratio = wall / base
            p = f"{proc[alg]:.2f}" if alg in proc else "-"
            ok, total = seg[alg]
            print(f"{alg:24s} {wall:8.2f} {cpu:7.2f} {ratio:9.2f} {p:>15s} "
                  f"{ok:>10d}/{total}")
            table.append({"algorithm": alg, "seconds": wall, "cpu_seconds": cpu,
                          "ratio_to_geotri": ratio, "qgis_process_seconds": proc.get(alg),
                          "segments": [ok, total]})
    print("(x geotri: wall time over geotri's in the same pair; "
          "native:tinmeshcreation cannot run through qgis_process 3.22, see above)")
    (folder / "results.json").write_text(json.dumps(table, indent=1))


if __name__ == "__main__":
    main()

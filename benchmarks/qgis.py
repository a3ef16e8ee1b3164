"""geotri's Processing algorithms against QGIS's built-ins, on the same input.

* ``geotri:buildtin`` vs ``native:tinmeshcreation`` (points + break lines -> mesh);
* ``geotri:tininterpolation`` vs ``qgis:tininterpolation`` (-> elevation raster).

Input: ``--points`` random elevation points (default 1e5) on a smooth surface
in EPSG:32632, and ``--lines`` straight break lines with z crossing each other.
Each algorithm runs in one headless QGIS process (``processing.run``, median of
``--repeat``), so start-up cost is not counted; the three whose parameters the
3.22 command line can express also run through ``qgis_process.bin`` (wall time,
start-up included).  ``native:tinmeshcreation``'s TIN-input-layers parameter
cannot be given on the 3.22 command line (it needs a list of maps), so it runs
in-process only.

"Segments honoured": input break-line segments present in the output as a
chain of triangle edges (checked on the triangles each algorithm outputs:
geotri's EDGES, QGIS's TRIANGULATION sink, the mesh's faces).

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


def honoured(lines, edges, tolerance=1e-3):
    """How many input segments lie on a chain of output edges (within ``tolerance`` m)."""
    edges = np.asarray(edges, dtype=object)
    tree = shapely.STRtree(edges)
    total = ok = 0
    for line in lines:
        c = shapely.get_coordinates(line)
        for seg in shapely.linestrings(np.stack([c[:-1], c[1:]], axis=1)):
            near = edges[tree.query(seg, predicate="dwithin", distance=tolerance)]
            total += 1
            ok += bool(len(near)) and shapely.union_all(near).buffer(tolerance).contains(seg)
    return ok, total


def triangle_edges(geoms):
    """Edges of a triangulation output: its lines, or the boundaries of its triangles."""
    geoms = np.asarray(geoms, dtype=object)
    polygons = shapely.get_type_id(geoms) >= 3
    return np.concatenate([geoms[~polygons], shapely.boundary(geoms[polygons])])


def mesh_edges(path):
    """Triangle boundaries of a 2DM file."""
    nodes, faces = {}, []
    with open(path) as f:
        rows = [line.split() for line in f]
    for p in rows:
        if p and p[0] == "ND":
            nodes[int(p[1])] = (float(p[2]), float(p[3]))
        elif p and p[0] == "E3T":
            faces.append([int(v) for v in p[2:5]])
    xy = np.array([nodes[k] for k in sorted(nodes)])
    f = np.array(faces) - 1
    return shapely.boundary(shapely.polygons(xy[f]))


def read_geoms(path):
    from osgeo import ogr
    ds = ogr.Open(path)            # keep the data source alive while its layer is read
    layer = ds.GetLayer(0)
    return [shapely.from_wkb(bytes(f.GetGeometryRef().ExportToIsoWkb())) for f in layer]


def timed(fn, repeat):
    times, out = [], None
    for _ in range(repeat):
        start = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times), out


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
    results["qgis:tininterpolation"] = timed(lambda: run("qgis:tininterpolation", {
        "INTERPOLATION_DATA": data, "METHOD": 0, "EXTENT": ext, "PIXEL_SIZE": cell,
        "OUTPUT": str(folder / "q.tif"), "TRIANGULATION": str(folder / "q_tri.gpkg")}), repeat)
    return results


def by_qgis_process(paths, folder, cell):
    """Wall times of whole qgis_process.bin runs (start-up included)."""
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
            start = time.perf_counter()
            r = subprocess.run(["qgis_process.bin", "--json", "run", alg, "--", *args],
                               env=env, capture_output=True, text=True)
            out[alg] = time.perf_counter() - start
            if r.returncode != 0:
                raise SystemExit(f"{alg} failed:\n{r.stderr[-2000:]}")
        return out


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--points", type=int, default=100_000)
    parser.add_argument("--lines", type=int, default=50)
    parser.add_argument("--cell", type=float, default=20.0)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--no-qgis-process", action="store_true")
    args = parser.parse_args()
    folder = Path(tempfile.mkdtemp(prefix="geotri-qgis-bench-"))
    paths, lines = make_data(folder, args.points, args.lines)
    print(f"{args.points} points, {args.lines} break lines "
          f"({sum(len(shapely.get_coordinates(l)) - 1 for l in lines)} segments), "
          f"raster cell {args.cell} m, data in {folder}")
    res = in_process(paths, folder, args.cell, args.repeat)
    seg = {
        "geotri:buildtin": honoured(lines, read_geoms(str(folder / "g_edges.gpkg"))),
        "native:tinmeshcreation": honoured(lines, mesh_edges(folder / "q.2dm"), 0.01),   # 2DM: 2 decimals
        "qgis:tininterpolation": honoured(lines, triangle_edges(read_geoms(
            str(folder / "q_tri.gpkg")))),
    }
    seg["geotri:tininterpolation"] = seg["geotri:buildtin"]   # the same TIN
    proc = {} if args.no_qgis_process else by_qgis_process(paths, folder, args.cell)
    print(f"\n{'algorithm':26s} {'in-process s':>13s} {'ratio':>7s} {'qgis_process s':>15s} "
          f"{'segments honoured':>18s}")
    pairs = [("geotri:buildtin", "native:tinmeshcreation"),
             ("geotri:tininterpolation", "qgis:tininterpolation")]
    table = []
    for ours, theirs in pairs:
        for alg in (ours, theirs):
            t = res[alg][0]
            ratio = t / res[ours][0]
            p = f"{proc[alg]:.2f}" if alg in proc else "-"
            ok, total = seg[alg]
            print(f"{alg:26s} {t:13.2f} {ratio:7.2f} {p:>15s} {ok:>10d}/{total}")
            table.append({"algorithm": alg, "seconds": t, "ratio_to_geotri": ratio,
                          "qgis_process_seconds": proc.get(alg), "segments": [ok, total]})
    (folder / "results.json").write_text(json.dumps(table, indent=1))


if __name__ == "__main__":
    main()

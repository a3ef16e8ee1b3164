"""Output benchmark: a big TIN written as GeoParquet and as GeoPackage, and a DEM.

    python benchmarks/outputs.py [--points 1000000] [--cells 4000] [--repeat 3]

Builds a TIN of ``--points`` random points (about twice as many triangles),
then times, as medians of ``--repeat`` runs (wall clock; CPU time of this
process), ``geotri.io.write_tin`` of the triangles layer to ``.parquet``
(GeoParquet 1.1 through pyarrow) and to ``.gpkg`` (GDAL through
pyogrio.write_arrow, with its R-tree), the default ``triangles + nodes``
of ``geotri tin`` in both formats, and ``write_raster`` of a
``--cells`` x ``--cells`` DEM sampled window by window (tiled GeoTIFF, and
COG).  On a shared machine the wall clock includes waiting for a core.
"""
import argparse
import os
import statistics
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
from geotri.io import write_raster, write_tin  # noqa: E402
from geotri.tin import build_tin  # noqa: E402

CRS = "EPSG:32632"


def timed(function, repeat):
    times, cpu = [], []
    for _ in range(repeat):
        started, started_cpu = time.perf_counter(), time.process_time()
        function()
        times.append(time.perf_counter() - started)
        cpu.append(time.process_time() - started_cpu)
    return statistics.median(times), statistics.median(cpu)


def size(paths):
    return sum(os.path.getsize(p) for p in paths) / 2**20


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--points", type=int, default=1_000_000)
    parser.add_argument("--cells", type=int, default=4000)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    xy = 400_000 + rng.random((args.points, 2)) * 100_000
    tin = build_tin(np.column_stack([xy, 300 + 200 * np.sin(xy[:, 0] / 9000)]))
    tin.validate()
    tin.measures()
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        for label, layers in (("triangles", ("triangles",)),
                              ("triangles + nodes", ("triangles", "nodes"))):
            for ext in (".parquet", ".gpkg"):
                out = os.path.join(folder, "tin" + ext)
                wall, cpu = timed(lambda: write_tin(out, tin, CRS, overwrite=True,
                                                    layers=layers), args.repeat)
                written = write_tin(out, tin, CRS, overwrite=True, layers=layers)
                rows.append((f"write_tin {label} {ext}", f"{size(written):,.0f} MiB", wall, cpu))
        plan = tin.raster_plan(100_000 / args.cells)
        for cog in (False, True):
            out = os.path.join(folder, "dem.tif")
            wall, cpu = timed(lambda: write_raster(out, plan, CRS, overwrite=True, cog=cog),
                              args.repeat)
            rows.append((f"write_raster {plan.cols} x {plan.rows}{' COG' if cog else ''}",
                         f"{size([out]):,.0f} MiB", wall, cpu))
    print(f"{len(tin):,} triangles, {len(tin.points):,} nodes; median of {args.repeat} "
          "(wall clock s; CPU s of this process)")
    for name, note, wall, cpu in rows:
        print(f"  {name:<40} {note:>10}  {wall:7.2f}  {cpu:7.2f}")


if __name__ == "__main__":
    main()

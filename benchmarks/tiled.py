"""Benchmark: the tiled TIN (geotri.tiled.build_tin) on 1 and 2 workers of a LocalCluster.

The points are synthetic LiDAR-like ground: one point per square metre,
uniform in 100 m cells, each cell drawn from its own seed, so that every
tile task makes ("reads") the points of its window itself and no point
passes through the client.  Each task triangulates its window, keeps its
final triangles and writes them as one GeoParquet part file, and their
cells of the DEM (``--cell-size`` metres, 0: no DEM) as one GeoTIFF.

For each worker count a LocalCluster of worker processes is started, warmed
up on a small job (numba kernels loaded from the cache), then the job is
timed ``--repeat`` times (the median is reported).  Peak memory per worker
is the largest ``VmHWM`` (peak RSS) a worker process reported after one of its
tasks (the whole process: Python, numpy, numba, dask and the largest tile).
The per-tile costs are the wall time of each step of the tasks (read,
triangulate, finality test, write the part, DEM), per million points owned,
from which the last lines estimate a 10**9-point job.

Usage::

    python benchmarks/tiled.py                         # 10**6 points
    python benchmarks/tiled.py --points 1e7 --repeat 1
    python benchmarks/tiled.py --points 1e8 --repeat 1 # 3.7 CPU-s per 10**6 points: about
                                                       # 10 min on 2 quiet cores; 13 GB of
                                                       # parts on disk at a time

Nothing is asserted about time: the numbers are for reading.
"""
import argparse
import os
import platform
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

# This checkout's geotri, for this process and the workers it spawns.
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

CELL = 100.0                  # metres: the points of a cell come from one seed
DENSITY = 1.0                 # points per square metre


class SyntheticGround:
    """``n`` points, ``DENSITY`` per m², uniform in ``CELL``-sized cells (a window source)."""

    def __init__(self, n, seed=0):
        self.per_cell = int(CELL * CELL * DENSITY)
        self.cells = max(1, int(round(np.sqrt(n / self.per_cell))))
        side = self.cells * CELL
        self.bounds = (0.0, 0.0, side, side)
        self.count = self.cells ** 2 * self.per_cell
        self.seed = seed
        self.crs = None

    def cell_points(self, i, j):
        rng = np.random.default_rng([self.seed, i, j])
        xyz = rng.random((self.per_cell, 3))
        xyz[:, 0] = (i + xyz[:, 0]) * CELL
        xyz[:, 1] = (j + xyz[:, 1]) * CELL
        xyz[:, 2] *= 20.0
        return xyz

    def read_window(self, box):
        x0, y0, x1, y1 = box
        i_range = range(max(0, int(x0 // CELL)), min(self.cells, int(x1 // CELL) + 1))
        j_range = range(max(0, int(y0 // CELL)), min(self.cells, int(y1 // CELL) + 1))
        parts, ids = [], []
        for i in i_range:
            for j in j_range:
                xyz = self.cell_points(i, j)
                keep = np.flatnonzero((xyz[:, 0] >= x0) & (xyz[:, 0] <= x1)
                                      & (xyz[:, 1] >= y0) & (xyz[:, 1] <= y1))
                parts.append(xyz[keep])
                ids.append((i * self.cells + j) * self.per_cell + keep)
        if not parts:
            return np.zeros((0, 2)), np.zeros(0), np.zeros(0, np.int64)
        xyz = np.concatenate(parts)
        return xyz[:, :2], xyz[:, 2], np.concatenate(ids).astype(np.int64)


def run(points, workers, tile_size, repeat, cell_size, folder):
    """Median seconds, all times, result of the last run, on a fresh cluster of ``workers``."""
    from dask.distributed import Client, LocalCluster

    from geotri import tiled

    def job(source, size, name):
        out = os.path.join(folder, name)
        dem = {} if not cell_size else {"raster": out + "_dem.vrt", "cell_size": cell_size}
        try:
            return tiled.build_tin(source, tile_size=size, output=out, client=client, **dem)
        finally:
            for path in (out, out + "_dem_tiles", out + "_dem.vrt"):
                if os.path.isdir(path):
                    shutil.rmtree(path)
                elif os.path.exists(path):
                    os.remove(path)

    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        job(SyntheticGround(40_000), 100.0, "warmup")
        times, result = [], None
        for k in range(repeat):
            started = time.perf_counter()
            result = job(points, tile_size, f"run{k}")
            times.append(time.perf_counter() - started)
    return statistics.median(times), times, result


STEPS = ("read", "triangulate", "finality", "write", "dem")


def report_steps(job, count):
    """The tasks' wall time per step, per million points, and per tile."""
    tiles = [t for t in job.tiles if t["triangles"]]
    total = {step: sum(t["steps"].get(step, 0.0) for t in tiles) for step in STEPS}
    task = sum(t["seconds"] for t in tiles)
    cpu = sum(t["cpu_seconds"] for t in tiles)
    per_million = {step: total[step] / count * 1e6 for step in STEPS}
    print("  per 10**6 points (task wall time): "
          + ", ".join(f"{step} {per_million[step]:.2f} s" for step in STEPS)
          + f"; whole task {task / count * 1e6:.2f} s (CPU {cpu / count * 1e6:.2f} s)")
    big = max(tiles, key=lambda t: t["points_read"])
    print(f"  largest tile: {big['points_read']:,} points read, {big['triangles']:,} "
          f"triangles, " + ", ".join(f"{step} {big['steps'].get(step, 0.0):.2f} s"
                                     for step in STEPS)
          + f", whole task {big['seconds']:.2f} s")
    retried = [t for t in tiles if t["retries"]]
    print(f"  {len(retried)} of {len(tiles)} tiles read a second time (the hull of B): "
          f"{sum(t['retries'] for t in retried)} retriangulations")
    return task / count, cpu / count


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=float, default=1e6)
    # The tasks' CPU time per point was the same from 250 m to 1400 m tiles
    # (6 x 10**4 to 2 x 10**6 points); memory grows with the tile (415 MiB
    # to 1.35 GiB a worker), and more tiles share out better: 500 m.
    parser.add_argument("--tile-size", type=float, default=500.0,
                        help="metres (250,000 points a tile); default 500")
    parser.add_argument("--cell-size", type=float, default=1.0,
                        help="DEM cell size in metres; 0: no DEM")
    parser.add_argument("--workers", default="1,2", help="worker counts, e.g. 1,2")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--folder", default=None, help="where the outputs go (deleted)")
    args = parser.parse_args(argv)
    points = SyntheticGround(int(args.points))
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, "
          f"load average {os.getloadavg()[0]:.2f} at start")
    print(f"{points.count:,} points, {points.bounds[2]:.0f} m square, tiles of "
          f"{args.tile_size:g} m, DEM "
          + (f"{args.cell_size:g} m cells" if args.cell_size else "none"))
    folder = tempfile.mkdtemp(prefix="geotri-tiled-bench-", dir=args.folder)
    results, per_point = {}, None
    try:
        for workers in (int(w) for w in args.workers.split(",")):
            median, times, job = run(points, workers, args.tile_size, args.repeat,
                                     args.cell_size, folder)
            results[workers] = median
            rate = points.count / median / workers
            print(f"{workers} worker(s): {median:.2f} s median of "
                  f"{[round(t, 2) for t in times]}; {points.count / median:,.0f} points/s, "
                  f"{rate:,.0f} points/s per worker; {job.triangles:,} triangles in "
                  f"{len(job.tiles)} tiles; peak memory per worker "
                  f"{job.peak_memory / 2**20:,.0f} MiB; load average "
                  f"{os.getloadavg()[0]:.2f}")
            per_point = report_steps(job, points.count)
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    if 1 in results and 2 in results:
        print(f"speedup 1 -> 2 workers: {results[1] / results[2]:.2f}x")
    if per_point is not None:
        for what, seconds in zip(("task wall time here", "task CPU time (a core of its own)"),
                                 per_point):
            hours = seconds * 1e9 / 3600
            print(f"a 10**9-point job at the {what}: {hours:.1f} worker-hours "
                  f"({hours * 60 / 64:.1f} min on 64 workers, {hours * 60 / 256:.1f} min "
                  "on 256)")
    print(f"load average {os.getloadavg()[0]:.2f} at the end")




if __name__ == "__main__":
    main()

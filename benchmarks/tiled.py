"""Benchmark: the tiled TIN (geotri.tiled.build_tin) on 1 and 2 workers of a LocalCluster.

The points are synthetic LiDAR-like ground: one point per square metre,
uniform in 100 m cells, each cell drawn from its own seed, so that every
tile task makes ("reads") the points of its window itself and no point
passes through the client.  Each task triangulates its window, keeps its
final triangles and writes them as one GeoParquet part file.

For each worker count a LocalCluster of worker processes is started, warmed
up on a small job (numba kernels loaded from the cache), then the job is
timed ``--repeat`` times (the median is reported).  Peak memory per worker
is the largest ``ru_maxrss`` a worker process reported after one of its
tasks (the whole process: Python, numpy, numba, dask and the largest tile).

Usage::

    python benchmarks/tiled.py                         # 10**6 points
    python benchmarks/tiled.py --points 1e7 --tile-size 500
    python benchmarks/tiled.py --points 1e8            # long: an hour or more on 2 cores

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


def run(points, workers, tile_size, repeat):
    """Median seconds, result of the last run, on a fresh cluster of ``workers``."""
    from dask.distributed import Client, LocalCluster

    from geotri import tiled

    folder = tempfile.mkdtemp(prefix="geotri-tiled-bench-")
    try:
        with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                          dashboard_address=None) as cluster, Client(cluster) as client:
            tiled.build_tin(SyntheticGround(40_000), tile_size=100.0,
                            output=os.path.join(folder, "warmup"), client=client)
            times, job = [], None
            for k in range(repeat):
                out = os.path.join(folder, f"run{k}")
                started = time.perf_counter()
                job = tiled.build_tin(points, tile_size=tile_size, output=out, client=client)
                times.append(time.perf_counter() - started)
                shutil.rmtree(out)
        return statistics.median(times), times, job
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=float, default=1e6)
    parser.add_argument("--tile-size", type=float, default=250.0)
    parser.add_argument("--workers", default="1,2", help="worker counts, e.g. 1,2")
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args(argv)
    points = SyntheticGround(int(args.points))
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, "
          f"load average {os.getloadavg()[0]:.2f} at start")
    print(f"{points.count:,} points, {points.bounds[2]:.0f} m square, tiles of "
          f"{args.tile_size:g} m")
    results = {}
    for workers in (int(w) for w in args.workers.split(",")):
        median, times, job = run(points, workers, args.tile_size, args.repeat)
        results[workers] = median
        rate = points.count / median / workers
        print(f"{workers} worker(s): {median:.2f} s median of {[round(t, 2) for t in times]}; "
              f"{points.count / median:,.0f} points/s, {rate:,.0f} points/s per worker; "
              f"{job.triangles:,} triangles in {len(job.tiles)} tiles, {job.retries} grown "
              f"windows; peak memory per worker {job.peak_memory / 2**20:,.0f} MiB; "
              f"task time median {statistics.median(t['seconds'] for t in job.tiles):.3f} s")
    if 1 in results and 2 in results:
        print(f"speedup 1 -> 2 workers: {results[1] / results[2]:.2f}x")
    print(f"load average {os.getloadavg()[0]:.2f} at the end")


if __name__ == "__main__":
    main()

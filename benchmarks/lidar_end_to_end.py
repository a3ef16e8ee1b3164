"""Benchmark: ``geotri raster`` and ``geotri tin`` on a LAZ file, against Triangle's triangulation alone.

Issue #15's end-to-end target: the two commands, reading a 10**7-point LAZ,
keeping its ground class, triangulating and writing, finish within 1.5 x the
time Shewchuk's Triangle takes to triangulate the same ground points (read
for it beforehand, untimed), and under 2 GB.

The cloud is the flight-line one of ``lidar.py`` (strips in file order,
0.04 % second returns at the same xy), 60 % ground (class 2), written once
as LAZ 1.4 (point format 6, centimetre scale, EPSG:32632) into ``--work``.

Each command runs as a subprocess, ``--repeat`` times, alternating with the
others (A B C A B C); reported: the median wall time, user + system CPU
time, and peak RSS (from ``wait4``), and the ratio of each to Triangle's
median.  Triangle runs in a subprocess too, which reads the ground points
with laspy and times ``triangle.triangulate(xy, "Q")`` alone.

Run it from the checkout with ``PYTHONPATH=.`` to time that checkout::

    PYTHONPATH=. python benchmarks/lidar_end_to_end.py                  # 10**7 points
    PYTHONPATH=. python benchmarks/lidar_end_to_end.py --points 1e6 --repeat 5
    PYTHONPATH=. python benchmarks/lidar_end_to_end.py --steps          # and each step alone

Nothing is asserted about time: the numbers are for reading.
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import time

import numpy as np

from delaunay import machine
from lidar import strips, with_duplicates

_TRIANGLE_ONLY = """
import json, sys, time
import laspy, numpy as np, triangle
las = laspy.read(sys.argv[1])
keep = np.asarray(las.classification) == 2
xy = np.column_stack([np.asarray(las.x)[keep], np.asarray(las.y)[keep]])
start = time.perf_counter(); cpu = time.process_time()
out = triangle.triangulate({"vertices": xy}, "Q")
print(json.dumps({"wall": time.perf_counter() - start, "cpu": time.process_time() - cpu,
                  "points": len(xy), "triangles": len(out["triangles"])}))
"""


def make_cloud(path, n, seed):
    import laspy
    import pyproj

    rng = np.random.default_rng(seed)
    xyz = with_duplicates(strips(n, rng), 0.0004, rng) + [500000.0, 5000000.0, 0.0]
    header = laspy.LasHeader(point_format=6, version="1.4")
    header.scales = [0.01, 0.01, 0.01]
    header.offsets = [500000.0, 5000000.0, 0.0]
    header.add_crs(pyproj.CRS.from_epsg(32632))
    las = laspy.LasData(header)
    las.x, las.y, las.z = xyz[:, 0], xyz[:, 1], xyz[:, 2]
    las.classification = np.where(rng.random(len(xyz)) < 0.6, 2, 1).astype(np.uint8)
    las.return_number = np.ones(len(xyz), np.uint8)
    las.number_of_returns = np.ones(len(xyz), np.uint8)
    las.write(path)


# Each step of the two commands alone, in one fresh process, in the order
# the commands run them (the commands overlap the three writers of `tin`).
_STEPS = """
import json, os, sys, time, warnings
from geotri.io import (build_tin_from_inputs, raster_plan_in_crs, read_tin_inputs, write_2dm,
                       write_raster, write_tin)
cloud, work = sys.argv[1], sys.argv[2]
steps, clock = {}, [time.perf_counter(), time.process_time()]
def step(name):
    now = [time.perf_counter(), time.process_time()]
    steps[name] = [now[0] - clock[0], now[1] - clock[1]]
    clock[:] = now
inputs = read_tin_inputs(cloud, classes=[2]); step("read LAZ, ground class")
with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    tin = build_tin_from_inputs(inputs)
del inputs
step("build_tin")
out = lambda name: os.path.join(work, name)
write_raster(out("steps_dem.tif"), raster_plan_in_crs(tin, 1.0), overwrite=True)
step("DEM GeoTIFF, 1 m cells")
write_tin(out("steps.parquet"), tin, overwrite=True, layers=("triangles",))
step(f"triangles GeoParquet ({len(tin):,})")
write_tin(out("steps.parquet"), tin, overwrite=True, layers=("nodes",))
step(f"nodes GeoParquet ({len(tin.points):,})")
write_2dm(out("steps.2dm"), tin, overwrite=True)
step("2DM mesh")
print(json.dumps(steps))
"""


def run(command):
    """(wall s, user + sys CPU s, peak RSS bytes, stdout) of one subprocess."""
    start = time.perf_counter()
    child = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _, status, usage = os.wait4(child.pid, 0)
    wall = time.perf_counter() - start
    out, err = child.stdout.read(), child.stderr.read()
    child.returncode = os.waitstatus_to_exitcode(status)
    if child.returncode != 0:
        raise SystemExit(f"{command[:3]} failed ({child.returncode}):\n{err}")
    return wall, usage.ru_utime + usage.ru_stime, usage.ru_maxrss * 1024, out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--points", type=float, default=1e7)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--work", default="/tmp/geotri-lidar-e2e", help="folder for the files")
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--steps", action="store_true",
                    help="also time each step alone (read, build, DEM, each output)")
    args = ap.parse_args(argv)
    n = int(args.points)
    os.makedirs(args.work, exist_ok=True)
    cloud = os.path.join(args.work, f"cloud_{n}.laz")
    if not os.path.exists(cloud):
        make_cloud(cloud, n, args.seed)
    out = lambda name: os.path.join(args.work, name)             # noqa: E731
    geotri = [sys.executable, "-m", "geotri"]
    commands = {
        "triangle (triangulation only)": [sys.executable, "-c", _TRIANGLE_ONLY, cloud],
        "geotri raster": geotri + ["raster", cloud, "--classes", "2", "--cell-size", "1",
                                   "-o", out("dem.tif"), "--overwrite", "--quiet"],
        "geotri tin": geotri + ["tin", cloud, "--classes", "2", "-o", out("tin.parquet"),
                                "--mesh", out("tin.2dm"), "--overwrite", "--quiet"],
    }
    runs = {name: [] for name in commands}
    for _ in range(args.repeat):
        for name, command in commands.items():
            wall, cpu, peak, text = run(command)
            if name.startswith("triangle"):
                inner = json.loads(text)
                wall, cpu = inner["wall"], inner["cpu"]
            runs[name].append((wall, cpu, peak))
    model, cpus, usable = machine()
    print(f"{n:,} points ({os.path.getsize(cloud) / 1e6:.0f} MB LAZ), {model}, {usable} of "
          f"{cpus} cores, load {os.getloadavg()[0]:.1f}; medians of {args.repeat}")
    base = [statistics.median(r[k] for r in runs[next(iter(runs))]) for k in range(2)]
    print(f"{'':32} {'wall s':>8} {'x Tri':>6} {'CPU s':>8} {'x Tri':>6} {'peak GB':>8}")
    for name, rows in runs.items():
        wall, cpu, peak = (statistics.median(r[k] for r in rows) for k in range(3))
        print(f"{name:32} {wall:8.2f} {wall / base[0]:6.2f} {cpu:8.2f} {cpu / base[1]:6.2f} "
              f"{peak / 1e9:8.2f}")
    print("(Triangle's peak is that of its whole process, reading included.)")
    if args.steps:
        _, _, _, text = run([sys.executable, "-c", _STEPS, cloud, args.work])
        print(f"\nEach step alone (one run, load {os.getloadavg()[0]:.1f}):")
        print(f"{'':32} {'wall s':>8} {'x Tri':>6} {'CPU s':>8}")
        for name, (wall, cpu) in json.loads(text).items():
            print(f"{name:32} {wall:8.2f} {wall / base[0]:6.2f} {cpu:8.2f}")


if __name__ == "__main__":
    main()

"""Benchmark: Delaunay triangulation of LiDAR-like point clouds, in the orders files have.

Airborne LiDAR comes as flight-line strips, scanned line by line across the
track, stored in that order, by tile, by Morton code or coarse to fine (an
octree, as COPC), with exact xy duplicates (multiple returns, repeated with
another z).  geotri's time must not depend on any of that.  The clouds are
synthetic (the generator is below): overlapping strips of scan lines on a
jittered near-grid, 8 points per square metre, coordinates rounded to the
centimetre as LAS stores them.

Compares, side by side in one run,

- ``geotri.delaunay``                 (this package) on the xy
- ``geotri.build_tin``                (tool ``geotri-tin``, on the xyz)
- ``triangle.triangulate(.., 'Q')``   (Shewchuk's Triangle; the reference column)
- ``startinpy.DT().insert``           (startinpy, which reads LAS too; on the xyz)

Every (case, tool) runs in a fresh subprocess: the library is imported and
warmed up, the cloud is built, then the call is timed ``--repeat`` times
(the median is reported).  Memory is the peak resident set size of the first
call (VmHWM, reset just before it through /proc/self/clear_refs) minus the
RSS just before it, per input point: what the call adds to its input.

Run it from the checkout with ``PYTHONPATH=.`` to time that checkout's
geotri rather than an installed one (the versions line shows which).

Usage::

    python benchmarks/lidar.py                            # n = 1e6, every case
    python benchmarks/lidar.py --sizes 1e7 --cases file-dup,file,shuffled,uniform,tiles-dup
    python benchmarks/lidar.py --tools geotri,triangle --repeat 5

Nothing is asserted about time: the numbers are for reading.
"""
import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time

import numpy as np

# The memory probes and machine line of the Delaunay benchmark beside this script.
from delaunay import _hwm_bytes, _reset_peak, _rss_bytes, machine

TOOLS = ("geotri", "geotri-tin", "triangle", "startinpy")

# Points per square metre, and LAS's usual scale of coordinates.
DENSITY = 8.0
SCALE = 0.01


# ---------------------------------------------------------------- the clouds


def strips(n, rng):
    """xyz of a flight-line cloud in file order: strips 120 m wide with 20 %
    overlap, flown alternately north and south, each a sequence of scan
    lines across the track (zigzag), points jittered about a near-grid."""
    spacing = 1.0 / np.sqrt(DENSITY)
    width, step = 120.0, 96.0
    side = max(np.sqrt(n / DENSITY / (width / step)), width)
    across = int(width / spacing)
    lines = int(side / spacing)
    per_strip = across * lines
    n_strips = -(-n // per_strip)
    parts = []
    for s in range(n_strips):
        j = np.repeat(np.arange(lines), across)            # scan line (along the track)
        i = np.tile(np.arange(across), lines)               # position along the scan line
        i = np.where(j % 2 == 1, across - 1 - i, i)          # zigzag scan
        if s % 2 == 1:
            j = lines - 1 - j                                # flown the other way
        x = s * step + (i + rng.uniform(-0.3, 0.3, i.size)) * spacing
        y = (j + rng.uniform(-0.3, 0.3, j.size)) * spacing
        parts.append(np.stack([x, y], axis=1))
    xy = np.concatenate(parts)[:n]
    xy = np.round(xy / SCALE) * SCALE
    z = terrain(xy)
    return np.column_stack([xy, z])


def terrain(xy):
    x, y = xy[:, 0], xy[:, 1]
    return 100 + 8 * np.sin(x / 70) * np.cos(y / 55) + 0.02 * x


def uniform(n, rng):
    side = np.sqrt(n / DENSITY)
    xy = rng.random((n, 2)) * side
    return np.column_stack([xy, terrain(xy)])


def with_duplicates(xyz, fraction, rng):
    """Copies of ``fraction`` of the rows (xy exact, another z), each right
    after its original, as a file stores the returns of one pulse; the
    cloud keeps its size."""
    n = len(xyz)
    base = int(round(n / (1 + fraction)))
    xyz = xyz[:base]
    rows = np.sort(rng.choice(base, n - base, replace=False))
    copies = xyz[rows].copy()
    copies[:, 2] -= rng.uniform(0.1, 15, len(rows))          # a lower return
    return np.insert(xyz, rows + 1, copies, axis=0)


def morton_key(xy, bits=16):
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    q = ((xy - lo) / np.maximum(hi - lo, 1e-300) * (2 ** bits - 1)).astype(np.uint64)
    key = np.zeros(len(xy), np.uint64)
    for b in range(bits):
        key |= ((q[:, 0] >> np.uint64(b)) & np.uint64(1)) << np.uint64(2 * b)
        key |= ((q[:, 1] >> np.uint64(b)) & np.uint64(1)) << np.uint64(2 * b + 1)
    return key


def tile_order(xyz, tile=100.0):
    """Tile by tile (row-major tiles), the file order kept inside each."""
    t = np.floor(xyz[:, :2] / tile).astype(np.int64)
    return xyz[np.lexsort((t[:, 0], t[:, 1]))]


def coarse_to_fine(xyz, rng):
    """An octree's order (as COPC): level 0 holds a few points of the whole
    area, each next level four times as many, each level in Morton order."""
    n = len(xyz)
    level = np.empty(n, np.int64)
    rank = rng.permutation(n)
    size, start, lev = 1024, 0, 0
    while start < n:
        level[rank[start:start + size]] = lev
        start += size
        size *= 4
        lev += 1
    return xyz[np.lexsort((morton_key(xyz[:, :2]), level))]


def make_case(case, n, seed):
    """The cloud of one case, (n, 3) float64."""
    rng = np.random.default_rng(seed)
    if case == "uniform":
        return uniform(n, rng)
    if case == "tiles-dup":                                  # uniform, stored by tile
        return with_duplicates(tile_order(uniform(n, rng)), 0.0005, rng)
    base = strips(n, rng)
    dup = with_duplicates(base, 0.0004, rng)
    if case == "file":
        return base
    if case == "file-dup":
        return dup
    if case == "shuffled":
        return dup[rng.permutation(n)]
    if case == "x-sorted":
        return dup[np.argsort(dup[:, 0], kind="stable")]
    if case == "morton":
        return dup[np.argsort(morton_key(dup[:, :2]), kind="stable")]
    if case == "tiles":
        return tile_order(dup)
    if case == "coarse-to-fine":
        return coarse_to_fine(dup, rng)
    if case == "file-dup30":
        return with_duplicates(base, 0.30, rng)
    raise SystemExit(f"unknown case {case!r}")


CASES = {
    "file-dup": "strips, file order, 0.04 % exact xy duplicates",
    "file": "strips, file order, no duplicates",
    "shuffled": "strips + 0.04 % duplicates, shuffled",
    "uniform": "uniform random",
    "tiles-dup": "uniform, stored tile by tile, + 0.05 % duplicates",
    "x-sorted": "strips + 0.04 % duplicates, sorted by x",
    "morton": "strips + 0.04 % duplicates, Morton order",
    "tiles": "strips + 0.04 % duplicates, tile by tile",
    "coarse-to-fine": "strips + 0.04 % duplicates, octree levels",
    "file-dup30": "strips, file order, 30 % duplicates with other z",
}


# ---------------------------------------------------------------- the tools


def _setup(tool):
    """Import a tool; return a function xyz -> number of triangles."""
    import warnings
    if tool == "geotri":
        import geotri

        def run(p):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                return len(geotri.delaunay(p[:, :2]))
    elif tool == "geotri-tin":
        from geotri.tin import build_tin

        def run(p):
            return len(build_tin(p))
    elif tool == "triangle":
        import triangle

        def run(p):
            return len(triangle.triangulate({"vertices": p[:, :2]}, "Q")["triangles"])
    elif tool == "startinpy":
        import startinpy

        def run(p):
            dt = startinpy.DT()
            dt.insert(p)
            return dt.number_of_triangles()
    else:
        raise SystemExit(f"unknown tool {tool!r}")
    return run


def worker(case, tool, n, repeat, seed):
    """Runs in a fresh process; prints one JSON line."""
    run = _setup(tool)
    warm = make_case(case, 5000, seed + 1)            # the same code paths
    run(warm)
    run(warm)
    p = np.ascontiguousarray(make_case(case, n, seed))
    rss_before = _rss_bytes()
    reset = _reset_peak()
    times = []
    for i in range(repeat):
        t0 = time.perf_counter()
        m = run(p)
        times.append(time.perf_counter() - t0)
        if i == 0:
            hwm = _hwm_bytes() if reset else None
    print(json.dumps({"case": case, "tool": tool, "n": n, "times": times, "triangles": m,
                      "extra": None if hwm is None else max(hwm - rss_before, 0)}))


def _spawn(args, timeout=3600):
    out = subprocess.run([sys.executable, os.path.abspath(__file__), *args],
                         capture_output=True, text=True, timeout=timeout)
    if out.returncode != 0:
        raise RuntimeError(f"worker {args} failed:\n{out.stderr[-3000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def versions():
    out = [f"python {platform.python_version()}", f"numpy {np.__version__}"]
    for mod in ("geotri", "triangle", "startinpy"):
        try:
            m = __import__(mod)
            where = f" ({os.path.dirname(m.__file__)})" if mod == "geotri" else ""
            out.append(f"{mod} {getattr(m, '__version__', '?')}{where}")
        except ImportError:
            out.append(f"{mod} (not installed)")
    return ", ".join(out)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", default="1e6", help="comma-separated point counts (default 1e6)")
    ap.add_argument("--cases", default=",".join(CASES),
                    help="comma-separated subset of " + ", ".join(CASES))
    ap.add_argument("--tools", default=",".join(TOOLS), help="comma-separated subset of "
                    + ", ".join(TOOLS))
    ap.add_argument("--repeat", type=int, default=3, help="timed runs per case and tool")
    ap.add_argument("--seed", type=int, default=2026)
    ap.add_argument("--results", metavar="FILE",
                    help="keep each result as a JSON line in FILE, and reuse those already "
                         "there (to resume, or to run the tools at different times)")
    ap.add_argument("--worker", nargs=5, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        case, tool, n, repeat, seed = args.worker
        worker(case, tool, int(n), int(repeat), int(seed))
        return
    sizes = [int(float(s)) for s in args.sizes.split(",") if s]
    cases = [c for c in args.cases.split(",") if c]
    tools = [t for t in args.tools.split(",") if t]
    stored = {}
    if args.results and os.path.exists(args.results):
        with open(args.results) as f:
            for line in f:
                r = json.loads(line)
                stored[r["case"], r["tool"], r["n"]] = r
    model, cores, _ = machine()
    print("Delaunay triangulation of synthetic LiDAR clouds, by storage order")
    print(f"machine: {model}; {cores} logical cores; {platform.system()} {platform.machine()}")
    print(f"versions: {versions()}")
    print("NOTE: shared, noisy machine: treat timings as indicative only.")
    print(f"median of {max(args.repeat, 1)} run(s); each case and tool in a fresh process")
    print()
    head = (f"{'n':>10}  {'case':<15} {'tool':<11} {'median s':>9} {'min s':>8} "
            f"{'x Triangle':>10} {'peak+ B/pt':>10} {'triangles':>10}")
    print(head)
    print("-" * len(head))
    for n in sizes:
        for case in cases:
            results = {}
            for tool in tools:
                results[tool] = stored.get((case, tool, n))
                if results[tool] is None:
                    results[tool] = _spawn(["--worker", case, tool, str(n),
                                            str(max(args.repeat, 1)), str(args.seed)])
                    if args.results:
                        with open(args.results, "a") as f:
                            f.write(json.dumps(results[tool]) + "\n")
            ref = results.get("triangle")
            ref_t = statistics.median(ref["times"]) if ref else None
            for tool in tools:
                r = results[tool]
                med = statistics.median(r["times"])
                ratio = f"{med / ref_t:10.2f}" if ref_t else f"{'-':>10}"
                extra = "-" if r["extra"] is None else f"{r['extra'] / n:.0f}"
                print(f"{n:>10,}  {case:<15} {tool:<11} {med:9.2f} {min(r['times']):8.2f} "
                      f"{ratio} {extra:>10} {r['triangles']:>10,}", flush=True)
        print()
    print("cases: " + "; ".join(f"{c}: {CASES[c]}" for c in cases))
    print("x Triangle: median time / Triangle's median time on the same cloud.")
    print("peak+ B/pt: peak RSS of the first call minus the RSS before it, per input point.")


if __name__ == "__main__":
    main()

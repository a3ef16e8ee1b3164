"""Benchmark: Delaunay triangulation of uniform random points in the unit square.

Compares, side by side in one run,

- ``geotri.delaunay``            (this package; numba kernels, exact predicates)
- ``scipy.spatial.Delaunay``     (Qhull)
- ``triangle.triangulate(.., 'Q')`` (Shewchuk's Triangle; the reference column)
- ``pythoncdt``                  (artem-ogre/CDT: insert_vertices + erase_super_triangle)

Every (tool, size) runs in a fresh subprocess: the library is imported and
warmed up on a small input, the input is created, then the call is timed
``--repeat`` times (the median is reported).  Memory is the peak resident
set size during the first call (``ru_maxrss`` afterwards) minus the RSS just
before it, divided by the number of points.  RSS is used because numba's
allocations are invisible to tracemalloc.

numba compile time is reported separately: the time of ``import geotri`` and
of the first ``geotri.delaunay`` on 1000 points in a fresh process, once with
an empty ``NUMBA_CACHE_DIR`` (cold: everything is compiled) and once with
the cache that run filled (warm: compiled code loaded from disk).

Usage::

    python benchmarks/delaunay.py                      # n = 1e4, 1e5, 1e6
    python benchmarks/delaunay.py --sizes 1e4,1e5 --repeat 5
    python benchmarks/delaunay.py --skip-slow          # no scipy at n >= 1e6

Nothing is asserted about time: the numbers are for reading.
"""
import argparse
import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time

TOOLS = ("geotri", "scipy", "triangle", "pythoncdt")
SLOW = {"scipy": 10 ** 6}  # tool -> size from which --skip-slow skips it


# ---------------------------------------------------------------- the tools


def _setup(tool):
    """Import a tool; return a function points -> number of triangles."""
    if tool == "geotri":
        import geotri

        def run(p):
            return len(geotri.delaunay(p))
    elif tool == "scipy":
        from scipy.spatial import Delaunay

        def run(p):
            return len(Delaunay(p).simplices)
    elif tool == "triangle":
        import triangle

        def run(p):
            return len(triangle.triangulate({"vertices": p}, "Q")["triangles"])
    elif tool == "pythoncdt":
        import pythoncdt as cdt

        def run(p):
            t = cdt.Triangulation(cdt.VertexInsertionOrder.AUTO,
                                  cdt.IntersectingConstraintEdges.NOT_ALLOWED, 0.0)
            t.insert_vertices(p)           # (n, 2) float64 buffer
            t.erase_super_triangle()       # leaves the Delaunay triangulation
            return len(t.triangles_array())
    else:
        raise SystemExit(f"unknown tool {tool!r}")
    return run


def _rss_bytes():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def _reset_peak():
    """Reset this process's VmHWM to its current RSS (Linux >= 4.0); False if impossible."""
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
        return True
    except OSError:
        return False


def _hwm_bytes():
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) * 1024
    return None


def worker(tool, n, repeat, seed):
    """Runs in a fresh process; prints one JSON line."""
    import numpy as np

    run = _setup(tool)
    warm = np.random.default_rng(seed + 1).random((1000, 2))
    run(warm)
    run(warm)
    p = np.random.default_rng(seed).random((n, 2))
    rss_before = _rss_bytes()
    hwm_reset = _reset_peak()
    t0 = time.perf_counter()
    m = run(p)
    t1 = time.perf_counter()
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # KiB on Linux
    hwm = _hwm_bytes() if hwm_reset else None
    times = [t1 - t0]
    for _ in range(repeat - 1):
        t0 = time.perf_counter()
        run(p)
        times.append(time.perf_counter() - t0)
    print(json.dumps({"tool": tool, "n": n, "times": times, "triangles": m,
                      "extra_bytes": max(peak - rss_before, 0),
                      "extra_hwm": None if hwm is None else max(hwm - rss_before, 0)}))


def compile_worker():
    """Time import geotri and the first delaunay of 1000 points; one JSON line."""
    t0 = time.perf_counter()
    import numpy as np

    import geotri
    t1 = time.perf_counter()
    p = np.random.default_rng(0).random((1000, 2))
    t2 = time.perf_counter()
    geotri.delaunay(p)
    t3 = time.perf_counter()
    geotri.delaunay(p)
    t4 = time.perf_counter()
    print(json.dumps({"import": t1 - t0, "first": t3 - t2, "second": t4 - t3}))


# ---------------------------------------------------------------- the driver


def _spawn(args, env=None, timeout=3600):
    out = subprocess.run([sys.executable, os.path.abspath(__file__), *args],
                         capture_output=True, text=True, env=env, timeout=timeout)
    if out.returncode != 0:
        raise RuntimeError(f"worker {args} failed:\n{out.stderr[-3000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def machine():
    model = "unknown CPU"
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    model = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:
        usable = os.cpu_count()
    return model, os.cpu_count(), usable


def versions_worker():
    import numba
    import numpy
    import scipy
    out = [f"python {platform.python_version()}", f"numpy {numpy.__version__}",
           f"numba {numba.__version__}", f"scipy {scipy.__version__}"]
    for mod in ("geotri", "triangle", "pythoncdt"):
        try:
            m = __import__(mod)
            out.append(f"{mod} {getattr(m, '__version__', '?')}")
        except ImportError:
            out.append(f"{mod} (not installed)")
    print(json.dumps(", ".join(out)))


def parse_sizes(text):
    return [int(float(s)) for s in text.replace(" ", "").split(",") if s]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", default="1e4,1e5,1e6",
                    help="comma-separated point counts (default 1e4,1e5,1e6)")
    ap.add_argument("--repeat", type=int, default=3, help="timed runs per tool and size (>= 1)")
    ap.add_argument("--skip-slow", action="store_true",
                    help="skip scipy at n >= 1e6 (about 10 s per run)")
    ap.add_argument("--tools", default=",".join(TOOLS), help="comma-separated subset of "
                    + ", ".join(TOOLS))
    ap.add_argument("--seed", type=int, default=12345)
    ap.add_argument("--no-compile", action="store_true", help="skip the compile-time runs")
    ap.add_argument("--worker", nargs=4, metavar=("TOOL", "N", "REPEAT", "SEED"),
                    help=argparse.SUPPRESS)
    ap.add_argument("--compile-worker", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--versions-worker", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)

    if args.worker:
        tool, n, repeat, seed = args.worker
        worker(tool, int(n), int(repeat), int(seed))
        return
    if args.compile_worker:
        compile_worker()
        return
    if args.versions_worker:
        versions_worker()
        return

    sizes = parse_sizes(args.sizes)
    tools = [t for t in args.tools.split(",") if t]
    repeat = max(args.repeat, 1)
    model, cores, usable = machine()
    print("Delaunay triangulation benchmark: uniform random points in the unit square")
    print(f"machine: {model}; {cores} logical cores ({usable} usable by this process); "
          f"{platform.system()} {platform.machine()}")
    print(f"versions: {_spawn(['--versions-worker'])}")
    print("NOTE: shared, noisy machine (other jobs run concurrently): treat timings "
          "as indicative only.")
    print(f"median of {repeat} run(s) per tool and size, each tool and size in a fresh "
          f"process, library imported and warmed first; seed {args.seed}")
    print()

    if not args.no_compile and "geotri" in tools:
        with tempfile.TemporaryDirectory(prefix="geotri_bench_numba_") as cache:
            env = dict(os.environ, NUMBA_CACHE_DIR=cache)
            cold = _spawn(["--compile-worker"], env=env)
            warm = _spawn(["--compile-worker"], env=env)
        print("geotri numba compile time (fresh process, 1000 points):")
        print(f"  cold cache (empty NUMBA_CACHE_DIR): import {cold['import']:.2f} s, "
              f"first delaunay {cold['first']:.2f} s, second {cold['second'] * 1e3:.1f} ms")
        print(f"  warm cache (filled by the cold run): import {warm['import']:.2f} s, "
              f"first delaunay {warm['first']:.2f} s, second {warm['second'] * 1e3:.1f} ms")
        print()

    results = {}
    for n in sizes:
        for tool in tools:
            if args.skip_slow and tool in SLOW and n >= SLOW[tool]:
                continue
            r = _spawn(["--worker", tool, str(n), str(repeat), str(args.seed)])
            results[tool, n] = r
            print(f"  ... {tool:<10} n={n:>9,}: median {statistics.median(r['times']):.4f} s",
                  file=sys.stderr, flush=True)

    head = (f"{'n':>10}  {'tool':<10} {'median s':>9} {'min s':>9} {'x Triangle':>10} "
            f"{'peak+ MB':>9} {'B/point':>8} {'HWM B/pt':>9} {'triangles':>10}")
    print(head)
    print("-" * len(head))
    for n in sizes:
        ref = results.get(("triangle", n))
        ref_t = statistics.median(ref["times"]) if ref else None
        for tool in tools:
            r = results.get((tool, n))
            if r is None:
                print(f"{n:>10,}  {tool:<10} skipped (--skip-slow)")
                continue
            med = statistics.median(r["times"])
            ratio = f"{med / ref_t:10.2f}" if ref_t else f"{'-':>10}"
            hwm = "-" if r["extra_hwm"] is None else f"{r['extra_hwm'] / n:.1f}"
            print(f"{n:>10,}  {tool:<10} {med:9.4f} {min(r['times']):9.4f} {ratio} "
                  f"{r['extra_bytes'] / 2 ** 20:9.1f} {r['extra_bytes'] / n:8.1f} {hwm:>9} "
                  f"{r['triangles']:>10,}")
        print()
    print("x Triangle: median time / median time of triangle.triangulate(..., 'Q') at "
          "the same n (lower is faster).")
    print("peak+ MB, B/point: ru_maxrss after the first timed call minus the RSS just "
          "before it (input built, library imported and warmed), total and per input point.")
    print("HWM B/pt: the same with the peak (VmHWM) reset via /proc/self/clear_refs just "
          "before the call, so earlier peaks (imports, warm-up) cannot hide the call's own; "
          "ru_maxrss cannot be reset and is a lower bound of the call's peak.")


if __name__ == "__main__":
    main()

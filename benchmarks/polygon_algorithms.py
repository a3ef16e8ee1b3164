"""Polygon-triangulation algorithms: geotri's methods side by side, and the
published comparisons reproduced (results go to docs/polygon_algorithms.md).

1. mapbox_earcut vs geotri "earclip", "seidel", "monotone", "graham" on QGIS's world
   map countries (EPSG:6933, as benchmarks/cdt.py loads them) and on the
   earcut fixtures: median time of several runs, ratio, triangle counts,
   average minimum angle.
2. Lamot & Zalik (1999): average minimum interior angle over random
   concave polygons of 500 vertices, and run time on 5,000-vertex concave
   and convex polygons, for every method.
3. The parallel greedy's number of generations on n uniform random points.
4. "optimal" on a 1,000-vertex simple polygon.
5. ``pseudo_triangulate`` on random y-monotone polygons: pieces against the
   lower bound k - 2 (k convex corners), and time.

Random concave polygons (Lamot & Zalik used polygons "generated randomly";
their generator is not published): star-shaped around the origin, n sorted
uniform angles, radii uniform in [0.2, 1].  Convex: the same angles on the
unit circle.

Run: ``.venv/bin/python benchmarks/polygon_algorithms.py [--quick]``.
"""
import argparse
import sys
import warnings
from pathlib import Path

import numpy as np
import shapely

import geotri
from geotri import polygon as gp

sys.path.insert(0, str(Path(__file__).parent))
sys.path.insert(0, str(Path(__file__).parent.parent / "tests"))
from cdt import load_countries, polygons_of, timed  # noqa: E402

FAST = ["diagonal", "earclip", "graham", "seidel", "monotone", "delaunay"]


def concave(rng, n):
    angles = np.sort(rng.uniform(0, 2 * np.pi, n))
    radii = rng.uniform(0.2, 1.0, n)
    return np.c_[radii * np.cos(angles), radii * np.sin(angles)]


def convex(rng, n):
    angles = np.sort(rng.uniform(0, 2 * np.pi, n))
    return np.c_[np.cos(angles), np.sin(angles)]


def mean_min_angle(xy, tri):
    return gp.quality(xy, tri).mean_min_angle


def earcut_triangles(rings):
    import mapbox_earcut as earcut
    verts = np.concatenate(rings)
    ends = np.cumsum([len(r) for r in rings]).astype(np.uint32)
    return earcut.triangulate_float64(verts, ends).reshape(-1, 3).astype(np.int64)


def supported_parts(polys):
    """Polygon parts inside geotri.polygon's contract (valid OGC polygons),
    the ones among them with disjoint rings, and how many were skipped."""
    keep, disjoint, skipped = [], [], 0
    for poly in polys:
        try:
            gp.triangulate(poly, "earclip")
        except geotri.InputError:
            skipped += 1
            continue
        keep.append(poly)
        try:
            gp.prepare(poly)
        except geotri.InputError:
            continue                    # rings touch
        disjoint.append(poly)
    return keep, disjoint, skipped


def rings_of(poly):
    return [np.asarray(r.coords)[:-1] for r in [poly.exterior, *poly.interiors]]


def bench_layer(title, polys, repeat, methods=("earclip", "seidel", "monotone", "graham")):
    polys, disjoint, skipped = supported_parts(polys)
    n = sum(len(np.concatenate(rings_of(p))) for p in polys)
    print(f"\n{title}: {len(polys)} polygons ({len(polys) - len(disjoint)} with touching "
          f"rings), {n} vertices" + (f" ({skipped} invalid ones skipped)" if skipped else ""))
    rings = [rings_of(p) for p in polys]
    t_ref, ref = timed(lambda: [earcut_triangles(r) for r in rings], repeat)
    ref_angle = np.mean([mean_min_angle(np.concatenate(r), t) for r, t in zip(rings, ref) if len(t)])
    print(f"  {'method':12s} {'median s':>9s} {'x earcut':>9s} {'triangles':>10s} "
          f"{'avg min angle':>14s}")
    print(f"  {'earcut':12s} {t_ref:9.3f} {1:9.2f} {sum(map(len, ref)):10d} {ref_angle:14.2f}")
    t_door, _ = timed(lambda: [gp.prepare(p) for p in disjoint], repeat)
    print(f"  {'(input checks, disjoint rings only)':12s} {t_door:9.3f}")
    for method in methods:
        t, out = timed(lambda: [gp.triangulate(p, method) for p in polys], repeat)
        angle = np.mean([mean_min_angle(gp.vertices(p), tri) for p, tri in zip(polys, out)])
        print(f"  {method:12s} {t:9.3f} {t / t_ref:9.2f} {sum(map(len, out)):10d} {angle:14.2f}")


def lamot_zalik(count, n, time_n, repeat):
    print(f"\nLamot & Zalik: average minimum angle over {count} random concave polygons "
          f"of {n} vertices (degrees)")
    rng = np.random.default_rng(1999)
    polys = [concave(rng, n) for _ in range(count)]
    methods = FAST + ["greedy", "optimal"]
    for method in methods:
        angles = [mean_min_angle(p, gp.triangulate(p, method)) for p in polys]
        print(f"  {method:12s} {np.mean(angles):6.2f}")
    print(f"\nrun time, {time_n} vertices (median of {repeat}, ms): concave / convex")
    cav, vex = concave(rng, time_n), convex(rng, time_n)
    for method in FAST:
        t1, _ = timed(lambda: gp.triangulate(cav, method), repeat)
        t2, _ = timed(lambda: gp.triangulate(vex, method), repeat)
        print(f"  {method:12s} {1000 * t1:8.1f} / {1000 * t2:8.1f}")
    import mapbox_earcut as earcut
    for name, p in (("earcut", None),):
        t1, _ = timed(lambda: earcut.triangulate_float64(cav, np.array([len(cav)], np.uint32)),
                      repeat)
        t2, _ = timed(lambda: earcut.triangulate_float64(vex, np.array([len(vex)], np.uint32)),
                      repeat)
        print(f"  {name:12s} {1000 * t1:8.1f} / {1000 * t2:8.1f}   (mapbox_earcut, C++)")


def generations(trials):
    print("\nparallel greedy: generations on n uniform random points")
    print(f"  {'n':>5s} {'trials':>6s} {'mean':>6s} {'0.3192 + 0.6100 ln n':>21s}")
    rng = np.random.default_rng(2)
    for n, k in trials:
        rounds = [int(gp.generations(rng.random((n, 2))).max()) for _ in range(k)]
        print(f"  {n:5d} {k:6d} {np.mean(rounds):6.2f} {0.3192 + 0.61 * np.log(n):21.2f}")


def optimal_1000(repeat):
    rng = np.random.default_rng(3)
    p = concave(rng, 1000)
    for objective in ("weight", "max_min_angle"):
        t, _ = timed(lambda: gp.triangulate(p, "optimal", objective=objective), repeat)
        print(f"\noptimal ({objective}) on a 1000-vertex concave polygon: {t:.2f} s "
              f"(median of {repeat})")


def pseudo_triangulations(count, sizes, repeat):
    from test_pseudo_triangulate import convex_corners, monotone_polygon
    print(f"\npseudo_triangulate: random y-monotone polygons (wavy spine, {count} per size)")
    print(f"  {'n':>6s} {'pieces':>8s} {'k - 2':>8s} {'ratio':>6s} {'ms (median)':>12s}")
    rng = np.random.default_rng(2022)
    for n in sizes:
        rings = [monotone_polygon(rng, n, wiggle=1.0) for _ in range(count)]
        pieces = [len(gp.pseudo_triangulate(r)) for r in rings]
        bound = [convex_corners(r, np.arange(len(r))) - 2 for r in rings]
        t, _ = timed(lambda: [gp.pseudo_triangulate(r) for r in rings], repeat)
        print(f"  {n:6d} {np.mean(pieces):8.1f} {np.mean(bound):8.1f} "
              f"{np.sum(pieces) / np.sum(bound):6.2f} {1000 * t / count:12.3f}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="fewer polygons and trials")
    args = parser.parse_args()
    repeat = 3 if args.quick else 5
    warnings.simplefilter("ignore", geotri.GeotriWarning)
    # Compile everything once, outside the timings.
    for method in gp.METHODS:
        make = convex if method == "fan" else concave
        gp.triangulate(make(np.random.default_rng(0), 12), method)
    gp.generations(np.random.default_rng(0).random((8, 2)))
    gp.pseudo_triangulate(convex(np.random.default_rng(0), 12))
    geoms = load_countries()
    if geoms is None:
        print("world map: world_map.gpkg not found (apt-get install qgis-common); skipped")
    else:
        bench_layer("world map countries (EPSG:6933)", polygons_of(geoms), repeat)
    from test_polygon_support import EXPECTED, earcut_polygon
    bench_layer("earcut fixtures", [earcut_polygon(n) for n in sorted(EXPECTED)], repeat)
    lamot_zalik(20 if args.quick else 100, 500, 5000, 3)
    trials = [(5, 1000), (10, 1000), (20, 500), (50, 200), (100, 100), (200, 40), (500, 10),
              (1000, 4)]
    if args.quick:
        trials = [(n, max(2, k // 10)) for n, k in trials[:-1]]
    generations(trials)
    optimal_1000(1 if args.quick else 3)
    pseudo_triangulations(5 if args.quick else 20, [10, 100, 1000, 10000], repeat)


if __name__ == "__main__":
    main()

"""Compile every kernel once, on tiny inputs, so that later runs load them from the cache.

numba compiles a kernel the first time it is called and, with ``cache=True``,
writes the machine code to ``NUMBA_CACHE_DIR`` (or ``__pycache__``); a later
process with the same geotri files loads it from there in milliseconds.  A
first call of the whole library compiles for about a minute, which is why
``geotri qgis-install`` runs this into the QGIS plugin's cache.

Run as ``python -m geotri._warmup`` (prints each step).
"""
import sys
import warnings

import numpy as np

STEPS = ("predicates", "delaunay", "constrained", "refinement", "tin", "tin products",
         "polygon methods", "polygon tools")


def warmup(progress=None, *, quiet=True):
    """Compile (or load from numba's cache) every geotri kernel, on tiny inputs.

    Parameters
    ----------
    progress : callable(fraction, message), optional
        Called before each step, with the fraction done and the step's name.
    quiet : bool, default True
        Silence the warnings of the (degenerate) tiny inputs, with
        ``warnings.catch_warnings``, which is process-wide: a program that
        runs this beside other work on threads passes False and routes the
        warnings of this thread itself (the QGIS plugin does).

    Examples
    --------
    >>> import geotri
    >>> geotri.warmup(lambda fraction, message: None)
    """
    if quiet:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")            # degenerate tiny inputs warn
            _run_steps(progress)
    else:
        _run_steps(progress)


def _run_steps(progress):
    import geotri
    for i, (name, step) in enumerate(zip(STEPS, _STEPS)):
        if progress is not None:
            progress(i / len(STEPS), name)
        step(geotri)
    if progress is not None:
        progress(1.0, "done")


def _predicates(geotri):
    geotri.predicates.orient2d([0, 0], [1, 0], [0, 1])
    geotri.predicates.incircle([0, 0], [1, 0], [0, 1], [0.3, 0.3])
    geotri.predicates.incircle_sos([0, 0], [1, 0], [0, 1], [1, 1])


def _delaunay(geotri):
    for xy in (_square(), np.vstack([_square(), _square()])):      # with duplicates
        geotri.delaunay(xy).validate()


def _constrained(geotri):
    import shapely
    square = shapely.Polygon(_square() * 4, [_square() + 1.5])
    lines = [shapely.LineString([(0, 0), (4, 4)]), shapely.LineString([(0, 4), (4, 0)])]
    geotri.triangulate([square, *lines]).validate()
    geotri.triangulate(square, exterior="keep", tolerance=1e-9).validate()
    for segments, holes in (([[0, 1], [1, 2]], [[3.9, 0.5]]),           # the general door
                            (np.array([[0, 1], [1, 2]]), np.array([[3.9, 0.5]]))):
        geotri.triangulate(_square() * 4, segments, holes=holes, exterior="remove").validate()
    geotri.triangulate(shapely.Polygon(_square_xyz())).validate()                  # PolygonZ
    geotri.triangulate(shapely.MultiLineString([[(0, 0), (4, 0), (4, 4), (0, 0)]])).validate()
    geotri.triangulate_each([square, None])[0].validate()


def _refinement(geotri):
    import shapely
    square = shapely.Polygon(_square() * 4, [_square() + 1.5])
    geotri.triangulate(square, min_angle=30, max_area=0.5).validate()
    geotri.triangulate(square, max_area={0: 0.5}, conforming=True).validate()
    geotri.triangulate(square, min_angle=30, max_steiner=2).validate()


def _tin(geotri):
    return _a_tin(geotri).validate()


def _a_tin(geotri):
    import shapely
    rng = np.random.default_rng(0)
    points = np.column_stack([rng.random((40, 2)) * 10, rng.random(40)])
    road = shapely.LineString([(1, 1, 5), (9, 9, 5)])
    river = shapely.LineString([(1, 9, 1), (9, 1, 2)])
    return geotri.tin.build_tin(points, breaklines=[road, river],
                                soft_breaklines=[shapely.LineString([(1, 5), (9, 5)])],
                                boundary=shapely.box(0.5, 0.5, 9.5, 9.5),
                                holes=[shapely.box(4, 6, 5, 7)], max_edge=8.0,
                                tolerance=1e-6, min_angle=20)


def _tin_products(geotri):
    tin = _a_tin(geotri)
    tin.slope, tin.aspect
    tin.interpolate(np.array([5.0, 2.0]), np.array([5.0, 3.0]))
    tin.contours(interval=0.25)
    for method in geotri.tin.METHODS:
        tin.interpolate(np.array([5.0, 2.0]), np.array([5.0, 3.0]), method=method)
        tin.to_raster(1.0, method=method)
    tin.volume(0.5)
    geotri.tin.build_tin(_square_xyz(), max_edge=0.5).validate()
    _mesh_file(tin)


def _mesh_file(tin):
    """The 2DM writer's kernels (numbers as text), into a file thrown away."""
    import os
    import tempfile

    from geotri.io.mesh import write_2dm
    with tempfile.TemporaryDirectory() as folder:
        write_2dm(os.path.join(folder, "warmup.2dm"), tin)


def _polygon_methods(geotri):
    import shapely
    square = shapely.Polygon(_square() * 4)
    holed = shapely.Polygon(_square() * 4, [_square() + 1.5])
    touching = shapely.Polygon(_square() * 4, [[(4, 4), (2, 3), (3, 2)]])
    def quiet(fraction, message=None):
        pass

    for method in geotri.polygon.METHODS:
        for polygon in (square, holed, touching):
            # With a progress callback (QGIS passes one) some methods run in steps.
            for progress in (None, quiet):
                try:
                    geotri.polygon.triangulate(polygon, method, progress=progress)
                except geotri.InputError:      # a method that takes no holes
                    pass
    for objective in geotri.polygon.OBJECTIVES:
        geotri.polygon.triangulate(square, "optimal", objective=objective)
    for bad in (shapely.Polygon([(0, 0), (2, 2), (2, 0), (0, 2)]),           # bow-tie
                shapely.Polygon(_square() * 4, [[(1, 1), (5, 1), (5, 2)]])):  # hole crossing out
        try:
            geotri.polygon.triangulate(bad, "monotone")
        except geotri.InputError:
            pass


def _polygon_tools(geotri):
    poly = geotri.polygon
    square = [(0, 0), (4, 0), (4, 1), (0, 1)]
    poly.count_triangulations(square)
    poly.dual_tree([[0, 1, 2], [0, 2, 3], [0, 3, 4]])
    poly.quality(square, [[0, 1, 3], [1, 2, 3]])
    poly.improve(square, [[0, 1, 3], [1, 2, 3]])
    poly.flip([(0, 0), (1, 0), (1, 1), (0, 1)], [[0, 1, 2], [0, 2, 3]], (0, 2))
    poly.pseudo_triangulate([(0, 0), (3, 2), (0, 4), (1, 2)])
    points = np.random.default_rng(1).random((12, 2))
    poly.greedy_points(points)
    poly.generations(points)


def _square():
    return np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])


def _square_xyz():
    return np.column_stack([_square() * 4, np.arange(4.0)])


_STEPS = (_predicates, _delaunay, _constrained, _refinement, _tin, _tin_products,
          _polygon_methods, _polygon_tools)


def main():
    def say(fraction, message):
        print(f"  [{fraction:4.0%}] {message}", flush=True)
    warmup(say)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""The ``geotri`` command.

Each subcommand is a pair of small functions: ``_add_<name>(subparsers)``
declares its arguments and ``_run_<name>(args)`` does the work and returns
the exit code.  A new subcommand (tin, triangulate, contours, raster) is one
more pair plus one line in ``SUBCOMMANDS``.

Exit codes: 0 success; 2 bad arguments, bad input or a system that
refuses (disk full, no permission, a locked file), with one ``geotri:
error:`` line on stderr and never a traceback (an argument error adds one
usage line before it); 1 an unexpected internal error (a bug: a short
message asking for a report; ``GEOTRI_DEBUG=1`` shows the traceback); 130
interrupted.  On any exit but 0 no output is written or replaced: a run's
outputs are committed together at its end (``geotri.io.output_set``).

Only the parser is built at import: numpy, the kernels and the GDAL
bindings are imported by the run functions, so ``geotri --help`` is quick.
"""
from __future__ import annotations

import argparse
import contextlib
import importlib.util
import math
import os
import sys
import time
import traceback
import warnings

import geotri
from geotri._memory import without_huge_page_advice
from geotri._options import CROSSING_RULES, METHODS
from geotri.errors import DegenerateInputError, GeotriError, GeotriWarning, InputError

EXIT_OK = 0
EXIT_INTERNAL = 1
EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130

_EPILOG = """\
examples:
  geotri tin sample_data/rhine_basin/elevation_points.gpkg \\
      --breaklines sample_data/rhine_basin/rivers.gpkg \\
      --boundary 'sample_data/rhine_basin/boundary.gpkg|layername=basin_outline' \\
      -o out/tin.gpkg --mesh out/tin.2dm --raster out/dem.tif --cell-size 1000
  geotri contours points.gpkg --interval 10 -o contours.gpkg
  geotri raster points.gpkg --cell-size 5 -o dem.tif
  geotri triangulate sample_data/helsinki/areas.gpkg sample_data/helsinki/roads.gpkg -o cdt.gpkg
  geotri info sample_data/rhine_basin/boundary.gpkg
  geotri delaunay sample_data/rhine_basin/elevation_points.gpkg -o out/mesh.gpkg --png out/mesh.png
  geotri delaunay survey.shp -o mesh.fgb --z-field height --working-crs EPSG:25832
  geotri delaunay local.geojson -o mesh.gpkg --crs EPSG:31467   (input without a CRS)
  geotri raster sample_data/autzen/autzen_trim.laz --classes 2 --cell-size 3 -o dem.tif
  geotri info sample_data/autzen/autzen_trim.laz

Layers: PATH, or PATH|layername=NAME|zfield=FIELD (QGIS style).
Point clouds: a .las or .laz path (LAS 1.0-1.4, LAZ, COPC) wherever points are
read, filtered with --classes (e.g. 2 = ground) and --returns.
Output formats follow the extension: .gpkg, .shp, .geojson, .fgb, .parquet
(GeoParquet 1.1, written by pyarrow); rasters are tiled, compressed GeoTIFFs
with overviews (--cog: Cloud Optimized).
Run 'geotri COMMAND --help' for the options of one command.
"""

_DELAUNAY_EPILOG = """\
Geographic inputs (degrees) are reprojected to the UTM zone of their centre
unless --working-crs names another projected CRS; the output is written in
that CRS.  Each triangle carries id, area, min_angle (degrees) and v0, v1, v2
(the input row of each vertex).  Points at one place with different z (a
LAS file's multiple returns) become one vertex with the first one's z (in
file order), and the command warns.

examples:
  geotri delaunay sample_data/rhine_basin/elevation_points.gpkg -o out/mesh.gpkg
  geotri delaunay points.gpkg --layer spots --z-field elev -o mesh.shp --png mesh.png
  geotri delaunay local.geojson --crs EPSG:31467 -o mesh.fgb --overwrite
  geotri delaunay cloud.laz --classes 2 --returns last -o ground.gpkg
"""


def main(argv=None):
    """Run the ``geotri`` command line; return its exit code.

    Parameters
    ----------
    argv : list of str, optional
        Arguments without the program name; ``sys.argv[1:]`` by default.

    Returns
    -------
    int
        0 on success, 2 on bad input or arguments, 1 on an internal error.

    Examples
    --------
    >>> main(["info", "sample_data/rhine_basin/boundary.gpkg"])  # doctest: +SKIP
    0
    """
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        if not hasattr(args, "run"):
            parser.error("name a command: " + ", ".join(_command_names(parser)))
    except SystemExit as exc:  # argparse has printed help, or our short error
        return exc.code if isinstance(exc.code, int) else EXIT_BAD_INPUT
    without_huge_page_advice()
    return _run_reporting_errors(args)


class _Parser(argparse.ArgumentParser):
    """argparse with short errors: one usage line, then one ``geotri: error:`` line."""

    def error(self, message):
        self.exit(EXIT_BAD_INPUT, f"{self._one_line_usage()}\ngeotri: error: {message}\n")

    def _one_line_usage(self):
        words = [self.prog]
        for action in self._actions:
            if action.nargs == argparse.PARSER:
                words.append("COMMAND")
            elif not action.option_strings:
                words.append(action.metavar or action.dest)
            elif action.required:
                words.append(f"{action.option_strings[0]} {action.metavar or action.dest}")
        return f"usage: {' '.join(words)} [options]  ('{self.prog} --help' for more)"


def _command_names(parser):
    for action in parser._actions:
        if action.nargs == argparse.PARSER:
            return list(action.choices)
    return []


def build_parser():
    """The argument parser with every subcommand registered.

    Building it imports nothing heavy (no numpy, numba or GDAL).
    """
    parser = _Parser(
        prog="geotri",
        description="Exact, fast triangulation of geospatial layers.",
        epilog=_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version",
                        version=f"geotri {_version()}")
    subparsers = parser.add_subparsers(title="commands", metavar="COMMAND")
    for add_subcommand in SUBCOMMANDS:
        add_subcommand(subparsers)
    return parser


def _run_reporting_errors(args):
    with warnings.catch_warnings():
        warnings.simplefilter("default")
        warnings.showwarning = _show_warning
        try:
            return args.run(args)
        except GeotriError as exc:
            _say(f"error: {exc}")
            return EXIT_BAD_INPUT
        except OSError as exc:  # the system refused: disk, permissions, a device
            _say(f"error: {_os_error_text(exc)}")
            return EXIT_BAD_INPUT
        except KeyboardInterrupt:
            _say("interrupted")
            return EXIT_INTERRUPTED
        except Exception as exc:  # a bug: say so briefly, never dump on users
            if os.environ.get("GEOTRI_DEBUG"):
                traceback.print_exc()
            _say(f"internal error: {type(exc).__name__}: {_first_line(exc)}")
            _say("this is a bug in geotri; please report it with the command "
                 "line and, if you can, the input (GEOTRI_DEBUG=1 shows the "
                 "traceback)")
            return EXIT_INTERNAL


# --- delaunay ---------------------------------------------------------------

def _add_delaunay(subparsers):
    parser = subparsers.add_parser(
        "delaunay", help="Delaunay triangulation of a point layer",
        description="Delaunay triangulation of the points of one layer, "
                    "written as triangle polygons.",
        epilog=_DELAUNAY_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("input", metavar="INPUT",
                        help="vector file with points, or a .las/.laz point cloud")
    parser.add_argument("-o", "--output", required=True, metavar="OUTPUT",
                        help="output file (.gpkg, .shp, .geojson, .fgb, .parquet)")
    _add_layer_options(parser)
    _add_crs_options(parser)
    parser.add_argument("--png", metavar="PICTURE",
                        help="also save a picture of the mesh (.png)")
    parser.add_argument("--overwrite", action="store_true",
                        help="replace existing outputs")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(run=_run_delaunay)


def _run_delaunay(args):
    from geotri.io import as_crs, project_layer, read_points

    started = time.perf_counter()
    assumed, working = as_crs(args.crs, "--crs"), as_crs(args.working_crs, "--working-crs")
    output_crs = as_crs(args.output_crs, "--output-crs")
    outputs = [("vector", args.output)] + ([("png", args.png)] if args.png else [])
    with _run_outputs(outputs, [args.input], args.overwrite):
        layer = project_layer(read_points(args.input, args.layer, args.z_field,
                                          **_cloud_filter(args), progress=_bar(args)),
                              working=working, assume_crs=assumed)
        tri = geotri.delaunay(_points_with_z(layer), progress=_bar(args))
        _require_triangles(tri, args.input)
        _write_outputs(args, tri, layer.crs, output_crs, title=f"Delaunay of {layer.name}")
    print(f"geotri delaunay: {len(tri.points):,} vertices, "
          f"{len(tri.triangles):,} triangles in {_crs_label(layer.crs)}"
          f"{_written_in(output_crs)} -> "
          f"{args.output}{_png_note(args)} ({time.perf_counter() - started:.1f} s)")
    return EXIT_OK


def _require_triangles(tri, input_path):
    # The library returns an empty triangulation (with a warning) for
    # collinear input; as a command's result an empty file only hides that.
    if len(tri.triangles) == 0:
        raise DegenerateInputError(f"{input_path}: no triangles to write (fewer "
                                   "than 3 distinct points, or all collinear)")


def _points_with_z(layer):
    import numpy as np

    if layer.z is None:
        return layer.xy
    return np.column_stack([layer.xy, layer.z])


# --- info -------------------------------------------------------------------

def _add_info(subparsers):
    parser = subparsers.add_parser(
        "info", help="list the layers of a vector file, or describe a point cloud",
        description="List each layer of a vector file: geometry type, "
                    "feature count, CRS and fields.  For a LAS/LAZ point cloud: "
                    "version, point format, point count, bounds, CRS and the "
                    "points of each class.",
        epilog="examples:\n  geotri info sample_data/rhine_basin/boundary.gpkg\n"
               "  geotri info sample_data/autzen/autzen_trim.laz",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("input", metavar="INPUT", help="vector file, or .las/.laz file")
    parser.set_defaults(run=_run_info)


# The ASPRS standard classes (LAS 1.4, codes 0-18), named in 'geotri info'.
_LAS_CLASSES = ("created, never classified", "unclassified", "ground", "low vegetation",
                "medium vegetation", "high vegetation", "building", "low point (noise)",
                "model key-point", "water", "rail", "road surface", "overlap",
                "wire guard", "wire conductor", "transmission tower", "wire connector",
                "bridge deck", "high noise")


def _run_info(args):
    from geotri.io.las import is_las_path

    if is_las_path(args.input):
        return _run_las_info(args)
    from geotri.io import layer_info

    infos = layer_info(args.input)
    driver = infos[0].driver if infos else "?"
    print(f"{args.input} ({driver}, {len(infos)} layer{'s' if len(infos) != 1 else ''})")
    width = max((len(info.name) for info in infos), default=0)
    for info in infos:
        noun = "feature" if info.count == 1 else "features"
        print(f"  {info.name:<{width}}  {info.geometry:<15} "
              f"{info.count:>9,} {noun:<8}  {_crs_label(info.crs)}")
        fields = ", ".join(f"{k} ({v})" for k, v in info.fields.items())
        print(f"  {'':<{width}}  fields: {fields or 'none'}")
    return EXIT_OK


def _run_las_info(args):
    from geotri.io.las import las_info

    info = las_info(args.input)
    kind = "LAZ" if info.compressed else "LAS"
    print(f"{args.input} ({kind} {info.version}, point format {info.point_format})")
    print(f"  points  {info.count:,}" + (f" ({info.withheld:,} withheld: left out when read)"
                                         if info.withheld else ""))
    if info.bounds is not None:
        xmin, ymin, zmin, xmax, ymax, zmax = info.bounds
        print(f"  bounds  x {xmin:.3f} .. {xmax:.3f}, y {ymin:.3f} .. {ymax:.3f}, "
              f"z {zmin:.3f} .. {zmax:.3f}")
    print(f"  CRS     {_crs_label(info.crs)}")
    print("  classes" + ("  none" if not info.classes else ""))
    for code, count in info.classes.items():
        name = _LAS_CLASSES[code] if code < len(_LAS_CLASSES) else "user defined"
        print(f"    {code:>3}  {name:<26} {count:>12,}")
    return EXIT_OK


# --- tin, contours, raster ---------------------------------------------------

_TIN_EPILOG = """\
Breakline layers with z (3D lines, or |zfield=) are hard: the TIN follows
their z.  Lines without z are soft: their shape becomes edges, their z comes
from the surface.  Where a hard breakline meets another z (a crossing line,
an overlapping one, a point on it) --crossing-z picks the z, where points
alone coincide --merge-z does, and the command reports each place whose z
differ (a bridge over a river).  Geographic
inputs are reprojected to the UTM zone of the points (or --working-crs);
a layer without a CRS needs --crs.  POINTS may be a .las/.laz point cloud,
filtered with --classes and --returns as it is read; its points of one
place with different z (multiple returns) take the z --merge-z picks.

--replace polygons (lakes, building pads) make the TIN flat at their z inside
(their ring a hard breakline at it); --tag polygons give the triangles inside
them their field's value (the triangles' 'tag').

The TIN output has the layers 'triangles' (area, slope, aspect, min_angle,
region, and tag with --tag) and 'nodes' (kind, source layer and feature id); --edges adds
'edges' (every edge once, with a breakline flag), the largest layer by far.
--output-crs writes every output in another CRS (e.g. EPSG:4326 for a web
map): coordinates are transformed, z and the attributes are not (area is in
working-CRS units squared, aspect from its grid north).  A raster is then
laid out in the output CRS and --cell-size is in its units (degrees for
EPSG:4326); each cell is interpolated from the TIN, not warped.

examples:
  geotri tin points.gpkg --breaklines 'lines.gpkg|layername=roads' -o tin.gpkg
  geotri tin points.gpkg --breaklines rivers.gpkg -o tin.gpkg --edges \\
      --output-crs EPSG:4326 --raster dem.tif --cell-size 0.001
  geotri tin survey.shp --z-field height --breaklines 'contours.shp|zfield=elev' \\
      --boundary site.gpkg --holes ponds.gpkg -o tin.gpkg --mesh tin.2dm
  geotri tin points.gpkg --replace 'lakes.gpkg|zfield=level' \\
      --tag 'landuse.gpkg|field=class' -o tin.gpkg
  geotri tin points.gpkg -o tin.gpkg --raster dem.tif --cell-size 10 \\
      --contours contours.gpkg --interval 5 --png tin.png --overwrite
  geotri tin sample_data/autzen/autzen_trim.laz --classes 2 -o tin.gpkg \\
      --raster dem.tif --cell-size 3
  geotri tin 'tiles/*.laz' --classes 2 --workers 2 --tile-size 1000 -o tin_parts/ \\
      --raster dem.vrt --cell-size 1 --contours contours.gpkg --interval 1
  geotri tin 'tiles/*.laz' --classes 2 --worker-memory 2GB --scheduler tcp://host:8786 \
      -o tin_parts/
"""


def _add_tin_inputs(parser):
    parser.add_argument("input", metavar="POINTS",
                        help="elevation points (PATH or PATH|layername=L|zfield=F), or a "
                             ".las/.laz point cloud")
    _add_layer_options(parser)
    parser.add_argument("--breaklines", action="append", default=[], metavar="LAYER",
                        help="breakline layer (repeatable); without z it is soft")
    parser.add_argument("--soft-breaklines", action="append", default=[], metavar="LAYER",
                        help="soft breakline layer (repeatable): shape kept, z from the surface")
    parser.add_argument("--boundary", metavar="LAYER", help="polygon layer clipping the TIN")
    parser.add_argument("--holes", action="append", default=[], metavar="LAYER",
                        help="polygon layer of areas to leave out (repeatable)")
    parser.add_argument("--replace", action="append", default=[], metavar="LAYER",
                        help="polygon layer made flat at its z (repeatable; lakes, building "
                             "pads): 'PATH|zfield=F', 'PATH|z=VALUE' or PolygonZ at one z; "
                             "points inside are dropped, hard breaklines cut at the ring, "
                             "the later polygon wins where they overlap")
    parser.add_argument("--replace-edges", choices=("hard", "soft"), default="hard",
                        help="the replace rings' edges: hard (default; cubic is only C0 "
                             "across them) or soft")
    parser.add_argument("--tag", action="append", default=[], metavar="LAYER",
                        help="polygon layer whose value the triangles inside take: "
                             "'PATH|field=F' (repeatable; the later polygon wins where they "
                             "overlap); the triangles layer gets a 'tag' field, null outside")
    parser.add_argument("--tag-edges", choices=("soft", "hard", "none"), default="soft",
                        help="the tag rings as soft breakline edges (default: every triangle "
                             "in one polygon, the surface unchanged), as hard edges, or "
                             "not inserted (tagged by centroid)")
    _add_crs_options(parser)
    parser.add_argument("--crossing-z", choices=CROSSING_RULES, default="min",
                        help="z where a hard breakline meets another z: a crossing or "
                        "overlapping line, a point on it (default: min)")
    parser.add_argument("--merge-z", choices=CROSSING_RULES, default="mean",
                        help="z where points alone coincide or merge (default: mean)")
    parser.add_argument("--z-tolerance", type=_non_negative, default=0.0, metavar="DZ",
                        help="z differences up to this are not reported")
    parser.add_argument("--tolerance", type=_non_negative, default=0.0, metavar="D",
                        help="merge vertices closer than this (CRS units)")
    parser.add_argument("--max-edge", type=_positive, metavar="L",
                        help="peel hull triangles with a boundary edge longer than this")
    _add_refine_options(parser)
    parser.add_argument("--overwrite", action="store_true", help="replace existing outputs")
    parser.add_argument("--quiet", action="store_true", help="no progress messages")


def _add_tin(subparsers):
    parser = subparsers.add_parser(
        "tin", help="TIN from elevation points and breaklines",
        description="Build a TIN from elevation points, breaklines, a boundary and "
                    "holes; write its triangles, edges and nodes, and optionally a "
                    ".2dm mesh, a GeoTIFF, contours and a picture.",
        epilog=_TIN_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    _add_tin_inputs(parser)
    parser.add_argument("-o", "--output", required=True, metavar="OUTPUT",
                        help="TIN layers triangles and nodes (.gpkg: one file; "
                             ".shp/.geojson/.fgb/.parquet: one per layer, "
                             "OUTPUT_triangles.EXT, ...)")
    parser.add_argument("--edges", action="store_true",
                        help="also write the edges layer (every edge once, with its "
                             "breakline flag; about 3 per vertex, so the largest layer)")
    parser.add_argument("--mesh", metavar="MESH", help="also write a .2dm mesh")
    parser.add_argument("--raster", metavar="TIF",
                        help="also write a GeoTIFF (needs --cell-size; with --tile-size: a .vrt "
                             "of GeoTIFF tiles)")
    parser.add_argument("--cell-size", type=_positive, metavar="C", help="raster cell size")
    _add_method_option(parser)
    _add_cog_option(parser)
    parser.add_argument("--contours", metavar="FILE", help="also write contours (needs --interval)")
    parser.add_argument("--interval", type=_positive, metavar="DZ", help="contour interval")
    parser.add_argument("--png", metavar="PICTURE", help="also save a picture (.png)")
    _add_tiled_options(parser)
    parser.set_defaults(run=_run_tin)


def _add_contours(subparsers):
    parser = subparsers.add_parser(
        "contours", help="contour lines of a TIN",
        description="Build a TIN (same inputs as 'geotri tin') and write its contour "
                    "lines (LineStringZ with a 'level' field).",
        epilog="example:\n  geotri contours points.gpkg --breaklines rivers.gpkg "
               "--interval 10 -o contours.gpkg",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    _add_tin_inputs(parser)
    parser.add_argument("-o", "--output", required=True, metavar="OUTPUT")
    group = parser.add_mutually_exclusive_group(required=True)
    group.add_argument("--interval", type=_positive, metavar="DZ")
    group.add_argument("--levels", type=_finite, nargs="+", metavar="Z")
    parser.set_defaults(run=_run_contours)


def _add_raster(subparsers):
    parser = subparsers.add_parser(
        "raster", help="elevation GeoTIFF from a TIN",
        description="Build a TIN (same inputs as 'geotri tin') and write it as an "
                    "elevation GeoTIFF (NaN outside the TIN).",
        epilog="example:\n  geotri raster points.gpkg --cell-size 25 -o dem.tif",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    _add_tin_inputs(parser)
    parser.add_argument("-o", "--output", required=True, metavar="TIF")
    parser.add_argument("--cell-size", type=_positive, required=True, metavar="C")
    _add_method_option(parser)
    _add_cog_option(parser)
    parser.set_defaults(run=_run_raster)


def _add_method_option(parser):
    parser.add_argument("--method", choices=METHODS, metavar="M",
                        help="raster interpolation: linear (default; the triangles' planes), "
                             "natural (Sibson's natural neighbours) or cubic (Clough-Tocher); "
                             "all keep the hard breaklines' z and take nothing from across them")


def _add_cog_option(parser):
    parser.add_argument("--cog", action="store_true",
                        help="write the raster as a Cloud Optimized GeoTIFF (the same 512 x "
                             "512 DEFLATE tiles and overviews, laid out for reading over HTTP)")


def _tin_outputs(args):
    """(kind, path) of every output a TIN command will write."""
    if args.run is _run_contours:
        return [("vector", args.output)]
    if args.run is _run_raster:
        return [("raster", args.output)]
    from geotri.io import tin_layer_paths

    if args.raster and args.cell_size is None:
        raise InputError("--raster needs --cell-size")
    if args.contours and args.interval is None:
        raise InputError("--contours needs --interval")
    if args.cog and not args.raster:
        raise InputError("--cog needs --raster")
    outputs = [("vector", p) for p in tin_layer_paths(args.output, _tin_layers(args))]
    return outputs + [(kind, path) for kind, path in (("mesh", args.mesh), ("raster", args.raster),
                                                      ("vector", args.contours),
                                                      ("png", args.png)) if path]


def _tin_inputs(args):
    return [args.input, *args.breaklines, *args.soft_breaklines, *args.holes,
            *args.replace, *args.tag] + ([args.boundary] if args.boundary else [])


def _build_tin(args):
    from geotri.io import (build_tin_from_inputs, check_raster_size, parse_layer_spec,
                           read_tin_inputs)

    spec = parse_layer_spec(args.input, args.z_field)
    if args.layer:
        spec = type(spec)(spec.path, args.layer, spec.z_field)
    inputs = read_tin_inputs(spec, **_cloud_filter(args), progress=_bar(args),
                             breaklines=args.breaklines,
                             soft_breaklines=args.soft_breaklines, boundary=args.boundary,
                             holes=args.holes, replace=args.replace, tag=args.tag,
                             assume_crs=args.crs, working_crs=args.working_crs)
    if args.run is _run_raster or getattr(args, "raster", None):
        # A raster too big for the disk is refused now, not after the TIN is built.
        check_raster_size(inputs, args.cell_size, args.output_crs, path=_raster_path(args),
                          cog=args.cog)
    return build_tin_from_inputs(
        inputs, crossing_z=args.crossing_z, merge_z=args.merge_z,
        z_tolerance=args.z_tolerance, tolerance=args.tolerance, max_edge=args.max_edge,
        min_angle=args.min_angle, max_area=args.max_area, max_steiner=args.max_steiner,
        replace_edges=args.replace_edges, tag_edges=args.tag_edges, progress=_bar(args))


# How each kind of z conflict is named in the note (geotri.tin.Crossing.kind).
_CONFLICT_WORDS = {
    "crossing_z": {"crossing": "breakline crossing(s)",
                   "on breakline": "vertex(es) lying on a breakline",
                   "duplicate": "breakline vertex(es) at a point or another line's vertex",
                   "merged": "breakline vertex(es) merged with a point or another line"},
    "merge_z": {"duplicate": "duplicate point(s)", "merged": "merged point(s)"},
}


def _report_conflicts(tin):
    for rule, items in (("crossing_z", tin.crossings), ("merge_z", tin.merges)):
        if not items:
            continue
        what = ", ".join(f"{n} {_CONFLICT_WORDS[rule].get(kind, kind)}"
                         for kind, n in items.kind_counts().items())
        _say(f"note: {what} with different z (z chosen by {rule.replace('_', '-')}); first: "
             + "; ".join(f"({c.x:.2f}, {c.y:.2f}) z {list(c.z_values)} -> {c.z:g}"
                         for c in items[:3]))


def _raster_path(args):
    return args.output if args.run is _run_raster else args.raster


def _write_raster_of(tin, path, args, output_crs):
    """The GeoTIFF of a TIN command, sampled and written tile by tile."""
    from geotri.io import raster_plan_in_crs, write_raster

    plan = raster_plan_in_crs(tin, args.cell_size, output_crs, method=args.method or "linear")
    write_raster(path, plan, overwrite=args.overwrite, cog=args.cog,
                 progress=_bar(args))
    return plan


def _tin_from_args(args):
    """What every TIN command does first: build the TIN, report conflicts.

    Returns ``(tin, output CRS or None)``.
    """
    from geotri.io import as_crs

    output_crs = as_crs(args.output_crs, "--output-crs")
    tin = _build_tin(args)
    _report_conflicts(tin)
    return tin, output_crs


def _run_tin(args):
    from geotri import _progress
    from geotri._parallel import together
    from geotri.io import plot_mesh, write_2dm, write_contours, write_tin

    if args.method is not None and not args.raster:
        raise InputError("--method needs --raster")
    if any(v is not None for v in (args.tile_size, args.workers, args.worker_memory,
                                   args.scheduler)):
        return _run_tiled_tin(args)
    started = time.perf_counter()
    with _run_outputs(_tin_outputs(args), _tin_inputs(args), args.overwrite):
        tin, output_crs = _tin_from_args(args)
        # The layers and the mesh are written at the same time, one core each.
        layers_bar, mesh_bar = _progress.together(_bar(args), [1, 1 if args.mesh else 0],
                                                  "writing")
        mesh = (lambda: write_2dm(args.mesh, tin, overwrite=args.overwrite,
                                  output_crs=output_crs, progress=mesh_bar)) \
            if args.mesh else (lambda: None)
        written, mesh_path = together([
            lambda: write_tin(args.output, tin, overwrite=args.overwrite,
                              layers=_tin_layers(args), output_crs=output_crs,
                              progress=layers_bar), mesh])
        if args.mesh:
            written.append(mesh_path)
        if args.raster:
            _write_raster_of(tin, args.raster, args, output_crs)
            written.append(args.raster)
        if args.contours:
            written.append(write_contours(args.contours, tin.contours(interval=args.interval),
                                          tin.crs, overwrite=args.overwrite,
                                          output_crs=output_crs))
        if args.png:
            written.append(plot_mesh(tin, args.png, title="TIN", overwrite=args.overwrite))
    print(f"geotri tin: {len(tin.points):,} vertices, {len(tin):,} triangles, "
          f"{int((tin.edge_kind >= 0).sum() // 2):,} constrained edges in "
          f"{_crs_label(tin.crs)}{_written_in(output_crs)} -> {', '.join(written)} "
          f"({time.perf_counter() - started:.1f} s)")
    return EXIT_OK


# --- tin on Dask, tile by tile (geotri.tiled) ----------------------------------

def _add_tiled_options(parser):
    parser.add_argument("--tile-size", type=_positive, metavar="T",
                        help="build the TIN tile by tile on Dask (tiles of T x T CRS units; "
                             "1000 with --workers alone): POINTS may be a pattern of files "
                             "('tiles/*.laz'), OUTPUT is a GeoParquet dataset folder with one "
                             "file per tile; the triangles are those of a single run "
                             "(--breaklines and --soft-breaklines too); --raster "
                             "is then a VRT (dem.vrt) of one GeoTIFF per tile (in dem_tiles/), "
                             "the single run's DEM cell for cell; --contours are joined across "
                             "the tiles into the single run's lines")
    parser.add_argument("--workers", type=_count, metavar="N",
                        help="Dask workers of the local cluster (default: one per core)")
    parser.add_argument("--worker-memory", metavar="SIZE",
                        help="instead of --tile-size: the largest tiles whose tasks stay "
                             "within SIZE per worker (2GB), from the files' point density")
    parser.add_argument("--scheduler", metavar="ADDRESS",
                        help="run the tiles on this Dask cluster (tcp://host:8786) instead "
                             "of a local one; its workers must reach the input files")


# Options of the single run that the tiled TIN does not take yet.
_NOT_TILED = ("boundary", "holes", "replace", "tag", "layer", "z_field", "crs",
              "working_crs", "output_crs", "max_edge", "min_angle", "max_area", "max_steiner",
              "mesh", "png", "edges", "cog")


def _run_tiled_tin(args):
    import glob

    from geotri import tiled

    started = time.perf_counter()
    for name in _NOT_TILED:
        if getattr(args, name, None) not in (None, False, []):
            raise InputError(f"--{name.replace('_', '-')} is not available with "
                             "--tile-size/--workers yet")
    if args.tolerance:
        raise InputError("--tolerance is not available with --tile-size/--workers yet")
    if args.method not in (None, "linear"):
        raise InputError(f"--method {args.method} is not available with --tile-size/--workers "
                         "yet (the tiled DEM is linear)")
    if args.raster and args.cell_size is None:
        raise InputError("--raster needs --cell-size")
    if args.contours and args.interval is None:
        raise InputError("--contours needs --interval")
    if args.tile_size is not None and args.worker_memory is not None:
        raise InputError("give --tile-size or --worker-memory, not both")
    if args.scheduler is not None and args.workers is not None:
        raise InputError("--workers is for the local cluster; the --scheduler's cluster "
                         "has its own")
    paths = sorted(glob.glob(args.input)) or [args.input]
    hard, soft = _tiled_breaklines(args, paths)
    tile_size = args.tile_size or 1000.0
    if args.worker_memory is not None:
        tile_size = tiled.tile_size_for_memory(paths, args.worker_memory, **_cloud_filter(args))
        if not args.quiet:
            _say(f"note: tiles of {tile_size:g} CRS units, for --worker-memory "
                 f"{args.worker_memory}")
    bar = _bar(args)
    with _scheduler_client(args.scheduler) as client:
        job = tiled.build_tin(
            paths, tile_size=tile_size, output=args.output.rstrip("/") or args.output,
            client=client, workers=args.workers, merge_z=args.merge_z,
            overwrite=args.overwrite,
            progress=bar, on_dashboard=None if args.quiet else
            (lambda link: _say(f"note: Dask dashboard at {link}")),
            breaklines=hard, soft_breaklines=soft, crossing_z=args.crossing_z,
            z_tolerance=args.z_tolerance,
            raster=args.raster, cell_size=args.cell_size if args.raster else None,
            contours=args.contours, interval=args.interval if args.contours else None,
            **_cloud_filter(args))
    written = ", ".join(p for p in (job.path, job.raster, job.contours) if p)
    print(f"geotri tin: {job.triangles:,} triangles from {len(paths)} file(s) in "
          f"{len(job.tiles)} tiles ({job.retries} grown windows) in {_crs_label(job.crs)} -> "
          f"{written} ({time.perf_counter() - started:.1f} s)")
    return EXIT_OK


@contextlib.contextmanager
def _scheduler_client(address):
    """A client of the Dask scheduler at `address` (None: no client, a local
    cluster is started by the job)."""
    if address is None:
        yield None
        return
    from dask.distributed import Client

    try:
        client = Client(address, timeout="10s")
    except (OSError, TimeoutError, ValueError) as exc:
        raise InputError(f"--scheduler {address}: cannot connect ({exc})") from None
    with client:
        yield client


def _tiled_breaklines(args, paths):
    """The breakline layers, read here (they are small) in the points' CRS."""
    if not (args.breaklines or args.soft_breaklines):
        return [], []
    from geotri import tiled
    from geotri.io.tin import read_breaklines

    _, crs, _, _ = tiled._scan_files(paths, args.classes, args.returns)
    if crs is None:
        raise InputError(f"{paths[0]}: the points have no CRS; --breaklines with "
                         "--tile-size/--workers need one to read the lines in")
    return read_breaklines(args.breaklines, args.soft_breaklines, crs)


def _tin_layers(args):
    return ("triangles", "edges", "nodes") if args.edges else ("triangles", "nodes")


def _run_contours(args):
    import numpy as np

    from geotri.io import write_contours

    started = time.perf_counter()
    with _run_outputs(_tin_outputs(args), _tin_inputs(args), args.overwrite):
        tin, output_crs = _tin_from_args(args)
        lines = tin.contours(interval=args.interval, levels=args.levels)
        write_contours(args.output, lines, tin.crs, overwrite=args.overwrite,
                       output_crs=output_crs)
    print(f"geotri contours: {len(lines.lines):,} lines at {len(np.unique(lines.levels))} "
          f"levels -> {args.output} ({time.perf_counter() - started:.1f} s)")
    return EXIT_OK


def _run_raster(args):
    started = time.perf_counter()
    with _run_outputs(_tin_outputs(args), _tin_inputs(args), args.overwrite):
        tin, output_crs = _tin_from_args(args)
        grid = _write_raster_of(tin, args.output, args, output_crs)
    rows, cols = grid.shape
    print(f"geotri raster: {cols} x {rows} cells of {args.cell_size:g} in "
          f"{_crs_label(grid.crs)} -> {args.output} ({time.perf_counter() - started:.1f} s)")
    return EXIT_OK


def _bar(args):
    """The progress callback of one step of a command (None with --quiet)."""
    return None if args.quiet else _progress_bar()


def _progress_bar():
    """A progress callback drawing one line on a terminal (nothing otherwise)."""
    if not sys.stderr.isatty():
        return None

    def report(fraction, message=""):
        done = int(30 * min(max(fraction, 0.0), 1.0))
        sys.stderr.write(f"\r[{'#' * done}{'.' * (30 - done)}] {message[:40]:<40}")
        if fraction >= 1.0:
            sys.stderr.write("\n")
        sys.stderr.flush()

    return report


# --- triangulate ------------------------------------------------------------

def _add_triangulate(subparsers):
    parser = subparsers.add_parser(
        "triangulate", help="constrained triangulation of polygon and line layers",
        description="Constrained Delaunay triangulation of polygon and line layers: "
                    "polygon holes stay holes, crossing lines get a shared vertex.  With "
                    "polygons only their inside is kept.",
        epilog="examples:\n  geotri triangulate sample_data/helsinki/areas.gpkg "
               "sample_data/helsinki/roads.gpkg -o out/cdt.gpkg\n"
               "  geotri triangulate site.gpkg --min-angle 25 -o mesh.gpkg --png mesh.png",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("inputs", nargs="+", metavar="LAYER",
                        help="polygon or line layers (PATH or PATH|layername=L)")
    parser.add_argument("-o", "--output", required=True, metavar="OUTPUT")
    _add_crs_options(parser)
    _add_refine_options(parser)
    parser.add_argument("--png", metavar="PICTURE")
    parser.add_argument("--overwrite", action="store_true")
    parser.set_defaults(run=_run_triangulate)


def _run_triangulate(args):
    import numpy as np

    from geotri.io import (LINES, POLYGONS, as_crs, parse_layer_spec, project_features,
                           read_features, working_crs)

    started = time.perf_counter()
    assumed, output_crs = as_crs(args.crs, "--crs"), as_crs(args.output_crs, "--output-crs")
    outputs = [("vector", args.output)] + ([("png", args.png)] if args.png else [])
    with _run_outputs(outputs, args.inputs, args.overwrite):
        layers = []
        for source in args.inputs:
            spec = parse_layer_spec(source)
            layers.append(read_features(spec.path, spec.layer, None, LINES + POLYGONS,
                                        "inputs"))
        crs = as_crs(args.working_crs, "--working-crs")
        if crs is None:
            first = layers[0]
            import shapely
            crs = working_crs(first.crs if first.crs is not None else assumed,
                              shapely.get_coordinates(first.geometries),
                              name=f"{first.path}, layer '{first.name}'")
        moved = [project_features(layer, crs, assumed) for layer in layers]
        geoms = np.concatenate([layer.geometries for layer in moved])
        refine = {k: v for k, v in (("min_angle", args.min_angle), ("max_area", args.max_area),
                                    ("max_steiner", args.max_steiner)) if v is not None}
        tri = geotri.triangulate(geoms, **refine)
        _require_triangles(tri, args.inputs[0])
        _write_outputs(args, tri, crs, output_crs, title="constrained triangulation")
    print(f"geotri triangulate: {len(tri.points):,} vertices, {len(tri):,} triangles in "
          f"{_crs_label(crs)}{_written_in(output_crs)} -> {args.output}{_png_note(args)} "
          f"({time.perf_counter() - started:.1f} s)")
    return EXIT_OK


def _add_refine_options(parser):
    parser.add_argument("--min-angle", type=_positive, metavar="DEG",
                        help="refine: no triangle angle below DEG (up to about 33)")
    parser.add_argument("--max-area", type=_positive, metavar="A",
                        help="refine: no triangle area above A (working CRS units squared)")
    parser.add_argument("--max-steiner", type=_count, metavar="N",
                        help="refine: add at most N Steiner points (default: 20 per vertex "
                             "+ 10,000, plus 4 per --max-area in the domain's area, at most "
                             "what fits in half the available memory)")


def _add_qgis_install(subparsers):
    from . import qgis_install
    parser = subparsers.add_parser(
        "qgis-install", help="install the QGIS Processing plugin into a QGIS profile",
        description=qgis_install.__doc__.split("\n")[0])
    qgis_install.add_arguments(parser)
    parser.set_defaults(run=qgis_install.run)


def _surface_subcommands():
    from . import cli_surface      # drape, profile, surface-info, cut-fill

    return cli_surface.SUBCOMMANDS


SUBCOMMANDS = [_add_tin, _add_triangulate, _add_delaunay, _add_contours, _add_raster,
               *_surface_subcommands(), _add_info, _add_qgis_install]


# --- shared options and helpers ---------------------------------------------

def _add_layer_options(parser):
    parser.add_argument("--layer", metavar="L",
                        help="layer to read (needed when the file has several)")
    parser.add_argument("--z-field", metavar="F",
                        help="numeric field to use as z (default: PointZ geometry)")
    parser.add_argument("--classes", type=_class_list, metavar="C,C",
                        help="LAS/LAZ input: keep only these classes, e.g. 2 (ground) "
                             "or 2,9 (ground and water)")
    parser.add_argument("--returns", type=_return_choice, metavar="R",
                        help="LAS/LAZ input: keep only the first, last or single returns, "
                             "or these return numbers (e.g. 1,2)")


def _cloud_filter(args):
    """The point-cloud filter keywords of ``read_points`` that the user gave."""
    return {key: value for key, value in (("classes", args.classes),
                                          ("returns", args.returns)) if value is not None}


def _add_crs_options(parser):
    parser.add_argument("--crs", metavar="CRS",
                        help="CRS of an input that declares none, e.g. EPSG:25832")
    parser.add_argument("--working-crs", metavar="CRS",
                        help="projected CRS to triangulate in "
                             "(default: the input's, or its UTM zone if geographic)")
    parser.add_argument("--output-crs", metavar="CRS",
                        help="CRS to write the outputs in (default: the working CRS); "
                             "geometry is transformed, z is not, and attributes "
                             "(area, slope, aspect, min_angle) stay measured in the "
                             "working CRS; a raster is laid out in it, --cell-size "
                             "in its units; the PNG stays in the working CRS")


# --- outputs: checked before the work, committed together after it ------------

@contextlib.contextmanager
def _run_outputs(outputs, inputs, overwrite):
    """Check every output before the work; commit all files written in the block together.

    `outputs` is ``[(kind, path)]`` with kind "vector", "mesh", "raster",
    "png" or "csv"; `inputs` are the layer specs read (an output may not be one of
    them).  Folders made for the outputs are removed again if the run
    fails, like everything else it would have written.
    """
    from geotri.io import output_set

    _check_output_names(outputs, inputs)
    made = []
    try:
        for _, path in outputs:
            made += _make_folder_for(path)
        for kind, path in outputs:
            _check_output_place(kind, path, overwrite)
        with output_set():
            yield
    except BaseException:
        _remove_folders(made)
        raise


_SUFFIXES = {"mesh": (".2dm",), "raster": (".tif", ".tiff"), "png": (".png",),
             "csv": (".csv",)}


def _check_output_names(outputs, inputs):
    """Formats, duplicates and inputs: everything that needs no file system."""
    from geotri.io import driver_for, parse_layer_spec
    from geotri.io.tin import ANY_OPTIONS

    seen = set()
    for kind, path in outputs:
        if os.path.abspath(path) in seen:
            raise InputError(f"{path} is named as two outputs")
        seen.add(os.path.abspath(path))
        for source in inputs:
            _refuse_to_replace_input(parse_layer_spec(source, options=ANY_OPTIONS).path, path)
        suffix = _SUFFIXES.get(kind)
        if suffix is None:
            driver_for(path)
        elif not path.lower().endswith(suffix):
            what = "the picture must be a .png file" if kind == "png" else \
                f"a {kind} output must end in {' or '.join(suffix)}"
            raise InputError(f"{path}: {what}")
        if kind == "png" and importlib.util.find_spec("matplotlib") is None:
            raise GeotriError("--png needs matplotlib: pip install 'geotri[plot]'")


def _check_output_place(kind, path, overwrite):
    """The folder is writable and nothing is in the way (unless `overwrite`)."""
    from geotri.io import check_file_output, check_output

    if kind == "vector":
        check_output(path, overwrite)
    else:
        check_file_output(path, overwrite)


def _refuse_to_replace_input(input_path, output_path):
    if os.path.exists(output_path) and os.path.exists(input_path) \
            and os.path.samefile(input_path, output_path):
        raise InputError(f"{output_path} is the input file; write the result "
                         "to another file")


def _write_outputs(args, tri, crs, output_crs, title):
    from geotri.io import plot_mesh, write_triangles

    write_triangles(args.output, tri, crs, overwrite=args.overwrite, output_crs=output_crs)
    if args.png:
        plot_mesh(tri, args.png, title=title, overwrite=args.overwrite)


def _folder_of(path):
    return os.path.dirname(os.path.abspath(path))


def _make_folder_for(path):
    """Make the folder of `path` and its missing parents; return those made, deepest first."""
    missing = []
    folder = _folder_of(path)
    while not os.path.exists(folder):
        missing.append(folder)
        folder = os.path.dirname(folder)
    try:
        for folder in reversed(missing):
            os.mkdir(folder)
    except OSError as exc:
        _remove_folders(missing)
        raise GeotriError(f"cannot create folder {folder}: {_os_error_text(exc)}") from exc
    return missing


def _remove_folders(folders):
    """Remove the folders a failed run made (deepest first), if they are empty."""
    for folder in folders:
        with contextlib.suppress(OSError):
            os.rmdir(folder)


# --- argument types: every number is checked before any work -------------------

def _finite(text):
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def _positive(text):
    value = _finite(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"expected a number above 0, got {text!r}")
    return value


def _non_negative(text):
    value = _finite(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected 0 or more, got {text!r}")
    return value


def _whole_numbers(text, low, high, what):
    values = []
    for word in text.split(","):
        try:
            value = int(word.strip())
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what} separated by commas, "
                                             f"got {text!r}") from None
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"{what} go from {low} to {high}, got {value}")
        values.append(value)
    return tuple(values)


def _class_list(text):
    return _whole_numbers(text, 0, 255, "class codes")


def _return_choice(text):
    from geotri.io.las import RETURN_CHOICES

    if text in RETURN_CHOICES:
        return text
    if not text[:1].isdigit():
        raise argparse.ArgumentTypeError(f"expected {', '.join(RETURN_CHOICES)} or return "
                                         f"numbers such as 1,2, got {text!r}")
    return _whole_numbers(text, 1, 15, "return numbers")


def _count(text):
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected 0 or more, got {text!r}")
    return value


def _written_in(output_crs):
    return "" if output_crs is None else f", written in {_crs_label(output_crs)}"


def _png_note(args):
    return f" and {args.png}" if args.png else ""


def _crs_label(crs):
    if crs is None:
        return "no CRS"
    authority = crs.to_authority(min_confidence=100)
    if authority:
        return f"{':'.join(authority)} ({crs.name})"
    return crs.name


def _show_warning(message, category, filename, lineno, file=None, line=None):
    if issubclass(category, GeotriWarning):
        _say(f"warning: {message}")
    elif issubclass(category, RuntimeWarning):
        # numpy's floating-point warnings say what but not where; geotri
        # handles the expected ones itself, so one reaching here is a bug.
        where = os.path.join(*os.path.normpath(filename).split(os.sep)[-2:])
        _say(f"warning: numeric problem at {where}:{lineno}: {message} (please report it)")
    else:
        _say(f"warning: {category.__name__}: {message}")


def _os_error_text(exc):
    import errno

    reason = exc.strerror or str(exc)
    if exc.errno in (errno.ENOSPC, errno.EDQUOT):
        reason = f"the disk is full ({reason})"
    return f"{exc.filename}: {reason}" if exc.filename else reason


def _first_line(exc):
    lines = str(exc).strip().splitlines()
    return lines[0] if lines else "(no message)"


def _say(text):
    print(f"geotri: {text}", file=sys.stderr)


def _version():
    try:
        from importlib.metadata import version

        return version("geotri")
    except Exception:  # running from a source tree that is not installed
        return "unknown"


if __name__ == "__main__":
    sys.exit(main())

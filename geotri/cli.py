"""The ``geotri`` command.

Each subcommand is a pair of small functions: ``_add_<name>(subparsers)``
declares its arguments and ``_run_<name>(args)`` does the work and returns
the exit code.  A new subcommand (tin, triangulate, contours, raster) is one
more pair plus one line in ``SUBCOMMANDS``.

Exit codes: 0 success; 2 bad arguments or bad input (one ``geotri: error:``
line on stderr, never a traceback); 1 an unexpected internal error (a bug:
a short message asking for a report; ``GEOTRI_DEBUG=1`` shows the
traceback); 130 interrupted.
"""
from __future__ import annotations

import argparse
import importlib.util
import os
import sys
import time
import traceback
import warnings

import numpy as np

import geotri
from geotri.errors import DegenerateInputError, GeotriError, InputError
from geotri.io import (as_crs, check_output, driver_for, layer_info, plot_mesh,
                       project_layer, read_points, write_triangles)

EXIT_OK = 0
EXIT_INTERNAL = 1
EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130

_EPILOG = """\
examples:
  geotri info sample_data/rhine_basin/boundary.gpkg
  geotri delaunay sample_data/rhine_basin/elevation_points.gpkg -o out/mesh.gpkg --png out/mesh.png
  geotri delaunay survey.shp -o mesh.fgb --z-field height --working-crs EPSG:25832
  geotri delaunay local.geojson -o mesh.gpkg --crs EPSG:31467   (input without a CRS)

Output formats follow the extension: .gpkg, .shp, .geojson, .fgb.
Run 'geotri COMMAND --help' for the options of one command.
"""

_DELAUNAY_EPILOG = """\
Geographic inputs (degrees) are reprojected to the UTM zone of their centre
unless --working-crs names another projected CRS; the output is written in
that CRS.  Each triangle carries id, area, min_angle (degrees) and v0, v1, v2
(the input row of each vertex).

examples:
  geotri delaunay sample_data/rhine_basin/elevation_points.gpkg -o out/mesh.gpkg
  geotri delaunay points.gpkg --layer spots --z-field elev -o mesh.shp --png mesh.png
  geotri delaunay local.geojson --crs EPSG:31467 -o mesh.fgb --overwrite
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
    except SystemExit as exc:  # argparse has printed usage or help already
        return exc.code if isinstance(exc.code, int) else EXIT_BAD_INPUT
    if not hasattr(args, "run"):
        parser.print_help(sys.stderr)
        return EXIT_BAD_INPUT
    return _run_reporting_errors(args)


def build_parser():
    """The argument parser with every subcommand registered."""
    parser = argparse.ArgumentParser(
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
    parser.add_argument("input", metavar="INPUT", help="vector file with points")
    parser.add_argument("-o", "--output", required=True, metavar="OUTPUT",
                        help="output file (.gpkg, .shp, .geojson, .fgb)")
    _add_layer_options(parser)
    _add_crs_options(parser)
    parser.add_argument("--png", metavar="PICTURE",
                        help="also save a picture of the mesh (.png)")
    parser.add_argument("--overwrite", action="store_true",
                        help="replace existing outputs")
    parser.set_defaults(run=_run_delaunay)


def _run_delaunay(args):
    started = time.perf_counter()
    _check_outputs(args)
    assumed, working = as_crs(args.crs, "--crs"), as_crs(args.working_crs, "--working-crs")
    layer = project_layer(read_points(args.input, args.layer, args.z_field),
                          working=working, assume_crs=assumed)
    tri = geotri.delaunay(_points_with_z(layer))
    _require_triangles(tri, args.input)
    _write_outputs(args, tri, layer.crs, title=f"Delaunay of {layer.name}")
    print(f"geotri delaunay: {len(tri.points):,} vertices, "
          f"{len(tri.triangles):,} triangles in {_crs_label(layer.crs)} -> "
          f"{args.output}{_png_note(args)} ({time.perf_counter() - started:.1f} s)")
    return EXIT_OK


def _require_triangles(tri, input_path):
    # The library returns an empty triangulation (with a warning) for
    # collinear input; as a command's result an empty file only hides that.
    if len(tri.triangles) == 0:
        raise DegenerateInputError(f"{input_path}: no triangles to write (fewer "
                                   "than 3 distinct points, or all collinear)")


def _points_with_z(layer):
    if layer.z is None:
        return layer.xy
    return np.column_stack([layer.xy, layer.z])


# --- info -------------------------------------------------------------------

def _add_info(subparsers):
    parser = subparsers.add_parser(
        "info", help="list the layers of a vector file",
        description="List each layer of a vector file: geometry type, "
                    "feature count, CRS and fields.",
        epilog="example:\n  geotri info sample_data/rhine_basin/boundary.gpkg",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("input", metavar="INPUT", help="vector file")
    parser.set_defaults(run=_run_info)


def _run_info(args):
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


SUBCOMMANDS = [_add_delaunay, _add_info]


# --- shared options and helpers ---------------------------------------------

def _add_layer_options(parser):
    parser.add_argument("--layer", metavar="L",
                        help="layer to read (needed when the file has several)")
    parser.add_argument("--z-field", metavar="F",
                        help="numeric field to use as z (default: PointZ geometry)")


def _add_crs_options(parser):
    parser.add_argument("--crs", metavar="CRS",
                        help="CRS of an input that declares none, e.g. EPSG:25832")
    parser.add_argument("--working-crs", metavar="CRS",
                        help="projected CRS to triangulate and write in "
                             "(default: the input's, or its UTM zone if geographic)")


def _check_outputs(args):
    """Fail before any work if an output cannot be written."""
    _check_vector_target(args.input, args.output, args.overwrite)
    if args.png is not None:
        _check_picture_target(args.input, args.png, args.overwrite)


def _check_vector_target(input_path, path, overwrite):
    _refuse_to_replace_input(input_path, path)
    if os.path.isdir(_folder_of(path)):
        check_output(path, overwrite)
    else:
        # The folder is made just before writing, so nothing can exist there
        # yet; only the format can be checked now.
        driver_for(path)


def _check_picture_target(input_path, path, overwrite):
    if not path.lower().endswith(".png"):
        raise InputError(f"--png {path}: the picture must be a .png file")
    _refuse_to_replace_input(input_path, path)
    if os.path.exists(path) and not overwrite:
        raise InputError(f"{path} already exists; pass --overwrite to replace it")
    if importlib.util.find_spec("matplotlib") is None:
        raise GeotriError("--png needs matplotlib: pip install 'geotri[plot]'")


def _refuse_to_replace_input(input_path, output_path):
    if os.path.exists(output_path) and os.path.exists(input_path) \
            and os.path.samefile(input_path, output_path):
        raise InputError(f"{output_path} is the input file; write the result "
                         "to another file")


def _write_outputs(args, tri, crs, title):
    _make_folder_for(args.output)
    write_triangles(args.output, tri, crs, overwrite=args.overwrite)
    if args.png:
        _make_folder_for(args.png)
        plot_mesh(tri, args.png, title=title, overwrite=args.overwrite)


def _folder_of(path):
    return os.path.dirname(os.path.abspath(path))


def _make_folder_for(path):
    folder = _folder_of(path)
    try:
        os.makedirs(folder, exist_ok=True)
    except OSError as exc:
        raise GeotriError(f"cannot create folder {folder}: {exc}") from exc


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
    prefix = "" if issubclass(category, geotri.errors.GeotriWarning) \
        else f"{category.__name__}: "
    _say(f"warning: {prefix}{message}")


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

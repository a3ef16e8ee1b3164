"""The surface commands of ``geotri``: drape, profile, surface-info, cut-fill.

Each builds its TIN(s) as ``geotri tin`` does (same inputs and options),
reads the features of another layer, moves them into the TIN's working CRS,
and writes the results back in the features' own CRS (or ``--output-crs``).
The pairs ``_add_<name>`` / ``_run_<name>`` follow :mod:`geotri.cli`.
"""
from __future__ import annotations

import argparse
import time

from geotri.errors import InputError


class _Cli:
    """geotri.cli, imported when first used: it imports this module to list
    the commands (also when it runs as ``python -m geotri.cli``)."""

    def __getattr__(self, name):
        from geotri import cli as module

        return getattr(module, name)


cli = _Cli()

_DRAPE_EPILOG = """\
Lines get a vertex wherever they cross a TIN edge, so they follow the surface
exactly; where a line leaves the TIN it is cut.  Points get the surface z,
polygons are clipped to the TIN and their rings draped.  Features off the
TIN are left out.  Each feature keeps its fid (field 'src_fid').

example:
  geotri drape sample_data/rhine_basin/elevation_points.gpkg \\
      --features sample_data/rhine_basin/rivers.gpkg -o out/rivers_3d.gpkg
"""

_INFO_EPILOG = """\
Fields: points z; lines z_min, z_max, z_mean (along the line), length_3d,
avg_slope (degrees, weighted by length); polygons z_min, z_max, z_mean (over
the area), area_3d, volume_above and volume_below (between the surface and
--reference-z).  Measured in the TIN's working CRS, exactly for the
piecewise-linear surface; the parts of features off the TIN do not count.

example:
  geotri surface-info sample_data/rhine_basin/elevation_points.gpkg \\
      --features sample_data/rhine_basin/rivers.gpkg -o out/rivers_info.gpkg
"""

_PROFILE_EPILOG = """\
Without --step the rows are the line's breaks on the surface: its vertices
and every crossing of a TIN edge (the surface is straight in between).
CSV columns: src_fid, part (stretch on the TIN), distance, x, y, z.

example:
  geotri profile sample_data/rhine_basin/elevation_points.gpkg \\
      --line sample_data/rhine_basin/rivers.gpkg -o out/profile.csv --png out/profile.png
"""

_CUT_FILL_EPILOG = """\
Cut: where AFTER is below BEFORE (material removed); fill: where it is above.
Volumes and areas are exact for the two TINs (their triangles overlaid, the
linear difference integrated on each piece; no grid).  Only ground on both
TINs (and inside --polygon) counts.  The polygons layer has one feature per
kind (cut, fill, unchanged) with its area and volume.

examples:
  geotri cut-fill before.gpkg after.gpkg --polygon site.gpkg -o out/cutfill.gpkg \\
      --raster out/difference.tif --cell-size 1
  geotri cut-fill sample_data/autzen/autzen_trim.laz sample_data/autzen/autzen_trim.laz \\
      --before-classes 2 --after-returns first -o out/above_ground.gpkg
      (ground against the first returns: the volume of trees and buildings is the fill)
"""


def _add_features_command(subparsers, name, help_text, description, epilog):
    parser = subparsers.add_parser(name, help=help_text, description=description,
                                   epilog=epilog,
                                   formatter_class=argparse.RawDescriptionHelpFormatter)
    cli._add_tin_inputs(parser)
    return parser


def add_drape(subparsers):
    parser = _add_features_command(
        subparsers, "drape", "drape features on a TIN (3-D geometries on its surface)",
        "Build a TIN (same inputs as 'geotri tin') and write the features of a "
        "layer as 3-D geometries lying on its surface.", _DRAPE_EPILOG)
    parser.add_argument("--features", required=True, metavar="LAYER",
                        help="points, lines or polygons to drape (PATH or PATH|layername=L)")
    parser.add_argument("-o", "--output", required=True, metavar="OUTPUT")
    parser.set_defaults(run=run_drape)


def add_surface_info(subparsers):
    parser = _add_features_command(
        subparsers, "surface-info", "z, lengths, slopes, areas and volumes of features on a TIN",
        "Build a TIN (same inputs as 'geotri tin') and write the features of a layer "
        "with their surface measures.", _INFO_EPILOG)
    parser.add_argument("--features", required=True, metavar="LAYER",
                        help="points, lines or polygons (PATH or PATH|layername=L)")
    parser.add_argument("--reference-z", type=cli._finite, default=0.0, metavar="Z",
                        help="level of the polygons' volumes (default 0)")
    parser.add_argument("-o", "--output", required=True, metavar="OUTPUT")
    parser.set_defaults(run=run_surface_info)


def add_profile(subparsers):
    parser = _add_features_command(
        subparsers, "profile", "profiles of lines on a TIN (CSV and a picture)",
        "Build a TIN (same inputs as 'geotri tin') and write the profile of every "
        "line of a layer: distance and z.", _PROFILE_EPILOG)
    parser.add_argument("--line", required=True, metavar="LAYER",
                        help="line layer (PATH or PATH|layername=L)")
    parser.add_argument("--step", type=cli._positive, metavar="D",
                        help="z every D along the line instead of at the TIN's edges")
    parser.add_argument("-o", "--output", required=True, metavar="CSV")
    parser.add_argument("--png", metavar="PICTURE", help="also plot the profiles (.png)")
    parser.set_defaults(run=run_profile)


def add_cut_fill(subparsers):
    parser = subparsers.add_parser(
        "cut-fill", help="cut and fill volumes between two surfaces",
        description="Build a TIN of each of two elevation point layers and write the "
                    "cut and fill between them: volumes and areas, polygons, and "
                    "optionally a difference GeoTIFF (AFTER - BEFORE).",
        epilog=_CUT_FILL_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("before", metavar="BEFORE",
                        help="elevation points of the surface before (PATH or "
                             "PATH|layername=L|zfield=F, or a .las/.laz cloud)")
    parser.add_argument("after", metavar="AFTER", help="elevation points of the surface after")
    parser.add_argument("--before-breaklines", action="append", default=[], metavar="LAYER",
                        help="breaklines of BEFORE (repeatable; without z they are soft)")
    parser.add_argument("--after-breaklines", action="append", default=[], metavar="LAYER",
                        help="breaklines of AFTER (repeatable)")
    parser.add_argument("--polygon", metavar="LAYER",
                        help="polygon layer: count only inside it")
    parser.add_argument("--z-tolerance", type=cli._non_negative, default=0.0, metavar="DZ",
                        help="ground changed by at most DZ counts as unchanged (default 0: "
                             "only where the surfaces agree exactly); volumes do not "
                             "depend on it")
    parser.add_argument("--max-edge", type=cli._positive, metavar="L",
                        help="peel hull triangles with a boundary edge longer than this "
                             "(both TINs)")
    for which in ("before", "after"):
        parser.add_argument(f"--{which}-classes", type=cli._class_list, metavar="C,C",
                            help=f"LAS/LAZ {which.upper()}: keep only these classes, e.g. 2")
        parser.add_argument(f"--{which}-returns", type=cli._return_choice, metavar="R",
                            help=f"LAS/LAZ {which.upper()}: keep only these returns "
                                 "(first, last, single, or numbers)")
    cli._add_crs_options(parser)
    parser.add_argument("-o", "--output", required=True, metavar="OUTPUT",
                        help="cut/fill polygons (one feature per kind)")
    parser.add_argument("--raster", metavar="TIF",
                        help="also write the difference AFTER - BEFORE as a GeoTIFF (needs "
                             "--cell-size; laid out in the working CRS)")
    parser.add_argument("--cell-size", type=cli._positive, metavar="C", help="raster cell size")
    parser.add_argument("--overwrite", action="store_true", help="replace existing outputs")
    parser.add_argument("--quiet", action="store_true", help="no progress messages")
    parser.set_defaults(run=run_cut_fill)


SUBCOMMANDS = [add_drape, add_profile, add_surface_info, add_cut_fill]


# --- running ------------------------------------------------------------------------

def _features_in_tin_crs(args, source, kinds, role):
    """Read a layer and move it into the TIN's CRS; returns (layer, moved)."""
    from geotri.io import as_crs, parse_layer_spec, project_features, read_features

    spec = parse_layer_spec(source)
    layer = read_features(spec.path, spec.layer, None, kinds, role)
    return layer, project_features(layer, args.tin.crs, as_crs(args.crs, "--crs"))


def _source_crs(args, layer):
    """The features' own CRS (declared, or --crs)."""
    from geotri.io import as_crs

    return layer.crs if layer.crs is not None else as_crs(args.crs, "--crs")


def _target(args, layer, output_crs):
    """The CRS outputs are written in: --output-crs, else the features' own."""
    return output_crs if output_crs is not None else _source_crs(args, layer)


def _outputs_of(args, *more):
    return [("vector", args.output)] + [item for item in more if item[1]]


def run_drape(args):
    import numpy as np

    from geotri.io import reproject_geometries
    from geotri.io.surface import FEATURES, write_features

    started = time.perf_counter()
    with cli._run_outputs(_outputs_of(args), cli._tin_inputs(args) + [args.features],
                          args.overwrite):
        args.tin, output_crs = cli._tin_from_args(args)
        layer, moved = _features_in_tin_crs(args, args.features, FEATURES, "features")
        draped = args.tin.drape(moved.geometries)
        kept = sum(g is not None for g in draped)
        if kept == 0:
            raise InputError(f"{args.features}: no feature lies on the TIN")
        target = _target(args, layer, output_crs)
        present = [g for g in draped if g is not None]
        back = reproject_geometries(present, args.tin.crs, target,
                                    name=f"{args.output}: output coordinates")
        fids = [f for f, g in zip(layer.fid.tolist(), draped) if g is not None]
        write_features(args.output, back, {"src_fid": np.array(fids, dtype=np.int64)},
                       target, overwrite=args.overwrite)
    if kept < len(draped):
        cli._say(f"note: {len(draped) - kept} feature(s) off the TIN left out")
    print(f"geotri drape: {kept:,} features -> {args.output} "
          f"({time.perf_counter() - started:.1f} s)")
    return cli.EXIT_OK


_INFO_FIELDS = {"point": ("z",),
                "line": ("z_min", "z_max", "z_mean", "length_3d", "avg_slope"),
                "polygon": ("z_min", "z_max", "z_mean", "area_3d", "volume_above",
                            "volume_below")}


def run_surface_info(args):
    import numpy as np

    from geotri.io.surface import FEATURES, write_features

    started = time.perf_counter()
    with cli._run_outputs(_outputs_of(args), cli._tin_inputs(args) + [args.features],
                          args.overwrite):
        args.tin, output_crs = cli._tin_from_args(args)
        layer, moved = _features_in_tin_crs(args, args.features, FEATURES, "features")
        info = args.tin.surface_info(moved.geometries, reference_z=args.reference_z)
        fields = {"src_fid": np.asarray(layer.fid, dtype=np.int64)}
        for family in _families(layer.geometries):
            for name in _INFO_FIELDS[family]:
                fields[name] = getattr(info, name)
        write_features(args.output, layer.geometries, fields, _source_crs(args, layer),
                       output_crs=output_crs, overwrite=args.overwrite)
    print(f"geotri surface-info: {len(layer):,} features -> {args.output} "
          f"({time.perf_counter() - started:.1f} s)")
    return cli.EXIT_OK


def _families(geometries):
    kinds = {g.geom_type for g in geometries}
    return [family for family, names in (("point", ("Point", "MultiPoint")),
                                         ("line", ("LineString", "MultiLineString")),
                                         ("polygon", ("Polygon", "MultiPolygon")))
            if kinds & set(names)]


def run_profile(args):
    from geotri.io import LINES
    from geotri.io.surface import plot_profile, write_profile

    started = time.perf_counter()
    outputs = [("csv", args.output)] + ([("png", args.png)] if args.png else [])
    with cli._run_outputs(outputs, cli._tin_inputs(args) + [args.line], args.overwrite):
        args.tin, output_crs = cli._tin_from_args(args)
        layer, moved = _features_in_tin_crs(args, args.line, LINES, "lines")
        profiles = [args.tin.profile(g, step=args.step) for g in moved.geometries]
        write_profile(args.output, layer.fid, profiles, args.tin.crs,
                      output_crs=_target(args, layer, output_crs), overwrite=args.overwrite)
        if args.png:
            plot_profile(args.png, layer.fid, profiles, title=f"profile of {layer.name}",
                         overwrite=args.overwrite)
    rows = sum(len(p.distance) for p in profiles)
    print(f"geotri profile: {len(profiles):,} lines, {rows:,} points -> {args.output}"
          f"{cli._png_note(args)} ({time.perf_counter() - started:.1f} s)")
    return cli.EXIT_OK


def _cloud_filter(args, which):
    """The point-cloud filter keywords of one of the two surfaces."""
    return {key: value for key in ("classes", "returns")
            if (value := getattr(args, f"{which}_{key}")) is not None}


def run_cut_fill(args):
    from geotri.io import (POLYGONS, as_crs, build_tin_from_files, parse_layer_spec,
                           project_features, read_features, write_raster)
    from geotri.io.surface import write_cut_fill_polygons
    from geotri.tin import cut_fill

    started = time.perf_counter()
    if args.raster and args.cell_size is None:
        raise InputError("--raster needs --cell-size")
    outputs = _outputs_of(args, ("raster", args.raster))
    inputs = [args.before, args.after, *args.before_breaklines, *args.after_breaklines] + \
        ([args.polygon] if args.polygon else [])
    with cli._run_outputs(outputs, inputs, args.overwrite):
        output_crs = as_crs(args.output_crs, "--output-crs")
        before = build_tin_from_files(args.before, breaklines=args.before_breaklines,
                                      assume_crs=args.crs, working_crs=args.working_crs,
                                      max_edge=args.max_edge, **_cloud_filter(args, "before"))
        after = build_tin_from_files(args.after, breaklines=args.after_breaklines,
                                     assume_crs=args.crs, working_crs=before.crs,
                                     max_edge=args.max_edge, **_cloud_filter(args, "after"))
        polygon = None
        if args.polygon:
            spec = parse_layer_spec(args.polygon)
            layer = project_features(read_features(spec.path, spec.layer, None, POLYGONS,
                                                   "polygon"), before.crs,
                                     as_crs(args.crs, "--crs"))
            import shapely

            polygon = shapely.union_all(layer.geometries)
        result = cut_fill(before, after, polygon, z_tolerance=args.z_tolerance,
                          progress=cli._bar(args))
        write_cut_fill_polygons(args.output, result, output_crs=output_crs,
                                overwrite=args.overwrite)
        if args.raster:
            write_raster(args.raster, result.raster_plan(args.cell_size),
                         overwrite=args.overwrite, progress=cli._bar(args))
    print(f"geotri cut-fill: cut {result.cut:.6g}, fill {result.fill:.6g}, net "
          f"{result.net:+.6g} (volume); cut {result.cut_area:.6g}, fill "
          f"{result.fill_area:.6g}, unchanged {result.unchanged_area:.6g} (area) in "
          f"{cli._crs_label(before.crs)} -> {args.output}"
          f"{', ' + args.raster if args.raster else ''} "
          f"({time.perf_counter() - started:.1f} s)")
    return cli.EXIT_OK

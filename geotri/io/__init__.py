"""File input and output: read layers, reproject, write results, draw them.

The numeric core of geotri never sees a file or a CRS; this package turns
vector files (anything fiona reads: GeoPackage, shapefile, GeoJSON,
FlatGeobuf, ...) and LiDAR point clouds (LAS/LAZ/COPC, through laspy:
``geotri.io.las``) into coordinate arrays in a projected working CRS and
writes triangulations back, atomically.

Its submodules load when a name of theirs is first used: ``geotri.io.outputs``
(the output sets) needs no GDAL binding, so the QGIS plugin can stage its
files with it without bringing fiona's GDAL into QGIS.

Examples
--------
>>> import geotri
>>> from geotri.io import read_points, project_layer, write_triangles
>>> pts = project_layer(read_points("sample_data/rhine_basin/elevation_points.gpkg"))
>>> tri = geotri.delaunay(pts.xy)
>>> write_triangles("out/rhine.gpkg", tri, pts.crs, overwrite=True)
'out/rhine.gpkg'
"""
import importlib
import sys
import types

# Public name -> the submodule that defines it.
_HOMES = {
    "plot": ("plot_mesh",),
    "mesh": ("write_2dm",),
    "las": ("read_las", "las_info"),
    "read": ("LINES", "POLYGONS", "FeatureLayer", "LayerInfo", "PointLayer", "layer_info",
             "read_features", "read_points"),
    "reproject": ("as_crs", "project_features", "project_layer", "reproject", "reproject_geometries",
                  "working_crs"),
    "write": ("atomic_path", "check_file_output", "check_output", "driver_for", "output_set",
              "tin_layer_paths", "write_contours", "write_points", "write_raster",
              "write_tin", "write_triangles"),
    "surface": ("write_features", "write_profile", "plot_profile", "write_cut_fill_polygons"),
    "tin": ("LayerSpec", "build_tin_from_files", "build_tin_from_inputs", "check_raster_size",
            "parse_layer_spec", "raster_in_crs", "raster_plan_in_crs", "read_tin_inputs"),
}
_HOME_OF = {name: module for module, names in _HOMES.items() for name in names}

__all__ = [
    "PointLayer", "LayerInfo", "read_points", "layer_info", "read_las", "las_info",
    "as_crs", "working_crs", "reproject", "project_layer",
    "write_triangles", "write_points", "driver_for", "check_output",
    "check_file_output", "atomic_path", "output_set", "plot_mesh",
    "LINES", "POLYGONS", "FeatureLayer", "read_features", "project_features", "reproject_geometries",
    "write_tin", "write_2dm", "write_raster", "write_contours", "tin_layer_paths",
    "LayerSpec", "parse_layer_spec", "read_tin_inputs", "build_tin_from_files",
    "build_tin_from_inputs", "raster_in_crs", "raster_plan_in_crs", "check_raster_size",
    "write_features", "write_profile", "plot_profile", "write_cut_fill_polygons",
]


class _Package(types.ModuleType):
    """``geotri.io.reproject`` is the function, not the submodule of that name.

    Python binds a submodule to its package's attribute once it is imported;
    importing geotri.io.reproject eagerly here would settle the clash, but it
    loads pyproj, whose PROJ beside QGIS's crashes qgis_process at its exit.
    """

    def __setattr__(self, name, value):
        if name == "reproject" and isinstance(value, types.ModuleType):
            value = value.reproject
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package


def __getattr__(name):
    # PEP 562: called only for names not bound yet; each is bound on first use.
    if name not in _HOME_OF:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{_HOME_OF[name]}"), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))

"""File input and output: read layers, reproject, write results, draw them.

The numeric core of geotri never sees a file or a CRS; this package turns
vector files (anything fiona reads: GeoPackage, shapefile, GeoJSON,
FlatGeobuf, ...) into coordinate arrays in a projected working CRS and
writes triangulations back, atomically.

Examples
--------
>>> import geotri
>>> from geotri.io import read_points, project_layer, write_triangles
>>> pts = project_layer(read_points("sample_data/rhine_basin/elevation_points.gpkg"))
>>> tri = geotri.delaunay(pts.xy)
>>> write_triangles("out/rhine.gpkg", tri, pts.crs, overwrite=True)
'out/rhine.gpkg'
"""
from geotri.io.plot import plot_mesh
from geotri.io.read import (LINES, POLYGONS, FeatureLayer, LayerInfo, PointLayer, layer_info,
                            read_features,
                            read_points)
from geotri.io.reproject import (as_crs, project_features, project_layer, reproject,
                                 reproject_geometries, working_crs)
from geotri.io.write import (atomic_path, check_file_output, check_output, driver_for,
                             output_set, tin_layer_paths, write_2dm, write_contours,
                             write_points, write_raster, write_tin, write_triangles)
from geotri.io.tin import (LayerSpec, build_tin_from_files, build_tin_from_inputs,
                           check_raster_size, parse_layer_spec, raster_in_crs, read_tin_inputs)

__all__ = [
    "PointLayer", "LayerInfo", "read_points", "layer_info",
    "as_crs", "working_crs", "reproject", "project_layer",
    "write_triangles", "write_points", "driver_for", "check_output",
    "check_file_output", "atomic_path", "output_set", "plot_mesh",
    "LINES", "POLYGONS", "FeatureLayer", "read_features", "project_features", "reproject_geometries",
    "write_tin", "write_2dm", "write_raster", "write_contours", "tin_layer_paths",
    "LayerSpec", "parse_layer_spec", "read_tin_inputs", "build_tin_from_files",
    "build_tin_from_inputs", "raster_in_crs", "check_raster_size",
]

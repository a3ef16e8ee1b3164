"""water.gpkg from this folder's own files: the double-lined river of rivers.gpkg
(GSHHG level 0, a closed outline of the wide Rhine/Meuse estuary water near
Dordrecht) as a polygon, with `level` = the lowest elevation point inside it
(the water surface, for `geotri tin --replace 'water.gpkg|zfield=level'`).
Needs numpy, shapely and pyogrio (as build_rhine_sample.py).

    python make_water.py [FOLDER]
"""
import os
import sys

import numpy as np
import shapely
from pyogrio.raw import read, write


def main(folder):
    meta, _, wkb, fields = read(os.path.join(folder, "rivers.gpkg"))
    columns = dict(zip(meta["fields"], fields))
    lines = shapely.from_wkb(wkb)[np.asarray(columns["gshhg_level"]) == 0]
    _, _, point_wkb, point_fields = read(os.path.join(folder, "elevation_points.gpkg"),
                                         columns=["elev_m"])
    xy = shapely.get_coordinates(shapely.from_wkb(point_wkb))
    elevation = np.asarray(point_fields[0], dtype=np.float64)
    polygons, levels = [], []
    for line in lines:
        polygon = shapely.Polygon(line.coords)
        assert line.is_closed and polygon.is_valid
        polygons.append(polygon)
        levels.append(round(float(elevation[shapely.contains_xy(polygon, *xy.T)].min()), 3))
    desc = np.asarray(columns["level_desc"], dtype=object)[np.asarray(columns["gshhg_level"]) == 0]
    write(os.path.join(folder, "water.gpkg"), shapely.to_wkb(polygons),
          [desc, np.array(levels)], ["level_desc", "level"], layer="river_lakes",
          driver="GPKG", geometry_type="Polygon", crs=meta["crs"],
          VERSION="1.2")                        # Debian's GDAL 3.6 reads it quietly


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else os.path.dirname(os.path.abspath(__file__)))

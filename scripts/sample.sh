#!/usr/bin/env bash
# Build the Rhine sample TIN and its products, and a TIN and DEM of a LiDAR
# tile: the quickest way to see geotri work end to end on a fresh machine.
#
#   bash scripts/sample.sh        (from any folder)
#
# Makes .venv (with the system's site-packages) if it is missing, installs
# geotri into it in editable mode with the plotting extra, then writes
# the TIN products listed at the end into out/sample/.
set -euo pipefail

repo_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$repo_root"

if [ ! -x .venv/bin/python ]; then
    echo "sample.sh: creating .venv"
    /usr/bin/python3 -m venv --system-site-packages .venv
fi

echo "sample.sh: installing geotri into .venv (pip install -e '.[plot]')"
.venv/bin/python -m pip install --quiet --quiet --disable-pip-version-check -e '.[plot]'

# The main job: a TIN of the Rhine elevation points with the rivers as
# breaklines, clipped to the basin outline.  The layers are EPSG:4326
# (degrees); geotri reprojects them to their UTM zone (EPSG:32632) before
# triangulating.  The rivers have no z, so they are soft breaklines: their
# shape becomes TIN edges, their z comes from the points.  There are no
# roads for this area in the sample data (see sample_data/README.md); a
# roads layer would be one more --breaklines.  The first run also compiles
# the numba kernels (about a minute); later runs reuse the cache.
mkdir -p out/sample
.venv/bin/geotri tin sample_data/rhine_basin/elevation_points.gpkg \
    --breaklines sample_data/rhine_basin/rivers.gpkg \
    --boundary 'sample_data/rhine_basin/boundary.gpkg|layername=basin_outline' \
    -o out/sample/tin.gpkg --edges --mesh out/sample/tin.2dm \
    --raster out/sample/dem.tif --cell-size 1000 \
    --contours out/sample/contours.gpkg --interval 250 \
    --png out/sample/tin.png --overwrite

# The second example: a real airborne LiDAR tile (LAZ, 110,000 points,
# Oregon Lambert in feet).  --classes 2 keeps the 26,107 ground points,
# read chunk by chunk; the TIN and a 3 ft DEM are built in the file's CRS.
.venv/bin/geotri tin sample_data/autzen/autzen_trim.laz --classes 2 \
    -o out/sample/autzen_tin.gpkg --raster out/sample/autzen_dem.tif --cell-size 3 \
    --overwrite

echo "sample.sh: outputs"
echo "  TIN layers: $repo_root/out/sample/tin.gpkg (triangles, edges, nodes)"
echo "  mesh:       $repo_root/out/sample/tin.2dm (open in QGIS as a mesh layer; CRS EPSG:32632)"
echo "  raster:     $repo_root/out/sample/dem.tif (1 km cells)"
echo "  contours:   $repo_root/out/sample/contours.gpkg (every 250 m)"
echo "  picture:    $repo_root/out/sample/tin.png"
echo "  LiDAR:      $repo_root/out/sample/autzen_tin.gpkg and autzen_dem.tif (ground points, 3 ft cells)"

#!/usr/bin/env bash
# Triangulate the Rhine sample points and draw the mesh: the quickest way to
# see geotri work end to end on a fresh machine.
#
#   bash scripts/sample.sh        (from any folder)
#
# Makes .venv (with the system's site-packages) if it is missing, installs
# geotri into it in editable mode with the plotting extra, then writes
# out/sample/delaunay.gpkg and out/sample/delaunay.png.
set -euo pipefail

repo_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$repo_root"

if [ ! -x .venv/bin/python ]; then
    echo "sample.sh: creating .venv"
    /usr/bin/python3 -m venv --system-site-packages .venv
fi

echo "sample.sh: installing geotri into .venv (pip install -e '.[plot]')"
.venv/bin/python -m pip install --quiet --quiet --disable-pip-version-check -e '.[plot]'

# The points are EPSG:4326 (degrees); geotri reprojects them to their UTM
# zone (EPSG:32632) before triangulating. The first run also compiles the
# numba kernels (about half a minute); later runs reuse the cache.
.venv/bin/geotri delaunay sample_data/rhine_basin/elevation_points.gpkg \
    -o out/sample/delaunay.gpkg --png out/sample/delaunay.png --overwrite

echo "sample.sh: outputs"
echo "  triangles: $repo_root/out/sample/delaunay.gpkg (layer 'triangles')"
echo "  picture:   $repo_root/out/sample/delaunay.png"

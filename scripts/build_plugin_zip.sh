#!/usr/bin/env bash
# Build the QGIS plugin zip ("Plugins > Install from ZIP"):
#   bash scripts/build_plugin_zip.sh [out/geotri_processing.zip]
# Uses $PYTHON, else the repository's venv, to run geotri.qgis_install --zip.
set -euo pipefail
repo_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
out="$(realpath -m "${1:-$repo_root/out/geotri_processing.zip}")"
python="${PYTHON:-}"
for candidate in "$repo_root/.venv-np1/bin/python" "$repo_root/.venv/bin/python" python3; do
    [ -n "$python" ] && break
    command -v "$candidate" >/dev/null && python=$candidate
done
cd "$repo_root"
"$python" -m geotri.qgis_install --zip "$out"

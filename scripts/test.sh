#!/usr/bin/env bash
# Set up and run geotri's whole test suite:
#
#   bash scripts/test.sh [pytest args]      (from any folder)
#
# 1. .venv (numpy 2.x, with the test and benchmark extras): the suite with
#    numba's JIT as users run it.
# 2. .venv-np1 (numpy 1.26, the numpy QGIS's Python needs): the suite again
#    with NUMBA_BOUNDSCHECK=1, so an out-of-bounds index in a kernel is an
#    IndexError instead of a crash or silent corruption.
set -euo pipefail

repo_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$repo_root"

make_venv() {  # make_venv DIR PIP-ARGS...
    local dir=$1; shift
    [ -x "$dir/bin/python" ] || /usr/bin/python3 -m venv --system-site-packages "$dir"
    "$dir/bin/python" -m pip install --quiet --quiet --disable-pip-version-check "$@"
}

echo "test.sh: setting up .venv (numpy 2) and .venv-np1 (numpy 1.26)"
make_venv .venv -e '.[test,bench]'
make_venv .venv-np1 'numpy<2' -e '.[test,bench]'

echo "test.sh: [1/2] test suite, numpy $(.venv/bin/python -c 'import numpy; print(numpy.__version__)')"
.venv/bin/python -m pytest -q "$@"

echo "test.sh: [2/2] test suite with NUMBA_BOUNDSCHECK=1, numpy $(.venv-np1/bin/python -c 'import numpy; print(numpy.__version__)')"
# A separate cache: code compiled with bounds checks must not be mixed with the fast build.
NUMBA_BOUNDSCHECK=1 NUMBA_CACHE_DIR="$repo_root/.venv-np1/numba-cache" \
    .venv-np1/bin/python -m pytest -q "$@"

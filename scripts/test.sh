#!/usr/bin/env bash
# Set up and run geotri's whole test suite:
#
#   bash scripts/test.sh [pytest args]      (from any folder)
#
# Stages 1 and 2 run one after the other, stage 3 beside them (the machine has
# two cores); each stage's output is printed when it ends.
#
# 1. .venv (numpy 2.x, with the test and benchmark extras): the suite with
#    numba's JIT as users run it.
# 2. .venv-np1 (numpy 1.26, the numpy QGIS's Python needs): the suite again
#    with NUMBA_BOUNDSCHECK=1, so an out-of-bounds index in a kernel is an
#    IndexError instead of a crash or silent corruption; in two processes
#    (pytest-xdist), as the QGIS stage is over by then.
# 3. The QGIS Processing provider in a real QGIS 3.22 (tests/qgis): in-process
#    processing.run tests and qgis_process runs, under .venv-np1 (QGIS's Python
#    is /usr/bin/python3; its GDAL bindings need numpy < 2).  QGIS itself is
#    installed with apt when missing (root, Debian), see install_qgis below.
set -euo pipefail

repo_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$repo_root"

make_venv() {  # make_venv DIR PIP-ARGS...
    local dir=$1; shift
    [ -x "$dir/bin/python" ] || /usr/bin/python3 -m venv --system-site-packages "$dir"
    "$dir/bin/python" -m pip install --quiet --quiet --disable-pip-version-check "$@"
}

install_qgis() {  # the Debian packages the QGIS tests run in
    command -v qgis_process.bin >/dev/null && /usr/bin/python3 -c 'import qgis.core' 2>/dev/null \
        && return 0
    echo "test.sh: installing QGIS (apt: qgis python3-qgis qgis-providers)"
    local sudo=""; [ "$(id -u)" -eq 0 ] || sudo="sudo"
    $sudo apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends \
        qgis python3-qgis qgis-providers >/dev/null
}

install_qgis
echo "test.sh: setting up .venv (numpy 2) and .venv-np1 (numpy 1.26)"
make_venv .venv 'numpy>=2' -e '.[test,bench]'   # numpy 2 even where the system has numpy 1
make_venv .venv-np1 'numpy<2' 'pyarrow<22' -e '.[test,bench]'

logs="$(mktemp -d)"
echo "test.sh: stages 1 and 2 run one after the other, stage 3 beside them (2 cores); logs in $logs"

suite_stages() {
    echo "test.sh: [1/3] test suite, numpy $(.venv/bin/python -c 'import numpy; print(numpy.__version__)')"
    .venv/bin/python -m pytest -q "$@" || return

    echo "test.sh: [2/3] test suite with NUMBA_BOUNDSCHECK=1, numpy $(.venv-np1/bin/python -c 'import numpy; print(numpy.__version__)')"
    # A separate cache: code compiled with bounds checks must not be mixed with the fast build.
    # On both cores (pytest-xdist): the QGIS stage beside is done by then.
    NUMBA_BOUNDSCHECK=1 NUMBA_CACHE_DIR="$repo_root/.venv-np1/numba-cache" \
        .venv-np1/bin/python -m pytest -q -n 2 "$@"
}

qgis_stage() {
    echo "test.sh: [3/3] QGIS Processing provider in QGIS $(dpkg-query -W -f='${Version}' qgis 2>/dev/null || echo '?')"
    # Never skipped: with GEOTRI_QGIS_TESTS=1 a missing QGIS fails the run.
    GEOTRI_QGIS_TESTS=1 QT_QPA_PLATFORM=offscreen NUMBA_CACHE_DIR="$repo_root/.venv-np1/numba-cache-qgis" \
        .venv-np1/bin/python -m pytest -q tests/qgis "$@"
}

suite_stages "$@" >"$logs/suite.log" 2>&1 & suite=$!
qgis_stage "$@" >"$logs/qgis.log" 2>&1 & qgis=$!
status=0
wait "$suite" || status=$?
cat "$logs/suite.log"
wait "$qgis" || status=$?
cat "$logs/qgis.log"
[ "$status" -eq 0 ] && echo "test.sh: all stages passed" || echo "test.sh: FAILED (exit $status)"
exit "$status"

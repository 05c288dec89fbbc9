#!/usr/bin/env bash
# The test command: installs what the tests need when it is missing (the
# reference engines from Debian, meshio from PyPI), then runs the whole suite
# optimised. CI runs exactly this (.ci/run). Outside CI, tests that need an
# engine skip with a printed reason when it is absent and SLMSIM_NO_INSTALL=1.
set -euo pipefail
cd "$(dirname "$0")/.."

need_apt=()
command -v laplacianFoam >/dev/null 2>&1 || need_apt+=(openfoam)
command -v liggghts >/dev/null 2>&1 || need_apt+=(liggghts)
# OpenFOAM's own tutorials: the FoamFile parser is checked on all of them.
[ -d /usr/share/doc/openfoam-examples/examples ] || need_apt+=(openfoam-examples)
if [ ${#need_apt[@]} -gt 0 ] && [ "${SLMSIM_NO_INSTALL:-0}" != 1 ]; then
    echo "installing reference engines: ${need_apt[*]}"
    if [ "$(id -u)" = 0 ]; then SUDO=""; else SUDO="sudo"; fi
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${need_apt[@]}" >/dev/null
fi
if ! python3 -c "import meshio" >/dev/null 2>&1 && [ "${SLMSIM_NO_INSTALL:-0}" != 1 ]; then
    echo "installing meshio (independent VTK reader for the output tests)"
    python3 -m pip install -q meshio numpy
fi
if ! python3 -c "import vtk" >/dev/null 2>&1 && [ "${SLMSIM_NO_INSTALL:-0}" != 1 ]; then
    echo "installing vtk (VTK's own XML reader for the time-series test)"
    python3 -m pip install -q vtk
fi

# A single-node SLURM for the sweep's job-array test, where this machine can
# run one (root, no SLURM configuration of its own); the test skips saying
# why where none runs.
if [ "${SLMSIM_NO_INSTALL:-0}" != 1 ] && [ "$(id -u)" = 0 ]; then
    bash scripts/slurm-local.sh || echo "no local SLURM: the SLURM sweep test will skip"
fi

# The wall-time estimates of `check` and `run` come from a throughput
# measured once per machine and cached; the suite measures its own (under its
# own load) apart from the user's cache.
export SLMSIM_CACHE_DIR="${SLMSIM_CACHE_DIR:-$PWD/target/test-cache}"

cargo test --release --all-targets

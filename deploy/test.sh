#!/usr/bin/env bash
# Installs the Debian packages, builds GroomLight (Release, Ninja; the benchmarks are left out:
# they are not tests, and a build by hand includes them) and runs the whole test suite.
# Usage: bash deploy/test.sh [extra ctest arguments]
set -euo pipefail
cd "$(dirname "$0")/.."
bash deploy/install_deps.sh
start=$(date +%s)
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release -DGROOMLIGHT_BUILD_BENCH=OFF
cmake --build build
echo "build took $(( $(date +%s) - start )) s"
ctest --test-dir build --output-on-failure -j "$(nproc)" "$@"

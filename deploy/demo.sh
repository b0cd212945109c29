#!/usr/bin/env bash
# The main job, end to end, on the embedded default data: installs the Debian packages, builds
# GroomLight and runs it on the real strand data in ../shared/data.
# Usage: bash deploy/demo.sh [output directory, default ./out/demo]
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)
out=${1:-$root/out/demo}
data=${GROOMLIGHT_DATA:-$root/../shared/data}
bash deploy/install_deps.sh
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release
cmake --build build
gl=$root/build/bin/groomlight
mkdir -p "$out"
echo "== strands of the Sintel capture"
"$gl" strands info "$data/sintel/sintel_hair_16pt.tfx"
"$gl" strands convert "$data/sintel/sintel_hair_16pt.tfx" "$out/sintel.hair"
"$gl" strands info "$out/sintel.hair"
echo "demo: outputs are in $out"

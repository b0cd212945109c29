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
echo "== the Chiang hair BSDF: lobes of dark-brown hair"
"$gl" bsdf plot --out "$out/lobes.png"
echo "== path-traced Sintel hair and head under one point light (8 bounces, 32 spp)"
"$gl" render --strands "$data/sintel/sintel_hair_16pt.tfx" --head "$data/sintel/head.obj" \
  --eye 0.25 1.62 0.45 --target 0 1.55 0 --light 0.6 2.2 0.8 --light-intensity 0.6 0.6 0.6 \
  --eumelanin 0.4 --pheomelanin 0.3 --width 256 --height 256 --spp 32 --bounces 8 \
  -o "$out/sintel.exr" --png "$out/sintel.png"
echo "== a synthetic OLAT capture of 3,000 Sintel strands (8 cameras x 24 lights) with known truth"
"$gl" synth --preset small --overwrite --out "$out/capture_small"
"$gl" capture check "$out/capture_small"
echo "== stage 1: fit the extended Chiang BSDF (absorption volume, rotation correctives, light gains)"
"$gl" fit --local "$out/capture_small" -o "$out/assets_small" --iterations 150
echo "== render a held-out camera of the capture with the fitted appearance"
"$gl" render --capture "$out/capture_small" --camera cam01 --assets "$out/assets_small" \
  --light 0.6 2.2 0.8 --light-intensity 0.6 0.6 0.6 --spp 64 --bounces 6 \
  -o "$out/fitted_cam01.exr" --png "$out/fitted_cam01.png"
echo "demo: outputs are in $out (sintel.exr: linear RGBA, alpha = hair coverage; sintel.png; lobes.png; capture_small/ with preview/contact_sheet.png; assets_small/ = appearance.json + EXR volumes; fitted_cam01.png)"
echo "Sintel hair and head (c) Blender Foundation | durian.blender.org, CC BY 3.0"

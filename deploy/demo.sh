#!/usr/bin/env bash
# The main job, end to end, on the embedded default data: installs the Debian packages, builds
# GroomLight, starts groomlightd on loopback with a temporary state directory, makes a synthetic
# OLAT capture of the Sintel hair, fits it through the service (`groomlight run`: upload, stage 1,
# stage 2, live progress, download), renders the fitted hair under a light the capture never had,
# prints where everything is and stops the daemon.
# Usage: bash deploy/demo.sh [output directory, default ./out/demo]
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)
out=${1:-$root/out/demo}
data=${GROOMLIGHT_DATA:-$root/../shared/data}
bash deploy/install_deps.sh
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release -DGROOMLIGHT_SHARED_DATA="$data"
cmake --build build --target groomlight groomlightd  # only what the demo runs; deploy/test.sh builds the rest
gl=$root/build/bin/groomlight
mkdir -p "$out"
start=$(date +%s)

echo "== groomlightd on loopback (temporary state directory)"
state=$(mktemp -d /tmp/groomlightd-state.XXXXXX)
"$root/build/bin/groomlightd" --state-dir "$state" --listen 127.0.0.1:0 --port-file "$state/port" \
  > "$out/groomlightd.log" 2>&1 &
daemon=$!
stop_daemon() { kill -TERM "$daemon" 2>/dev/null && wait "$daemon" 2>/dev/null || true; }
trap stop_daemon EXIT
for _ in $(seq 100); do [ -s "$state/port" ] && break; sleep 0.1; done
[ -s "$state/port" ] || { echo "demo: groomlightd did not start; see $out/groomlightd.log" >&2; exit 1; }
server=127.0.0.1:$(cat "$state/port")
echo "   serving on $server, state in $state, log in $out/groomlightd.log"

echo "== a synthetic OLAT capture of 3,000 Sintel strands (8 cameras x 24 lights) with known truth"
"$gl" synth --preset small --overwrite --data "$data" --out "$out/capture_small"

echo "== groomlight run: upload, fit stage 1 then stage 2 on the server, download the bundle"
echo '{"iterations": 150}' > "$out/fit.json"
"$gl" run "$out/capture_small" -o "$out/assets_small" --config "$out/fit.json" --server "$server"

echo "== relight: a held-out camera under a light that is not in the capture (stage 1, plus the residual if kept)"
"$gl" render --capture "$out/capture_small" --camera cam01 --assets "$out/assets_small" \
  --light 0.9 2.0 1.0 --light-intensity 9 8.5 8 --spp 64 --bounces 6 \
  -o "$out/relit_cam01.exr" --png "$out/relit_cam01.png"

stop_daemon
trap - EXIT
echo "demo: done in $(( $(date +%s) - start )) s after the build"
echo "  capture   $out/capture_small (preview/contact_sheet.png; truth/ is for evaluation only)"
echo "  assets    $out/assets_small (appearance.json, sigma_a.exr, rotation.exr; residual.bin when stage 2 kept a residual)"
echo "  relit     $out/relit_cam01.png (linear EXR beside it)"
echo "  daemon    $out/groomlightd.log (state was in $state)"
echo "Sintel hair and head (c) Blender Foundation | durian.blender.org, CC BY 3.0"

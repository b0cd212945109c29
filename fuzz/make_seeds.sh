#!/usr/bin/env bash
# Seeds for the fuzz targets whose formats ../shared/data lacks: a few strands of a real groom
# converted by the CLI to .hair, .data and .ply, and the capture.json of the pbrt_lite capture.
# Usage: make_seeds.sh GROOMLIGHT_BIN SHARED_DATA OUT_DIR
set -euo pipefail
bin=$1 data=$2 out=$3
mkdir -p "$out"/strand_cyhair "$out"/strand_usc_data "$out"/strand_ply "$out"/capture_manifest
for n in 3 20; do
  "$bin" strands convert "$data/ponytail/tail.tfx" "$out/strand_cyhair/tail$n.hair" --subsample $n >/dev/null
  "$bin" strands convert "$data/ponytail/tail.tfx" "$out/strand_usc_data/tail$n.data" --subsample $n >/dev/null
  "$bin" strands convert "$data/ponytail/tail.tfx" "$out/strand_ply/tail$n.ply" --subsample $n >/dev/null
done
cp "$data/pbrt_lite/capture.json" "$out/capture_manifest/pbrt_lite.json"
cp "$data/lightstage/openillumination_142_lights.json" "$out/capture_manifest/lights.json"
echo "seeds in $out"

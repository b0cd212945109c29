#!/usr/bin/env bash
# Builds the fuzz targets with clang-14 (libFuzzer, AddressSanitizer, UndefinedBehaviorSanitizer)
# in build-fuzz/ and runs each for SECONDS on its seeds and regressions. A crash stops the run and
# leaves its input in build-fuzz/findings/<target>/: copy it into fuzz/regressions/<target>/, fix
# the parser, and the replay test keeps it fixed.
# Usage: fuzz/run.sh [SECONDS per target, default 300] [TARGET ...]   (default: every target)
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-300}
shift || true
targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then
  targets=(strand_cyhair strand_usc_data strand_tressfx strand_ply capture_manifest daemon_config fit_config)
fi
flags="-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined -g -O1"
cmake -S . -B build-fuzz -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DGROOMLIGHT_FUZZ=ON \
  -DGROOMLIGHT_BUILD_TESTS=OFF -DGROOMLIGHT_BUILD_BENCH=OFF \
  -DCMAKE_C_COMPILER=clang-14 -DCMAKE_CXX_COMPILER=clang++-14 \
  -DCMAKE_C_FLAGS="$flags" -DCMAKE_CXX_FLAGS="$flags" >/dev/null
start=$(date +%s)
cmake --build build-fuzz --target "${targets[@]/#/fuzz_}"
echo "fuzz build took $(( $(date +%s) - start )) s"
seeds=build-fuzz/seeds
if [ -x build/bin/groomlight ]; then bash fuzz/make_seeds.sh build/bin/groomlight ../shared/data "$seeds" >/dev/null; fi
data=../shared/data
for t in "${targets[@]}"; do
  corpus=build-fuzz/corpus/$t
  findings=build-fuzz/findings/$t
  mkdir -p "$corpus" "$findings"
  inputs=("$corpus")
  for extra in "$seeds/$t" "fuzz/seeds/$t" "fuzz/regressions/$t"; do [ -d "$extra" ] && inputs+=("$extra"); done
  case $t in
    strand_tressfx) inputs+=("$data/ponytail") ;;
  esac
  echo "== $t: ${seconds} s"
  # -rss_limit_mb: a parser that allocates past its input's size is a finding too.
  build-fuzz/bin/fuzz_$t -max_total_time="$seconds" -max_len=65536 -rss_limit_mb=2048 -timeout=10 \
    -artifact_prefix="$findings/" -print_final_stats=1 "${inputs[@]}" 2>&1 |
    grep -E "^(#[0-9]+ +DONE|stat::number_of_executed_units|stat::peak_rss_mb|==[0-9]+==ERROR|SUMMARY|Done)|cov:" |
    tail -4
  if [ -n "$(ls -A "$findings")" ]; then echo "fuzz: $t found a crash: $findings"; exit 1; fi
done

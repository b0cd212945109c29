# Benchmarks: each prints its figures, ratios against a baseline measured in the same run,
# medians of repeated runs and peak memory. Not tests: run them by hand (see README).
add_executable(bench_render render_bench.cpp)
target_link_libraries(bench_render PRIVATE groomlight::render TBB::tbb groomlight_warnings)
target_compile_definitions(bench_render PRIVATE GROOMLIGHT_SHARED_DATA="${GROOMLIGHT_SHARED_DATA}")

add_executable(bench_stage1 stage1_bench.cpp)
target_link_libraries(bench_stage1 PRIVATE groomlight::fit groomlight::pipeline groomlight::synth groomlight::geometry groomlight_warnings)
target_compile_definitions(bench_stage1 PRIVATE GROOMLIGHT_SHARED_DATA="${GROOMLIGHT_SHARED_DATA}"
  GROOMLIGHT_BENCH_DATA="${CMAKE_BINARY_DIR}/bench-data")

add_executable(bench_stage2 stage2_bench.cpp)
target_link_libraries(bench_stage2 PRIVATE groomlight::stage2 groomlight::fit groomlight::synth groomlight_warnings)
target_compile_definitions(bench_stage2 PRIVATE GROOMLIGHT_SHARED_DATA="${GROOMLIGHT_SHARED_DATA}"
  GROOMLIGHT_BENCH_DATA="${CMAKE_BINARY_DIR}/bench-data")

# Benchmarks: each prints its figures, ratios against a baseline measured in the same run,
# medians of repeated runs and peak memory. Not tests: run them by hand (see README).
add_executable(bench_render render_bench.cpp)
target_link_libraries(bench_render PRIVATE groomlight::render TBB::tbb groomlight_warnings)
target_compile_definitions(bench_render PRIVATE GROOMLIGHT_SHARED_DATA="${GROOMLIGHT_SHARED_DATA}")

add_executable(bench_stage1 stage1_bench.cpp)
target_link_libraries(bench_stage1 PRIVATE groomlight::stage1 groomlight::pipeline groomlight::synth groomlight::geometry groomlight_warnings)
target_compile_definitions(bench_stage1 PRIVATE GROOMLIGHT_SHARED_DATA="${GROOMLIGHT_SHARED_DATA}"
  GROOMLIGHT_BENCH_DATA="${CMAKE_BINARY_DIR}/bench-data")

add_executable(bench_stage2 stage2_bench.cpp)
target_link_libraries(bench_stage2 PRIVATE groomlight::bundle groomlight::stage2 groomlight::stage1 groomlight::synth groomlight_warnings)
target_compile_definitions(bench_stage2 PRIVATE GROOMLIGHT_SHARED_DATA="${GROOMLIGHT_SHARED_DATA}"
  GROOMLIGHT_BENCH_DATA="${CMAKE_BINARY_DIR}/bench-data")

# The evaluation benchmarks drive the groomlight tool (synth, fit --local, eval) as child
# processes and draw their figures with bench/plots.py (python3-matplotlib).
add_library(groomlight_bench_tools STATIC bench_tools.cpp)
target_link_libraries(groomlight_bench_tools PUBLIC nlohmann_json::nlohmann_json groomlight::base PRIVATE groomlight_warnings)
target_include_directories(groomlight_bench_tools PUBLIC ${PROJECT_SOURCE_DIR})
target_compile_definitions(groomlight_bench_tools PRIVATE GROOMLIGHT_BIN_DIR="${CMAKE_BINARY_DIR}/bin"
  GROOMLIGHT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
foreach(bench table1 pareto stability)
  add_executable(bench_${bench} ${bench}_bench.cpp)
  target_link_libraries(bench_${bench} PRIVATE groomlight_bench_tools groomlight::evaluation groomlight::synth groomlight_warnings)
  target_compile_definitions(bench_${bench} PRIVATE GROOMLIGHT_SHARED_DATA="${GROOMLIGHT_SHARED_DATA}"
    GROOMLIGHT_BENCH_DATA="${CMAKE_BINARY_DIR}/bench-data")
  add_dependencies(bench_${bench} groomlight)
endforeach()

add_executable(bench_fidelity fidelity_bench.cpp)
target_link_libraries(bench_fidelity PRIVATE groomlight::pbrt TBB::tbb groomlight_warnings)
target_compile_definitions(bench_fidelity PRIVATE GROOMLIGHT_SHARED_DATA="${GROOMLIGHT_SHARED_DATA}")

add_executable(bench_fit_estimate fit_estimate_bench.cpp)
target_link_libraries(bench_fit_estimate PRIVATE groomlight::pipeline groomlight::capture groomlight_warnings)
target_include_directories(bench_fit_estimate PRIVATE ${PROJECT_SOURCE_DIR})
target_compile_definitions(bench_fit_estimate PRIVATE GROOMLIGHT_BIN_DIR="${CMAKE_BINARY_DIR}/bin")
add_dependencies(bench_fit_estimate groomlight)

# Data-parallel fits under mpirun at 1 and 2 ranks (drives the groomlight tool).
if(GROOMLIGHT_WITH_MPI)
  add_executable(bench_mpi mpi_bench.cpp)
  target_link_libraries(bench_mpi PRIVATE groomlight_bench_tools groomlight_warnings)
  target_compile_definitions(bench_mpi PRIVATE GROOMLIGHT_BIN_DIR="${CMAKE_BINARY_DIR}/bin"
    GROOMLIGHT_BENCH_DATA="${CMAKE_BINARY_DIR}/bench-data")
  add_dependencies(bench_mpi groomlight)
endif()

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
add_executable(bench_gradient_bias gradient_bias_bench.cpp)
target_link_libraries(bench_gradient_bias PRIVATE groomlight::stage1 groomlight::scene groomlight::geometry nlohmann_json::nlohmann_json Eigen3::Eigen groomlight_warnings)
target_compile_definitions(bench_gradient_bias PRIVATE GROOMLIGHT_SHARED_DATA="${GROOMLIGHT_SHARED_DATA}")

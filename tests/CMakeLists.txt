# Cross-module and end-to-end tests (real binaries, real files).

# The `small` capture, made once per ctest run for the slow tests that need it
# (FIXTURES small_capture); a test binary run by hand makes it itself when it is missing.
add_test(NAME synth_small_capture
  COMMAND groomlight synth --preset small --overwrite --quiet --data ${GROOMLIGHT_SHARED_DATA}
          --out ${CMAKE_BINARY_DIR}/test-output/small)
set_tests_properties(synth_small_capture PROPERTIES FIXTURES_SETUP small_capture LABELS slow TIMEOUT 600 COST 1000)
groomlight_add_gtest(groomlight_cli_tests SOURCES cli_test.cpp
  LIBS groomlight::geometry groomlight::capture nlohmann_json::nlohmann_json LABELS integration)
add_dependencies(groomlight_cli_tests groomlight groomlightd)

# Data-parallel fits under a real mpirun (Open MPI) on this machine.
if(GROOMLIGHT_WITH_MPI)
  groomlight_add_gtest(groomlight_mpi_tests SOURCES mpi_fit_test.cpp
    LIBS groomlight::capture nlohmann_json::nlohmann_json LABELS integration COST 200)
  add_dependencies(groomlight_mpi_tests groomlight)
endif()

# The service end to end: the real groomlightd on 127.0.0.1 port 0.
groomlight_add_gtest(groomlight_service_tests SOURCES service_test.cpp
  LIBS groomlight::client_service groomlight::pipeline groomlight::synth groomlight::capture nlohmann_json::nlohmann_json
  LABELS integration)
add_dependencies(groomlight_service_tests groomlightd)
target_compile_definitions(groomlight_service_tests PRIVATE GROOMLIGHTD="$<TARGET_FILE:groomlightd>")

# The Slurm executor against a real single-node cluster each test starts (tests/slurm_cluster.sh),
# one test at a time.
groomlight_add_gtest(groomlight_slurm_tests SOURCES slurm_test.cpp
  LIBS groomlight::client_service groomlight::pipeline groomlight::synth groomlight::capture nlohmann_json::nlohmann_json
  LABELS integration COST 100 LOCK slurm)
add_dependencies(groomlight_slurm_tests groomlightd)
target_compile_definitions(groomlight_slurm_tests PRIVATE GROOMLIGHTD="$<TARGET_FILE:groomlightd>"
  SLURM_CLUSTER_SCRIPT="${CMAKE_CURRENT_SOURCE_DIR}/slurm_cluster.sh")

# A head albedo texture through stage 1 and its held-out scoring (tiny, two short fits).
groomlight_add_gtest(groomlight_head_texture_tests SOURCES head_texture_fit_test.cpp
  LIBS groomlight::pipeline groomlight::synth groomlight::capture nlohmann_json::nlohmann_json LABELS integration)

# The stability suite's cases, one seed each (bench_stability runs 5).
groomlight_add_gtest(groomlight_stability_tests SOURCES stability_test.cpp
  LIBS groomlight::evaluation groomlight::pipeline groomlight::synth LABELS slow COST 60)

# The stages on synthetic captures (core/stage1 and core/stage2 know nothing of core/synth).
groomlight_add_gtest(groomlight_stage1_tests SOURCES stage1_path_cache_test.cpp stage1_fit_test.cpp
  LIBS groomlight::stage1 groomlight::synth groomlight::metrics LABELS unit COST 250)
# Slow (about two minutes on two cores), but part of CI.
groomlight_add_gtest(groomlight_stage1_table1_tests SOURCES stage1_table1_test.cpp
  LIBS groomlight::stage1 groomlight::synth LABELS slow FIXTURES small_capture COST 900)
# Slow (a few minutes on two cores), but part of CI.
groomlight_add_gtest(groomlight_stage2_small_tests SOURCES stage2_small_test.cpp
  LIBS groomlight::stage2 groomlight::synth groomlight::stage1 LABELS slow FIXTURES small_capture COST 800)

# Every include between core modules is one docs/architecture.md allows.
add_test(NAME groomlight_architecture COMMAND python3 ${CMAKE_SOURCE_DIR}/tests/check_architecture.py ${CMAKE_SOURCE_DIR})
set_tests_properties(groomlight_architecture PROPERTIES LABELS unit)

# No function longer than a screen or two (100 lines).
add_test(NAME groomlight_function_lengths COMMAND python3 ${CMAKE_SOURCE_DIR}/tests/function_lengths.py ${CMAKE_SOURCE_DIR})
set_tests_properties(groomlight_function_lengths PROPERTIES LABELS unit)

# Our renderer against frames pbrt-v3 rendered with a known scene (about a minute on two cores).
groomlight_add_gtest(groomlight_pbrt_fidelity_tests SOURCES pbrt_fidelity_test.cpp
  LIBS groomlight::pbrt groomlight::scene groomlight::metrics nlohmann_json::nlohmann_json LABELS slow)

# Stage 1's defaults on the pbrt-v3 capture against its truth (about 40 s on two cores).
groomlight_add_gtest(groomlight_pbrt_recovery_tests SOURCES pbrt_recovery_test.cpp
  LIBS groomlight::stage1 nlohmann_json::nlohmann_json LABELS slow COST 300)

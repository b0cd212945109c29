# Fuzz targets, one per parser that reads user input. With GROOMLIGHT_FUZZ=ON (clang-14, flags
# from fuzz/run.sh) each links with libFuzzer; otherwise each becomes a replay test over its seeds
# and the regression inputs in fuzz/regressions/<target>/ (every crash found lands there).
set(GROOMLIGHT_FUZZ_SEEDS "${CMAKE_BINARY_DIR}/fuzz-seeds")

function(groomlight_add_fuzzer name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS;DEFINES;INPUTS" ${ARGN})
  add_executable(fuzz_${name} ${ARG_SOURCES})
  target_link_libraries(fuzz_${name} PRIVATE ${ARG_LIBS} groomlight_warnings)
  target_include_directories(fuzz_${name} PRIVATE ${PROJECT_SOURCE_DIR})
  target_compile_definitions(fuzz_${name} PRIVATE ${ARG_DEFINES})
  if(GROOMLIGHT_FUZZ)
    target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
  else()
    target_sources(fuzz_${name} PRIVATE replay_main.cpp)
    set(regressions "${CMAKE_CURRENT_SOURCE_DIR}/regressions/${name}")
    if(EXISTS "${regressions}")
      list(APPEND ARG_INPUTS "${regressions}")
    endif()
    if(GROOMLIGHT_BUILD_TESTS)
      add_test(NAME Fuzz.${name}_replay COMMAND fuzz_${name} ${ARG_INPUTS})
      set_tests_properties(Fuzz.${name}_replay PROPERTIES LABELS unit TIMEOUT 120 FIXTURES_REQUIRED fuzz_seeds)
    endif()
  endif()
endfunction()

set(data "${GROOMLIGHT_SHARED_DATA}")
set(seeds "${GROOMLIGHT_FUZZ_SEEDS}")
groomlight_add_fuzzer(strand_cyhair SOURCES strand_fuzzers.cpp LIBS groomlight::geometry
  DEFINES GROOMLIGHT_STRAND_FORMAT=0 INPUTS "${seeds}/strand_cyhair")
groomlight_add_fuzzer(strand_usc_data SOURCES strand_fuzzers.cpp LIBS groomlight::geometry
  DEFINES GROOMLIGHT_STRAND_FORMAT=1 INPUTS "${seeds}/strand_usc_data")
groomlight_add_fuzzer(strand_tressfx SOURCES strand_fuzzers.cpp LIBS groomlight::geometry
  DEFINES GROOMLIGHT_STRAND_FORMAT=2 INPUTS "${data}/ponytail" "${data}/sintel_lite/sintel_lite_hair.tfx")
groomlight_add_fuzzer(strand_ply SOURCES strand_fuzzers.cpp LIBS groomlight::geometry
  DEFINES GROOMLIGHT_STRAND_FORMAT=3 INPUTS "${seeds}/strand_ply")
groomlight_add_fuzzer(capture_manifest SOURCES capture_manifest_fuzzer.cpp LIBS groomlight::capture
  INPUTS "${data}/pbrt_lite/capture.json" "${seeds}/capture_manifest")
# FIT.json's reader alone: its options are header-only, so the target needs no fit code.
groomlight_add_fuzzer(fit_config
  SOURCES fit_config_fuzzer.cpp ${PROJECT_SOURCE_DIR}/core/pipeline/fit_config.cpp
  LIBS groomlight::base nlohmann_json::nlohmann_json INPUTS "${CMAKE_CURRENT_SOURCE_DIR}/seeds/fit_config")
groomlight_add_fuzzer(daemon_config SOURCES daemon_config_fuzzer.cpp LIBS groomlight_daemon_flags
  INPUTS "${CMAKE_CURRENT_SOURCE_DIR}/seeds/daemon_config")

# Seeds of the formats the shared data lacks, converted by the CLI from a real groom.
if(GROOMLIGHT_BUILD_TESTS AND NOT GROOMLIGHT_FUZZ)
  add_test(NAME fuzz_seeds COMMAND bash "${CMAKE_CURRENT_SOURCE_DIR}/make_seeds.sh"
    "$<TARGET_FILE:groomlight>" "${GROOMLIGHT_SHARED_DATA}" "${seeds}")
  set_tests_properties(fuzz_seeds PROPERTIES FIXTURES_SETUP fuzz_seeds LABELS unit TIMEOUT 120)
endif()

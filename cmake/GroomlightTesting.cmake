include(GoogleTest)

# groomlight_add_gtest(NAME SOURCES a.cpp b.cpp LIBS lib... LABELS unit|integration|slow
#                      [FIXTURES fixture...])
# One executable per module; every TEST becomes one ctest entry carrying the labels (and
# requiring the fixtures, e.g. small_capture: the `small` capture made once per ctest run).
function(groomlight_add_gtest name)
  cmake_parse_arguments(ARG "" "TIMEOUT;COST;LOCK" "SOURCES;LIBS;LABELS;FIXTURES" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gtest GTest::gtest_main groomlight_warnings)
  target_compile_definitions(${name} PRIVATE
    GROOMLIGHT_SHARED_DATA="${GROOMLIGHT_SHARED_DATA}"
    GROOMLIGHT_TEST_OUTPUT="${CMAKE_BINARY_DIR}/test-output"
    GROOMLIGHT_BIN_DIR="${CMAKE_BINARY_DIR}/bin")
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 600)
  endif()
  # COST: a fresh tree has no timing history, so the long suites say so and ctest -j starts them
  # first instead of leaving them for the end.
  if(NOT ARG_COST)
    set(ARG_COST 0)
  endif()
  # An empty value would swallow the next property's name: name only those given.
  set(properties LABELS "${ARG_LABELS}" TIMEOUT ${ARG_TIMEOUT} COST ${ARG_COST})
  if(ARG_FIXTURES)
    list(APPEND properties FIXTURES_REQUIRED "${ARG_FIXTURES}")
  endif()
  if(ARG_LOCK)
    list(APPEND properties RESOURCE_LOCK "${ARG_LOCK}")
  endif()
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES ${properties})
endfunction()

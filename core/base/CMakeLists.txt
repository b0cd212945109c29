add_library(groomlight_base log.cpp status.cpp binary_reader.cpp digest.cpp json_limits.cpp)
add_library(groomlight::base ALIAS groomlight_base)
# The version and `git describe` of the tree, baked in at configure time (provenance, --version).
find_package(Git QUIET)
set(GROOMLIGHT_GIT_DESCRIBE "unknown")
if(GIT_FOUND)
  execute_process(COMMAND ${GIT_EXECUTABLE} describe --always --dirty --tags
                  WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} OUTPUT_VARIABLE GROOMLIGHT_GIT_DESCRIBE
                  OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
  if(NOT GROOMLIGHT_GIT_DESCRIBE)
    set(GROOMLIGHT_GIT_DESCRIBE "unknown")
  endif()
endif()
configure_file(version.h.in ${PROJECT_BINARY_DIR}/generated/core/base/version.h @ONLY)
target_include_directories(groomlight_base PUBLIC ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR}/generated)
target_link_libraries(groomlight_base
  PUBLIC absl::status absl::statusor spdlog::spdlog
  PRIVATE OpenSSL::Crypto groomlight_warnings)

if(GROOMLIGHT_BUILD_TESTS)
  groomlight_add_gtest(groomlight_base_tests SOURCES base_test.cpp
    LIBS groomlight::base LABELS unit)
endif()

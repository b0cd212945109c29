cmake_minimum_required(VERSION 3.25)
project(groomlight VERSION 0.1.0 DESCRIPTION "Relightable hair appearance capture" LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(GROOMLIGHT_BUILD_TESTS "Build the GoogleTest suites" ON)
option(GROOMLIGHT_BUILD_BENCH "Build the benchmarks in bench/" ON)
option(GROOMLIGHT_WARNINGS_AS_ERRORS "Treat warnings in our code as errors" OFF)
option(GROOMLIGHT_FUZZ "Link the fuzz targets with libFuzzer (clang; see fuzz/run.sh)" OFF)
set(GROOMLIGHT_SHARED_DATA "${CMAKE_SOURCE_DIR}/../shared/data" CACHE PATH
    "Folder with the real strand files and head meshes used by tests and benchmarks")

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  # Paths hashed relative to the checkout's parent, so that another clone of the repository
  # (a fresh CI checkout) reuses what this machine has compiled.
  get_filename_component(GROOMLIGHT_CHECKOUT_PARENT "${CMAKE_SOURCE_DIR}" DIRECTORY)
  set(CMAKE_CXX_COMPILER_LAUNCHER "${CMAKE_COMMAND}" -E env "CCACHE_BASEDIR=${GROOMLIGHT_CHECKOUT_PARENT}"
                                  "${CCACHE_PROGRAM}")
endif()

set(CMAKE_RUNTIME_OUTPUT_DIRECTORY "${CMAKE_BINARY_DIR}/bin")
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY "${CMAKE_BINARY_DIR}/lib")
set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY "${CMAKE_BINARY_DIR}/lib")

list(APPEND CMAKE_MODULE_PATH "${CMAKE_SOURCE_DIR}/cmake")
include(GroomlightDependencies)
include(GroomlightWarnings)
if(GROOMLIGHT_BUILD_TESTS)
  enable_testing()
  include(GroomlightTesting)
endif()

add_subdirectory(core)
add_subdirectory(client)
add_subdirectory(server)
add_subdirectory(proto)
add_subdirectory(fuzz)
if(GROOMLIGHT_BUILD_TESTS)
  add_subdirectory(tests)
endif()
if(GROOMLIGHT_BUILD_BENCH)
  add_subdirectory(bench)
endif()

# Every external dependency is looked up here, in one place. A missing one stops configure with
# the Debian 12 package that provides it (deploy/install_deps.sh installs them all).

macro(groomlight_require package debian_package)
  find_package(${package} ${ARGN} QUIET)
  if(NOT ${package}_FOUND)
    message(FATAL_ERROR
      "GroomLight needs ${package}, which was not found. Install the Debian package "
      "'${debian_package}' (sudo apt-get install ${debian_package}) or run deploy/install_deps.sh.")
  endif()
  if(DEFINED ${package}_VERSION)
    message(STATUS "Found ${package} ${${package}_VERSION}")
  else()
    message(STATUS "Found ${package}")
  endif()
endmacro()

find_package(Threads REQUIRED)
groomlight_require(embree libembree-dev 3.13 CONFIG)
groomlight_require(TBB libtbb-dev CONFIG)
groomlight_require(OpenImageIO libopenimageio-dev CONFIG)
groomlight_require(OpenEXR libopenexr-dev CONFIG)
groomlight_require(Protobuf "libprotobuf-dev protobuf-compiler")
groomlight_require(gRPC "libgrpc++-dev protobuf-compiler-grpc" CONFIG)
groomlight_require(absl "libabsl-dev (comes with libgrpc++-dev)" CONFIG)
groomlight_require(Eigen3 libeigen3-dev CONFIG)
groomlight_require(spdlog libspdlog-dev CONFIG)
groomlight_require(SQLite3 libsqlite3-dev)
groomlight_require(OpenSSL libssl-dev)
groomlight_require(CLI11 libcli11-dev CONFIG)
groomlight_require(nlohmann_json nlohmann-json3-dev CONFIG)
groomlight_require(assimp libassimp-dev CONFIG)
# Data-parallel fits (mpirun -np N groomlight fit --local); off builds one-process fits only.
option(GROOMLIGHT_WITH_MPI "Build the MPI communicator for data-parallel fits" ON)
if(GROOMLIGHT_WITH_MPI)
  groomlight_require(MPI "libopenmpi-dev openmpi-bin" COMPONENTS CXX)
endif()
if(GROOMLIGHT_BUILD_TESTS)
  groomlight_require(GTest "libgtest-dev libgmock-dev" CONFIG)
endif()
if(GROOMLIGHT_BUILD_BENCH)
  groomlight_require(benchmark libbenchmark-dev CONFIG)
endif()

# Debian 12 packaging bug: OpenImageIO's imported target lists /usr/include/opencv4, which nothing
# installs, and CMake's generate step rejects missing include directories. Drop that entry.
get_target_property(_oiio_includes OpenImageIO::OpenImageIO INTERFACE_INCLUDE_DIRECTORIES)
if(_oiio_includes)
  list(FILTER _oiio_includes EXCLUDE REGEX "opencv4")
  set_target_properties(OpenImageIO::OpenImageIO PROPERTIES
    INTERFACE_INCLUDE_DIRECTORIES "${_oiio_includes}")
endif()

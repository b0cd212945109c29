# The ranks of one fit. With MPI (libopenmpi-dev) WorldCommunicator is the MPI world when a
# launcher started the process; without it every fit runs as one process.
add_library(groomlight_parallel single_process.cpp)
add_library(groomlight::parallel ALIAS groomlight_parallel)
target_link_libraries(groomlight_parallel PUBLIC groomlight::base PRIVATE groomlight_warnings)
if(GROOMLIGHT_WITH_MPI)
  target_sources(groomlight_parallel PRIVATE mpi_communicator.cpp)
  target_link_libraries(groomlight_parallel PRIVATE MPI::MPI_CXX)
else()
  target_sources(groomlight_parallel PRIVATE no_mpi.cpp)
endif()

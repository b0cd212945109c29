add_library(groomlight_geometry strands.cpp strand_io.cpp ply_strands.cpp head_mesh.cpp scalp_map.cpp)
add_library(groomlight::geometry ALIAS groomlight_geometry)
target_link_libraries(groomlight_geometry
  PUBLIC groomlight::base
  PRIVATE assimp::assimp groomlight_warnings)

if(GROOMLIGHT_BUILD_TESTS)
  groomlight_add_gtest(groomlight_geometry_tests
    SOURCES strands_test.cpp strand_io_test.cpp scalp_map_test.cpp
    LIBS groomlight::geometry LABELS unit)
endif()

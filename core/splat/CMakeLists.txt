add_library(groomlight_splat sh.cpp strand_gaussians.cpp rasterizer.cpp)
add_library(groomlight::splat ALIAS groomlight_splat)
target_link_libraries(groomlight_splat
  PUBLIC groomlight::geometry groomlight::capture
  PRIVATE groomlight::render TBB::tbb groomlight_warnings)

if(GROOMLIGHT_BUILD_TESTS)
  groomlight_add_gtest(groomlight_splat_tests SOURCES splat_test.cpp
    LIBS groomlight::splat groomlight::render groomlight::synth LABELS unit)
endif()

add_library(groomlight_render hair_scene.cpp head_texture.cpp environment.cpp hair_shading.cpp path_tracer.cpp)
add_library(groomlight::render ALIAS groomlight_render)
target_link_libraries(groomlight_render
  PUBLIC groomlight::geometry groomlight::capture groomlight::bsdf
  PRIVATE embree TBB::tbb groomlight_warnings)

if(GROOMLIGHT_BUILD_TESTS)
  groomlight_add_gtest(groomlight_render_tests SOURCES path_tracer_test.cpp
    LIBS groomlight::render TBB::tbb LABELS unit)
endif()

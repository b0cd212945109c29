add_library(groomlight_scene capture_scene.cpp capture_validation.cpp frame_split.cpp)
add_library(groomlight::scene ALIAS groomlight_scene)
target_link_libraries(groomlight_scene
  PUBLIC groomlight::render groomlight::capture groomlight::geometry
  PRIVATE groomlight_warnings)

if(GROOMLIGHT_BUILD_TESTS)
  groomlight_add_gtest(groomlight_scene_tests SOURCES frame_split_test.cpp capture_validation_test.cpp
    LIBS groomlight::scene groomlight::synth LABELS unit)
endif()

add_library(groomlight_pbrt pbrt_export.cpp fidelity_set.cpp)
add_library(groomlight::pbrt ALIAS groomlight_pbrt)
target_link_libraries(groomlight_pbrt
  PUBLIC groomlight::geometry groomlight::capture groomlight::render
  PRIVATE groomlight::metrics nlohmann_json::nlohmann_json groomlight_warnings)

if(GROOMLIGHT_BUILD_TESTS)
  groomlight_add_gtest(groomlight_pbrt_tests SOURCES pbrt_export_test.cpp pbrt_scene_parser.cpp
    LIBS groomlight::pbrt LABELS unit)
endif()

add_library(groomlight_capture camera.cpp camera_formats.cpp capture_import.cpp image_io.cpp manifest.cpp light_stage.cpp)
add_library(groomlight::capture ALIAS groomlight_capture)
target_link_libraries(groomlight_capture
  PUBLIC groomlight::base groomlight::geometry
  PRIVATE OpenImageIO::OpenImageIO nlohmann_json::nlohmann_json groomlight_warnings)

if(GROOMLIGHT_BUILD_TESTS)
  groomlight_add_gtest(groomlight_capture_tests
    SOURCES camera_test.cpp camera_formats_test.cpp image_io_test.cpp manifest_test.cpp
    LIBS groomlight::capture nlohmann_json::nlohmann_json OpenImageIO::OpenImageIO LABELS unit)
endif()

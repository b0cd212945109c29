add_library(groomlight_bundle asset_bundle.cpp provenance.cpp)
add_library(groomlight::bundle ALIAS groomlight_bundle)
target_link_libraries(groomlight_bundle
  PUBLIC groomlight::stage1 groomlight::stage2 groomlight::capture groomlight::base
  PRIVATE nlohmann_json::nlohmann_json groomlight_warnings)

if(GROOMLIGHT_BUILD_TESTS)
  groomlight_add_gtest(groomlight_bundle_tests SOURCES asset_bundle_test.cpp
    LIBS groomlight::bundle groomlight::capture LABELS unit)
endif()

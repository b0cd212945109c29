add_library(groomlight_stage1 stage1_params.cpp path_cache.cpp stage1_checkpoint.cpp stage1_fit.cpp)
add_library(groomlight::stage1 ALIAS groomlight_stage1)
target_link_libraries(groomlight_stage1
  PUBLIC groomlight::parallel groomlight::scene groomlight::render groomlight::capture groomlight::geometry
  PRIVATE groomlight::metrics nlohmann_json::nlohmann_json TBB::tbb groomlight_warnings)

if(GROOMLIGHT_BUILD_TESTS)
  groomlight_add_gtest(groomlight_stage1_params_tests SOURCES stage1_params_test.cpp
    LIBS groomlight::stage1 LABELS unit)
endif()

add_library(groomlight_stage2 residual_model.cpp residual_operator.cpp solvers.cpp residual_render.cpp light_visibility.cpp stage2_fit.cpp)
add_library(groomlight::stage2 ALIAS groomlight_stage2)
target_link_libraries(groomlight_stage2
  PUBLIC groomlight::splat groomlight::stage1 groomlight::capture groomlight::render
  PRIVATE groomlight::geometry nlohmann_json::nlohmann_json TBB::tbb groomlight_warnings)

if(GROOMLIGHT_BUILD_TESTS)
  groomlight_add_gtest(groomlight_stage2_tests SOURCES stage2_test.cpp
    LIBS groomlight::stage2 groomlight::render LABELS unit)
endif()

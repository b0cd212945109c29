add_library(groomlight_pipeline fit_config.cpp fit_estimate.cpp fit_job.cpp)
add_library(groomlight::pipeline ALIAS groomlight_pipeline)
target_link_libraries(groomlight_pipeline
  PUBLIC groomlight::stage1 groomlight::stage2 groomlight::capture
  PRIVATE nlohmann_json::nlohmann_json groomlight_warnings)
target_link_libraries(groomlight_pipeline PRIVATE groomlight::bundle groomlight::evaluation groomlight::scene groomlight::splat)

if(GROOMLIGHT_BUILD_TESTS)
  groomlight_add_gtest(groomlight_pipeline_tests SOURCES fit_config_test.cpp fit_estimate_test.cpp
    LIBS groomlight::pipeline groomlight::scene groomlight::splat nlohmann_json::nlohmann_json LABELS unit)
endif()

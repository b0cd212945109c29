add_library(groomlight_pipeline fit_config.cpp fit_job.cpp)
add_library(groomlight::pipeline ALIAS groomlight_pipeline)
target_link_libraries(groomlight_pipeline
  PUBLIC groomlight::stage1 groomlight::stage2 groomlight::capture
  PRIVATE nlohmann_json::nlohmann_json groomlight_warnings)

add_library(groomlight_evaluation fitted_bundle.cpp heldout_eval.cpp fit_report.cpp svg_chart.cpp)
add_library(groomlight::evaluation ALIAS groomlight_evaluation)
target_link_libraries(groomlight_evaluation
  PUBLIC groomlight::apply groomlight::bundle groomlight::scene groomlight::metrics groomlight::stage1 groomlight::stage2 groomlight::render
  PRIVATE nlohmann_json::nlohmann_json absl::strings groomlight_warnings)

if(GROOMLIGHT_BUILD_TESTS)
  groomlight_add_gtest(groomlight_evaluation_tests SOURCES heldout_eval_test.cpp
    LIBS groomlight::evaluation groomlight::pipeline groomlight::synth LABELS integration)
endif()

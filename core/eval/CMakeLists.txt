add_library(groomlight_eval metrics.cpp)
add_library(groomlight::eval ALIAS groomlight_eval)
target_link_libraries(groomlight_eval PUBLIC groomlight::capture PRIVATE groomlight_warnings)

if(GROOMLIGHT_BUILD_TESTS)
  groomlight_add_gtest(groomlight_eval_tests SOURCES metrics_test.cpp LIBS groomlight::eval LABELS unit)
endif()

add_library(groomlight_metrics metrics.cpp display.cpp filter.cpp ssim.cpp flip.cpp)
add_library(groomlight::metrics ALIAS groomlight_metrics)
target_link_libraries(groomlight_metrics PUBLIC groomlight::capture PRIVATE groomlight_warnings)

if(GROOMLIGHT_BUILD_TESTS)
  groomlight_add_gtest(groomlight_metrics_tests SOURCES metrics_test.cpp LIBS groomlight::metrics LABELS unit)
endif()

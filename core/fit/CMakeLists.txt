add_library(groomlight_fit stage1_params.cpp path_cache.cpp stage1_fit.cpp appearance_assets.cpp)
add_library(groomlight::fit ALIAS groomlight_fit)
target_link_libraries(groomlight_fit
  PUBLIC groomlight::render groomlight::capture groomlight::geometry
  PRIVATE groomlight::metrics nlohmann_json::nlohmann_json TBB::tbb groomlight_warnings)

if(GROOMLIGHT_BUILD_TESTS)
  groomlight_add_gtest(groomlight_fit_tests SOURCES path_cache_test.cpp stage1_fit_test.cpp
    LIBS groomlight::fit groomlight::synth groomlight::metrics LABELS unit)
endif()

if(GROOMLIGHT_BUILD_TESTS)
  # Slow (about two minutes on two cores), but part of CI.
  groomlight_add_gtest(groomlight_fit_table1_tests SOURCES stage1_table1_test.cpp
    LIBS groomlight::fit groomlight::synth LABELS slow FIXTURES small_capture)
endif()

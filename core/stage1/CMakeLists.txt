add_library(groomlight_stage1 stage1_params.cpp path_cache.cpp stage1_checkpoint.cpp stage1_fit.cpp)
add_library(groomlight::stage1 ALIAS groomlight_stage1)
target_link_libraries(groomlight_stage1
  PUBLIC groomlight::scene groomlight::render groomlight::capture groomlight::geometry
  PRIVATE groomlight::metrics nlohmann_json::nlohmann_json TBB::tbb groomlight_warnings)

if(GROOMLIGHT_BUILD_TESTS)
  groomlight_add_gtest(groomlight_stage1_tests SOURCES path_cache_test.cpp stage1_fit_test.cpp
    LIBS groomlight::stage1 groomlight::synth groomlight::metrics LABELS unit)
endif()

if(GROOMLIGHT_BUILD_TESTS)
  # Slow (about two minutes on two cores), but part of CI.
  groomlight_add_gtest(groomlight_stage1_table1_tests SOURCES stage1_table1_test.cpp
    LIBS groomlight::stage1 groomlight::synth LABELS slow FIXTURES small_capture)
endif()

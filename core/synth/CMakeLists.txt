add_library(groomlight_synth synth_config.cpp rig.cpp truth_effects.cpp truth_appearance.cpp imperfection.cpp hair_mask.cpp
  synthesize.cpp)
add_library(groomlight::synth ALIAS groomlight_synth)
target_link_libraries(groomlight_synth
  PUBLIC groomlight::render groomlight::capture groomlight::geometry
  PRIVATE groomlight::scene groomlight::metrics nlohmann_json::nlohmann_json TBB::tbb groomlight_warnings)

if(GROOMLIGHT_BUILD_TESTS)
  groomlight_add_gtest(groomlight_synth_tests SOURCES synth_test.cpp truth_effects_test.cpp
    LIBS groomlight::synth TBB::tbb LABELS unit)
endif()

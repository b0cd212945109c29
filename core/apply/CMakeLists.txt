add_library(groomlight_apply groom_transfer.cpp material_edit.cpp strand_edits.cpp)
add_library(groomlight::apply ALIAS groomlight_apply)
target_link_libraries(groomlight_apply
  PUBLIC groomlight::bundle groomlight::scene groomlight::stage1 groomlight::stage2 groomlight::geometry groomlight::render
  PRIVATE groomlight::splat nlohmann_json::nlohmann_json groomlight_warnings)

if(GROOMLIGHT_BUILD_TESTS)
  groomlight_add_gtest(groomlight_apply_tests SOURCES groom_transfer_test.cpp material_edit_test.cpp strand_edits_test.cpp
    LIBS groomlight::apply groomlight::geometry LABELS unit)
endif()

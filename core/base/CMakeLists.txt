add_library(groomlight_base log.cpp status.cpp binary_reader.cpp digest.cpp)
add_library(groomlight::base ALIAS groomlight_base)
target_include_directories(groomlight_base PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(groomlight_base
  PUBLIC absl::status absl::statusor spdlog::spdlog
  PRIVATE OpenSSL::Crypto groomlight_warnings)

if(GROOMLIGHT_BUILD_TESTS)
  groomlight_add_gtest(groomlight_base_tests SOURCES base_test.cpp
    LIBS groomlight::base LABELS unit)
endif()

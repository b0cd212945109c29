# Cross-module and end-to-end tests (real binaries, real files).
groomlight_add_gtest(groomlight_cli_tests SOURCES cli_test.cpp
  LIBS groomlight::geometry nlohmann_json::nlohmann_json LABELS integration)
add_dependencies(groomlight_cli_tests groomlight)

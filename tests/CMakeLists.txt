# Cross-module and end-to-end tests (real binaries, real files).
groomlight_add_gtest(groomlight_cli_tests SOURCES cli_test.cpp
  LIBS groomlight::geometry nlohmann_json::nlohmann_json LABELS integration)
add_dependencies(groomlight_cli_tests groomlight)

# The service end to end: the real groomlightd on 127.0.0.1 port 0.
groomlight_add_gtest(groomlight_service_tests SOURCES service_test.cpp
  LIBS groomlight::client_service groomlight::pipeline groomlight::synth groomlight::capture nlohmann_json::nlohmann_json
  LABELS integration)
add_dependencies(groomlight_service_tests groomlightd)
target_compile_definitions(groomlight_service_tests PRIVATE GROOMLIGHTD="$<TARGET_FILE:groomlightd>")

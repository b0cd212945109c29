# The groomlight command-line tool. Local commands call the core directly; service commands
# (upload, submit, watch, ...) arrive with the daemon.
add_executable(groomlight main.cpp commands/strands_commands.cpp commands/capture_commands.cpp
  commands/bsdf_commands.cpp commands/render_commands.cpp commands/synth_commands.cpp
  commands/fit_commands.cpp)
target_link_libraries(groomlight PRIVATE groomlight::geometry groomlight::capture groomlight::bsdf groomlight::render groomlight::synth groomlight::fit groomlight::stage2 groomlight::pipeline
  CLI11::CLI11 nlohmann_json::nlohmann_json groomlight_warnings)
target_compile_definitions(groomlight PRIVATE GROOMLIGHT_DEFAULT_DATA_DIR="${GROOMLIGHT_SHARED_DATA}")

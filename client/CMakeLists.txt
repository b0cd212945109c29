# The groomlight command-line tool. Local commands call the core directly; service commands talk
# to groomlightd through the client library below.
add_library(groomlight_client_service service/service_client.cpp)
add_library(groomlight::client_service ALIAS groomlight_client_service)
target_link_libraries(groomlight_client_service PUBLIC groomlight::proto groomlight::base PRIVATE groomlight_warnings)

add_executable(groomlight main.cpp commands/strands_commands.cpp commands/capture_commands.cpp
  commands/bsdf_commands.cpp commands/render_commands.cpp commands/synth_commands.cpp
  commands/fit_commands.cpp commands/export_commands.cpp commands/edit_commands.cpp commands/eval_commands.cpp commands/service_commands.cpp commands/progress.cpp)
target_link_libraries(groomlight PRIVATE groomlight::geometry groomlight::capture groomlight::bsdf groomlight::render groomlight::scene groomlight::synth
  groomlight::stage1 groomlight::stage2 groomlight::bundle groomlight::apply groomlight::pbrt groomlight::pipeline groomlight::evaluation groomlight::client_service groomlight::parallel
  CLI11::CLI11 nlohmann_json::nlohmann_json groomlight_warnings)
target_compile_definitions(groomlight PRIVATE GROOMLIGHT_DEFAULT_DATA_DIR="${GROOMLIGHT_SHARED_DATA}")

# groomlightd: the gRPC daemon around the core (job store, blob store, job queues, services).
add_library(groomlight_server state_store.cpp blob_store.cpp capture_library.cpp command.cpp fit_process.cpp slurm_executor.cpp job_runner.cpp garbage_collector.cpp
  service.cpp)
add_library(groomlight::server ALIAS groomlight_server)
target_link_libraries(groomlight_server
  PUBLIC groomlight::proto groomlight::base
  PRIVATE groomlight::pipeline groomlight::parallel groomlight::bundle groomlight::scene groomlight::capture SQLite::SQLite3 TBB::tbb
  nlohmann_json::nlohmann_json groomlight_warnings)

# The flags alone (CLI11, no gRPC): what the daemon.ini fuzzer needs.
add_library(groomlight_daemon_flags daemon_flags.cpp)
target_include_directories(groomlight_daemon_flags PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(groomlight_daemon_flags PUBLIC CLI11::CLI11 groomlight::base PRIVATE groomlight_warnings)

add_executable(groomlightd main.cpp)
target_link_libraries(groomlightd PRIVATE groomlight::server groomlight_daemon_flags gRPC::grpc++_reflection CLI11::CLI11
  groomlight_warnings)

if(GROOMLIGHT_BUILD_TESTS)
  groomlight_add_gtest(groomlight_daemon_flags_tests SOURCES daemon_flags_test.cpp LIBS groomlight_daemon_flags
    LABELS unit)
  target_compile_definitions(groomlight_daemon_flags_tests PRIVATE GROOMLIGHT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  groomlight_add_gtest(groomlight_server_unit_tests SOURCES blob_store_test.cpp command_test.cpp
    LIBS groomlight::server LABELS unit)
  # The systemd unit, checked by systemd itself against the binary it starts.
  add_test(NAME deploy_systemd_unit COMMAND bash ${PROJECT_SOURCE_DIR}/deploy/check_unit.sh
    ${PROJECT_SOURCE_DIR}/deploy/groomlightd.service $<TARGET_FILE:groomlightd>)
  set_tests_properties(deploy_systemd_unit PROPERTIES LABELS unit)
endif()

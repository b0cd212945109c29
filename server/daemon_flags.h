// Every flag of groomlightd, also read from a --config file (TOML or INI, key = value), each
// checked by value: a bad one stops the daemon before it starts, naming the flag.
#pragma once

#include <cstdint>
#include <string>

#include "server/daemon_options.h"

namespace CLI {
class App;
}

namespace groomlight::server {

struct DaemonFlags {
    std::string listen = "127.0.0.1:50151", state_dir, port_file, tokens, tls_cert, tls_key;
    RunnerOptions runner;
    Limits limits;
    int64_t max_blob_mib = 4096;
    double drain_timeout_s = 30;
    double partial_upload_max_age_s = 86400;  ///< untouched partial uploads are removed after this
    int64_t min_free_mib = 64;  ///< below this free on the state disk the daemon serves read-only
    std::string log_level = "info";
};

void AddDaemonFlags(CLI::App& app, DaemonFlags& flags);

}  // namespace groomlight::server

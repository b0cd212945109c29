// Every flag of groomlightd, also read from a --config file (TOML or INI, key = value), each
// checked by value: a bad one stops the daemon before it starts, naming the flag.
#pragma once

#include <cstdint>
#include <istream>
#include <string>

#include "core/base/status.h"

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
    /// Unreferenced blobs untouched this long are garbage; collections run this often (0 = only on demand).
    double blob_gc_min_age_s = 86400, blob_gc_every_s = 3600;
    int64_t min_free_mib = 64;  ///< below this free on the state disk the daemon serves read-only
    std::string log_level = "info";
};

void AddDaemonFlags(CLI::App& app, DaemonFlags& flags);

/// Every key of a --config file (`key = value` lines; `#` and `;` comments, `[sections]`) must
/// be one of `app`'s long flags without the dashes: an unknown or misspelt key is an error
/// naming `name`, the line and the key, with the nearest flag as a suggestion.
Status CheckConfigKeys(const CLI::App& app, std::istream& text, const std::string& name);

/// The value of --config FILE / --config=FILE in argv, or "".
std::string ConfigFileArgument(int argc, const char* const* argv);

}  // namespace groomlight::server

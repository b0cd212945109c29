// groomlightd's --config file (TOML or INI): parsed into the daemon's flags with every range
// checked; a bad file is a usage error, never a crash.
#include <sstream>
#include <string>

#include <CLI/CLI.hpp>

#include "fuzz/fuzz_target.h"
#include "server/daemon_flags.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    std::istringstream in(std::string(reinterpret_cast<const char*>(data), size));
    CLI::App app;
    groomlight::server::DaemonFlags flags;
    groomlight::server::AddDaemonFlags(app, flags);
    std::istringstream keys(in.str());
    if (!groomlight::server::CheckConfigKeys(app, keys, "fuzz input").ok()) return 0;
    try {
        app.parse_from_stream(in);
    } catch (const CLI::Error&) {}
    return 0;
}

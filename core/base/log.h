// The one logging entry point (spdlog 1.10). Library code logs through named loggers
// ("core.geometry", "core.render", "server.jobs", ...), never through spdlog's default logger.
#pragma once

#include <memory>
#include <string>
#include <string_view>

#include <spdlog/logger.h>

namespace groomlight {

/// Returns the logger called `name`, creating it (stderr sink, shared level) on first use.
std::shared_ptr<spdlog::logger> GetLogger(std::string_view name);

/// Sets the level of every logger ("trace", "debug", "info", "warn", "error", "off"), then
/// applies SPDLOG_LEVEL from the environment (e.g. SPDLOG_LEVEL=core.render=debug).
/// Returns false when `level` is not a level name.
bool InitLogging(std::string_view level);

}  // namespace groomlight

#include "core/base/log.h"

#include <mutex>

#include <spdlog/cfg/env.h>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

namespace groomlight {
namespace {

std::mutex& LoggerMutex() {
    static std::mutex mutex;
    return mutex;
}

spdlog::level::level_enum& DefaultLevel() {
    static spdlog::level::level_enum level = spdlog::level::warn;
    return level;
}

}  // namespace

std::shared_ptr<spdlog::logger> GetLogger(std::string_view name) {
    std::lock_guard<std::mutex> lock(LoggerMutex());
    std::string key(name);
    if (auto existing = spdlog::get(key)) return existing;
    auto logger = spdlog::stderr_color_mt(key);
    logger->set_pattern("%Y-%m-%dT%H:%M:%S.%e %^%l%$ [%n] %v");
    logger->set_level(DefaultLevel());
    return logger;
}

bool InitLogging(std::string_view level) {
    auto parsed = spdlog::level::from_str(std::string(level));
    if (parsed == spdlog::level::off && level != "off") return false;
    {
        std::lock_guard<std::mutex> lock(LoggerMutex());
        DefaultLevel() = parsed;
    }
    spdlog::set_level(parsed);
    spdlog::cfg::load_env_levels();
    return true;
}

}  // namespace groomlight

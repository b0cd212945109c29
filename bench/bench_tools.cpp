#include "bench/bench_tools.h"

#include <fcntl.h>
#include <spawn.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <sstream>

#include "core/base/strings.h"

extern char** environ;

namespace groomlight::bench {
namespace {

ToolRun Spawn(const std::vector<std::string>& argv, const fs::path& log) {
    ToolRun r;
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_addopen(&actions, STDOUT_FILENO, log.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
    posix_spawn_file_actions_adddup2(&actions, STDOUT_FILENO, STDERR_FILENO);
    std::vector<char*> args;
    for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
    args.push_back(nullptr);
    {
        std::ofstream l(log, std::ios::app);
        l << "\n$";
        for (const std::string& a : argv) l << " " << a;
        l << "\n";
    }
    pid_t pid = 0;
    const auto start = std::chrono::steady_clock::now();
    int err = posix_spawn(&pid, argv[0].c_str(), &actions, nullptr, args.data(), environ);
    posix_spawn_file_actions_destroy(&actions);
    if (err != 0) {
        std::fprintf(stderr, "cannot run %s\n", argv[0].c_str());
        return r;
    }
    int status = 0;
    rusage usage{};
    wait4(pid, &status, 0, &usage);
    r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    r.peak_mib = double(usage.ru_maxrss) / 1024.0;
    r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    return r;
}

}  // namespace

ToolRun RunGroomlight(const std::vector<std::string>& args, const fs::path& log) {
    // GROOMLIGHT_BENCH_TOOL: another groomlight binary (a copy, so that a rebuild of build/bin
    // during a long benchmark does not change the tool half-way).
    const char* tool = std::getenv("GROOMLIGHT_BENCH_TOOL");
    std::vector<std::string> argv{tool && *tool ? std::string(tool) : std::string(GROOMLIGHT_BIN_DIR) + "/groomlight"};
    argv.insert(argv.end(), args.begin(), args.end());
    return Spawn(argv, log);
}

nlohmann::json ReadJson(const fs::path& path) {
    std::ifstream in(path);
    if (!in) return nullptr;
    nlohmann::json j = nlohmann::json::parse(in, nullptr, false);
    return j.is_discarded() ? nlohmann::json() : j;
}

void WriteText(const fs::path& path, const std::string& text) {
    fs::create_directories(path.parent_path());
    std::ofstream(path) << text;
}

bool EnsureCapture(const fs::path& dir, const std::string& preset, const std::vector<std::string>& overrides, int seed,
                   const fs::path& log) {
    std::vector<std::string> args{"synth",   "--preset",   preset, "--seed", std::to_string(seed),
                                  "--quiet", "--overwrite"};
    for (const std::string& o : overrides) {
        args.push_back("--set");
        args.push_back(o);
    }
    args.push_back("--out");
    args.push_back(dir.string());
    std::string stamp;
    for (const std::string& a : args) stamp += a + "\n";
    std::ifstream old(dir / "bench_args");
    std::stringstream had;
    had << old.rdbuf();
    if (fs::exists(dir / "capture.json") && had.str() == stamp) return true;
    std::printf("  synth %s (seed %d%s) ...\n", preset.c_str(), seed, overrides.empty() ? "" : ", overrides");
    std::fflush(stdout);
    if (!RunGroomlight(args, log).ok()) return false;
    WriteText(dir / "bench_args", stamp);
    return true;
}

FitRun FitOnce(const fs::path& capture, const fs::path& out, const FitSpec& spec, bool refit, const fs::path& log) {
    FitRun f;
    nlohmann::json kept = ReadJson(out / "fit_run.json");
    if (!refit && kept.is_object() && kept.value("ok", false) && fs::exists(out / "appearance.json")) {
        f.ok = true;
        f.seconds = kept.value("seconds", 0.0);
        f.peak_mib = kept.value("peak_mib", 0.0);
        return f;
    }
    fs::remove_all(out);
    fs::create_directories(out);
    if (spec.stage == "2")
        for (const char* file : {"appearance.json", "sigma_a.exr", "rotation.exr"})
            fs::copy_file(spec.stage1_from / file, out / file, fs::copy_options::overwrite_existing);
    WriteText(out / "fit_config.json", spec.config.dump(2));
    std::vector<std::string> args{"fit",      "--local",    capture.string(),
                                  "-o",       out.string(), "--stage",
                                  spec.stage, "--config",   (out / "fit_config.json").string(),
                                  "--quiet"};
    if (!spec.variant.empty()) {
        args.push_back("--variant");
        args.push_back(spec.variant);
    }
    ToolRun r = RunGroomlight(args, log);
    f.ok = r.ok();
    f.seconds = r.seconds;
    f.peak_mib = r.peak_mib;
    WriteText(out / "fit_run.json",
              nlohmann::json{{"ok", f.ok}, {"seconds", f.seconds}, {"peak_mib", f.peak_mib}}.dump(2));
    return f;
}

nlohmann::json EvalOnce(const fs::path& capture, const fs::path& bundle, int spp, int bounces, bool again,
                        const fs::path& log) {
    const fs::path report = bundle / "eval.json";
    nlohmann::json kept = ReadJson(report);
    if (!again && kept.is_object() && kept.value("spp", 0) == spp) return kept;
    ToolRun r =
        RunGroomlight({"eval", "--capture", capture.string(), "--assets", bundle.string(), "--spp", std::to_string(spp),
                       "--bounces", std::to_string(bounces), "--quiet", "--out", report.string()},
                      log);
    if (!r.ok()) return nullptr;
    nlohmann::json j = ReadJson(report);
    j["spp"] = spp;  // also in reports of today's tool; kept for reports written before it said so
    j["eval_seconds"] = r.seconds;
    WriteText(report, j.dump(2));
    return j;
}

bool Plot(const std::vector<std::string>& args, const fs::path& log) {
    std::vector<std::string> argv{"/usr/bin/python3", std::string(GROOMLIGHT_SOURCE_DIR) + "/bench/plots.py"};
    argv.insert(argv.end(), args.begin(), args.end());
    return Spawn(argv, log).ok();
}

std::vector<std::string> SplitList(const std::string& list) {
    std::vector<std::string> out;
    for (std::string_view item : SplitAny(list, ",")) out.emplace_back(item);
    return out;
}

}  // namespace groomlight::bench

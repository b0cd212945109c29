// The admission estimate (core/pipeline/fit_estimate.h) against what the fits take: for each
// capture, stage 1 and then stage 2 run as `groomlight fit --local` child processes, whose
// core-seconds (user + system) and peak resident memory come from wait4. Prints medians of
// --repeats runs and the ratio estimate / measured, which should be at least 1.
//
//   bench_fit_estimate [--repeats N] CAPTURE...
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include "bench/bench_stats.h"
#include "core/capture/manifest.h"
#include "core/pipeline/fit_estimate.h"

namespace fs = std::filesystem;
using namespace groomlight;

namespace {

struct Measured {
    double core_seconds = 0, peak_bytes = 0;
    bool ok = false;
};

// Runs the tool with `args` and returns its own resource use.
Measured RunTool(const std::vector<std::string>& args) {
    std::vector<char*> argv;
    for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    pid_t pid = fork();
    if (pid == 0) {
        execv(argv[0], argv.data());
        _exit(127);
    }
    int status = 0;
    rusage u{};
    wait4(pid, &status, 0, &u);
    Measured m;
    m.ok = WIFEXITED(status) && WEXITSTATUS(status) == 0;
    m.core_seconds =
        double(u.ru_utime.tv_sec + u.ru_stime.tv_sec) + 1e-6 * double(u.ru_utime.tv_usec + u.ru_stime.tv_usec);
    m.peak_bytes = double(u.ru_maxrss) * 1024.0;
    return m;
}

}  // namespace

int main(int argc, char** argv) {
    int repeats = 3;
    std::vector<std::string> captures;
    for (int i = 1; i < argc; ++i) {
        std::string a = argv[i];
        if (a == "--repeats" && i + 1 < argc) repeats = std::max(1, std::atoi(argv[++i]));
        else captures.push_back(a);
    }
    if (captures.empty()) {
        std::fprintf(stderr, "usage: bench_fit_estimate [--repeats N] CAPTURE...\n");
        return 2;
    }
    const std::string tool = GROOMLIGHT_BIN_DIR "/groomlight";
    std::printf("%-12s %5s %12s %12s %7s %12s %12s %7s\n", "capture", "stage", "est. memory", "peak RSS", "ratio",
                "est. core-s", "core-s", "ratio");
    for (const std::string& dir : captures) {
        auto cap = capture::LoadCapture(dir);
        if (!cap.ok()) return std::fprintf(stderr, "%s\n", std::string(cap.status().message()).c_str()), 1;
        auto extent = pipeline::MeasureSceneExtent(*cap);
        if (!extent.ok()) return std::fprintf(stderr, "%s\n", std::string(extent.status().message()).c_str()), 1;
        const fs::path out = fs::temp_directory_path() / ("bench_fit_estimate_" + std::to_string(getpid()));
        std::vector<double> seconds[2], bytes[2];
        for (int r = 0; r < repeats; ++r) {
            fs::remove_all(out);
            for (int stage = 1; stage <= 2; ++stage) {
                Measured m = RunTool(
                    {tool, "fit", "--local", dir, "-o", out.string(), "--stage", std::to_string(stage), "--quiet"});
                if (!m.ok) return std::fprintf(stderr, "fit of %s stage %d failed\n", dir.c_str(), stage), 1;
                seconds[stage - 1].push_back(m.core_seconds);
                bytes[stage - 1].push_back(m.peak_bytes);
            }
        }
        fs::remove_all(out);
        for (int stage = 1; stage <= 2; ++stage) {
            pipeline::FitEstimate e = pipeline::EstimateJob(*cap, *extent, {}, stage);
            const double s = bench::Median(seconds[stage - 1]), b = bench::Median(bytes[stage - 1]);
            std::printf("%-12s %5d %12s %12s %7.2f %12.1f %12.1f %7.2f\n", fs::path(dir).filename().c_str(), stage,
                        pipeline::FormatBytes(e.peak_bytes()).c_str(), pipeline::FormatBytes(b).c_str(),
                        e.peak_bytes() / b, e.core_seconds, s, e.core_seconds / s);
        }
    }
    std::printf("(medians of %d runs; peak RSS includes the tool's libraries, about 145 MiB)\n", repeats);
    return 0;
}

// What the evaluation benchmarks (bench_table1, bench_pareto, bench_stability) share: they drive
// the `groomlight` tool itself (synth, fit --local, eval) as child processes, so every figure is
// what a user's command gives, and each run's wall time and peak memory are its own (wait4).
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace groomlight::bench {

namespace fs = std::filesystem;

struct ToolRun {
    int exit_code = -1;
    double seconds = 0, peak_mib = 0;
    bool ok() const { return exit_code == 0; }
};

/// Runs build/bin/groomlight with `args`, its stdout and stderr appended to `log`.
ToolRun RunGroomlight(const std::vector<std::string>& args, const fs::path& log);

/// A synthetic capture in `dir` from `preset` with `overrides` (synth --set) and `seed`; made
/// again only when `dir` lacks one made from the same arguments (recorded in DIR/bench_args).
bool EnsureCapture(const fs::path& dir, const std::string& preset, const std::vector<std::string>& overrides, int seed,
                   const fs::path& log);

nlohmann::json ReadJson(const fs::path& path);  ///< null when missing or unreadable
void WriteText(const fs::path& path, const std::string& text);

/// One fit of a capture: `groomlight fit --local` with a FIT.json, timed. A stage-2 fit starts
/// from a copy of `stage1_from`'s stage-1 files. Kept in `out` (with its time in fit_run.json)
/// and reused when present unless `refit`.
struct FitSpec {
    std::string stage = "1";  ///< "1", "2" or "both"
    std::string variant;  ///< "" = the config's
    nlohmann::json config = nlohmann::json::object();
    fs::path stage1_from;  ///< for stage "2"
};
struct FitRun {
    bool ok = false;
    double seconds = 0, peak_mib = 0;
};
FitRun FitOnce(const fs::path& capture, const fs::path& out, const FitSpec& spec, bool refit, const fs::path& log);

/// `groomlight eval --json` of a bundle (kept in OUT/eval.json, reused unless `again`).
nlohmann::json EvalOnce(const fs::path& capture, const fs::path& bundle, int spp, int bounces, bool again,
                        const fs::path& log);

/// Runs bench/plots.py (Debian's python3-matplotlib) with `args`; false when it fails.
bool Plot(const std::vector<std::string>& args, const fs::path& log);

/// "a,b,c" as its items (empty items dropped).
std::vector<std::string> SplitList(const std::string& list);

}  // namespace groomlight::bench

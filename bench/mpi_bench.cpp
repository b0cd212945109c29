// Data-parallel fits: stage 1 and stage 2 of `groomlight fit --local` under `mpirun -np N` at 1
// and 2 ranks of one thread each (this machine has 2 cores), on synthetic captures. Prints, per
// capture, stage and N: the median wall time per iteration (stage 1: per optimiser step; stage
// 2: per solver pass), the parallel efficiency against N = 1 of the same run, the bytes summed
// over the ranks per iteration and the root's seconds in those sums (waits for the slowest rank
// included), and each rank's peak memory.
//
//   bench_mpi [--captures small,demo] [--ranks 1,2] [--repeats 3] [--iterations 40] [--out DIR]
//
// Stage 1 runs one fit (no bounce or corrective selection, no held-out render) of --iterations
// steps, so that its time is the optimiser's; stage 2 runs as the fit does (model selection
// and all), on the stage-1 bundle of the N = 1 run.
#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <cstring>
#include <map>
#include <string>
#include <vector>

#include "bench/bench_stats.h"
#include "bench/bench_tools.h"
#include "core/base/strings.h"

using namespace groomlight;
using namespace groomlight::bench;
using nlohmann::json;

namespace {

struct Args {
    std::vector<std::string> captures{"small", "demo"};
    std::vector<int> ranks{1, 2};
    int repeats = 3, iterations = 40;
    fs::path out = fs::path(GROOMLIGHT_BENCH_DATA) / "mpi";
};

// The stage's JSON line from `mpirun -np N groomlight fit ...`, or null when it failed.
json FitUnderMpirun(int ranks, const std::vector<std::string>& fit_args, const fs::path& log) {
    std::string cmd = StrCat("mpirun --allow-run-as-root --oversubscribe --bind-to core -np ", ranks, " ",
                             GROOMLIGHT_BIN_DIR, "/groomlight");
    for (const std::string& a : fit_args) cmd += " '" + a + "'";
    cmd += " 2>>'" + log.string() + "'";
    FILE* pipe = popen(cmd.c_str(), "r");
    std::string out;
    std::array<char, 4096> buf{};
    for (size_t n; pipe && (n = fread(buf.data(), 1, buf.size(), pipe)) > 0;) out.append(buf.data(), n);
    const int status = pipe ? pclose(pipe) : -1;
    if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) return nullptr;
    json last = nullptr;
    for (size_t at = 0, end; at < out.size(); at = end + 1) {
        end = out.find('\n', at);
        if (end == std::string::npos) end = out.size();
        json j = json::parse(out.substr(at, end - at), nullptr, false);
        if (!j.is_discarded() && j.contains("parallel")) last = j;
    }
    return last;
}

struct Figures {
    std::vector<double> per_iteration_s;
    double bytes_per_iteration = 0, reduce_s_per_iteration = 0;
    std::vector<double> peak_mib;
};

// Runs one stage `repeats` times at `ranks`; per-iteration times of every run.
Figures Measure(const Args& a, int ranks, int stage, const fs::path& capture, const fs::path& bundle,
                const fs::path& config, const fs::path& log) {
    Figures f;
    for (int r = 0; r < a.repeats; ++r) {
        std::vector<std::string> args{
            "fit",       "--local", capture.string(), "-o",     bundle.string(), "--stage",      std::to_string(stage),
            "--threads", "1",       "--quiet",        "--json", "--config",      config.string()};
        json j = FitUnderMpirun(ranks, args, log);
        if (j.is_null()) {
            std::fprintf(stderr, "fit failed (stage %d, %d ranks): see %s\n", stage, ranks, log.c_str());
            return f;
        }
        const double steps = stage == 1 ? j["iterations"].get<double>() : j["passes"].get<double>();
        f.per_iteration_s.push_back(j["seconds"].get<double>() / steps);
        f.bytes_per_iteration = j["parallel"]["bytes_reduced"].get<double>() / steps;
        f.reduce_s_per_iteration = j["parallel"]["seconds_reducing"].get<double>() / steps;
        f.peak_mib = j["parallel"]["peak_rss_mib_per_rank"].get<std::vector<double>>();
    }
    return f;
}

void PrintRow(const std::string& capture, int stage, int ranks, const Figures& f, double baseline) {
    if (f.per_iteration_s.empty()) return;
    const double t = Median(f.per_iteration_s);
    std::string peaks;
    for (double m : f.peak_mib) peaks += StrCat(peaks.empty() ? "" : " / ", int(m + 0.5));
    std::printf("%-6s  %d  %5d  %9.4f  %9.2f  %9.1f %%  %12.0f  %9.5f  %s\n", capture.c_str(), stage, ranks, t,
                baseline / t, 100 * baseline / (t * ranks), f.bytes_per_iteration, f.reduce_s_per_iteration,
                peaks.c_str());
}

Args Parse(int argc, char** argv) {
    Args a;
    for (int i = 1; i + 1 < argc; i += 2) {
        std::string k = argv[i], v = argv[i + 1];
        if (k == "--captures") a.captures = SplitList(v);
        else if (k == "--repeats") a.repeats = std::max(1, std::atoi(v.c_str()));
        else if (k == "--iterations") a.iterations = std::max(1, std::atoi(v.c_str()));
        else if (k == "--out") a.out = v;
        else if (k == "--ranks") {
            a.ranks.clear();
            for (const std::string& n : SplitList(v)) a.ranks.push_back(std::max(1, std::atoi(n.c_str())));
        }
    }
    return a;
}

}  // namespace

int main(int argc, char** argv) {
    const Args a = Parse(argc, argv);
    fs::create_directories(a.out);
    const fs::path log = a.out / "bench_mpi.log", config = a.out / "FIT.json";
    WriteText(
        config,
        json{{"iterations", a.iterations}, {"select_bounces", false}, {"select_correctives", false}, {"heldout_spp", 0}}
            .dump());
    std::printf("capture stage ranks  s/iter     speed-up  efficiency  bytes/iter    s reducing  peak MiB per rank\n");
    for (const std::string& name : a.captures) {
        const fs::path capture = a.out / name;
        if (!EnsureCapture(capture, name, {}, 1, log)) {
            std::fprintf(stderr, "synth %s failed: see %s\n", name.c_str(), log.c_str());
            return 1;
        }
        std::map<int, Figures> stage1, stage2;
        for (int n : a.ranks)
            stage1[n] = Measure(a, n, 1, capture, a.out / (name + "_np" + std::to_string(n)), config, log);
        for (int n : a.ranks) {
            // Stage 2 starts from the N = 1 stage-1 bundle, so every N solves the same problem.
            const fs::path bundle = a.out / (name + "_s2_np" + std::to_string(n));
            fs::remove_all(bundle);
            fs::create_directories(bundle);
            for (const char* f : {"appearance.json", "sigma_a.exr", "rotation.exr"})
                fs::copy_file(a.out / (name + "_np" + std::to_string(a.ranks.front())) / f, bundle / f);
            stage2[n] = Measure(a, n, 2, capture, bundle, config, log);
        }
        for (auto* stage : {&stage1, &stage2}) {
            const Figures& base = (*stage)[a.ranks.front()];
            if (base.per_iteration_s.empty()) continue;
            const double baseline = Median(base.per_iteration_s) * a.ranks.front();
            for (int n : a.ranks) PrintRow(name, stage == &stage1 ? 1 : 2, n, (*stage)[n], baseline);
        }
    }
    std::printf(
        "(medians of %d runs; efficiency = T(1) / (N T(N)); bytes: doubles summed over the ranks, 0 at N = 1; "
        "this process %.0f MiB)\n",
        a.repeats, PeakRssMiB());
    return 0;
}

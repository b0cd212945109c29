// Stage-1 benchmark: the cached/re-weighted engine against re-tracing every iteration, on a
// synthetic capture (default: the `small` preset, generated once under build/bench-data/).
// Prints wall time per iteration (median) and to the end of the run, held-out PSNR from fresh
// renders, the per-iteration ratio, and the peak memory of each mode (each mode runs in its own
// child process so that its peak is its own).
//
//   bench_stage1 [--preset small|demo] [--capture DIR] [--iterations N] [--retrace-iterations M]
//   bench_stage1 --table1 [--variants orig,nocorr,full] ...   held-out PSNR of the variants instead
//   --config FIT.json   stage-1 options as `groomlight fit --config` reads them (the variant and the
//                       iteration count still come from the flags)
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "core/base/strings.h"
#include "core/capture/manifest.h"
#include "core/stage1/stage1_fit.h"
#include "core/geometry/scalp_map.h"
#include "core/pipeline/fit_config.h"
#include "core/synth/synthesize.h"

#include "bench/bench_stats.h"

using namespace groomlight;
using bench::PeakRssMiB;

namespace {

stage1::Stage1Options g_options;  // --config, else the defaults
bool g_table1 = false;
int g_eval_spp = 256;  // a 32-spp render caps held-out PSNR near 33 dB by its own noise

struct ModeResult {
    double per_iteration_s = 0, total_s = 0, heldout_db = 0, peak_mib = 0;
    int iterations = 0;
    stage1::CorrectiveChoice correctives;
};

ModeResult RunMode(const capture::Capture& cap, bool retrace, int iterations,
                   stage1::Variant variant = stage1::Variant::kFull) {
    stage1::Stage1Options o = g_options;
    o.variant = variant;
    // The engine comparison times one fit; the corrective selection (three fits) is Table 1's.
    if (!g_table1) o.select_correctives = false;
    o.iterations = iterations;
    o.retrace_every_iteration = retrace;
    o.validate_every = 0;
    o.patience = 0;
    std::vector<double> stamps;
    auto start = std::chrono::steady_clock::now();
    stage1::Stage1Control control;
    control.progress = [&](const stage1::Stage1Progress&) {
        stamps.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
    };
    auto r = stage1::FitStage1(cap, o, control);
    ModeResult m;
    if (!r.ok()) {
        std::fprintf(stderr, "fit failed: %s\n", std::string(r.status().message()).c_str());
        return m;
    }
    std::vector<double> dt;
    for (size_t i = 1; i < stamps.size(); ++i) dt.push_back(stamps[i] - stamps[i - 1]);
    std::sort(dt.begin(), dt.end());
    m.per_iteration_s = dt.empty() ? r->seconds : dt[dt.size() / 2];
    m.total_s = r->seconds;
    m.iterations = r->iterations_run;
    m.correctives = r->correctives;
    if (g_eval_spp > 0) {  // --eval-spp 0 skips the held-out renders (for profiling the fit alone)
        auto scene = scene::LoadCaptureScene(cap);
        auto score = stage1::RenderHeldOut(cap, *scene, r->params, r->point_uvw, g_eval_spp, o.bounces, o.rr_depth);
        m.heldout_db = score.ok() ? score->mean_psnr_db : 0;
    }
    m.peak_mib = PeakRssMiB();
    return m;
}

// Runs one mode in a child process and reads its figures back through a pipe.
ModeResult InChild(const capture::Capture& cap, bool retrace, int iterations,
                   stage1::Variant variant = stage1::Variant::kFull) {
    int fd[2];
    if (pipe(fd) != 0) return {};
    pid_t pid = fork();
    if (pid == 0) {
        close(fd[0]);
        ModeResult m = RunMode(cap, retrace, iterations, variant);
        ssize_t n = write(fd[1], &m, sizeof(m));
        _exit(n == ssize_t(sizeof(m)) ? 0 : 1);
    }
    close(fd[1]);
    ModeResult m;
    ssize_t n = read(fd[0], &m, sizeof(m));
    close(fd[0]);
    int status = 0;
    waitpid(pid, &status, 0);
    if (n != ssize_t(sizeof(m))) std::fprintf(stderr, "child failed\n");
    return m;
}

}  // namespace

int main(int argc, char** argv) {
    std::string preset = "small", dir;
    int iterations = 200, retrace_iterations = 20;
    std::string variants = "orig,nocorr,full";
    for (int i = 1; i < argc; ++i) {
        std::string a = argv[i];
        auto next = [&] { return i + 1 < argc ? std::string(argv[++i]) : std::string(); };
        if (a == "--preset") preset = next();
        else if (a == "--capture") dir = next();
        else if (a == "--iterations") iterations = std::stoi(next());
        else if (a == "--retrace-iterations") retrace_iterations = std::stoi(next());
        else if (a == "--table1") g_table1 = true;
        else if (a == "--variants") variants = next();
        else if (a == "--config") {
            pipeline::FitConfig config;
            Status read = pipeline::ApplyFitConfigFile(next(), config);
            if (!read.ok()) {
                std::fprintf(stderr, "%s\n", std::string(read.message()).c_str());
                return ExitCodeFor(read);
            }
            g_options = config.stage1;
        } else if (a == "--eval-spp") g_eval_spp = std::stoi(next());
        else {
            std::fprintf(
                stderr, "usage: bench_stage1 [--preset P] [--capture DIR] [--iterations N] [--retrace-iterations M]\n");
            return 2;
        }
    }
    if (dir.empty()) {
        dir = std::string(GROOMLIGHT_BENCH_DATA) + "/" + preset;
        if (!std::filesystem::exists(dir + "/capture.json"))
            std::printf("generating the %s capture in %s ...\n", preset.c_str(), dir.c_str());
        Status made = synth::EnsurePresetCapture(preset, dir, GROOMLIGHT_SHARED_DATA);
        if (!made.ok()) {
            std::fprintf(stderr, "%s\n", std::string(made.message()).c_str());
            return ExitCodeFor(made);
        }
    }
    auto cap = capture::LoadCapture(dir);
    if (!cap.ok()) {
        std::fprintf(stderr, "%s\n", std::string(cap.status().message()).c_str());
        return 1;
    }
    std::printf("capture %s: %zu cameras x %zu lights, %dx%d\n", dir.c_str(), cap->cameras.size(), cap->lights.size(),
                cap->cameras[0].width, cap->cameras[0].height);
    std::printf("stage 1, variant full, batch 8, cache 4 spp; held-out PSNR from fresh %d-spp renders\n", g_eval_spp);
    if (g_table1) {
        // The paper's Table 1 ablation on this capture: held-out PSNR of the three variants.
        std::printf("%-8s %14s %12s %10s  %s\n", "variant", "held-out dB", "total s", "peak MiB",
                    "corrective selection (held-back lights, with / without)");
        for (std::string_view piece : SplitAny(variants, ",")) {
            std::string name(piece);
            auto v = stage1::ParseVariant(name);
            if (!v.ok()) {
                std::fprintf(stderr, "%s\n", std::string(v.status().message()).c_str());
                return 2;
            }
            ModeResult m = InChild(*cap, false, iterations, *v);
            const stage1::CorrectiveChoice& c = m.correctives;
            std::string choice = c.tried ? StrCat(c.kept ? "kept" : "dropped", ": ", c.full_db, " / ", c.without_db,
                                                  " dB over ", c.frames, " frames")
                                         : "";
            std::printf("%-8s %14.3f %12.1f %10.0f  %s\n", name.c_str(), m.heldout_db, m.total_s, m.peak_mib,
                        choice.c_str());
        }
        return 0;
    }
    ModeResult cached = InChild(*cap, false, iterations);
    ModeResult retrace = InChild(*cap, true, retrace_iterations);
    std::printf("%-24s %14s %12s %12s %14s %10s\n", "mode", "s/iteration", "iterations", "total s", "held-out dB",
                "peak MiB");
    std::printf("%-24s %14.4f %12d %12.1f %14.2f %10.0f\n", "cached + re-weighted", cached.per_iteration_s,
                cached.iterations, cached.total_s, cached.heldout_db, cached.peak_mib);
    std::printf("%-24s %14.4f %12d %12.1f %14.2f %10.0f\n", "re-trace every iteration", retrace.per_iteration_s,
                retrace.iterations, retrace.total_s, retrace.heldout_db, retrace.peak_mib);
    std::printf("per-iteration ratio (re-trace / cached): %.2fx (same batch, same spp per image)\n",
                cached.per_iteration_s > 0 ? retrace.per_iteration_s / cached.per_iteration_s : 0.0);
    std::printf("re-trace to the cached run's iteration count would take %.0f s\n",
                retrace.per_iteration_s * cached.iterations);
    return 0;
}

// Stage-2 benchmark on a synthetic capture with a stage-1 fit (both made once under
// build/bench-data/ unless given): CGLS against Adam on the same objective and data, passes over
// the data and wall time until each reaches the same held-back loss; the model that selection
// chooses against the paper's configuration (coefficients and held-out PSNR of each); wall time
// and peak memory of each run (each in its own child process so that its peak is its own).
//
//   bench_stage2 [--preset small|demo] [--capture DIR --assets DIR] [--adam-iterations N] [--no-paper]
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <cstring>
#include <filesystem>
#include <string>

#include "core/capture/manifest.h"
#include "core/bundle/asset_bundle.h"
#include "core/stage1/stage1_fit.h"
#include "core/stage2/stage2_fit.h"
#include "core/synth/synthesize.h"

#include "bench/bench_stats.h"

using namespace groomlight;
using bench::PeakRssMiB;
namespace fs = std::filesystem;

namespace {

constexpr int kMaxHistory = 800;
struct RunFigures {
    bool ok = false;
    double seconds = 0, solve_seconds = 0, heldout_stage1_db = 0, heldout_db = 0, peak_mib = 0;
    double coefficients = 0, paper_coefficients = 0;
    int passes = 0, view_degree = 0, light_degree = 0, anchors = 0;
    double fraction = 0;
    int history = 0;
    double heldout_loss[kMaxHistory] = {};  // per iteration of the final solve
};

// Everything that reads images happens here, in the child: OpenEXR's and TBB's thread pools must
// not exist in the parent when it forks.
RunFigures Run(const std::string& cap_dir, const std::string& assets_dir, stage2::Stage2Options o) {
    RunFigures f;
    auto cap = capture::LoadCapture(cap_dir);
    auto assets = bundle::ReadBundle(assets_dir);
    if (!cap.ok() || !assets.ok()) {
        std::fprintf(stderr, "cannot read the capture or the stage-1 bundle\n");
        return f;
    }
    auto r = stage2::FitStage2(*cap, assets->stage1, o);
    if (!r.ok()) {
        std::fprintf(stderr, "stage 2 failed: %s\n", std::string(r.status().message()).c_str());
        return f;
    }
    f.ok = true;
    f.seconds = r->seconds;
    f.solve_seconds = r->seconds - r->target_seconds;
    f.heldout_stage1_db = r->heldout_psnr_stage1_db;
    f.heldout_db = r->heldout_psnr_db;
    f.passes = r->passes;
    const auto& c = r->model.config();
    f.view_degree = c.view_degree;
    f.light_degree = c.light_degree;
    f.anchors = c.anchors;
    f.fraction = c.strand_fraction;
    f.coefficients = double(r->model.coeffs().size());
    f.paper_coefficients = double(r->paper_coefficients);
    f.history = std::min<int>(kMaxHistory, int(r->final_history.size()));
    for (int i = 0; i < f.history; ++i) f.heldout_loss[i] = r->final_history[size_t(i)].heldout_loss;
    f.peak_mib = PeakRssMiB();
    return f;
}

RunFigures InChild(const std::string& cap_dir, const std::string& assets_dir, const stage2::Stage2Options& o) {
    int fd[2];
    if (pipe(fd) != 0) return {};
    pid_t pid = fork();
    if (pid == 0) {
        close(fd[0]);
        RunFigures f = Run(cap_dir, assets_dir, o);
        const char* p = reinterpret_cast<const char*>(&f);
        size_t left = sizeof(f);
        while (left > 0) {
            ssize_t n = write(fd[1], p, left);
            if (n <= 0) _exit(1);
            p += n;
            left -= size_t(n);
        }
        _exit(0);
    }
    close(fd[1]);
    RunFigures f;
    char* p = reinterpret_cast<char*>(&f);
    size_t got = 0;
    while (got < sizeof(f)) {
        ssize_t n = read(fd[0], p + got, sizeof(f) - got);
        if (n <= 0) break;
        got += size_t(n);
    }
    close(fd[0]);
    int status = 0;
    waitpid(pid, &status, 0);
    if (got != sizeof(f)) {
        std::fprintf(stderr, "child failed\n");
        return RunFigures{};
    }
    return f;
}

// First iteration (= pass) whose held-back loss is at or below `target`; -1 if none.
int PassesTo(const RunFigures& f, double target) {
    for (int i = 0; i < f.history; ++i)
        if (f.heldout_loss[i] <= target) return i;
    return -1;
}

void PrintRun(const char* name, const RunFigures& f) {
    std::printf(
        "%-22s l_v %d l_l %d k %d f %.2f %12.0f coeffs %8.1f s %6d passes  held-out %.2f -> %.2f dB  peak %6.0f MiB\n",
        name, f.view_degree, f.light_degree, f.anchors, f.fraction, f.coefficients, f.seconds, f.passes,
        f.heldout_stage1_db, f.heldout_db, f.peak_mib);
}

// Makes the preset's capture (if absent) and a 150-iteration stage-1 fit of it (if absent).
int Prepare(const std::string& preset, const std::string& cap_dir, const std::string& assets_dir) {
    if (!fs::exists(cap_dir + "/capture.json"))
        std::printf("generating the %s capture in %s ...\n", preset.c_str(), cap_dir.c_str());
    Status made = synth::EnsurePresetCapture(preset, cap_dir, GROOMLIGHT_SHARED_DATA);
    if (!made.ok()) {
        std::fprintf(stderr, "%s\n", std::string(made.message()).c_str());
        return ExitCodeFor(made);
    }
    auto cap = capture::LoadCapture(cap_dir);
    if (!cap.ok()) {
        std::fprintf(stderr, "%s\n", std::string(cap.status().message()).c_str());
        return 1;
    }
    // A stage-1 bundle older than the capture was fitted to an earlier one (a preset remade).
    std::error_code ec;
    bool stale = fs::exists(assets_dir + "/appearance.json") &&
        fs::last_write_time(assets_dir + "/appearance.json", ec) < fs::last_write_time(cap_dir + "/capture.json", ec);
    if (!fs::exists(assets_dir + "/appearance.json") || stale) {
        std::printf("fitting stage 1 (150 iterations) into %s ...\n", assets_dir.c_str());
        stage1::Stage1Options s1o;
        s1o.iterations = 150;
        auto r = stage1::FitStage1(*cap, s1o);
        if (!r.ok()) {
            std::fprintf(stderr, "%s\n", std::string(r.status().message()).c_str());
            return 1;
        }
        Status w = bundle::WriteBundle(assets_dir, bundle::Stage1Bundle(r->params, *cap));
        if (!w.ok()) {
            std::fprintf(stderr, "%s\n", std::string(w.message()).c_str());
            return 1;
        }
    }
    return 0;
}

enum class Race { kRun, kNothingToReach, kFailed };

// CGLS against Adam on the same objective and data: passes and wall time to the held-back loss
// both reach; kNothingToReach when CGLS never gets below the loss at x = 0.
Race CompareSolvers(const std::string& cap_dir, const std::string& assets_dir, const stage2::Stage2Options& fixed,
                    int adam_iterations, const char* what) {
    stage2::Stage2Options cg = fixed, adam = fixed;
    adam.solver = stage2::Solver::kAdam;
    adam.max_iterations = std::min(adam_iterations, kMaxHistory - 1);
    adam.patience = adam.max_iterations;
    RunFigures rc = InChild(cap_dir, assets_dir, cg), ra = InChild(cap_dir, assets_dir, adam);
    if (!rc.ok || !ra.ok) return Race::kFailed;
    std::printf("CGLS vs Adam on the %s:\n", what);
    PrintRun("fixed model, CGLS", rc);
    PrintRun("fixed model, Adam", ra);
    double best_cg = 1e30, best_adam = 1e30;
    for (int i = 1; i < rc.history; ++i) best_cg = std::min(best_cg, rc.heldout_loss[i]);
    for (int i = 1; i < ra.history; ++i) best_adam = std::min(best_adam, ra.heldout_loss[i]);
    if (rc.history < 2 || !(best_cg < rc.heldout_loss[0])) {
        std::printf("CGLS never gets below the held-back loss at x = 0 (%.4g): no loss to race to\n",
                    rc.heldout_loss[0]);
        return Race::kNothingToReach;
    }
    // The loss both reach: the worse of the two bests.
    double target = std::max(best_cg, best_adam);
    int pc = PassesTo(rc, target), pa = PassesTo(ra, target);
    double sec_per_pass_cg = rc.solve_seconds / std::max(1, rc.passes),
           sec_per_pass_adam = ra.solve_seconds / std::max(1, ra.passes);
    std::printf("held-back loss both reach %.4g (CGLS best %.4g, Adam best %.4g over %d passes)\n", target, best_cg,
                best_adam, ra.history - 1);
    std::printf("passes to it: CGLS %d (%.2f s), Adam %d (%.2f s); ratio Adam / CGLS = %.1fx passes\n", pc,
                pc * sec_per_pass_cg, pa, pa * sec_per_pass_adam, pc > 0 && pa >= 0 ? double(pa) / double(pc) : 0.0);
    return Race::kRun;
}

}  // namespace

int main(int argc, char** argv) {
    setvbuf(stdout, nullptr, _IOLBF, 0);
    std::string preset = "small", cap_dir, assets_dir;
    int adam_iterations = 400;
    bool paper = true;
    for (int i = 1; i < argc; ++i) {
        std::string a = argv[i];
        auto next = [&] { return i + 1 < argc ? std::string(argv[++i]) : std::string(); };
        if (a == "--preset") preset = next();
        else if (a == "--capture") cap_dir = next();
        else if (a == "--assets") assets_dir = next();
        else if (a == "--adam-iterations") adam_iterations = std::stoi(next());
        else if (a == "--no-paper") paper = false;
        else {
            std::fprintf(stderr,
                         "usage: bench_stage2 [--preset small|demo] [--capture DIR --assets DIR] [--adam-iterations N] "
                         "[--no-paper]\n");
            return 2;
        }
    }
    if (cap_dir.empty()) {
        cap_dir = std::string(GROOMLIGHT_BENCH_DATA) + "/" + preset;
        assets_dir = cap_dir + "-stage1";
    }
    if (assets_dir.empty()) {
        std::fprintf(stderr, "--capture needs --assets (a stage-1 bundle)\n");
        return 2;
    }
    // The capture and its stage-1 fit are made (or checked current) in a child process: the
    // parent never starts TBB's threads, so that the measuring children it forks start clean.
    {
        pid_t pid = fork();
        if (pid == 0) _exit(Prepare(preset, cap_dir, assets_dir));
        int status = 0;
        waitpid(pid, &status, 0);
        if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) return 1;
    }
    auto cap = capture::LoadCapture(cap_dir);
    if (!cap.ok()) {
        std::fprintf(stderr, "%s\n", std::string(cap.status().message()).c_str());
        return 1;
    }
    if (assets_dir.empty()) {
        std::fprintf(stderr, "--capture needs --assets (a stage-1 bundle)\n");
        return 2;
    }
    std::printf("capture %s: %zu cameras x %zu lights; stage 1 from %s\n", cap_dir.c_str(), cap->cameras.size(),
                cap->lights.size(), assets_dir.c_str());

    // 1. Model selection (the default job).
    stage2::Stage2Options sel;
    RunFigures selected = InChild(cap_dir, assets_dir, sel);
    if (!selected.ok) return 1;
    PrintRun("selected (CGLS)", selected);

    // 2. CGLS vs Adam on the selected model, same data, same objective.
    stage2::Stage2Options fixed;
    fixed.select = false;
    fixed.model.view_degree = selected.view_degree;
    fixed.model.light_degree = selected.light_degree;
    fixed.model.anchors = selected.anchors;
    fixed.model.strand_fraction = selected.fraction;
    // A model whose held-back loss never falls below its start (the residual dropped) leaves
    // nothing to race to: then the solvers are compared on the whole-image problem, where it does.
    Race race = CompareSolvers(cap_dir, assets_dir, fixed, adam_iterations, "selected model");
    if (race == Race::kNothingToReach) {
        stage2::Stage2Options whole = fixed;
        whole.whole_image = true;
        race = CompareSolvers(cap_dir, assets_dir, whole, adam_iterations, "whole-image (GaussianHair-like) problem");
    }
    if (race == Race::kFailed) return 1;

    // 3. The paper's configuration (l_v = l_l = 3, k = 8, every strand) on the same data.
    if (paper) {
        stage2::Stage2Options p = fixed;
        p.model.view_degree = p.model.light_degree = 3;
        p.model.anchors = 8;
        p.model.strand_fraction = 1.0;
        RunFigures rp = InChild(cap_dir, assets_dir, p);
        if (!rp.ok) return 1;
        PrintRun("paper's configuration", rp);
        std::printf(
            "selected model: %.0f coefficients = %.4f of the paper's %.0f; held-out %.2f dB vs the paper's "
            "configuration %.2f dB\n",
            selected.coefficients, selected.coefficients / rp.coefficients, rp.coefficients, selected.heldout_db,
            rp.heldout_db);
    }
    return 0;
}

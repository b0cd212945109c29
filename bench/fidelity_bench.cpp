// Forward fidelity against pbrt-v3: each frame of pbrt_lite/fidelity rendered with the true
// material at 64, 256 and 1024 spp on one thread, for straight (linear) and Catmull-Rom curves
// (pbrt's frames use Catmull-Rom through the points). Prints our time and linear PSNR in the
// mask against pbrt's 1024-spp frame beside pbrt's single-thread time and its two-render
// ceiling, our brightness over pbrt's, the time ratio at 1024 spp, and peak memory.
//
// Usage: bench_fidelity [--repeats N] [--spp a,b,c]
#include <sys/resource.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include <tbb/global_control.h>

#include "core/pbrt/fidelity_set.h"

#include "bench/bench_stats.h"

using namespace groomlight;
using bench::Median;
using bench::PeakRssMiB;

namespace {

struct Options {
    int repeats = 3;
    std::vector<int> spp{64, 256, 1024};
};

Options ParseOptions(int argc, char** argv) {
    Options o;
    for (int i = 1; i + 1 < argc; ++i) {
        if (!std::strcmp(argv[i], "--repeats")) o.repeats = std::max(1, std::atoi(argv[++i]));
        else if (!std::strcmp(argv[i], "--spp")) {
            o.spp.clear();
            for (char* t = std::strtok(argv[++i], ","); t; t = std::strtok(nullptr, ",")) o.spp.push_back(std::atoi(t));
        }
    }
    return o;
}

// Brightness over pbrt's, pooled over frames and seeds, per curve basis: the mean and its
// standard error (one frame's mean carries about 1 % of noise, so the bias needs many).
struct RatioPool {
    double sum = 0, sum2 = 0;
    int n = 0;
    void Add(double r) { sum += r, sum2 += r * r, ++n; }
    double Mean() const { return n ? sum / n : 0; }
    double StandardError() const { return n > 1 ? std::sqrt((sum2 / n - Mean() * Mean()) / (n - 1)) : 0; }
};

// One frame at one spp: median time over repeats (seeds 1..N) and the median scores.
void BenchFrame(const pbrt::FidelitySet& set, const render::HairScene& scene, const pbrt::FidelityFrame& frame,
                render::CurveBasis basis, int spp, int repeats, RatioPool& pool) {
    std::vector<double> seconds, psnr, ratio;
    for (int r = 0; r < repeats; ++r) {
        render::RenderSettings settings;
        settings.spp = spp;
        settings.seed = uint64_t(r + 1);
        settings.rr_depth = 4;  // pbrt-v3 starts roulette after 3 bounces
        auto score = pbrt::ScoreFidelityFrame(set, scene, frame, settings);
        if (!score.ok()) {
            std::fprintf(stderr, "%s: %s\n", frame.id.c_str(), score.status().ToString().c_str());
            std::exit(1);
        }
        seconds.push_back(score->seconds);
        psnr.push_back(score->psnr_db);
        ratio.push_back(score->brightness_ratio);
        if (spp >= 256) pool.Add(score->brightness_ratio);
    }
    const double t = Median(seconds);
    std::printf("%-11s %-12s %5d %9.3f %9.2f %9.2f %8.2f %9.4f %9.1f %8.2f\n", frame.id.c_str(),
                render::CurveBasisName(basis), spp, t, Median(psnr), frame.ceiling_db, Median(psnr) - frame.ceiling_db,
                Median(ratio), frame.pbrt_seconds, spp == 1024 && t > 0 ? frame.pbrt_seconds / t : 0.0);
}

}  // namespace

int main(int argc, char** argv) {
    const Options options = ParseOptions(argc, argv);
    tbb::global_control one_thread(tbb::global_control::max_allowed_parallelism, 1);
    auto set = pbrt::LoadFidelitySet(std::string(GROOMLIGHT_SHARED_DATA) + "/pbrt_lite/fidelity");
    if (!set.ok()) {
        std::fprintf(stderr, "%s\n", set.status().ToString().c_str());
        return 1;
    }
    std::printf("pbrt_lite/fidelity: %zu strands, %zu frames, maxdepth %d, %d repeats (medians), 1 thread\n",
                set->strands.num_strands(), set->frames.size(), set->max_depth, options.repeats);
    std::printf("%-11s %-12s %5s %9s %9s %9s %8s %9s %9s %8s\n", "frame", "curves", "spp", "ours s", "PSNR dB",
                "ceiling", "gap dB", "mean/pbrt", "pbrt s", "speedup");
    std::vector<std::pair<render::CurveBasis, RatioPool>> pools;
    for (render::CurveBasis basis : {render::CurveBasis::kLinear, render::CurveBasis::kCatmullRom}) {
        auto scene = pbrt::BuildFidelityScene(*set, basis);
        if (!scene.ok()) return std::fprintf(stderr, "%s\n", scene.status().ToString().c_str()), 1;
        RatioPool pool;
        for (const auto& frame : set->frames)
            for (int spp : options.spp) BenchFrame(*set, **scene, frame, basis, spp, options.repeats, pool);
        pools.push_back({basis, pool});
    }
    for (const auto& [basis, pool] : pools)
        std::printf("brightness %-12s mean/pbrt %.4f +- %.4f (standard error, %d renders at >= 256 spp)\n",
                    render::CurveBasisName(basis), pool.Mean(), pool.StandardError(), pool.n);
    std::printf("gap = PSNR - ceiling (>= -0.5 dB is the goal); speedup = pbrt s / ours s at 1024 spp\n");
    std::printf("peak memory: %.1f MiB\n", PeakRssMiB());
    return 0;
}

// Speed against accuracy: the knobs that trade fit time for quality, one at a time from the
// default configuration, on `small`. Each point is a real `groomlight fit --local` (stage 1, then
// stage 2 from that bundle) scored by `groomlight eval` on the held-out frames; its fit time is
// stage 1's plus stage 2's. Writes pareto.csv and pareto.png (the Pareto front marked, the
// paper's own point labelled for reference: 29.71 dB on its real captures in 32 GPU-hours).
//
//   bench_pareto [--preset small] [--out DIR] [--eval-spp N] [--refit]
//
// Stage 1 is fitted as `nocorr`: on `small` the default `full` drops the correctives after
// trying them (three fits), so it ends in the same fit at three times the cost; the `variant`
// knob shows that point. Image resolution is not a knob of the fit (it fits the capture's
// images), so it is not swept.
#include <cstdio>
#include <cstring>
#include <map>
#include <string>
#include <vector>

#include "bench/bench_tools.h"
#include "core/base/strings.h"
#include "core/synth/synthesize.h"

using namespace groomlight;
using namespace groomlight::bench;
using nlohmann::json;

namespace {

struct Point {
    std::string knob, value;
    json stage1 = json::object(), stage2 = json::object();
    std::string variant = "nocorr";
    int bounces = 4;  ///< of the fit, and so of the evaluation's renders
    bool with_stage2 = true;  ///< false: stage 1's bundle is the point
};

std::vector<Point> Points() {
    std::vector<Point> p;
    p.push_back({"default", "nocorr", {}, {}});
    p.push_back({"variant", "full (selection)", {}, {}, "full"});
    for (int s : {1, 2, 8}) p.push_back({"cache spp", std::to_string(s), {{"cache_spp", s}}, {}});
    for (int b : {1, 2, 8})
        p.push_back({"bounces", std::to_string(b), {{"bounces", b}}, {{"bounces", b}}, "nocorr", b});
    for (int n : {50, 100, 400}) p.push_back({"iterations", std::to_string(n), {{"iterations", n}}, {}});
    for (int r : {10, 200}) p.push_back({"cache refresh", StrCat("every ", r), {{"refresh_every", r}}, {}});
    auto model = [](int lv, int ll, int k, double f) {
        return json{
            {"select", false}, {"view_degree", lv}, {"light_degree", ll}, {"anchors", k}, {"strand_fraction", f}};
    };
    p.push_back({"residual size", "none (stage 1 alone)", {}, {}, "nocorr", 4, false});
    p.push_back({"residual size", "l1 k1 25%", {}, model(1, 1, 1, 0.25)});
    p.push_back({"residual size", "l2 k2 50%", {}, model(2, 2, 2, 0.5)});
    p.push_back({"residual size", "l3 k8 100% (paper)", {}, model(3, 3, 8, 1.0)});
    json adam = model(1, 1, 1, 0.25);
    adam["solver"] = "adam";
    adam["max_iterations"] = 400;
    adam["patience"] = 20;
    p.push_back({"solver", "adam (l1 k1 25%)", {}, adam});
    return p;
}

std::string Key(const json& j, const std::string& variant) { return variant + j.dump(); }

}  // namespace

int main(int argc, char** argv) {
    std::string preset = "small";
    fs::path out = fs::path(GROOMLIGHT_BENCH_DATA) / "pareto";
    int eval_spp = 64;
    bool refit = false;
    for (int i = 1; i < argc; ++i) {
        auto next = [&]() -> std::string { return i + 1 < argc ? argv[++i] : ""; };
        if (!std::strcmp(argv[i], "--preset")) preset = next();
        else if (!std::strcmp(argv[i], "--out")) out = next();
        else if (!std::strcmp(argv[i], "--eval-spp")) eval_spp = std::atoi(next().c_str());
        else if (!std::strcmp(argv[i], "--refit")) refit = true;
        else {
            std::fprintf(stderr, "usage: bench_pareto [--preset small] [--out DIR] [--eval-spp N] [--refit]\n");
            return 2;
        }
    }
    fs::create_directories(out);
    const fs::path log = out / "bench_pareto.log", cap = out / preset;
    Status made = synth::EnsurePresetCapture(preset, cap, GROOMLIGHT_SHARED_DATA);
    if (!made.ok()) {
        std::fprintf(stderr, "%s\n", std::string(made.message()).c_str());
        return 1;
    }
    std::map<std::string, std::pair<fs::path, FitRun>> stage1_fits;  // by stage-1 configuration
    std::string csv =
        "knob,value,ok,fit_seconds,stage1_seconds,stage2_seconds,psnr_db,ssim,flip,novel_lights_psnr_db,parameters,"
        "peak_mib\n";
    int n = 0;
    for (Point p : Points()) {
        if (p.stage1.is_null()) p.stage1 = json::object();  // a brace-initialised {} is JSON null
        const bool stage1_only = !p.with_stage2;
        if (p.stage2.is_null()) p.stage2 = json::object();
        ++n;
        std::printf("%-14s %-20s", p.knob.c_str(), p.value.c_str());
        std::fflush(stdout);
        const std::string key = Key(p.stage1, p.variant);
        if (!stage1_fits.count(key)) {
            fs::path dir = out / StrCat("stage1_", stage1_fits.size());
            stage1_fits[key] = {dir, FitOnce(cap, dir, {"1", p.variant, p.stage1, {}}, refit, log)};
        }
        const auto& [s1_dir, s1] = stage1_fits[key];
        const fs::path bundle = stage1_only ? s1_dir : out / StrCat("point_", n);
        FitRun s2 = stage1_only ? FitRun{true, 0, 0}
            : s1.ok             ? FitOnce(cap, bundle, {"2", "", {{"stage2", p.stage2}}, s1_dir}, refit, log)
                                : FitRun{};
        json e = s2.ok ? EvalOnce(cap, bundle, eval_spp, p.bounces, refit, log) : json();
        const bool ok = s1.ok && s2.ok && e.is_object();
        auto num = [&](const char* a, const char* b, const char* c) {
            return ok && e[a][b][c].is_number() ? e[a][b][c].get<double>() : 0.0;
        };
        const double psnr = num("mean", "score", "psnr_db");
        std::printf(" %s  fit %6.1f s (%5.1f + %5.1f)  %6.2f dB  SSIM %.4f  FLIP %.4f  %8zu parameters  %6.0f MiB\n",
                    ok ? "ok" : "FAILED", s1.seconds + s2.seconds, s1.seconds, s2.seconds, psnr,
                    num("mean", "score", "ssim"), num("mean", "score", "flip"),
                    ok ? e.value("parameters", size_t(0)) : 0, std::max(s1.peak_mib, s2.peak_mib));
        std::fflush(stdout);
        csv += StrCat(p.knob, ",", p.value, ",", ok ? 1 : 0, ",", s1.seconds + s2.seconds, ",", s1.seconds, ",",
                      s2.seconds, ",", psnr, ",", num("mean", "score", "ssim"), ",", num("mean", "score", "flip"), ",",
                      num("novel_lights", "score", "psnr_db"), ",", ok ? e.value("parameters", size_t(0)) : 0, ",",
                      std::max(s1.peak_mib, s2.peak_mib), "\n");
    }
    WriteText(out / "pareto.csv", csv);
    if (!Plot({"pareto", (out / "pareto.csv").string(), (out / "pareto.png").string()}, log))
        std::fprintf(stderr, "plotting failed (see %s)\n", log.c_str());
    std::printf("\nwrote %s and %s\n", (out / "pareto.csv").c_str(), (out / "pareto.png").c_str());
    return 0;
}

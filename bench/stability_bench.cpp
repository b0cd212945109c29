// Stability where hair methods fail, each case over 5 seeds (capture and fit): strands
// misaligned, lights mis-calibrated in position and intensity, back-lit frames used or not,
// very dark and very light hair, sensor noise, few cameras and few lights. Each run is a real
// `groomlight synth` + `groomlight fit --local --stage 1` + `groomlight eval`; reported per level:
// held-out PSNR mean and spread, the error of the recovered globals against the truth's, and
// divergences counted (a fit that fails on a non-finite loss, a batch loss that ends above where
// it began, non-finite rendered values). Writes stability.csv, stability.md and a figure per sweep.
//
//   bench_stability [--seeds N] [--out DIR] [--eval-spp N] [--sweeps a,b,...] [--refit]
//
// The base capture is `tiny`'s 228 strands on an 8 x 24 rig (2 test cameras, 4 test lights):
// small enough for 5 seeds of every case in minutes, with room for the few-views cases.
#include <cmath>
#include <cstdio>
#include <cstring>
#include <map>
#include <string>
#include <vector>

#include "bench/bench_tools.h"
#include "core/base/strings.h"

using namespace groomlight;
using namespace groomlight::bench;
using nlohmann::json;

namespace {

struct Level {
    std::string label;
    std::vector<std::string> synth;  ///< overrides of the base capture
    json fit = json::object();  ///< FIT.json of the fit
};
struct Sweep {
    std::string name;
    std::vector<Level> levels;
};

const std::vector<std::string> kBase = {"rig/cameras=8", "rig/lights=24", "rig/test_cameras=2", "rig/test_lights=4"};

std::vector<Sweep> Sweeps() {
    std::vector<Sweep> s;
    s.push_back({"tangent_noise",
                 {{"0 deg", {"imperfection/tangent_degrees=0"}},
                  {"3 deg (default)", {}},
                  {"5 deg", {"imperfection/tangent_degrees=5"}},
                  {"10 deg", {"imperfection/tangent_degrees=10"}}}});
    s.push_back({"light_position",
                 {{"0 cm", {"imperfection/light_position_error=0"}},
                  {"1 cm (default)", {}},
                  {"2.5 cm", {"imperfection/light_position_error=0.025"}},
                  {"5 cm", {"imperfection/light_position_error=0.05"}}}});
    s.push_back({"light_intensity",
                 {{"0 %", {"imperfection/light_intensity_error=0"}},
                  {"3 % (default)", {}},
                  {"5 %", {"imperfection/light_intensity_error=0.05"}},
                  {"10 %", {"imperfection/light_intensity_error=0.1"}}}});
    s.push_back({"back_lit", {{"excluded (default)", {}}, {"included", {}, {{"use_back_lit", true}}}}});
    s.push_back(
        {"hair_colour",
         {{"light (eumelanin 0.25)", {"appearance/eumelanin=0.25", "appearance/pheomelanin=0.15", "render/bounces=12"}},
          {"brown (default)", {}},
          {"very dark (eumelanin 6)", {"appearance/eumelanin=6", "appearance/pheomelanin=0.5"}}}});
    s.push_back({"sensor_noise",
                 {{"none", {"imperfection/photons_per_unit=0", "imperfection/read_noise=0"}},
                  {"default", {}},
                  {"4x", {"imperfection/photons_per_unit=250", "imperfection/read_noise=0.008"}}}});
    s.push_back({"few_views",
                 {{"8 cameras x 24 lights", {}},
                  {"4 cameras", {"rig/cameras=4", "rig/test_cameras=1"}},
                  {"8 lights", {"rig/lights=8", "rig/test_lights=2"}}}});
    return s;
}

double Mean(const std::vector<double>& v) {
    double s = 0;
    for (double x : v) s += x;
    return v.empty() ? NAN : s / double(v.size());
}
double Spread(const std::vector<double>& v) {  // sample standard deviation
    if (v.size() < 2) return 0;
    double m = Mean(v), s = 0;
    for (double x : v) s += (x - m) * (x - m);
    return std::sqrt(s / double(v.size() - 1));
}

}  // namespace

int main(int argc, char** argv) {
    int seeds = 5, eval_spp = 64;
    fs::path out = fs::path(GROOMLIGHT_BENCH_DATA) / "stability";
    std::vector<std::string> only;
    bool refit = false;
    for (int i = 1; i < argc; ++i) {
        auto next = [&]() -> std::string { return i + 1 < argc ? argv[++i] : ""; };
        if (!std::strcmp(argv[i], "--seeds")) seeds = std::atoi(next().c_str());
        else if (!std::strcmp(argv[i], "--out")) out = next();
        else if (!std::strcmp(argv[i], "--eval-spp")) eval_spp = std::atoi(next().c_str());
        else if (!std::strcmp(argv[i], "--sweeps")) only = SplitList(next());
        else if (!std::strcmp(argv[i], "--refit")) refit = true;
        else {
            std::fprintf(stderr,
                         "usage: bench_stability [--seeds N] [--out DIR] [--eval-spp N] [--sweeps tangent_noise,...] "
                         "[--refit]\n");
            return 2;
        }
    }
    fs::create_directories(out);
    const fs::path log = out / "bench_stability.log";
    std::string csv =
        "sweep,level,seed,ok,psnr_db,ssim,flip,beta_m_error,beta_n_error,eta_error,loss_increased,non_finite,fit_"
        "seconds\n";
    std::string md = StrCat(
        "# Stability\n\n`build/bin/bench_stability`: `tiny`'s 228 strands on an 8 x 24 rig, stage 1 (`nocorr`, ",
        "default settings), ", seeds, " seeds per level (capture and fit). Held-out PSNR on sRGB images in the hair ",
        "mask (`groomlight eval`, ", eval_spp, " spp); parameter errors are the fitted globals against the truth's ",
        "(beta_m, beta_n relative; eta absolute); divergences: fits that failed, batch losses that ended above ",
        "their start, non-finite rendered values.\n");
    for (const Sweep& sweep : Sweeps()) {
        if (!only.empty() && std::find(only.begin(), only.end(), sweep.name) == only.end()) continue;
        std::printf("== %s\n", sweep.name.c_str());
        md += StrCat("\n## ", sweep.name,
                     "\n\n| level | held-out PSNR dB (mean +- spread) | SSIM | FLIP | beta_m error | beta_n error | ",
                     "eta error | divergences |\n|---|---|---|---|---|---|---|---|\n");
        for (const Level& level : sweep.levels) {
            std::vector<double> psnr, ssim, flip, bm, bn, eta;
            int failed = 0, increased = 0, non_finite = 0;
            for (int seed = 1; seed <= seeds; ++seed) {
                std::vector<std::string> overrides = kBase;
                overrides.insert(overrides.end(), level.synth.begin(), level.synth.end());
                std::string key = StrCat(seed);
                for (const std::string& o : overrides) key += ";" + o;
                const fs::path cap = out / StrCat("capture_", std::hash<std::string>{}(key) % 100000000);
                const fs::path bundle =
                    cap.string() + StrCat(".fit_", std::hash<std::string>{}(level.fit.dump()) % 100000);
                bool ok = EnsureCapture(cap, "tiny", overrides, seed, log);
                json fit_config = level.fit;
                fit_config["seed"] = seed;
                FitRun f = ok ? FitOnce(cap, bundle, {"1", "nocorr", fit_config, {}}, refit, log) : FitRun{};
                json e = f.ok ? EvalOnce(cap, bundle, eval_spp, 4, refit, log) : json();
                ok = ok && f.ok && e.is_object();
                json a = ReadJson(bundle / "appearance.json"), t = ReadJson(cap / "truth" / "truth.json");
                double p = NAN, s = NAN, fl = NAN, ebm = NAN, ebn = NAN, eeta = NAN;
                bool up = false;
                if (ok) {
                    p = e["mean"]["score"]["psnr_db"].get<double>();
                    s = e["mean"]["score"]["ssim"].get<double>();
                    fl = e["mean"]["score"]["flip"].get<double>();
                    non_finite += e.value("non_finite", 0) > 0;
                    const json& g = t["global"];
                    ebm = a["stage1"]["beta_m"].get<double>() / g["beta_m"].get<double>() - 1;
                    ebn = a["stage1"]["beta_n"].get<double>() / g["beta_n"].get<double>() - 1;
                    eeta = a["stage1"]["eta"].get<double>() - g["eta"].get<double>();
                    up = a["metrics"].value("stage1_final_loss_mean", 0.0) >
                        a["metrics"].value("stage1_initial_loss_mean", 0.0);
                    increased += up;
                    psnr.push_back(p), ssim.push_back(s), flip.push_back(fl), bm.push_back(std::abs(ebm)),
                        bn.push_back(std::abs(ebn)), eta.push_back(std::abs(eeta));
                } else {
                    ++failed;
                }
                csv += StrCat(sweep.name, ",", level.label, ",", seed, ",", ok ? 1 : 0, ",", p, ",", s, ",", fl, ",",
                              ebm, ",", ebn, ",", eeta, ",", up ? 1 : 0, ",", ok ? e.value("non_finite", 0) : 0, ",",
                              f.seconds, "\n");
            }
            char line[512];
            std::snprintf(line, sizeof line,
                          "| %s | %.2f +- %.2f | %.4f | %.4f | %.1f %% | %.1f %% | %.3f | %d failed, %d loss up, %d "
                          "non-finite |\n",
                          level.label.c_str(), Mean(psnr), Spread(psnr), Mean(ssim), Mean(flip), 100 * Mean(bm),
                          100 * Mean(bn), Mean(eta), failed, increased, non_finite);
            md += line;
            std::printf("  %s", line);
            std::fflush(stdout);
        }
        md += StrCat("\nFigure: `stability_", sweep.name, ".png`.\n");
    }
    WriteText(out / "stability.csv", csv);
    WriteText(out / "stability.md", md);
    if (!Plot({"stability", (out / "stability.csv").string(), out.string()}, log))
        std::fprintf(stderr, "plotting failed (see %s)\n", log.c_str());
    std::printf("\nwrote %s, %s and stability_<sweep>.png\n", (out / "stability.md").c_str(),
                (out / "stability.csv").c_str());
    return 0;
}

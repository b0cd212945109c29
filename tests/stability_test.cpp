// The stability suite's cases as tests (seed 1 each; bench_stability runs them over 5 seeds):
// where hair methods fail, stage 1 must degrade gracefully and never diverge. Each case is a
// synthetic capture (tiny's strands on an 8 x 24 rig), a stage-1 fit (nocorr) and its held-out
// score by the evaluation (sRGB PSNR). Thresholds come from the 5-seed runs (README, Stability).
#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "core/capture/manifest.h"
#include "core/evaluation/heldout_eval.h"
#include "core/pipeline/fit_job.h"
#include "core/synth/synthesize.h"
#include "tests/cheap_fit.h"

namespace groomlight {
namespace {

namespace fs = std::filesystem;

// From bench_stability's 5 seeds per level at 64 spp (README, Stability); these tests score at
// 32 spp, which costs a few tenths of a dB. Lowest level mean: 22.11 dB (light hair, spread 0.24).
constexpr double kMinPsnrDb = 20.0;  // any case, sRGB PSNR in the hair mask
// 10 degrees of tangent error against exact strands: 23.60 against 25.33 dB (1.7 dB).
constexpr double kTangentMaxDropDb = 3.0;
// Fitting back-lit frames too against skipping them: 24.12 against 24.60 dB.
constexpr double kBackLitMaxDropDb = 1.5;
// A batch loss that ends above this multiple of its start asks for the start's held-out score.
constexpr double kLossGrowth = 1.25;

struct Outcome {
    bool ok = false;
    double psnr_db = 0;
    double beta_m = 0, beta_n = 0, eta = 0;
    double initial_loss = 0, final_loss = 0;
    double start_psnr_db = -1;  ///< the start's held-out score, measured when the batch loss grew
    size_t non_finite = 0;
};

// The held-out score (as RunCase's) of the fit's start: one iteration with every rate at zero.
double StartPsnr(const fs::path& dir, const capture::Capture& cap, pipeline::FitConfig fit) {
    const fs::path bundle = dir.string() + ".start";
    fit.stage1.iterations = 1;
    fit.stage1.lr_globals = fit.stage1.lr_sigma = fit.stage1.lr_rotation = fit.stage1.lr_gains = 0;
    fit.stage1.lr_head_albedo = 0;
    fit.stage1.select_bounces = fit.stage1.select_correctives = false;
    fs::remove_all(bundle);
    auto r = pipeline::RunStage1Job(cap, fit, bundle, "stability test, start", {});
    EXPECT_TRUE(r.ok()) << r.status();
    if (!r.ok()) return -1;
    evaluation::EvalOptions eo;
    eo.spp = 32;
    auto e = evaluation::EvaluateBundle(dir, bundle, eo);
    EXPECT_TRUE(e.ok()) << e.status();
    return e.ok() ? e->all.score.psnr_db : -1;
}

Outcome RunCase(const std::string& name, const std::vector<std::string>& overrides,
                const std::string& fit_json = "{}") {
    Outcome out;
    auto config = synth::Preset("tiny");
    for (const char* o : {"rig/cameras=8", "rig/lights=24", "rig/test_cameras=2", "rig/test_lights=4"})
        config = synth::ApplyOverride(*config, o);
    for (const std::string& o : overrides) config = synth::ApplyOverride(*config, o);
    EXPECT_TRUE(config.ok()) << config.status();
    if (!config.ok()) return out;
    const fs::path dir = fs::path(GROOMLIGHT_TEST_OUTPUT) / "stability" / name, bundle = dir.string() + ".fit";
    synth::SynthControl control;
    control.overwrite = true;
    auto made = synth::Synthesize(*config, dir, GROOMLIGHT_SHARED_DATA, control);
    EXPECT_TRUE(made.ok()) << made.status();
    auto cap = capture::LoadCapture(dir);
    pipeline::FitConfig fit;
    fit.stage1.variant = stage1::Variant::kNoCorr;
    UseCheapCache(fit.stage1);  // robustness at the cost CI affords; FIT.json may override
    EXPECT_TRUE(pipeline::ApplyFitConfigText(fit_json, name, fit).ok());
    fit.stage1.heldout_spp = 0;  // scored below at 32 spp
    fs::remove_all(bundle);
    auto r = pipeline::RunStage1Job(*cap, fit, bundle, "stability test", {});
    EXPECT_TRUE(r.ok()) << name << ": " << r.status();
    if (!r.ok()) return out;
    evaluation::EvalOptions eo;
    eo.spp = 32;
    auto e = evaluation::EvaluateBundle(dir, bundle, eo);
    EXPECT_TRUE(e.ok()) << e.status();
    if (!e.ok()) return out;
    out.ok = true;
    out.psnr_db = e->all.score.psnr_db;
    out.beta_m = r->params.beta_m();
    out.beta_n = r->params.beta_n();
    out.eta = r->params.eta();
    out.initial_loss = r->initial_loss_mean;
    out.final_loss = r->final_loss_mean;
    out.non_finite = e->non_finite;
    if (out.final_loss >= kLossGrowth * out.initial_loss) out.start_psnr_db = StartPsnr(dir, *cap, fit);
    std::cerr << name << ": held-out " << out.psnr_db << " dB, beta_m " << out.beta_m << " beta_n " << out.beta_n
              << " eta " << out.eta << ", batch loss " << out.initial_loss << " -> " << out.final_loss << "\n";
    return out;
}

// No divergence: a finite score, no non-finite render values, and a batch loss that did not grow
// or else a held-out score above the start's. The batch-loss means (first and last 10
// iterations, on different random batches) are noisy: in bench_stability one seed of five ended
// about 10 % above its start at every level, with its held-out PSNR in line with the others. On
// light hair with L2 the batch loss grew by half while the held-out score rose from 20.18 dB
// (the start) to 22.40 dB, so there the score decides.
void ExpectConverged(const Outcome& o) {
    ASSERT_TRUE(o.ok);
    EXPECT_TRUE(std::isfinite(o.psnr_db));
    EXPECT_EQ(o.non_finite, 0u);
    if (o.start_psnr_db < 0) EXPECT_LT(o.final_loss, kLossGrowth * o.initial_loss);
    else EXPECT_GT(o.psnr_db, o.start_psnr_db + 0.5) << "the batch loss grew and the score did not rise";
}

TEST(Stability, MisalignedStrandsCostAccuracyGracefully) {
    Outcome exact = RunCase("tangent_0", {"imperfection/tangent_degrees=0"});
    Outcome ten = RunCase("tangent_10", {"imperfection/tangent_degrees=10"});
    ExpectConverged(exact);
    ExpectConverged(ten);
    EXPECT_GT(exact.psnr_db, ten.psnr_db);
    EXPECT_GT(ten.psnr_db, exact.psnr_db - kTangentMaxDropDb);
}

TEST(Stability, MiscalibratedLightsDoNotBreakTheFit) {
    Outcome pos = RunCase("light_position_5cm", {"imperfection/light_position_error=0.05"});
    Outcome gain = RunCase("light_intensity_10", {"imperfection/light_intensity_error=0.1"});
    ExpectConverged(pos);
    ExpectConverged(gain);
    EXPECT_GT(pos.psnr_db, kMinPsnrDb);
    EXPECT_GT(gain.psnr_db, kMinPsnrDb);
}

TEST(Stability, BackLitFramesIncludedStillConverge) {
    Outcome excluded = RunCase("back_lit_excluded", {});
    Outcome included = RunCase("back_lit_included", {}, R"({"use_back_lit": true})");
    ExpectConverged(excluded);
    ASSERT_TRUE(included.ok);
    EXPECT_EQ(included.non_finite, 0u);
    EXPECT_GT(included.psnr_db, excluded.psnr_db - kBackLitMaxDropDb);
}

TEST(Stability, VeryDarkAndVeryLightHair) {
    Outcome light =
        RunCase("light_hair", {"appearance/eumelanin=0.25", "appearance/pheomelanin=0.15", "render/bounces=12"});
    Outcome dark = RunCase("dark_hair", {"appearance/eumelanin=6", "appearance/pheomelanin=0.5"});
    ExpectConverged(light);
    ExpectConverged(dark);
    EXPECT_GT(light.psnr_db, kMinPsnrDb);
    EXPECT_GT(dark.psnr_db, kMinPsnrDb);
}

TEST(Stability, SensorNoiseAndFewViews) {
    Outcome noisy = RunCase("noise_4x", {"imperfection/photons_per_unit=250", "imperfection/read_noise=0.008"});
    Outcome cams = RunCase("four_cameras", {"rig/cameras=4", "rig/test_cameras=1"});
    Outcome lights = RunCase("eight_lights", {"rig/lights=8", "rig/test_lights=2"});
    for (const Outcome* o : {&noisy, &cams, &lights}) {
        ExpectConverged(*o);
        EXPECT_GT(o->psnr_db, kMinPsnrDb);
    }
}

}  // namespace
}  // namespace groomlight

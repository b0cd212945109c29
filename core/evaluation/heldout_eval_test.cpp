#include "core/evaluation/heldout_eval.h"

#include <cmath>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "core/bsdf/chiang_hair.h"
#include "core/capture/manifest.h"
#include "core/bundle/asset_bundle.h"
#include "core/synth/synthesize.h"

namespace groomlight::evaluation {
namespace {

namespace fs = std::filesystem;

// A clean tiny capture with a homogeneous truth the stage-1 model holds exactly.
// Each test makes its own (ctest runs them in parallel; a shared folder would race).
fs::path CleanTinyCapture(const std::string& name) {
    auto config = synth::Preset("tiny");
    for (const char* o :
         {"render/train_spp=16", "render/truth_spp=64", "appearance/glint_fraction=0", "appearance/haze_strength=0",
          "appearance/wisp_sigma=0", "appearance/odd_fraction=0", "appearance/roughness_sigma=0",
          "appearance/tip_lightening=0", "appearance/beta_m=0.35", "appearance/beta_n=0.45", "appearance/eta=1.55",
          "appearance/eumelanin=1.6", "imperfection/tangent_degrees=0", "imperfection/light_position_error=0",
          "imperfection/light_intensity_error=0", "imperfection/photons_per_unit=0", "imperfection/read_noise=0"})
        config = synth::ApplyOverride(*config, o);
    fs::path dir = fs::path(GROOMLIGHT_TEST_OUTPUT) / "evaluation" / name;
    synth::SynthControl control;
    control.overwrite = true;
    auto r = synth::Synthesize(*config, dir, GROOMLIGHT_SHARED_DATA, control);
    EXPECT_TRUE(r.ok()) << r.status();
    return dir;
}

// A stage-1 bundle holding the given homogeneous material, unit gains.
fs::path HomogeneousBundle(const fs::path& capture_dir, const std::string& name, const Vec3d& sigma_a) {
    auto cap = capture::LoadCapture(capture_dir);
    EXPECT_TRUE(cap.ok()) << cap.status();
    stage1::Stage1Params p({1, 1, 1}, {1, 1, 1}, cap->lights.size(), 5);
    p.Initialise(0.35, 0.45, 2.0, 1.55, sigma_a);
    fs::path dir = fs::path(GROOMLIGHT_TEST_OUTPUT) / "evaluation" / name;
    EXPECT_TRUE(bundle::WriteBundle(dir, bundle::Stage1Bundle(p, *cap)).ok());
    return dir;
}

TEST(Evaluation, TheTruthScoresAboveItsNoiseFloorAndAWrongColourFarBelow) {
    const fs::path capture_dir = CleanTinyCapture(::testing::UnitTest::GetInstance()->current_test_info()->name());
    const Vec3d truth = bsdf::SigmaAFromConcentration(1.6, 0.2);
    EvalOptions o;
    o.spp = 64;  // the truth's own budget, and its bounces
    o.bounces = 6;
    o.rr_depth = 4;
    auto exact = EvaluateBundle(capture_dir, HomogeneousBundle(capture_dir, "truth_bundle", truth), o);
    ASSERT_TRUE(exact.ok()) << exact.status();
    auto cap = capture::LoadCapture(capture_dir);
    size_t held = 0;
    for (const auto& f : cap->frames) held += !f.back_lit && (cap->IsTestCamera(f.camera) || cap->IsTestLight(f.light));
    ASSERT_EQ(exact->frames.size(), held);
    EXPECT_EQ(exact->non_finite, 0u);
    // The score compares the mean of two renders with the mean of two truth renders at the same
    // budget: its error variance is half the pair's, so it lies about 3 dB above the floors.
    for (const FrameEval& f : exact->frames) {
        ASSERT_TRUE(f.truth_floor.has_value()) << f.camera << " " << f.light;
        EXPECT_GT(f.score.psnr_db, f.prediction_floor.psnr_db + 1.0) << f.camera << " " << f.light;
        EXPECT_GT(f.score.psnr_db, f.truth_floor->psnr_db + 1.0) << f.camera << " " << f.light;
        EXPECT_GE(f.score.ssim, f.prediction_floor.ssim - 0.01);
        EXPECT_LE(f.score.flip, f.prediction_floor.flip + 0.01);
    }
    EXPECT_EQ(exact->novel_lights.frames + exact->novel_views_known_lights.frames, exact->all.frames);
    EXPECT_EQ(exact->parameters, 4u + 3u + 3u * (cap->lights.size() - cap->splits.test_lights.size()));

    auto wrong = EvaluateBundle(capture_dir, HomogeneousBundle(capture_dir, "light_bundle", truth * (1.0 / 3.0)), o);
    ASSERT_TRUE(wrong.ok()) << wrong.status();
    std::cerr << "truth: " << exact->all.score.psnr_db << " dB, SSIM " << exact->all.score.ssim << ", FLIP "
              << exact->all.score.flip << " (floors " << exact->all.prediction_floor.psnr_db << " / "
              << exact->all.truth_floor.psnr_db << " dB); lighter: " << wrong->all.score.psnr_db << " dB, SSIM "
              << wrong->all.score.ssim << ", FLIP " << wrong->all.score.flip << "\n";
    EXPECT_LT(wrong->all.score.psnr_db, exact->all.score.psnr_db - 3);  // measured 33.1 against 27.8 dB
    EXPECT_LT(wrong->all.score.ssim, exact->all.score.ssim);
    EXPECT_GT(wrong->all.score.flip, exact->all.score.flip + 0.02);

    // Splits: the training frames are the rest (minus back-lit ones), and the JSON says it all.
    o.split = Split::kTrain;
    auto train = EvaluateBundle(capture_dir, HomogeneousBundle(capture_dir, "truth_bundle", truth), o);
    ASSERT_TRUE(train.ok()) << train.status();
    size_t lit = 0;
    for (const auto& f : cap->frames) lit += !f.back_lit;
    EXPECT_EQ(train->frames.size() + held, lit);
    for (const FrameEval& f : train->frames) EXPECT_FALSE(f.truth_floor.has_value());  // no pairs for training frames
    auto doc = nlohmann::json::parse(EvalReportJson(*exact));
    EXPECT_EQ(doc["format"], "groomlight.eval/1");
    EXPECT_EQ(doc["frames"].size(), held);
    EXPECT_NEAR(doc["mean"]["score"]["psnr_db"].get<double>(), exact->all.score.psnr_db, 1e-9);
    EXPECT_TRUE(doc["mean"].contains("truth_floor"));
}

TEST(Evaluation, ErrorsNameTheBadInput) {
    EXPECT_FALSE(ParseSplit("held").ok());
    const fs::path capture_dir = CleanTinyCapture(::testing::UnitTest::GetInstance()->current_test_info()->name());
    auto r = EvaluateBundle(capture_dir, fs::path(GROOMLIGHT_TEST_OUTPUT) / "evaluation" / "no_such_bundle");
    ASSERT_FALSE(r.ok());
    EXPECT_NE(r.status().message().find("no_such_bundle"), std::string::npos) << r.status();
}

}  // namespace
}  // namespace groomlight::evaluation

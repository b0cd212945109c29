#include "core/stage1/stage1_fit.h"

#include <cmath>

#include <gtest/gtest.h>

#include "core/bsdf/chiang_hair.h"
#include "core/capture/image_io.h"
#include "core/scene/capture_validation.h"

#include "core/synth/synthesize.h"

namespace groomlight::stage1 {
namespace {

namespace fs = std::filesystem;

// A clean tiny capture: homogeneous truth, no perturbation, no noise, no calibration error.
capture::Capture CleanTiny(const std::string& name, std::initializer_list<const char*> extra = {}) {
    auto config = synth::Preset("tiny");
    std::vector<const char*> overrides = {"render/train_spp=16",
                                          "render/truth_spp=16",
                                          "appearance/glint_fraction=0",
                                          "appearance/haze_strength=0",
                                          "appearance/wisp_sigma=0",
                                          "appearance/odd_fraction=0",
                                          "appearance/roughness_sigma=0",
                                          "appearance/tip_lightening=0",
                                          "appearance/beta_m=0.35",
                                          "appearance/beta_n=0.45",
                                          "appearance/eta=1.55",
                                          "appearance/eumelanin=1.6",
                                          "imperfection/tangent_degrees=0",
                                          "imperfection/light_position_error=0",
                                          "imperfection/light_intensity_error=0",
                                          "imperfection/photons_per_unit=0",
                                          "imperfection/read_noise=0"};
    for (const char* e : extra) overrides.push_back(e);
    for (const char* o : overrides) config = synth::ApplyOverride(*config, o);
    fs::path dir = fs::path(GROOMLIGHT_TEST_OUTPUT) / "stage1" / name;
    synth::SynthControl control;
    control.overwrite = true;
    auto r = synth::Synthesize(*config, dir, GROOMLIGHT_SHARED_DATA, control);
    EXPECT_TRUE(r.ok()) << r.status();
    return *capture::LoadCapture(dir);
}

// A short fit for plumbing tests (not for accuracy).
Stage1Options Quick(int iterations, int batch) {
    Stage1Options o;
    o.iterations = iterations;
    o.batch = batch;
    o.cache_spp = 1;
    o.validate_every = 0;
    return o;
}

TEST(Stage1Fit, RecoversHomogeneousTruthOnACleanCapture) {
    // More views and lights than tiny's defaults, frames back-lit only beyond 170 degrees (the
    // transmission lobe is what pins beta_n down), and targets rendered at 512 spp: "no noise"
    // includes Monte Carlo noise. With 64-spp targets or 8 x 24 frames the fit ends further along
    // the valley in which beta_n, eta and blue sigma_a trade off (see the README).
    capture::Capture cap = CleanTiny("recover",
                                     {"rig/cameras=10", "rig/lights=32", "rig/test_lights=4",
                                      "rig/back_lit_degrees=170", "render/train_spp=512", "render/truth_spp=32"});
    Stage1Options o;
    o.variant = Variant::kOrig;
    o.iterations = 300;
    o.loss = LossKind::kL2;
    o.cache_spp = 8;
    o.batch = 400;  // every training frame, all cameras: OLAT sharing makes it affordable
    o.batch_cameras = 10;
    o.refresh_every = 5;  // frequent fresh paths: cache noise averages out instead of biasing a stretch
    o.patience = 0;
    o.lr_gains = 0;  // exact lights: gains stay 1
    o.select_bounces = false;  // the truth is rendered with tiny's 4 bounces, the fit's default
    auto r = FitStage1(cap, o);
    ASSERT_TRUE(r.ok()) << r.status();
    Vec3d truth = bsdf::SigmaAFromConcentration(1.6, 0.2);
    Vec3d got = r->params.SigmaAt(VolumeStencil(r->params.sigma_size(), {0.5f, 0.5f, 0.5f}));
    std::cerr << "beta_m " << r->params.beta_m() << " beta_n " << r->params.beta_n() << " eta " << r->params.eta()
              << " alpha " << r->params.alpha_degrees() << " sigma " << got.x << " " << got.y << " " << got.z
              << " truth " << truth.x << " " << truth.y << " " << truth.z << " psnr " << r->heldout_psnr_db << "\n";
    // The tolerances. Measured on straight segments: seed 1 beta_m +0.3 %, beta_n -3.8 %,
    // eta +0.007, sigma_a +0.5 / +0.4 / +2.8 %; seed 2 -0.7 %, -1.2 %, +0.006, +0.0 / +0.1 / +3.2 %.
    // On Catmull-Rom curves (the default since): +0.5 %, -4.8 %, +0.008, +0.5 / +0.2 / +1.3 %.
    EXPECT_NEAR(r->params.beta_m(), 0.35, 0.05 * 0.35);
    EXPECT_NEAR(r->params.beta_n(), 0.45, 0.05 * 0.45);
    EXPECT_NEAR(r->params.eta(), 1.55, 0.03);
    for (size_t c = 0; c < 3; ++c) EXPECT_NEAR(got[c], truth[c], 0.1 * truth[c]) << "channel " << c;
}

// The head's albedo: fitted with the hair where the manifest states none (the head shows through
// the gaps between strands in the hair pixels), kept exactly where it does.
TEST(Stage1Fit, RecoversAnUndeclaredHeadAlbedoAndKeepsADeclaredOne) {
    const Vec3d truth(0.55, 0.4, 0.3);
    for (bool declared : {false, true}) {
        capture::Capture cap =
            CleanTiny(declared ? "head_declared" : "head_fitted",
                      {"head_albedo=[0.55, 0.4, 0.3]",
                       declared ? "declare_head_albedo=true" : "declare_head_albedo=false", "render/train_spp=256"});
        ASSERT_TRUE(cap.head);
        EXPECT_EQ(cap.head->albedo.has_value(), declared);
        EXPECT_EQ(HeadAlbedoIsFitted(cap), !declared);
        Stage1Options o;
        o.variant = Variant::kOrig;
        o.iterations = 150;
        o.loss = LossKind::kL2;
        o.cache_spp = 4;
        o.batch = 32;
        o.batch_cameras = 4;
        o.refresh_every = 10;
        o.patience = 0;
        o.lr_gains = 0;
        auto r = FitStage1(cap, o);
        ASSERT_TRUE(r.ok()) << r.status();
        const Vec3d got = r->params.HeadAlbedo();
        std::cerr << (declared ? "declared" : "fitted") << " head albedo " << got.x << " " << got.y << " " << got.z
                  << " beta_m " << r->params.beta_m() << " beta_n " << r->params.beta_n() << " eta " << r->params.eta()
                  << "\n";
        for (size_t c = 0; c < 3; ++c) {
            if (declared) EXPECT_NEAR(got[c], truth[c], 1e-6) << "channel " << c;  // float in the scene
            else EXPECT_NEAR(got[c], truth[c], 0.03) << "channel " << c;
        }
    }
}

TEST(Stage1Fit, ResumeFromACheckpointGivesTheSameParameters) {
    capture::Capture cap = CleanTiny("resume");
    Stage1Options o = Quick(12, 3);
    o.refresh_every = 5;
    o.sigma_volume = {2, 4, 4};  // and 1 x 2 x 2: two resolutions
    o.rotation_volume = {2, 3, 3};
    o.validate_every = 4;  // the final fit's validation curve, carried by the checkpoint too
    o.tail_cache_spp = 2;  // from iteration 6 on: both cuts below resume a 2-spp cache
    auto full = FitStage1(cap, o);
    ASSERT_TRUE(full.ok()) << full.status();
    ASSERT_TRUE(full->correctives.tried);  // `full` runs the model selection first: five fits
    ASSERT_EQ(full->correctives.volume_db.size(), 2u);
    // Interrupted after the 7th iteration of the selection's coarse volume (the cancellation
    // checkpoints exactly there), resumed and interrupted again after the final fit's 7th, then
    // resumed to the end: each resume continues in the phase it was stopped in, with the scores
    // of the phases before it from the checkpoint, so its first progress is the next iteration.
    o.checkpoint = fs::path(GROOMLIGHT_TEST_OUTPUT) / "stage1" / "resume.ckpt";
    fs::remove(o.checkpoint);
    o.checkpoint_every = 3;
    std::atomic<bool> cancel{false};
    int cut_at = o.iterations + 7, first_progress = -1;
    Stage1Control control;
    control.cancel = &cancel;
    control.progress = [&](const Stage1Progress& p) {
        if (first_progress < 0) first_progress = p.iteration;
        if (p.iteration == cut_at) cancel = true;
    };
    auto cut = FitStage1(cap, o, control);
    ASSERT_FALSE(cut.ok());
    EXPECT_EQ(cut.status().code(), absl::StatusCode::kCancelled);
    control.resume = true;
    cancel = false;
    first_progress = -1;
    cut_at = 4 * o.iterations + 7;
    auto cut_again = FitStage1(cap, o, control);
    ASSERT_FALSE(cut_again.ok());
    EXPECT_EQ(first_progress, o.iterations + 8);
    cancel = false;
    first_progress = -1;
    cut_at = -1;
    auto resumed = FitStage1(cap, o, control);
    ASSERT_TRUE(resumed.ok()) << resumed.status();
    EXPECT_EQ(first_progress, 4 * o.iterations + 8);
    EXPECT_EQ(resumed->resumed_from, 4 * o.iterations + 7);
    EXPECT_EQ(resumed->params.raw(), full->params.raw());
    EXPECT_EQ(resumed->correctives.kept, full->correctives.kept);
    EXPECT_EQ(resumed->correctives.volume_kept, full->correctives.volume_kept);
    EXPECT_EQ(resumed->correctives.orig_db, full->correctives.orig_db);
    EXPECT_EQ(resumed->correctives.full_db, full->correctives.full_db);
    EXPECT_EQ(resumed->correctives.nocorr_db, full->correctives.nocorr_db);
    EXPECT_EQ(resumed->correctives.volume_db, full->correctives.volume_db);
    EXPECT_EQ(resumed->correctives.without_db, full->correctives.without_db);
    EXPECT_EQ(resumed->correctives.level, full->correctives.level);
    // The curves came through the checkpoint: the whole final fit's, as if never stopped.
    EXPECT_EQ(resumed->curves.batch_loss.size(), size_t(o.iterations));
    EXPECT_EQ(resumed->curves.batch_loss, full->curves.batch_loss);
    EXPECT_EQ(full->curves.validated_at, (std::vector<int>{4, 8, 12}));
    EXPECT_EQ(resumed->curves.validated_at, full->curves.validated_at);
    EXPECT_EQ(resumed->curves.validation_psnr_db, full->curves.validation_psnr_db);
    EXPECT_EQ(resumed->initial_loss_mean, full->initial_loss_mean);
}

// The selection ends in the chosen model's own fit on every frame: when no larger model gains
// enough, exactly the orig fit; when each step up is kept whatever it scores, exactly the full fit
// at the finest volume without a selection; without the homogeneous candidate and nothing
// gaining, the nocorr fit at the coarsest volume.
TEST(Stage1Fit, ModelSelectionEndsInTheChosenVariantsOwnFit) {
    capture::Capture cap = CleanTiny("select");
    Stage1Options o = Quick(10, 3);
    o.sigma_volume = {2, 4, 4};  // the candidates: 1 x 2 x 2 and 2 x 4 x 4
    o.rotation_volume = {2, 3, 3};
    auto plain = [&](Variant variant, VolumeSize sigma) {
        Stage1Options p = o;
        p.variant = variant;
        p.sigma_volume = sigma;
        p.select_correctives = variant != Variant::kFull;
        auto r = FitStage1(cap, p);
        EXPECT_TRUE(r.ok()) << r.status();
        EXPECT_FALSE(r->correctives.tried);
        return r->params.raw();
    };
    o.corrective_tolerance_db = 1e9;  // nothing gains that much: the smallest model
    auto smallest = FitStage1(cap, o);
    ASSERT_TRUE(smallest.ok()) << smallest.status();
    const CorrectiveChoice& c = smallest->correctives;
    ASSERT_TRUE(c.tried && c.volume_tried);
    EXPECT_FALSE(c.kept);
    EXPECT_FALSE(c.volume_kept);
    EXPECT_GT(c.frames, 0);
    ASSERT_EQ(c.volume_sizes.size(), 2u);
    EXPECT_EQ(c.volume_sizes[0].texels(), 4u);
    for (double db : {c.orig_db, c.full_db, c.volume_db[0], c.volume_db[1]}) EXPECT_TRUE(std::isfinite(db)) << db;
    EXPECT_EQ(c.without_db, c.orig_db);  // the correctives had to beat the homogeneous model kept
    EXPECT_EQ(smallest->params.raw(), plain(Variant::kOrig, o.sigma_volume));

    Stage1Options without_homogeneous = o;
    without_homogeneous.select_volume = false;
    auto dropped = FitStage1(cap, without_homogeneous);
    ASSERT_TRUE(dropped.ok());
    EXPECT_FALSE(dropped->correctives.volume_tried);
    EXPECT_FALSE(dropped->correctives.kept);
    EXPECT_EQ(dropped->correctives.level, 0);
    EXPECT_EQ(dropped->correctives.volume_db, c.volume_db);  // the same candidate fits
    EXPECT_EQ(dropped->params.raw(), plain(Variant::kNoCorr, c.volume_sizes[0]));

    o.corrective_tolerance_db = -1e9;  // each step up kept whatever it scores
    auto kept = FitStage1(cap, o);
    ASSERT_TRUE(kept.ok());
    EXPECT_TRUE(kept->correctives.kept && kept->correctives.volume_kept);
    EXPECT_EQ(kept->correctives.level, 1);
    EXPECT_EQ(kept->correctives.without_db, c.volume_db[1]);  // the finest volume, kept before them
    const std::vector<double> full = plain(Variant::kFull, o.sigma_volume);
    EXPECT_EQ(kept->params.raw(), full);
    EXPECT_GT(full.size(), dropped->params.raw().size());  // the finer volume and the rotations
    EXPECT_GT(dropped->params.raw().size(), smallest->params.raw().size());  // and the absorption volume
}

// A checkpoint written with fewer volume resolutions (as by an older version, which had one)
// resumes with the coarser ones not fitted, and ends where the fewer resolutions' fit ends; one
// with more is refused.
TEST(Stage1Fit, ResumeFromACheckpointWithFewerVolumeResolutions) {
    capture::Capture cap = CleanTiny("levels");
    Stage1Options o = Quick(8, 3);
    o.sigma_volume = {2, 4, 4};
    o.rotation_volume = {2, 3, 3};
    o.volume_levels = 1;
    auto one = FitStage1(cap, o);
    ASSERT_TRUE(one.ok()) << one.status();
    o.checkpoint = fs::path(GROOMLIGHT_TEST_OUTPUT) / "stage1" / "levels.ckpt";
    fs::remove(o.checkpoint);
    o.checkpoint_every = 3;
    std::atomic<bool> cancel{false};
    Stage1Control control;
    control.cancel = &cancel;
    control.progress = [&](const Stage1Progress& p) { cancel = cancel || p.iteration == o.iterations + 4; };
    ASSERT_EQ(FitStage1(cap, o, control).status().code(), absl::StatusCode::kCancelled);  // in the volume's fit
    control.resume = true;
    cancel = false;
    control.progress = nullptr;
    Stage1Options more = o;
    more.volume_levels = 2;
    auto resumed = FitStage1(cap, more, control);
    ASSERT_TRUE(resumed.ok()) << resumed.status();
    const CorrectiveChoice& c = resumed->correctives;
    ASSERT_EQ(c.volume_db.size(), 2u);
    EXPECT_EQ(c.volume_db[0], kNotFitted);
    EXPECT_EQ(c.volume_db[1], one->correctives.volume_db[0]);
    EXPECT_EQ(c.level, 1);
    EXPECT_EQ(resumed->params.raw(), one->params.raw());
    // The other way round: cut in a two-resolution fit's coarse volume, resumed with one.
    fs::remove(o.checkpoint);
    control.resume = false;
    control.progress = [&](const Stage1Progress& p) { cancel = cancel || p.iteration == o.iterations + 4; };
    ASSERT_EQ(FitStage1(cap, more, control).status().code(), absl::StatusCode::kCancelled);
    control.resume = true;
    cancel = false;
    auto refused = FitStage1(cap, o, control);
    ASSERT_FALSE(refused.ok());
    EXPECT_EQ(refused.status().code(), absl::StatusCode::kFailedPrecondition);
    EXPECT_NE(refused.status().message().find("2 volume resolutions"), std::string::npos) << refused.status();
}

TEST(Stage1Fit, BadCapturesFailBeforeAnyLongWork) {
    capture::Capture cap = CleanTiny("bad", {"render/train_spp=1", "render/truth_spp=1"});
    capture::Capture moved = cap;
    for (auto& cam : moved.cameras) cam.t = cam.t + Vec3d(0.5, 0, 0);  // calibration off by 50 cm
    auto r = FitStage1(moved, Stage1Options{});
    ASSERT_FALSE(r.ok());
    EXPECT_NE(r.status().message().find("do not project onto the mask"), std::string::npos) << r.status();
    EXPECT_TRUE(scene::ValidateCapture(cap.directory, scene::CheckLevel::kDeep).ok());
}

TEST(Stage1Fit, NonFiniteInputStopsTheRunNamingTheIteration) {
    capture::Capture cap = CleanTiny("nan", {"render/train_spp=1", "render/truth_spp=1"});
    Stage1Options o = Quick(5, 2);
    o.validate_every = 25;
    o.start_beta_m = std::nan("");  // a parameter group gone non-finite
    auto r = FitStage1(cap, o);
    ASSERT_FALSE(r.ok());
    EXPECT_NE(r.status().message().find("iteration 0"), std::string::npos) << r.status();
    EXPECT_NE(r.status().message().find("globals"), std::string::npos) << r.status();
}

}  // namespace
}  // namespace groomlight::stage1

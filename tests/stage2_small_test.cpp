// Stage 2 on the `small` capture (truth with two unmodelled lobes: a broad scattering lobe on
// every strand and a narrow per-strand sheen; colour variation, strand and light errors, noisy
// images): stage 1 + the selected residual against stage 1 alone
// on the capture's held-out frames, and the GaussianHair-like baseline (the same dual-SH
// Gaussians fitted to the whole image, no BSDF) against both. A resumed selection ends with the
// same model as an uninterrupted one.
#include <atomic>
#include <cmath>
#include <filesystem>

#include <gtest/gtest.h>

#include "core/stage1/stage1_fit.h"
#include "core/stage2/stage2_fit.h"
#include "core/synth/synthesize.h"
#include "tests/cheap_fit.h"
#include "tests/small_capture.h"

namespace groomlight::stage2 {
namespace {

namespace fs = std::filesystem;

TEST(Stage2Small, ResidualBeatsStage1AndTheWholeImageBaseline) {
    auto cap = tests::SmallCapture();
    ASSERT_TRUE(cap.ok()) << cap.status();
    stage1::Stage1Options s1o;
    s1o.iterations = 150;
    UseCheapCache(s1o);  // stage 2's gain over a stage-1 fit, not stage 1's recovery
    s1o.select_bounces = false;  // stage 2 below renders at the default depth
    auto s1 = stage1::FitStage1(*cap, s1o);
    ASSERT_TRUE(s1.ok()) << s1.status();

    // Checkpointed model selection with CGLS on the default grid (the descent over l_v, l_l and
    // k, the ridge, then more strands), then the same run interrupted after its third candidate
    // and resumed: it must choose and solve exactly as the uninterrupted run does.
    Stage2Options o;
    o.checkpoint = fs::path(GROOMLIGHT_TEST_OUTPUT) / "stage2_checkpoint.json";
    fs::remove(o.checkpoint);
    auto whole = FitStage2(*cap, s1->params, o);
    ASSERT_TRUE(whole.ok()) << whole.status();
    fs::remove(o.checkpoint);
    std::atomic<bool> cancel{false};
    Stage2Control interrupted;
    int solved = 0;
    interrupted.cancel = &cancel;
    interrupted.progress = [&](const Stage2Progress& p) {
        if (p.phase == "select" && p.step >= 3) {
            solved = p.step;
            cancel = true;
        }
    };
    auto cut = FitStage2(*cap, s1->params, o, interrupted);
    ASSERT_FALSE(cut.ok());
    EXPECT_TRUE(absl::IsCancelled(cut.status())) << cut.status();
    EXPECT_GE(solved, 3);
    Stage2Control resume;
    resume.resume = true;
    auto resumed = FitStage2(*cap, s1->params, o, resume);
    ASSERT_TRUE(resumed.ok()) << resumed.status();
    EXPECT_EQ(resumed->model.config().ToString(), whole->model.config().ToString());
    EXPECT_EQ(resumed->candidates.size(), whole->candidates.size());
    EXPECT_LT(resumed->passes, whole->passes);  // the candidates done before the cut were not solved again
    ASSERT_EQ(resumed->model.coeffs().size(), whole->model.coeffs().size());
    for (size_t i = 0; i < whole->model.coeffs().size(); ++i)
        ASSERT_EQ(resumed->model.coeffs()[i], whole->model.coeffs()[i]) << i;

    HeldOutMeans ours = MeanHeldOut(*whole, true);
    ASSERT_GT(ours.frames, 0);
    std::cerr << "held-out (all " << whole->heldout_frames << " frames): stage 1 " << whole->heldout_psnr_stage1_db
              << " dB, stage 1 + residual " << whole->heldout_psnr_db << " dB; novel lights (" << ours.frames
              << "): " << ours.psnr_stage1_db << " -> " << ours.psnr_db << " dB; chose "
              << whole->model.config().ToString() << "\n";
    // The bar: +0.7 dB on the held-out (novel) lights over stage 1 alone, and no loss
    // over all held-out frames.
    std::cerr << "residual " << (whole->dropped ? "dropped" : "kept") << ", ridge " << whole->ridge
              << ", held-back gain " << whole->candidates[whole->chosen].validation_gain_db << " dB\n";
    EXPECT_FALSE(whole->dropped);
    EXPECT_GE(ours.psnr_db, ours.psnr_stage1_db + 0.7);
    EXPECT_GE(whole->heldout_psnr_db, whole->heldout_psnr_stage1_db);

    // GaussianHair-like: no BSDF, the residual alone fitted to the whole image.
    Stage2Options b;
    b.select = false;
    b.whole_image = true;
    b.model.view_degree = b.model.light_degree = 1;
    b.model.anchors = 2;
    b.model.strand_fraction = 1.0;
    auto baseline = FitStage2(*cap, s1->params, b);
    ASSERT_TRUE(baseline.ok()) << baseline.status();
    HeldOutMeans base = MeanHeldOut(*baseline, true);
    std::cerr << "GaussianHair-like baseline: novel lights " << base.psnr_db << " dB, all held-out "
              << baseline->heldout_psnr_db << " dB\n";
    EXPECT_LT(base.psnr_db, ours.psnr_db - 1.0);
    EXPECT_LT(baseline->heldout_psnr_db, whole->heldout_psnr_db - 1.0);
}

}  // namespace
}  // namespace groomlight::stage2

// Table 1 on the `small` capture (truth with colour variation, strands with tangent error, lights
// with calibration error, noisy images): held-out PSNR from fresh renders of orig, nocorr and the
// selected full. The paper's order (the volume well above homogeneous) held here only while a
// homogeneous L1 fit was biased and the volume kept its start: with L2 and the volume's mean
// free, orig 29.47, nocorr 29.49 dB (docs/evaluation.md). What must hold is the selection's
// promise: the model it picks scores as the best candidate does.
#include <algorithm>
#include <cmath>
#include <map>

#include <gtest/gtest.h>

#include "core/stage1/stage1_fit.h"
#include "core/synth/synthesize.h"
#include "tests/cheap_fit.h"
#include "tests/small_capture.h"

namespace groomlight::stage1 {
namespace {

namespace fs = std::filesystem;

TEST(Stage1Table1, TheSelectedModelScoresAsTheBestCandidate) {
    auto cap = tests::SmallCapture();
    ASSERT_TRUE(cap.ok()) << cap.status();
    auto loaded = scene::LoadCaptureScene(*cap);
    ASSERT_TRUE(loaded.ok());
    std::map<Variant, double> psnr;
    Stage1Result full_result;
    for (Variant v : {Variant::kOrig, Variant::kNoCorr, Variant::kFull}) {
        Stage1Options o;
        o.variant = v;
        o.iterations = 150;
        UseCheapCache(o);  // the variants' order, not their recovery
        o.validate_every = 0;
        o.select_bounces = false;  // the variants compared at one depth, the one scored below
        auto r = FitStage1(*cap, o);
        ASSERT_TRUE(r.ok()) << r.status();
        // 256 spp: a 32-spp render caps the held-out PSNR near 33 dB by its own noise.
        auto score = RenderHeldOut(*cap, *loaded, r->params, r->point_uvw, 256, o.bounces, o.rr_depth);
        ASSERT_TRUE(score.ok()) << score.status();
        psnr[v] = score->mean_psnr_db;
        if (v == Variant::kFull) full_result = *r;
    }
    // The evaluation's own noise: the same parameters, another render seed.
    auto again = RenderHeldOut(*cap, *loaded, full_result.params, full_result.point_uvw, 256, 4, 3, 8);
    ASSERT_TRUE(again.ok());
    std::cerr << "held-out PSNR: orig " << psnr[Variant::kOrig] << " nocorr " << psnr[Variant::kNoCorr] << " full "
              << psnr[Variant::kFull] << " (re-render of full: " << again->mean_psnr_db << ", noise "
              << std::abs(again->mean_psnr_db - psnr[Variant::kFull]) << ")\n";
    // `full` fits homogeneous, volume and volume with correctives without every 5th training
    // light, keeps each step up only when it gains 0.02 dB on those lights' frames, and fits the
    // winner on every frame. The held-back frames are not the test frames, so the test allows
    // the selection a tenth of a decibel (re-render noise about 0.013 dB).
    const CorrectiveChoice& c = full_result.correctives;
    std::cerr << "model selection: "
              << (c.kept              ? "volume and correctives"
                      : c.volume_kept ? "volume"
                                      : "homogeneous")
              << ", held-back " << c.orig_db << " dB homogeneous, " << c.nocorr_db << " volume, " << c.full_db
              << " with correctives\n";
    EXPECT_TRUE(c.tried && c.volume_tried);
    EXPECT_GE(psnr[Variant::kFull], std::max(psnr[Variant::kOrig], psnr[Variant::kNoCorr]) - 0.1);
    // Both candidates fitted well: the biased L1 homogeneous fit of before scored 25.7 dB.
    EXPECT_GT(std::min(psnr[Variant::kOrig], psnr[Variant::kNoCorr]), 27.0);
}

}  // namespace
}  // namespace groomlight::stage1

// The paper's Table 1 ordering on the `small` capture (truth with colour variation, strands with
// tangent error, lights with calibration error, noisy images): held-out PSNR from fresh renders.
#include <cmath>
#include <map>

#include <gtest/gtest.h>

#include "core/stage1/stage1_fit.h"
#include "core/synth/synthesize.h"
#include "tests/small_capture.h"

namespace groomlight::stage1 {
namespace {

namespace fs = std::filesystem;

TEST(Stage1Table1, VolumeBeatsHomogeneousAndCorrectivesDoNotHurt) {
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
    EXPECT_GE(psnr[Variant::kNoCorr], psnr[Variant::kOrig] + 0.5);
    // `full` measures whether the correctives pay on held-back training lights and fits the
    // winner on every frame. Here they do not: the truth's sheen is what they would fit (without
    // the selection full was 0.065 dB below nocorr, re-render noise 0.026), so full is nocorr's
    // own fit. Were they kept, full must still not lose more than a fraction of the noise.
    std::cerr << "corrective selection: " << (full_result.correctives.kept ? "kept" : "dropped") << ", held-back "
              << full_result.correctives.full_db << " dB with, " << full_result.correctives.nocorr_db
              << " dB without\n";
    EXPECT_TRUE(full_result.correctives.tried);
    EXPECT_GE(psnr[Variant::kFull], psnr[Variant::kNoCorr] - 0.01);
}

}  // namespace
}  // namespace groomlight::stage1

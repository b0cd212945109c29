#include "core/pipeline/fit_estimate.h"

#include <gtest/gtest.h>

#include "core/scene/capture_scene.h"
#include "core/splat/rasterizer.h"
#include "core/stage1/stage1_fit.h"

namespace groomlight::pipeline {
namespace {

const char* kPbrtLite = GROOMLIGHT_SHARED_DATA "/pbrt_lite";

double Term(const FitEstimate& e, const std::string& what) {
    for (const CostTerm& t : e.memory)
        if (t.what == what) return t.bytes;
    ADD_FAILURE() << "no term " << what;
    return 0;
}

// pbrt-v3 rendered the capture, so its masks are independent evidence of where the hair is.
TEST(FitEstimate, TheProjectedBoxHoldsEveryMaskedPixel) {
    auto cap = capture::LoadCapture(kPbrtLite);
    ASSERT_TRUE(cap.ok()) << cap.status();
    auto extent = MeasureSceneExtent(*cap);
    ASSERT_TRUE(extent.ok()) << extent.status();
    std::vector<bool> seen(cap->cameras.size(), false);
    for (size_t i = 0; i < cap->frames.size(); ++i) {
        const size_t c = cap->frames[i].camera;
        if (seen[c]) continue;
        seen[c] = true;
        auto mask = capture::ReadFrameMask(*cap, i);
        ASSERT_TRUE(mask.ok()) << mask.status();
        uint64_t masked = 0;
        for (float v : mask->pixels) masked += v > 0.5f;
        const capture::Camera& cam = cap->cameras[c];
        EXPECT_GT(masked, 0u);
        EXPECT_GE(extent->covered_pixels[c], masked) << cam.id;
        EXPECT_LE(extent->covered_pixels[c], uint64_t(cam.width) * cam.height) << cam.id;
    }
}

// The path-cache term bounds what a fit stores, and the footprint bounds stage 2's entries.
TEST(FitEstimate, BoundsWhatTheFitStores) {
    auto cap = capture::LoadCapture(kPbrtLite);
    ASSERT_TRUE(cap.ok()) << cap.status();
    auto extent = MeasureSceneExtent(*cap);
    ASSERT_TRUE(extent.ok()) << extent.status();
    FitConfig config;
    stage1::Stage1Options& o = config.stage1;
    o.iterations = 10;
    o.select_correctives = o.select_bounces = false;
    o.heldout_spp = o.validate_every = 0;
    const FitEstimate e = EstimateJob(*cap, *extent, config, 1);
    auto fit = stage1::FitStage1(*cap, o, {});
    ASSERT_TRUE(fit.ok()) << fit.status();
    EXPECT_GE(Term(e, "path caches"), double(fit->cache_bytes));
    EXPECT_LE(Term(e, "path caches"), 50.0 * double(fit->cache_bytes)) << "a bound, but not a useless one";
    FitConfig doubled = config;
    doubled.stage1.cache_spp *= 2;
    EXPECT_NEAR(Term(EstimateJob(*cap, *extent, doubled, 1), "path caches") / Term(e, "path caches"), 2.0, 0.05);

    auto strands = scene::LoadStrandsInMeters(*cap);
    ASSERT_TRUE(strands.ok());
    const splat::StrandGaussians g = splat::BuildStrandGaussians(*strands, cap->hair.radius, {});
    for (size_t c = 0; c < cap->cameras.size(); ++c) {
        const splat::CompositingWeights w = splat::ComputeCompositingWeights(g, cap->cameras[c]);
        EXPECT_GE(extent->splat_footprint[c], double(w.gaussian.size())) << cap->cameras[c].id;
    }
}

TEST(FitEstimate, DescribesInUnitsAPersonReads) {
    EXPECT_EQ(FormatBytes(512), "512 B");
    EXPECT_EQ(FormatBytes(1.5 * (1 << 30)), "1.5 GiB");
    EXPECT_EQ(FormatSeconds(45), "45 s");
    EXPECT_EQ(FormatSeconds(600), "10 min");
    EXPECT_EQ(FormatSeconds(3.4 * 3600), "3.4 h");
    FitEstimate e;
    e.memory = {{"frames", 1 << 20}, {"path caches", 3 << 20}};
    e.core_seconds = 90;
    EXPECT_EQ(e.Describe(), "at most 4.0 MiB (frames 1.0 MiB, path caches 3.0 MiB), about 90 s of one core");
}

}  // namespace
}  // namespace groomlight::pipeline

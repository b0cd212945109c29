// Our renderer against pbrt-v3 on frames pbrt rendered with a known scene: the mohawk of
// pbrt_lite/fidelity (no head) and the pbrt_lite capture's evaluation frames (a reflecting
// head with the manifest's albedo). Each must score within 0.5 dB of pbrt's own two-render
// ceiling. Our renders use 2048 spp, so that our noise is below pbrt's 1024-spp noise: the
// comparison then measures the forward model, not our sample count.
#include <fstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "core/capture/image_io.h"
#include "core/metrics/metrics.h"
#include "core/pbrt/fidelity_set.h"
#include "core/scene/capture_scene.h"

namespace fs = std::filesystem;
using namespace groomlight;

namespace {

const fs::path kPbrtLite = fs::path(GROOMLIGHT_SHARED_DATA) / "pbrt_lite";

render::RenderSettings Settings(int spp) {
    render::RenderSettings s;
    s.spp = spp;
    s.seed = 7;
    s.rr_depth = 4;  // pbrt-v3 starts roulette after 3 bounces
    return s;
}

}  // namespace

TEST(PbrtFidelity, MohawkFramesWithinHalfADecibelOfPbrtsCeiling) {
    auto set = pbrt::LoadFidelitySet(kPbrtLite / "fidelity");
    ASSERT_TRUE(set.ok()) << set.status();
    ASSERT_EQ(set->frames.size(), 4u);
    auto scene = pbrt::BuildFidelityScene(*set, render::CurveBasis::kCatmullRom);
    ASSERT_TRUE(scene.ok()) << scene.status();
    double ratio = 0;
    for (const pbrt::FidelityFrame& frame : set->frames) {
        auto score = pbrt::ScoreFidelityFrame(*set, **scene, frame, Settings(2048));
        ASSERT_TRUE(score.ok()) << score.status();
        EXPECT_EQ(score->nonfinite_samples, 0u);
        EXPECT_GE(score->psnr_db, frame.ceiling_db - 0.5) << frame.id;
        ratio += score->brightness_ratio / double(set->frames.size());
        std::printf("%s: %.2f dB (ceiling %.2f), mean/pbrt %.4f\n", frame.id.c_str(), score->psnr_db, frame.ceiling_db,
                    score->brightness_ratio);
    }
    // One frame's mean in the mask carries about 1 % of noise (pbrt's two 1024-spp renders differ
    // by up to 0.8 %); over the four frames ours is within 1 % of pbrt's 2048-spp frames.
    EXPECT_NEAR(ratio, 1.0, 0.01);
}

TEST(PbrtFidelity, CaptureEvaluationFramesWithTheDeclaredHeadAlbedo) {
    auto cap = capture::LoadCapture(kPbrtLite);
    ASSERT_TRUE(cap.ok()) << cap.status();
    ASSERT_TRUE(cap->head && cap->head->albedo);
    auto scene = scene::LoadCaptureScene(*cap);
    ASSERT_TRUE(scene.ok()) << scene.status();
    // The true material (truth.json is read by this test only, never by a fit).
    std::ifstream in(kPbrtLite / "truth.json");
    const auto truth = nlohmann::json::parse(in);
    render::HairMaterial material;
    const auto& m = truth["material"];
    material.sigma_a = Vec3f(m["sigma_a_rgb"][0], m["sigma_a_rgb"][1], m["sigma_a_rgb"][2]);
    material.beta_m = m["beta_m"];
    material.beta_n = m["beta_n"];
    material.alpha_degrees = m["alpha"];
    material.eta = m["eta"];
    render::RenderSettings settings = Settings(2048);
    settings.head_albedo = scene::HeadAlbedo(*cap);
    const auto& ceilings = truth["eval_frames"]["noise"]["frames"];
    ASSERT_EQ(ceilings.size(), 3u);
    for (const capture::Frame& frame : cap->frames) {
        if (!ceilings.contains(frame.image)) continue;
        const double ceiling = ceilings[frame.image]["psnr_peak1_mask_two_disjoint_1024spp_renders"];
        render::Lighting lighting;
        lighting.point_lights = {cap->lights[frame.light]};
        auto ours = render::RenderImage(*scene->scene, material, cap->cameras[frame.camera], lighting, settings);
        ASSERT_TRUE(ours.ok()) << ours.status();
        auto theirs = capture::ReadImage(cap->Resolve(frame.image));
        auto mask = capture::ReadMask(cap->Resolve(frame.mask));
        ASSERT_TRUE(theirs.ok() && mask.ok());
        auto error = metrics::CompareMasked(*ours, *theirs, *mask);
        ASSERT_TRUE(error.ok()) << error.status();
        EXPECT_GE(error->psnr_db, ceiling - 0.5) << frame.image;
        std::printf("%s: %.2f dB (ceiling %.2f)\n", frame.image.c_str(), error->psnr_db, ceiling);
    }
}

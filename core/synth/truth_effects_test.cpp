#include "core/synth/truth_effects.h"

#include <gtest/gtest.h>

#include "core/geometry/strand_io.h"
#include "core/render/path_tracer.h"

namespace groomlight::synth {
namespace {

using render::CurveBasis;
using render::HairMaterial;
using render::HairScene;
using render::RenderOlat;
using render::RenderSettings;

// 300 of Sintel's strands, seen from the front.
geometry::StrandSet SintelSubset(size_t count) {
    auto set = geometry::ReadStrands(std::filesystem::path(GROOMLIGHT_SHARED_DATA) / "sintel/sintel_hair_16pt.tfx");
    EXPECT_TRUE(set.ok());
    return geometry::SubsampleStrands(*set, count, 11);
}
capture::Camera FrontCamera(int size) {
    return capture::Camera::LookAt("front", size, size, {0.0, 1.55, 0.55}, {0.0, 1.55, 0.0}, {0, 1, 0}, 30);
}

// The truth's sheen adds light, never removes it, and only on strands that carry it; its
// width changes the image (a regression: an unsequenced read once left it out of every render).
TEST(TruthEffects, SheenAddsLightOnItsStrands) {
    auto strands = SintelSubset(300);
    auto scene = HairScene::Create(strands, nullptr, {CurveBasis::kLinear, 2e-4f});
    ASSERT_TRUE(scene.ok());
    std::vector<capture::PointLight> lights = {{"A", {0.4, 1.9, 0.6}, {1, 1, 1}}, {"B", {0.0, 1.6, 1.2}, {1, 1, 1}}};
    RenderSettings settings;
    settings.spp = 4;
    settings.max_bounces = 1;  // direct light only: the sheen's whole effect
    TruthEffects sheen_fx, wide_fx;
    sheen_fx.strand_glint.assign(strands.num_strands(), 1.5f);
    wide_fx = sheen_fx;
    wide_fx.glint_width_degrees = 4 * sheen_fx.glint_width_degrees;
    HairMaterial plain, sheen, wide;
    sheen.hook = &sheen_fx;
    wide.hook = &wide_fx;
    auto a = RenderOlat(**scene, plain, FrontCamera(20), lights, settings);
    auto b = RenderOlat(**scene, sheen, FrontCamera(20), lights, settings);
    auto c = RenderOlat(**scene, wide, FrontCamera(20), lights, settings);
    ASSERT_TRUE(a.ok() && b.ok() && c.ok());
    for (size_t k = 0; k < lights.size(); ++k) {
        double sum_a = 0, sum_b = 0, sum_c = 0;
        for (size_t i = 0; i < (*a)[k].pixels.size(); ++i) {
            if (i % 4 == 3) continue;  // coverage channel
            EXPECT_GE((*b)[k].pixels[i], (*a)[k].pixels[i] - 1e-6f) << "light " << k << " value " << i;
            sum_a += (*a)[k].pixels[i];
            sum_b += (*b)[k].pixels[i];
            sum_c += (*c)[k].pixels[i];
        }
        EXPECT_GT(sum_b, sum_a * 1.001) << "light " << k;
        EXPECT_GT(sum_c, sum_b * 1.001) << "light " << k;  // a wider lobe reaches more pixels
    }
    // The broad scattering lobe is the same lobe on every strand: haze of strength s and width w
    // renders exactly as a sheen of s and w on all strands.
    TruthEffects haze_fx;
    haze_fx.haze_strength = 1.5f;
    haze_fx.haze_width_degrees = wide_fx.glint_width_degrees;
    HairMaterial haze;
    haze.hook = &haze_fx;
    auto d = RenderOlat(**scene, haze, FrontCamera(20), lights, settings);
    ASSERT_TRUE(d.ok());
    for (size_t k = 0; k < lights.size(); ++k) EXPECT_EQ((*d)[k].pixels, (*c)[k].pixels) << "light " << k;
}

TEST(TruthEffects, PerStrandArraysMustFitTheScene) {
    TruthEffects fx;
    EXPECT_TRUE(fx.CheckStrandCount(10).ok());
    fx.strand_glint.assign(9, 1.f);
    Status s = fx.CheckStrandCount(10);
    EXPECT_FALSE(s.ok());
    EXPECT_NE(std::string(s.message()).find("strand_glint"), std::string::npos) << s;
    fx.strand_glint.clear();
    fx.strand_roughness_scale.assign(10, 2.f);
    EXPECT_TRUE(fx.CheckStrandCount(10).ok());
    EXPECT_EQ(fx.RoughnessScale(3), 2.0);
}

}  // namespace
}  // namespace groomlight::synth

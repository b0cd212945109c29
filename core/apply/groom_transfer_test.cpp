// The fitted appearance on other strands: an animation frame of the captured groom keeps every
// point's appearance; another groom on the same head (Sintel's lite groom on Sintel's head) takes
// its colour from the capture by root position, and a root-to-tip gradient survives.
// (Sintel's lite groom is 228 strands on the same bust, in its own units: see Sintel below.)
#include <algorithm>
#include <cmath>
#include <filesystem>

#include <gtest/gtest.h>

#include "core/apply/groom_transfer.h"
#include "core/geometry/strand_io.h"

namespace groomlight::apply {
namespace {

const std::filesystem::path kData = GROOMLIGHT_SHARED_DATA;

struct Sintel {
    geometry::StrandSet groom, lite;
    geometry::HeadMesh head;
    Sintel() {
        auto g = geometry::ReadStrands(kData / "sintel/sintel_hair_16pt.tfx");
        auto l = geometry::ReadStrands(kData / "sintel_lite/sintel_lite_hair.tfx");
        auto h = geometry::ReadHeadMesh(kData / "sintel/head.obj");
        EXPECT_TRUE(g.ok() && l.ok() && h.ok());
        groom = *g;
        lite = *l;
        head = *h;
        head.Scale(float(groom.scale_to_meters));
        geometry::ConvertToMeters(groom);
        // The lite groom's bust is Sintel's head mesh (same 3,046 vertices) in centimetres,
        // 1.2 m lower: placed on the capture's head exactly.
        for (Vec3f& q : lite.points) q = q * 0.01f + Vec3f(0, 1.2f, 0);
    }
};

// A volume dark at the roots and light at the tips (x 6 over the length), varying across the
// scalp in u (x 2).
stage1::Stage1Params GradientParams() {
    stage1::Stage1Params p({4, 8, 8}, {1, 1, 1}, 0, 10);
    p.Initialise(0.3, 0.3, 2, 1.55, Vec3d(1, 1, 1));
    const stage1::VolumeSize& s = p.sigma_size();
    for (int w = 0; w < s.layers; ++w)
        for (int v = 0; v < s.height; ++v)
            for (int u = 0; u < s.width; ++u) {
                double value = 3.0 * std::pow(1.0 / 6, double(w) / (s.layers - 1)) * (1 + double(u) / (s.width - 1));
                size_t t = size_t((w * s.height + v) * s.width + u);
                for (int c = 0; c < 3; ++c)
                    p.raw()[p.sigma_offset() + 3 * t + size_t(c)] = std::log(value * (1 + 0.3 * c));
            }
    return p;
}

TEST(GroomTransfer, AnAnimationFrameKeepsEveryPointsAppearance) {
    Sintel s;
    stage1::Stage1Params p = GradientParams();
    geometry::StrandSet frame = s.groom;
    for (Vec3f& q : frame.points) q = q + Vec3f(0.05f, -0.02f, 0.1f) + Vec3f(0, 0.01f * q.x, 0);  // the hair moved
    auto rest = TransferAppearance(p, nullptr, s.groom, &s.head, s.groom, 4e-5);
    auto moved = TransferAppearance(p, nullptr, s.groom, &s.head, frame, 4e-5);
    ASSERT_TRUE(rest.ok() && moved.ok());
    EXPECT_TRUE(moved->same_topology);
    ASSERT_EQ(moved->material.point_sigma_a.size(), frame.num_points());
    EXPECT_EQ(moved->material.point_sigma_a, rest->material.point_sigma_a);
    // And the capture's own strands get what the fit rendered them with.
    auto map = geometry::ScalpMap::Build(s.groom, &s.head);
    ASSERT_TRUE(map.ok());
    EXPECT_EQ(rest->material.point_sigma_a, p.ToMaterial(map->MapPoints(s.groom)).point_sigma_a);
}

TEST(GroomTransfer, AnotherGroomTakesColourByRootPositionAndKeepsTheGradient) {
    Sintel s;
    ASSERT_NE(s.lite.num_strands(), s.groom.num_strands());
    stage1::Stage1Params p = GradientParams();
    // A residual on the capture's groom whose coefficients name their strand.
    stage2::ResidualConfig rc;
    rc.view_degree = 1;
    rc.light_degree = 0;
    rc.anchors = 1;
    rc.strand_fraction = 0.25;
    splat::StrandGaussians carrying = splat::BuildStrandGaussians(s.groom, 4e-5, rc.gaussian_options());
    stage2::ResidualModel residual(rc, carrying.num_strands());
    const size_t block = size_t(rc.anchors) * rc.per_anchor();
    for (size_t j = 0; j < carrying.num_strands(); ++j)
        for (size_t q = 0; q < block; ++q) residual.coeffs()[j * block + q] = double(carrying.source_strand[j]);

    auto out = TransferAppearance(p, &residual, s.groom, &s.head, s.lite, 4e-5);
    ASSERT_TRUE(out.ok()) << out.status();
    EXPECT_FALSE(out->same_topology);
    ASSERT_EQ(out->material.point_sigma_a.size(), s.lite.num_points());
    auto map = geometry::ScalpMap::Build(s.groom, &s.head);
    ASSERT_TRUE(map.ok());
    render::HairMaterial own = p.ToMaterial(map->MapPoints(s.groom));
    // Root colour against the capture strand with the nearest root in space (no scalp map).
    std::vector<double> errors;
    int gradient_kept = 0;
    for (size_t t = 0; t < s.lite.num_strands(); ++t) {
        const Vec3f& root = s.lite.points[s.lite.offsets[t]];
        size_t best = 0;
        float best_d = 1e30f;
        for (size_t g = 0; g < s.groom.num_strands(); ++g) {
            float d = LengthSquared(s.groom.points[s.groom.offsets[g]] - root);
            if (d < best_d) {
                best_d = d;
                best = g;
            }
        }
        float got = out->material.point_sigma_a[s.lite.offsets[t]].x, want = own.point_sigma_a[s.groom.offsets[best]].x;
        errors.push_back(std::abs(got - want) / want);
        float tip = out->material.point_sigma_a[s.lite.offsets[t + 1] - 1].x;
        gradient_kept += tip < 0.4f * got;  // the volume's root-to-tip ratio is 6
    }
    // The roots spread over the scalp, so they see the volume's variation across it (x 2 in u).
    float lo = 1e30f, hi = 0;
    for (size_t t = 0; t < s.lite.num_strands(); ++t) {
        lo = std::min(lo, out->material.point_sigma_a[s.lite.offsets[t]].x);
        hi = std::max(hi, out->material.point_sigma_a[s.lite.offsets[t]].x);
    }
    EXPECT_GT(hi / lo, 1.3f);
    std::sort(errors.begin(), errors.end());
    EXPECT_LT(errors[errors.size() / 2], 0.05);
    EXPECT_LT(errors[errors.size() * 95 / 100], 0.2);
    EXPECT_GE(gradient_kept, int(0.95 * double(s.lite.num_strands())));
    // The residual: each new carrying strand holds a capture carrying strand's coefficients,
    // one whose root lies near its own.
    ASSERT_TRUE(out->residual.has_value());
    splat::StrandGaussians lite_carrying = splat::BuildStrandGaussians(s.lite, 4e-5, rc.gaussian_options());
    ASSERT_EQ(out->residual->num_strands(), lite_carrying.num_strands());
    EXPECT_LT(out->max_root_distance_uv, 0.05);
    std::vector<float> mm;
    for (size_t j = 0; j < lite_carrying.num_strands(); ++j) {
        size_t source = size_t(out->residual->coeffs()[j * block]);
        for (size_t q = 1; q < block; ++q) ASSERT_EQ(out->residual->coeffs()[j * block + q], double(source));
        mm.push_back(1000 *
                     Length(s.groom.points[s.groom.offsets[source]] -
                            s.lite.points[s.lite.offsets[lite_carrying.source_strand[j]]]));
    }
    std::sort(mm.begin(), mm.end());
    EXPECT_LT(mm[mm.size() / 2], 10.f);  // millimetres, median
}

}  // namespace
}  // namespace groomlight::apply

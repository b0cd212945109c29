// Material edits change exactly what they name: the identity edit nothing, a parameter edit its
// parameter alone, a region recolour only the scalp region it is given (in the volume and in a
// render), and the residual only where the edit applies.
#include <cmath>
#include <filesystem>

#include <gtest/gtest.h>

#include "core/apply/edit_footprint_test_util.h"
#include "core/apply/material_edit.h"
#include "core/geometry/scalp_map.h"
#include "core/geometry/strand_io.h"
#include "core/render/path_tracer.h"

namespace groomlight::apply {
namespace {

const std::filesystem::path kData = GROOMLIGHT_SHARED_DATA;

// A fitted-looking bundle: globals, an absorption varying over the volume, small rotations.
stage1::Stage1Params Fitted() {
    stage1::Stage1Params p({4, 8, 8}, {2, 4, 4}, 3, 10);
    p.Initialise(0.31, 0.42, 2.2, 1.56, Vec3d(1, 1, 1));
    for (size_t i = p.sigma_offset(); i < p.rotation_offset(); ++i) p.raw()[i] = 0.3 * std::sin(double(i));
    for (size_t i = p.rotation_offset(); i < p.size(); ++i) p.raw()[i] = 0.01 * std::cos(double(i));
    return p;
}

stage2::ResidualModel Residual(size_t strands) {
    stage2::ResidualConfig c;
    c.view_degree = 1;
    c.light_degree = 1;
    c.anchors = 2;
    stage2::ResidualModel m(c, strands);
    for (size_t i = 0; i < m.coeffs().size(); ++i) m.coeffs()[i] = 0.1 * std::sin(0.7 * double(i));
    return m;
}

TEST(MaterialEdit, TheIdentityEditChangesNothing) {
    stage1::Stage1Params p = Fitted(), before = p;
    stage2::ResidualModel r = Residual(10), r_before = r;
    auto report = ApplyMaterialEdit(MaterialEdit{}, p, &r, {});
    ASSERT_TRUE(report.ok()) << report.status();
    EXPECT_EQ(p.raw(), before.raw());
    EXPECT_EQ(r.coeffs(), r_before.coeffs());
    EXPECT_EQ(report->texels_changed, 0u);
}

TEST(MaterialEdit, AParameterEditChangesThatParameterAlone) {
    stage1::Stage1Params p = Fitted(), before = p;
    MaterialEdit e;
    e.parameters = {*ParseParameterEdit("beta_m=0.25", false), *ParseParameterEdit("beta_n=1.2", true)};
    ASSERT_TRUE(ApplyMaterialEdit(e, p, nullptr, {}).ok());
    EXPECT_NEAR(p.beta_m(), 0.25, 1e-12);
    EXPECT_NEAR(p.beta_n(), before.beta_n() * 1.2, 1e-12);
    EXPECT_NEAR(p.alpha_degrees(), before.alpha_degrees(), 1e-12);
    EXPECT_NEAR(p.eta(), before.eta(), 1e-12);
    EXPECT_TRUE(std::equal(p.raw().begin() + long(stage1::Stage1Params::kGlobals), p.raw().end(),
                           before.raw().begin() + long(stage1::Stage1Params::kGlobals)));
    // Out of range: refused, nothing changed.
    stage1::Stage1Params q = Fitted();
    MaterialEdit bad;
    bad.parameters = {*ParseParameterEdit("eta=1.2", false)};
    EXPECT_FALSE(ApplyMaterialEdit(bad, q, nullptr, {}).ok());
    EXPECT_EQ(q.raw(), Fitted().raw());
    EXPECT_FALSE(ParseParameterEdit("shine=2", false).ok());
    EXPECT_FALSE(ParseParameterEdit("beta_m=0.2x", false).ok());
}

TEST(MaterialEdit, ARegionRecolourStaysInItsRegion) {
    // The left half of the scalp (u < 0.5), recoloured blond; the residual dropped there.
    capture::Image mask(64, 32, 1);
    for (int y = 0; y < 32; ++y)
        for (int x = 0; x < 32; ++x) mask.at(x, y, 0) = 1;
    stage1::Stage1Params p = Fitted(), before = p;
    MaterialEdit e;
    e.sigma_a = Vec3d(0.2, 0.35, 0.7);
    e.scalp_mask = mask;
    e.residual_scale = 0;
    stage2::ResidualModel r = Residual(4), r_before = r;
    std::vector<Vec2f> roots{{0.1f, 0.5f}, {0.4f, 0.2f}, {0.6f, 0.5f}, {0.9f, 0.9f}};
    auto report = ApplyMaterialEdit(e, p, &r, roots);
    ASSERT_TRUE(report.ok()) << report.status();
    const stage1::VolumeSize& s = p.sigma_size();
    EXPECT_EQ(report->texels_changed, size_t(s.layers * s.height * s.width / 2));
    for (int w = 0; w < s.layers; ++w)
        for (int v = 0; v < s.height; ++v)
            for (int u = 0; u < s.width; ++u) {
                size_t t = size_t((w * s.height + v) * s.width + u);
                for (int c = 0; c < 3; ++c) {
                    if (u < s.width / 2) EXPECT_NEAR(p.SigmaTexel(t, c), (*e.sigma_a)[size_t(c)], 1e-12);
                    else EXPECT_EQ(p.SigmaTexel(t, c), before.SigmaTexel(t, c));
                }
            }
    const size_t block = r.coeffs().size() / 4;
    for (size_t j = 0; j < 4; ++j)
        for (size_t q = 0; q < block; ++q)
            EXPECT_EQ(r.coeffs()[j * block + q], j < 2 ? 0.0 : r_before.coeffs()[j * block + q]) << j;

    // In a render (direct light only, so that a pixel depends on the material where its camera
    // rays land): the edit changes only pixels whose rays land on points the edit reaches,
    // found by painting exactly those points black.
    auto full = geometry::ReadStrands(kData / "sintel/sintel_hair_16pt.tfx");
    auto head = geometry::ReadHeadMesh(kData / "sintel/head.obj");
    ASSERT_TRUE(full.ok() && head.ok());
    geometry::StrandSet strands = geometry::SubsampleStrands(*full, 2000, 3);
    geometry::ConvertToMeters(strands);
    auto map = geometry::ScalpMap::Build(strands, &*head);
    ASSERT_TRUE(map.ok());
    std::vector<Vec3f> uvw = map->MapPoints(strands);
    render::HairMaterial m0 = before.ToMaterial(uvw), m1 = p.ToMaterial(uvw), reach = m0;
    size_t reached = 0;
    for (size_t i = 0; i < m0.point_sigma_a.size(); ++i)
        if (!(m0.point_sigma_a[i] == m1.point_sigma_a[i])) {
            reach.point_sigma_a[i] = Vec3f(60, 60, 60);
            ++reached;
        }
    ASSERT_GT(reached, 0u);
    ASSERT_LT(reached, m0.point_sigma_a.size());
    EditFootprint f = RenderEditFootprint(strands, *head, m0, m1, reach);
    ASSERT_TRUE(f.rendered);
    EXPECT_GT(f.changed, 20);
    EXPECT_EQ(f.outside, 0);
    EXPECT_GT(f.unreached, 20);  // the region is not the whole image
}

}  // namespace
}  // namespace groomlight::apply

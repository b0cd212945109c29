#include <algorithm>
#include <cmath>
#include <numeric>

#include <gtest/gtest.h>

#include "core/geometry/strand_io.h"
#include "core/render/environment.h"
#include "core/splat/rasterizer.h"
#include "core/splat/sh.h"
#include "core/splat/strand_gaussians.h"
#include "core/synth/hair_mask.h"

namespace groomlight::splat {
namespace {

geometry::StrandSet SintelLite() {
    auto s = geometry::ReadStrands(std::string(GROOMLIGHT_SHARED_DATA) + "/sintel_lite/sintel_lite_hair.tfx");
    EXPECT_TRUE(s.ok()) << s.status();
    s->scale_to_meters = 0.01;
    geometry::ConvertToMeters(*s);
    return *s;
}

capture::Camera FrontCamera(const geometry::StrandSet& s, int size) {
    Vec3d lo(1e9, 1e9, 1e9), hi(-1e9, -1e9, -1e9);
    for (const Vec3f& p : s.points)
        for (size_t c = 0; c < 3; ++c) {
            lo[c] = std::min(lo[c], double(p[c]));
            hi[c] = std::max(hi[c], double(p[c]));
        }
    Vec3d centre = (lo + hi) * 0.5;
    return capture::Camera::LookAt("front", size, size, centre + Vec3d(0.1, 0.05, 0.6), centre, {0, 1, 0}, 30);
}

TEST(Sh, BasisIsOrthonormal) {
    // Lat-long quadrature with the exact solid angle per row; 16x16 Gram matrix against I.
    const int w = 512, h = 256;
    double gram[16][16] = {};
    double y[16];
    for (int v = 0; v < h; ++v) {
        double d_omega = (2 * M_PI / w) * (std::cos(M_PI * v / h) - std::cos(M_PI * (v + 1) / h));
        double theta = M_PI * (v + 0.5) / h;
        for (int u = 0; u < w; ++u) {
            double phi = 2 * M_PI * (u + 0.5) / w;
            EvalSh(3, {std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi), std::cos(theta)}, y);
            for (int i = 0; i < 16; ++i)
                for (int j = 0; j < 16; ++j) gram[i][j] += y[i] * y[j] * d_omega;
        }
    }
    for (int i = 0; i < 16; ++i)
        for (int j = 0; j < 16; ++j) EXPECT_NEAR(gram[i][j], i == j ? 1.0 : 0.0, 2e-4) << i << "," << j;
    EXPECT_EQ(ShBand(0), 0);
    EXPECT_EQ(ShBand(3), 1);
    EXPECT_EQ(ShBand(8), 2);
    EXPECT_EQ(ShBand(15), 3);
}

TEST(Sh, UniformEnvironmentProjectsOntoTheConstantOnly) {
    render::Environment env = render::Environment::Constant({2.0f, 0.5f, 1.0f});
    auto e = ProjectEnvironment(env);
    const double s = std::sqrt(4 * M_PI);
    EXPECT_NEAR(e[0].x, s * 2.0, 1e-5);
    EXPECT_NEAR(e[0].y, s * 0.5, 1e-5);
    EXPECT_NEAR(e[0].z, s * 1.0, 1e-5);
    for (int k = 1; k < 16; ++k)
        for (size_t c = 0; c < 3; ++c) EXPECT_NEAR(e[size_t(k)][c], 0.0, 1e-4) << "k " << k;  // 1e-5 of E_0
}

TEST(Sh, OneHotEnvironmentProjectsOntoTheTexelDirection) {
    // A single bright texel: E_k = L Y_k(direction of that texel) x its solid angle.
    capture::Image img(64, 32, 3);
    img.at(10, 7, 0) = img.at(10, 7, 1) = img.at(10, 7, 2) = 100.f;
    auto env = render::Environment::FromImage(img, 30.f);
    ASSERT_TRUE(env.ok());
    auto e = ProjectEnvironment(*env);
    double d_omega = (2 * M_PI / 64) * (std::cos(M_PI * 7 / 32) - std::cos(M_PI * 8 / 32));
    double y[16];
    EvalSh(3, Vec3d(env->TexelDirection(10, 7)), y);
    // (The projection integrates over the texel's patch; its centre value is within 2 % of the largest.)
    for (int k = 0; k < 16; ++k)
        EXPECT_NEAR(e[size_t(k)].x, 100 * y[k] * d_omega, 0.02 * 100 * 0.28 * d_omega * 2.4) << k;
}

TEST(Rasterizer, ProjectionOfAnIsotropicGaussianOnTheAxis) {
    capture::Camera cam = capture::Camera::LookAt("c", 64, 64, {0, 0, 1}, {0, 0, 0}, {0, 1, 0}, 40);
    StrandGaussians set;
    Gaussian3D g;
    g.axis = {1, 0, 0};
    g.sigma_long = g.sigma_radial = 0.01f;
    set.gaussians.push_back(g);
    auto p = ProjectGaussians(set, cam);
    ASSERT_TRUE(p[0].visible);
    double s2 = std::pow(cam.fx * 0.01 / 1.0, 2) + kDilation;
    EXPECT_NEAR(p[0].conic[0], 1 / s2, 1e-4 / s2);
    EXPECT_NEAR(p[0].conic[2], 1 / s2, 1e-4 / s2);
    EXPECT_NEAR(p[0].conic[1], 0, 1e-6);
    EXPECT_NEAR(p[0].opacity, 0.99 * (s2 - kDilation) / s2, 1e-4);
    EXPECT_NEAR(p[0].x, cam.cx, 1e-4);
    EXPECT_NEAR(p[0].depth, 1.0, 1e-6);
}

TEST(Rasterizer, TilesMatchABruteForcePerPixelEvaluation) {
    geometry::StrandSet strands = SintelLite();
    StrandGaussianOptions opt;
    opt.segments = 6;
    StrandGaussians set = BuildStrandGaussians(strands, 3e-4, opt);
    ASSERT_GT(set.gaussians.size(), 1000u);
    capture::Camera cam = FrontCamera(strands, 72);
    CompositingWeights tiled = ComputeCompositingWeights(set, cam);
    // Independent evaluation: every Gaussian at every pixel, one global front-to-back order.
    std::vector<ProjectedGaussian> proj = ProjectGaussians(set, cam);
    std::vector<uint32_t> order(proj.size());
    std::iota(order.begin(), order.end(), 0u);
    std::sort(order.begin(), order.end(), [&](uint32_t a, uint32_t b) {
        return proj[a].depth < proj[b].depth || (proj[a].depth == proj[b].depth && a < b);
    });
    size_t contributions = 0;
    for (int y = 0; y < cam.height; ++y) {
        for (int x = 0; x < cam.width; ++x) {
            size_t p = size_t(y) * cam.width + x;
            float T = 1;
            uint32_t k = tiled.pixel_begin[p];
            for (uint32_t id : order) {
                if (!proj[id].visible) continue;
                float alpha = GaussianAlpha(proj[id], float(x), float(y));
                if (alpha < kMinAlpha) continue;
                float T_next = T * (1 - alpha);
                if (T_next < kMinTransmittance) break;
                ASSERT_LT(k, tiled.pixel_begin[p + 1]) << "pixel " << x << "," << y;
                EXPECT_EQ(tiled.gaussian[k], id);
                EXPECT_FLOAT_EQ(tiled.weight[k], alpha * T);
                ++k;
                T = T_next;
            }
            EXPECT_EQ(k, tiled.pixel_begin[p + 1]) << "pixel " << x << "," << y;
            EXPECT_FLOAT_EQ(tiled.transmittance[p], T);
            contributions += tiled.pixel_begin[p + 1] - tiled.pixel_begin[p];
        }
    }
    EXPECT_GT(contributions, size_t(cam.width * cam.height));  // a real overlap, not an empty image
    // Composite is the weighted sum.
    std::vector<Vec3f> colors(set.gaussians.size(), Vec3f(1, 0.5f, 0.25f));
    capture::Image img = Composite(tiled, colors);
    for (size_t p = 0; p < tiled.transmittance.size(); ++p)
        EXPECT_NEAR(img.pixels[3 * p], 1 - tiled.transmittance[p], 2e-5);
}

TEST(StrandGaussians, CoverageMatchesTheHairMask) {
    geometry::StrandSet strands = SintelLite();
    capture::Camera cam = FrontCamera(strands, 64);
    capture::Image mask = synth::RasterizeHairMask(strands, nullptr, cam, nullptr);
    for (double fraction : {1.0, 0.5}) {
        StrandGaussianOptions opt;
        opt.strand_fraction = fraction;
        StrandGaussians set = BuildStrandGaussians(strands, 3e-4, opt);
        EXPECT_NEAR(double(set.num_strands()), fraction * strands.num_strands(), 1.0);
        CompositingWeights w = ComputeCompositingWeights(set, cam);
        size_t both = 0, either = 0;
        for (size_t p = 0; p < w.transmittance.size(); ++p) {
            bool covered = 1 - w.transmittance[p] >= kMinAlpha, hair = mask.pixels[p] > 0.5f;
            both += covered && hair;
            either += covered || hair;
        }
        double iou = double(both) / double(either);
        std::cerr << "fraction " << fraction << " IoU " << iou << "\n";
        // A subset leaves some lone-strand pixels of the mask uncovered.
        EXPECT_GT(iou, fraction == 1.0 ? 0.8 : 0.7) << "fraction " << fraction;
    }
}

TEST(StrandGaussians, ChainsFollowTheStrands) {
    geometry::StrandSet strands = SintelLite();
    StrandGaussianOptions opt;
    opt.segments = 4;
    opt.strand_fraction = 0.25;
    StrandGaussians a = BuildStrandGaussians(strands, 3e-4, opt), b = BuildStrandGaussians(strands, 3e-4, opt);
    ASSERT_EQ(a.gaussians.size(), b.gaussians.size());  // deterministic subset
    for (size_t i = 0; i < a.gaussians.size(); ++i) EXPECT_EQ(a.gaussians[i].mean, b.gaussians[i].mean);
    for (size_t s = 0; s < a.num_strands(); ++s) {
        uint32_t src = a.source_strand[s];
        Vec3f root = strands.points[strands.offsets[src]];
        const Gaussian3D& first = a.gaussians[a.strand_begin[s]];
        // The first Gaussian's centre lies half a segment from the root along its axis.
        Vec3f back = first.mean - first.axis * first.sigma_long;
        EXPECT_LT(Length(back - root), 1e-5f);
        EXPECT_FLOAT_EQ(first.s, 0.125f);
        EXPECT_EQ(a.strand_begin[s + 1] - a.strand_begin[s], 4u);
    }
}

}  // namespace
}  // namespace groomlight::splat

// The renderer against analytic cases (direct light, furnace, OLAT sharing), and the head's
// albedo texture.
#include "core/render/path_tracer.h"

#include <cmath>

#include <tbb/global_control.h>
#include <tbb/task_arena.h>

#include <gtest/gtest.h>

#include "core/base/rng.h"
#include "core/bsdf/chiang_hair.h"
#include "core/bsdf/hair_frame.h"
#include "core/geometry/head_mesh.h"
#include "core/geometry/strand_io.h"
#include "core/render/head_texture.h"

namespace groomlight::render {
namespace {

const std::filesystem::path kData = GROOMLIGHT_SHARED_DATA;

geometry::StrandSet SintelSubset(size_t count) {
    auto set = geometry::ReadStrands(kData / "sintel/sintel_hair_16pt.tfx");
    EXPECT_TRUE(set.ok());
    return geometry::SubsampleStrands(*set, count, 11);
}

// One ray through each pixel centre, direct light only: what the analytic checks compute.
RenderSettings DirectLightOnly() {
    RenderSettings settings;
    settings.spp = 1;
    settings.max_bounces = 1;
    settings.jitter = false;
    return settings;
}

capture::Camera FrontCamera(int size) {
    return capture::Camera::LookAt("front", size, size, {0.0, 1.55, 0.55}, {0.0, 1.55, 0.0}, {0, 1, 0}, 30);
}

// An extension of the shading for the tests: rougher odd strands and a white lobe that follows
// the light's cosine to the fibre.
class TestHook : public HairShadingHook {
public:
    double RoughnessScale(uint32_t strand) const override { return strand % 2 ? 1.5 : 1.0; }
    float ExtraProjected(uint32_t, const Vec3d&, const Vec3d& wi_local) const override {
        return 0.2f * float(std::abs(wi_local.z));
    }
    Status CheckStrandCount(size_t) const override { return Status(); }
};

TEST(HairScene, HitsGiveUnitFrameAndBoundedH) {
    auto strands = SintelSubset(300);
    auto scene = HairScene::Create(strands, nullptr, {CurveBasis::kLinear, 2e-4f});
    ASSERT_TRUE(scene.ok()) << scene.status();
    capture::Camera cam = FrontCamera(64);
    int hits = 0;
    double sum_h = 0;
    for (int y = 0; y < 64; ++y) {
        for (int x = 0; x < 64; ++x) {
            Vec3f dir(cam.PixelDirection(x, y));
            SurfaceHit hit = (*scene)->Intersect(Vec3f(cam.Position()), dir, 0, INFINITY);
            if (hit.kind != SurfaceHit::Kind::kHair) continue;
            ++hits;
            EXPECT_NEAR(Length(hit.tangent), 1.f, 1e-4);
            EXPECT_NEAR(Length(hit.normal), 1.f, 1e-4);
            EXPECT_NEAR(Dot(hit.normal, hit.tangent), 0.f, 1e-4);
            EXPECT_LE(Dot(hit.normal, dir), 0.f);  // faces the viewer
            EXPECT_LE(std::abs(hit.h), 1.f);
            sum_h += hit.h;
            // A ray leaving the hit point along the same direction, skipping its own strand,
            // never reports that strand again.
            SurfaceHit next = (*scene)->Intersect(hit.position, dir, 0, INFINITY, hit.strand);
            EXPECT_NE(next.strand, hit.strand);
        }
    }
    EXPECT_GT(hits, 50);
    EXPECT_LT(std::abs(sum_h / hits), 0.25);  // h spread over both sides of the fibres
}

// sigma_a = 0 in a white environment: energy is conserved, so every pixel converges to 1.
TEST(PathTracer, WhiteFurnaceConvergesToEnvironmentRadiance) {
    auto strands = SintelSubset(400);
    auto scene = HairScene::Create(strands, nullptr, {CurveBasis::kLinear, 3e-4f});
    ASSERT_TRUE(scene.ok());
    HairMaterial white;
    white.sigma_a = {0, 0, 0};
    Environment env = Environment::Constant({1, 1, 1});
    Lighting lighting;
    lighting.environment = &env;
    RenderSettings settings;
    settings.spp = 64;
    settings.max_bounces = 64;
    settings.rr_depth = 8;
    RenderStats stats;
    auto image = RenderImage(**scene, white, FrontCamera(24), lighting, settings, &stats);
    ASSERT_TRUE(image.ok()) << image.status();
    double hair_sum = 0, hair_weight = 0;
    for (int y = 0; y < 24; ++y) {
        for (int x = 0; x < 24; ++x) {
            float a = image->at(x, y, 3);
            double lum = (image->at(x, y, 0) + image->at(x, y, 1) + image->at(x, y, 2)) / 3.0;
            // pixel = a L_hair + (1 - a) L_background, and the background is exactly 1.
            hair_sum += lum - (1 - a);
            hair_weight += a;
        }
    }
    ASSERT_GT(hair_weight, 20);
    double mean = hair_sum / hair_weight;
    std::cout << "furnace: mean radiance over hair pixels " << mean << " (hair samples only, " << stats.total_rays()
              << " rays)\n";
    EXPECT_NEAR(mean, 1.0, 0.02);
    EXPECT_EQ(stats.nonfinite_samples, 0u);
    // Control: absorbing hair must come out darker than the environment.
    HairMaterial grey = white;
    grey.sigma_a = {0.5f, 0.5f, 0.5f};
    auto dark = RenderImage(**scene, grey, FrontCamera(24), lighting, settings);
    ASSERT_TRUE(dark.ok());
    double dark_sum = 0;
    for (int y = 0; y < 24; ++y)
        for (int x = 0; x < 24; ++x) dark_sum += dark->at(x, y, 1) - (1 - dark->at(x, y, 3));
    EXPECT_LT(dark_sum / hair_weight, 0.9);
}

// One bounce = direct lighting only: recompute it independently from the scene and the BSDF.
TEST(PathTracer, OneBounceEqualsDirectLighting) {
    auto strands = SintelSubset(500);
    auto scene = HairScene::Create(strands, nullptr, {CurveBasis::kLinear, 2e-4f});
    ASSERT_TRUE(scene.ok());
    HairMaterial m;
    capture::PointLight light{"L", {0.3, 1.9, 0.6}, {2, 2, 2}};
    Lighting lighting;
    lighting.point_lights = {light};
    RenderSettings settings = DirectLightOnly();
    capture::Camera cam = FrontCamera(48);
    auto image = RenderImage(**scene, m, cam, lighting, settings);
    ASSERT_TRUE(image.ok());
    double worst = 0, total = 0;
    for (int y = 0; y < 48; ++y) {
        for (int x = 0; x < 48; ++x) {
            Vec3f dir(cam.PixelDirection(x, y));
            SurfaceHit hit = (*scene)->Intersect(Vec3f(cam.Position()), dir, 0, INFINITY);
            double expect = 0;
            if (hit.kind == SurfaceHit::Kind::kHair) {
                Vec3d to = light.position - Vec3d(hit.position);
                double d = Length(to);
                Vec3d wi = to / d;
                bool blocked = (*scene)->Occluded(hit.position, Vec3f(wi), 0, float(d) * 0.9999f, hit.strand);
                auto frame = bsdf::HairFrame<double>::FromTangentNormal(Vec3d(hit.tangent), Vec3d(hit.normal));
                bsdf::ChiangHair<double> b(hit.h, m.eta, {m.sigma_a.x, m.sigma_a.y, m.sigma_a.z}, m.beta_m, m.beta_n,
                                           m.alpha_degrees);
                auto F = b.EvalProjected(frame.ToLocal(-Vec3d(dir)), frame.ToLocal(wi));
                if (!blocked) expect = F.y * light.intensity.y / (d * d);
            }
            double got = image->at(x, y, 1);
            worst = std::max(worst, std::abs(got - expect) / std::max(1e-3, expect));
            total += got;
        }
    }
    EXPECT_GT(total, 0);
    EXPECT_LT(worst, 1e-4);
    // More bounces add indirect light on top.
    settings.max_bounces = 4;
    settings.spp = 8;
    auto multi = RenderImage(**scene, m, cam, lighting, settings);
    ASSERT_TRUE(multi.ok());
    double total_multi = 0;
    for (int y = 0; y < 48; ++y)
        for (int x = 0; x < 48; ++x) total_multi += multi->at(x, y, 1);
    EXPECT_GT(total_multi, total * 1.02);
}

TEST(PathTracer, DeterministicAcrossThreadCounts) {
    auto strands = SintelSubset(300);
    auto scene = HairScene::Create(strands, nullptr, {CurveBasis::kLinear, 2e-4f});
    ASSERT_TRUE(scene.ok());
    HairMaterial m;
    Lighting lighting;
    lighting.point_lights = {{"L", {0.3, 1.9, 0.6}, {2, 2, 2}}};
    RenderSettings settings;
    settings.spp = 4;
    settings.max_bounces = 4;
    settings.seed = 99;
    auto render_with = [&](int threads) {
        tbb::task_arena arena(threads);
        StatusOr<capture::Image> out = absl::UnknownError("not run");
        arena.execute([&] { out = RenderImage(**scene, m, FrontCamera(32), lighting, settings); });
        return out;
    };
    auto one = render_with(1), two = render_with(2);
    ASSERT_TRUE(one.ok() && two.ok());
    EXPECT_EQ(one->pixels, two->pixels);
    settings.seed = 100;
    auto other = render_with(2);
    EXPECT_NE(other->pixels, two->pixels);
}

TEST(PathTracer, StrandPointsProjectOntoCoveredPixels) {
    auto strands = SintelSubset(200);
    auto scene = HairScene::Create(strands, nullptr, {CurveBasis::kLinear, 1e-3f});
    ASSERT_TRUE(scene.ok());
    capture::Camera cam = FrontCamera(64);
    cam.distortion = {-0.1, 0.02, 0.001, 0.0, 0.0};
    Lighting lighting;
    lighting.point_lights = {{"L", {0.3, 1.9, 0.6}, {1, 1, 1}}};
    RenderSettings settings;
    settings.spp = 16;
    settings.max_bounces = 1;
    auto image = RenderImage(**scene, HairMaterial{}, cam, lighting, settings);
    ASSERT_TRUE(image.ok());
    int inside = 0, covered = 0;
    for (const Vec3f& p : strands.points) {
        auto px = cam.Project(Vec3d(p));
        if (!px) continue;
        int x = int(std::lround(px->x)), y = int(std::lround(px->y));
        if (x < 0 || y < 0 || x >= 64 || y >= 64) continue;
        ++inside;
        covered += image->at(x, y, 3) > 0;
    }
    ASSERT_GT(inside, 500);
    EXPECT_GT(double(covered) / inside, 0.99) << covered << " of " << inside;
}

// Paths never depend on the lights, so the one-light-at-a-time render of light k is the
// single-light render of light k, bit for bit (same seed, same sample streams).
TEST(PathTracer, OlatImagesEqualSingleLightRenders) {
    auto strands = SintelSubset(300);
    auto scene = HairScene::Create(strands, nullptr, {CurveBasis::kLinear, 2e-4f});
    ASSERT_TRUE(scene.ok());
    TestHook hook;
    HairMaterial m;
    m.hook = &hook;  // the extension point's lobe is light-independent too
    std::vector<capture::PointLight> lights = {
        {"A", {0.4, 1.9, 0.6}, {1, 1, 1}}, {"B", {-0.5, 1.2, 0.3}, {2, 1, 0.5}}, {"C", {0.0, 1.6, -0.8}, {1, 1, 1}}};
    RenderSettings settings;
    settings.spp = 4;
    settings.max_bounces = 4;
    settings.rr_depth = 2;
    auto olat = RenderOlat(**scene, m, FrontCamera(20), lights, settings);
    ASSERT_TRUE(olat.ok()) << olat.status();
    ASSERT_EQ(olat->size(), 3u);
    for (size_t k = 0; k < lights.size(); ++k) {
        Lighting one;
        one.point_lights = {lights[k]};
        auto single = RenderImage(**scene, m, FrontCamera(20), one, settings);
        ASSERT_TRUE(single.ok());
        EXPECT_EQ(single->pixels, (*olat)[k].pixels) << "light " << k;
    }
}

TEST(HairScene, HeadOnlySceneHasNoHair) {
    auto head = geometry::ReadHeadMesh(kData / "sintel/head.obj");
    ASSERT_TRUE(head.ok()) << head.status();
    auto scene = HairScene::Create(geometry::StrandSet{}, &*head);
    ASSERT_TRUE(scene.ok()) << scene.status();
    SurfaceHit hit = (*scene)->Intersect({0.f, 1.55f, 0.6f}, {0.f, 0.f, -1.f}, 0, INFINITY);
    EXPECT_EQ(hit.kind, SurfaceHit::Kind::kHead);
}

TEST(PathTracer, CancellationStopsTheRender) {
    auto strands = SintelSubset(100);
    auto scene = HairScene::Create(strands, nullptr, {});
    ASSERT_TRUE(scene.ok());
    std::atomic<bool> cancel{true};
    RenderControl control;
    control.cancel = &cancel;
    Lighting lighting;
    lighting.point_lights = {{"L", {0, 2, 1}, {1, 1, 1}}};
    auto image = RenderImage(**scene, HairMaterial{}, FrontCamera(16), lighting, RenderSettings{}, nullptr, control);
    EXPECT_EQ(image.status().code(), absl::StatusCode::kCancelled);
}

// The hook's lobe is seen by direct light only and adds light everywhere the hair is lit; its
// roughness changes the image; a hook that refuses the scene's strands stops the render.
TEST(PathTracer, ShadingHookReachesTheRender) {
    auto strands = SintelSubset(300);
    auto scene = HairScene::Create(strands, nullptr, {CurveBasis::kLinear, 2e-4f});
    ASSERT_TRUE(scene.ok());
    Lighting lighting;
    lighting.point_lights = {{"A", {0.4, 1.9, 0.6}, {1, 1, 1}}};
    RenderSettings settings;
    settings.spp = 4;
    settings.max_bounces = 1;
    TestHook hook;
    HairMaterial plain, hooked;
    hooked.hook = &hook;
    auto a = RenderImage(**scene, plain, FrontCamera(24), lighting, settings);
    auto b = RenderImage(**scene, hooked, FrontCamera(24), lighting, settings);
    ASSERT_TRUE(a.ok() && b.ok());
    double sum_a = 0, sum_b = 0;
    for (size_t i = 0; i < a->pixels.size(); ++i) {
        if (i % 4 == 3) continue;
        sum_a += a->pixels[i];
        sum_b += b->pixels[i];
    }
    EXPECT_GT(sum_b, sum_a * 1.01);
    class Refusing : public TestHook {
        Status CheckStrandCount(size_t n) const override { return absl::InvalidArgumentError(std::to_string(n)); }
    } refusing;
    hooked.hook = &refusing;
    EXPECT_FALSE(RenderImage(**scene, hooked, FrontCamera(8), lighting, settings).ok());
}

TEST(Environment, ImportanceSamplingPdfIntegratesToOneAndMatches) {
    capture::Image img(64, 32, 3);
    for (int y = 0; y < 32; ++y)
        for (int x = 0; x < 64; ++x)
            for (int c = 0; c < 3; ++c) img.at(x, y, c) = (x > 40 && x < 46 && y > 8 && y < 12) ? 50.f : 0.1f;
    auto env = Environment::FromImage(img, 30);
    ASSERT_TRUE(env.ok());
    // Estimate the integral of radiance by uniform and by importance sampling.
    Pcg32 rng(8);
    double uniform = 0, importance = 0, pdf_int = 0;
    const int n = 200000;
    for (int i = 0; i < n; ++i) {
        float z = 1 - 2 * rng.NextFloat(), phi = 6.2831853f * rng.NextFloat(), r = std::sqrt(std::max(0.f, 1 - z * z));
        Vec3f d(r * std::cos(phi), z, r * std::sin(phi));
        uniform += env->Radiance(d).x * 4 * M_PI;
        pdf_int += env->Pdf(d) * 4 * M_PI;
        auto s = env->SampleDirection(rng.NextFloat(), rng.NextFloat());
        if (s.pdf > 0) importance += s.radiance.x / s.pdf;
    }
    EXPECT_NEAR(pdf_int / n, 1.0, 0.02);
    EXPECT_NEAR(importance / n, uniform / n, 0.02 * uniform / n);
}

// ---- the head albedo texture ----

// A square of side 0.2 m facing +z at z = 0, centred on (0, 1.55): u runs with x, v with y.
geometry::HeadMesh Square() {
    geometry::HeadMesh m;
    m.positions = {{-0.1f, 1.45f, 0.f}, {0.1f, 1.45f, 0.f}, {0.1f, 1.65f, 0.f}, {-0.1f, 1.65f, 0.f}};
    m.uvs = {{0.f, 0.f}, {1.f, 0.f}, {1.f, 1.f}, {0.f, 1.f}};
    m.triangles = {{0, 1, 2}, {0, 2, 3}};
    return m;
}

// 2 x 2 texels: rows top to bottom as stored in the file.
capture::Image FourTexels() {
    capture::Image im(2, 2, 3);
    const float texels[4][3] = {{0.8f, 0.1f, 0.1f}, {0.1f, 0.8f, 0.1f}, {0.1f, 0.1f, 0.8f}, {0.5f, 0.5f, 0.5f}};
    for (int i = 0; i < 4; ++i)
        for (int c = 0; c < 3; ++c) im.pixels[size_t(i) * 3 + c] = texels[i][c];
    return im;
}

// The texture's bilinear value at (s, t), written out for the test: texel centres at
// half-integers, t = 0 on the last row, repeating.
Vec3f ExpectedAlbedo(const capture::Image& im, double s, double t) {
    auto texel = [&](int x, int y) {
        x = ((x % im.width) + im.width) % im.width;
        y = ((y % im.height) + im.height) % im.height;
        const float* p = &im.pixels[(size_t(y) * im.width + x) * 3];
        return Vec3d(p[0], p[1], p[2]);
    };
    const double fx = s * im.width - 0.5, fy = (1 - t) * im.height - 0.5;
    const int x = int(std::floor(fx)), y = int(std::floor(fy));
    const double ax = fx - x, ay = fy - y;
    return Vec3f((texel(x, y) * (1 - ax) + texel(x + 1, y) * ax) * (1 - ay) +
                 (texel(x, y + 1) * (1 - ax) + texel(x + 1, y + 1) * ax) * ay);
}

TEST(HeadTexture, LooksUpTexelsWithVUpAndRepeats) {
    auto t = HeadTexture::Create(FourTexels(), Square(), "test");
    ASSERT_TRUE(t.ok()) << t.status();
    // Triangle 1 is (0, 2, 3): uv = b1 (1, 1) + b2 (0, 1). At (0.25, 0.75), the top-left texel's
    // centre: v = 1 is the image's first row.
    const Vec3f top_left = (*t)->At(1, 0.25f, 0.5f);
    EXPECT_NEAR(top_left.x, 0.8f, 1e-6);
    EXPECT_NEAR(top_left.y, 0.1f, 1e-6);
    // Triangle 0 is (0, 1, 2): uv = b1 (1, 0) + b2 (1, 1). At (0.75, 0.25): the bottom-right texel.
    EXPECT_NEAR((*t)->At(0, 0.5f, 0.25f).x, 0.5f, 1e-6);
    // At (0.25, 0), between the bottom row and the top row it repeats into.
    const Vec3f wrapped = (*t)->At(0, 0.25f, 0.f), expected = ExpectedAlbedo(FourTexels(), 0.25, 0.0);
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(wrapped[c], expected[c], 1e-6) << c;
    EXPECT_NEAR(wrapped.x, (0.8f + 0.1f) / 2, 1e-6);
    EXPECT_NEAR((*t)->mean().x, (0.8f + 0.1f + 0.1f + 0.5f) / 4, 1e-6);
}

TEST(HeadTexture, RefusesWhatCannotBeAnAlbedo) {
    geometry::HeadMesh no_uvs = Square();
    no_uvs.uvs.clear();
    EXPECT_NE(HeadTexture::Create(FourTexels(), no_uvs, "/head/albedo_texture")
                  .status()
                  .message()
                  .find("/head/albedo_texture: the head mesh has no texture coordinates"),
              std::string::npos);
    capture::Image two(2, 2, 2);
    EXPECT_NE(HeadTexture::Create(two, Square(), "f").status().message().find("3 or 4 channels"), std::string::npos);
    capture::Image bright = FourTexels();
    bright.pixels[4] = 1.5f;
    bright.pixels[5] = NAN;
    EXPECT_NE(HeadTexture::Create(bright, Square(), "f").status().message().find("2 values lie outside [0, 1]"),
              std::string::npos);
}

// Direct light only: every head pixel is albedo(uv) / pi * cos * I / d^2, with uv from where the
// camera ray meets the square (computed here, not by the renderer).
TEST(HeadTexture, OneBounceRenderShowsTheTexture) {
    const geometry::HeadMesh square = Square();
    auto scene = HairScene::Create(geometry::StrandSet{}, &square);
    ASSERT_TRUE(scene.ok()) << scene.status();
    auto texture = HeadTexture::Create(FourTexels(), square, "test");
    ASSERT_TRUE(texture.ok());
    capture::PointLight light{"L", {0.05, 1.6, 0.5}, {1, 1, 1}};
    Lighting lighting;
    lighting.point_lights = {light};
    RenderSettings settings = DirectLightOnly();
    settings.head_texture = texture->get();
    const capture::Camera cam =
        capture::Camera::LookAt("front", 32, 32, {0.0, 1.55, 0.5}, {0.0, 1.55, 0.0}, {0, 1, 0}, 30);
    auto image = RenderImage(**scene, HairMaterial{}, cam, lighting, settings);
    ASSERT_TRUE(image.ok()) << image.status();
    double worst = 0;
    int head_pixels = 0;
    for (int y = 0; y < 32; ++y)
        for (int x = 0; x < 32; ++x) {
            const Vec3d dir = cam.PixelDirection(x, y), org = cam.Position();
            const double t = -org.z / dir.z;  // the plane z = 0
            const Vec3d p = org + dir * t;
            const double s = (p.x + 0.1) / 0.2, v = (p.y - 1.45) / 0.2;
            if (!(s > 0.01 && s < 0.99 && v > 0.01 && v < 0.99)) continue;  // clear of the edges
            ++head_pixels;
            const Vec3d to = light.position - p;
            const double d = Length(to), cosine = to.z / d;
            const Vec3f albedo = ExpectedAlbedo(FourTexels(), s, v);
            for (int c = 0; c < 3; ++c) {
                const double expect = albedo[c] / M_PI * cosine * light.intensity[c] / (d * d);
                worst = std::max(worst, std::abs(image->at(x, y, c) - expect) / expect);
            }
        }
    EXPECT_GT(head_pixels, 200);
    EXPECT_LT(worst, 1e-3);
}

}  // namespace
}  // namespace groomlight::render

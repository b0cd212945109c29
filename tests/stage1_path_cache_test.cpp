#include "core/stage1/path_cache.h"

#include <cmath>
#include <cstdlib>

#include <gtest/gtest.h>

#include "core/base/rng.h"
#include "core/bsdf/chiang_hair.h"
#include "core/metrics/metrics.h"
#include "core/parallel/communicator.h"
#include "core/geometry/head_mesh.h"
#include "core/geometry/scalp_map.h"
#include "core/geometry/strand_io.h"
#include "core/render/path_tracer.h"
#include "core/synth/synthesize.h"

namespace groomlight::stage1 {
namespace {

namespace fs = std::filesystem;
const fs::path kData = GROOMLIGHT_SHARED_DATA;

// A tiny synthetic capture with a homogeneous truth, loaded as stage 1 would see it.
struct Fixture {
    capture::Capture cap;
    geometry::StrandSet strands;
    std::optional<geometry::HeadMesh> head;
    std::unique_ptr<render::HairScene> scene;
    EngineContext ctx;
    std::vector<capture::Image> images, masks;

    explicit Fixture(const std::string& name) {
        auto config = synth::Preset("tiny");
        for (const char* o :
             {"render/train_spp=8", "render/truth_spp=8", "appearance/glint_fraction=0", "appearance/haze_strength=0",
              "imperfection/photons_per_unit=0", "imperfection/read_noise=0"})
            config = synth::ApplyOverride(*config, o);
        fs::path dir = fs::path(GROOMLIGHT_TEST_OUTPUT) / "fit" / name;
        synth::SynthControl control;
        control.overwrite = true;
        auto r = synth::Synthesize(*config, dir, kData, control);
        EXPECT_TRUE(r.ok()) << r.status();
        cap = *capture::LoadCapture(dir);
        strands = *geometry::ReadStrands(cap.Resolve(cap.hair.strands));
        head = *geometry::ReadHeadMesh(cap.Resolve(cap.head->mesh));
        render::SceneOptions so;
        so.default_radius = float(cap.hair.radius);
        so.basis = *render::CurveBasisFromName(cap.hair.curve_basis);
        scene = std::move(*render::HairScene::Create(strands, &*head, so));
        auto map = geometry::ScalpMap::Build(strands, &*head);
        ctx.scene = scene.get();
        ctx.lights = cap.lights;
        ctx.point_uvw = map->MapPoints(strands);
        for (const auto& f : cap.frames) images.push_back(*capture::ReadImage(cap.Resolve(f.image)));
        for (const auto& f : cap.frames) masks.push_back(*capture::ReadMask(cap.Resolve(f.mask)));
    }

    Stage1Params Start() const {
        Stage1Params p({2, 3, 3}, {2, 3, 3}, cap.lights.size(), 10);
        p.Initialise(0.25, 0.35, 1.5, 1.5, bsdf::SigmaAFromConcentration(1.0, 0.1));
        // Away from the symmetric start so that every partial is exercised.
        Pcg32 rng(5);
        for (size_t i = p.sigma_offset(); i < p.size(); ++i) p.raw()[i] += 0.1 * (rng.NextDouble() - 0.5);
        return p;
    }
};

TEST(Stage1Engine, GradientMatchesFiniteDifferencesOfTheReweightedLoss) {
    Fixture fx("grad");
    Stage1Params p = fx.Start();
    CameraCache cache = CameraCache::Build(fx.ctx, p, fx.cap.cameras[0], 0, 2, 7);
    ASSERT_GT(cache.num_vertices(), 1000u);
    std::vector<LossImage> batch;
    for (size_t i = 0; i < fx.cap.frames.size(); ++i)
        if (fx.cap.frames[i].camera == 0 && batch.size() < 3)
            batch.push_back({&cache, fx.cap.frames[i].light, &fx.images[i], &fx.masks[i], 1.0});
    for (LossKind kind : {LossKind::kL2, LossKind::kL1}) {
        EngineResult r = EvaluateLoss(fx.ctx, p, batch, kind, true, /*decorrelate=*/false);
        ASSERT_EQ(r.grad.size(), p.size());
        EXPECT_EQ(r.nonfinite, 0u);
        // Globals, a few texels of each volume, the gains of the batch's lights.
        std::vector<size_t> check = {0, 1, 2, 3};
        for (size_t t : {0, 7, 13}) check.push_back(p.sigma_offset() + 3 * t + t % 3);
        for (size_t t : {1, 8, 12}) check.push_back(p.rotation_offset() + 3 * t + t % 3);
        for (const auto& b : batch) check.push_back(p.gain_offset() + 3 * b.light + 1);
        int compared = 0;
        for (size_t i : check) {
            // Small steps: pbrt's LogI0 switches to its asymptotic form at x = 12 with a jump of
            // ~5e-4 relative, and h = 1e-4 already carries one vertex of this capture across it.
            double h = 1e-6;
            Stage1Params a = p, b = p;
            a.raw()[i] += h;
            b.raw()[i] -= h;
            double fd =
                (EvaluateLoss(fx.ctx, a, batch, kind, false).loss - EvaluateLoss(fx.ctx, b, batch, kind, false).loss) /
                (2 * h);
            double tol = (kind == LossKind::kL2 ? 2e-3 : 2e-2) * std::abs(fd) + 1e-7;
            if (std::abs(r.grad[i]) < 1e-9 && std::abs(fd) < 1e-9) continue;
            ++compared;
            EXPECT_NEAR(r.grad[i], fd, tol)
                << GroupName(p.GroupOf(i)) << " parameter " << i << (kind == LossKind::kL1 ? " L1" : " L2");
        }
        EXPECT_GE(compared, 10);
    }
}

// The renderer's lights with the parameters' gains applied (the renderer has no gains).
render::Lighting GainedLight(const Fixture& fx, const Stage1Params& p, size_t light) {
    render::Lighting lighting;
    lighting.point_lights = {p.GainedLight(fx.cap.lights[light], light)};
    return lighting;
}

render::RenderSettings SettingsOf(const EngineContext& ctx, const Stage1Params& p, int spp, uint64_t seed) {
    render::RenderSettings s;
    s.spp = spp;
    s.max_bounces = ctx.max_bounces;
    s.rr_depth = ctx.rr_depth;
    s.head_albedo = Vec3f(p.HeadAlbedo());
    s.seed = seed;
    return s;
}

// One walk: with one seed, a cache and a render trace the same camera paths, head bounces and
// Russian roulette included, and the re-weighted estimate at theta_0 is the renderer's image
// bit for bit.
TEST(Stage1Engine, CacheAtSamplingParametersIsTheRendererBitForBit) {
    Fixture fx("same");
    fx.ctx.max_bounces = 4;
    fx.ctx.rr_depth = 2;
    Stage1Params p = fx.Start();
    for (size_t l = 0; l < fx.cap.lights.size(); ++l)  // gains away from 1 too
        for (int c = 0; c < 3; ++c) p.raw()[p.gain_offset() + 3 * l + size_t(c)] = 0.05 * (c + 1);
    const capture::Camera& cam = fx.cap.cameras[0];
    CameraCache cache = CameraCache::Build(fx.ctx, p, cam, 0, 4, 11);
    render::HairMaterial m = p.ToMaterial(fx.ctx.point_uvw);
    size_t head_vertices = 0, bounced = 0;
    for (const CacheVertex& v : cache.vertices()) {
        head_vertices += !v.hair;
        bounced += v.has_next;
    }
    EXPECT_GT(head_vertices, 100u) << "paths reach the head";
    EXPECT_GT(bounced, 1000u);
    for (size_t light : {size_t(0), size_t(3)}) {
        capture::Image cached = EstimateImage(fx.ctx, p, cache, light);
        capture::Image rendered =
            *render::RenderImage(*fx.scene, m, cam, GainedLight(fx, p, light), SettingsOf(fx.ctx, p, 4, 11));
        double sum = 0;
        size_t differing = 0;
        for (int y = 0; y < cam.height; ++y)
            for (int x = 0; x < cam.width; ++x)
                for (int c = 0; c < 3; ++c) {
                    sum += rendered.at(x, y, c);
                    differing += cached.at(x, y, c) != rendered.at(x, y, c);
                }
        EXPECT_GT(sum, 1.0) << "light " << light << " lights the hair";
        EXPECT_EQ(differing, 0u) << "light " << light;
    }
}

// The cached estimator at theta != theta_0 is unbiased: it agrees with fresh renders at theta
// (different paths, same expectation) to within the renders' own noise.
TEST(Stage1Engine, ReweightedEstimatesAgreeWithFreshRenders) {
    Fixture fx("reweight");
    Stage1Params theta0 = fx.Start(), theta = theta0;
    theta.raw()[0] += 0.4;  // beta_m up
    theta.raw()[3] -= 0.3;  // eta down
    for (size_t i = theta.sigma_offset(); i < theta.rotation_offset(); ++i) theta.raw()[i] += 0.3;  // darker
    theta.SetHeadAlbedo(theta0.HeadAlbedo() * 1.6);  // the head's recorded bounces re-weighted too
    for (size_t i = theta.rotation_offset(); i < theta.gain_offset(); ++i)  // frames tilted by 2 to 3 degrees
        theta.raw()[i] += 0.03 + 0.02 * double((i - theta.rotation_offset()) % 3);
    const capture::Camera& cam = fx.cap.cameras[0];
    CameraCache cache = CameraCache::Build(fx.ctx, theta0, cam, 0, 256, 11);
    render::HairMaterial m = theta.ToMaterial(fx.ctx.point_uvw);
    capture::Image mask = fx.masks[0];
    for (size_t light : {size_t(0), size_t(3)}) {
        capture::Image reweighted = EstimateImage(fx.ctx, theta, cache, light);
        render::Lighting lighting = GainedLight(fx, theta, light);
        capture::Image fresh_a = *render::RenderImage(*fx.scene, m, cam, lighting, SettingsOf(fx.ctx, theta, 256, 21));
        capture::Image fresh_b = *render::RenderImage(*fx.scene, m, cam, lighting, SettingsOf(fx.ctx, theta, 256, 22));
        double noise = metrics::CompareMasked(fresh_a, fresh_b, mask)->mse;
        double err = metrics::CompareMasked(reweighted, fresh_a, mask)->mse;
        // Independent estimates of one image: their difference has about the pair's variance
        // (re-weighting adds some: the paths were sampled for theta_0).
        EXPECT_LT(err, 1.5 * noise) << "light " << light;
        // The mean over the mask agrees closely (bias check).
        double sr = 0, sf = 0;
        for (int y = 0; y < cam.height; ++y)
            for (int x = 0; x < cam.width; ++x)
                if (mask.at(x, y, 0) > 0.5f)
                    for (int c = 0; c < 3; ++c) {
                        sr += reweighted.at(x, y, c);
                        sf += 0.5 * (fresh_a.at(x, y, c) + fresh_b.at(x, y, c));
                    }
        EXPECT_NEAR(sr / sf, 1.0, 0.01) << "light " << light;
    }
}

// The engine's gradient against central differences of fresh renders (new paths at every
// parameter value, common random numbers): d/dtheta of the mean hair radiance of one image,
// which is L1 against a black image.
TEST(Stage1Engine, GradientMatchesFiniteDifferencesOfFreshRenders) {
    Fixture fx("fresh_fd");
    Stage1Params p = fx.Start();
    const capture::Camera& cam = fx.cap.cameras[0];
    const size_t light = 0;
    const int spp = 512;
    CameraCache cache = CameraCache::Build(fx.ctx, p, cam, 0, spp, 5);
    capture::Image black(cam.width, cam.height, 3);
    capture::Image mask = fx.masks[0];
    std::vector<LossImage> batch = {{&cache, light, &black, &mask, 1.0}};
    EngineResult r = EvaluateLoss(fx.ctx, p, batch, LossKind::kL1, true, false);
    auto mean_radiance = [&](const Stage1Params& q, uint64_t seed) {
        capture::Image im = *render::RenderImage(*fx.scene, q.ToMaterial(fx.ctx.point_uvw), cam,
                                                 GainedLight(fx, q, light), SettingsOf(fx.ctx, q, spp, seed));
        double sum = 0;
        size_t n = 0;
        for (int y = 0; y < cam.height; ++y)
            for (int x = 0; x < cam.width; ++x)
                if (mask.at(x, y, 0) > 0.5f) {
                    for (int c = 0; c < 3; ++c) sum += im.at(x, y, c);
                    ++n;
                }
        return sum / (3.0 * double(n));
    };
    // The strongest texel of each volume (others see few hits), globals and the light's gain.
    auto strongest = [&](size_t begin, size_t end) {
        size_t best = begin;
        for (size_t i = begin; i < end; ++i)
            if (std::abs(r.grad[i]) > std::abs(r.grad[best])) best = i;
        return best;
    };
    std::vector<size_t> check = {0,
                                 1,
                                 3,
                                 strongest(p.sigma_offset(), p.rotation_offset()),
                                 strongest(p.rotation_offset(), p.gain_offset()),
                                 p.gain_offset() + 3 * light + 1,
                                 p.head_offset() + 0,
                                 p.head_offset() + 2};
    for (size_t i : check) {
        // Steps well inside the smooth maps (rotations are bounded at 10 degrees).
        double h = p.GroupOf(i) == Group::kRotation ? 0.04 : 0.15;
        Stage1Params a = p, b = p;
        a.raw()[i] += h;
        b.raw()[i] -= h;
        // Fresh paths at each value make the difference noisy: four seeds measure that noise
        // (two gave too unsure a spread), and the tolerance is 10 % plus three of its standard
        // deviations.
        std::vector<double> fds;
        for (uint64_t seed : {5, 6, 7, 8}) fds.push_back((mean_radiance(a, seed) - mean_radiance(b, seed)) / (2 * h));
        double fd = 0, var = 0;
        for (double f : fds) fd += f / double(fds.size());
        for (double f : fds) var += (f - fd) * (f - fd) / double(fds.size() - 1);
        const double noise = std::sqrt(var / double(fds.size()));  // sd of the mean
        std::cerr << GroupName(p.GroupOf(i)) << " " << i << ": engine " << r.grad[i] << " fresh-render fd " << fd
                  << " +- " << noise << "\n";
        EXPECT_NEAR(r.grad[i], fd, 0.1 * std::abs(fd) + 3 * noise + 1e-7)
            << GroupName(p.GroupOf(i)) << " parameter " << i << " (fd noise " << noise << ")";
    }
}

}  // namespace
}  // namespace groomlight::stage1

namespace groomlight::stage1 {
namespace {

// One rank of two as its own process sees it: its rows only, and sums that stay its own (the
// test adds the two ranks' results itself, as the root's reduction would).
class OneRankOfTwo final : public parallel::Communicator {
public:
    explicit OneRankOfTwo(int rank) : rank_(rank) {}
    int rank() const override { return rank_; }
    int size() const override { return 2; }
    void SumInPlace(std::vector<double>&) const override {}
    bool AnyFailed(bool failed) const override { return failed; }
    void Barrier() const override {}
    [[noreturn]] void Abort(int exit_code) const override { std::exit(exit_code); }

private:
    int rank_;
};

// The data-parallel split: caches traced on each rank's rows hold every path of the whole cache
// once, and the two ranks' losses and gradients add up to the whole batch's.
TEST(Stage1Engine, TwoRanksRowsAddUpToTheWholeLossAndGradient) {
    Fixture fx("ranks");
    Stage1Params p = fx.Start();
    CameraCache whole = CameraCache::Build(fx.ctx, p, fx.cap.cameras[0], 0, 2, 7);
    std::vector<LossImage> batch;
    for (size_t i = 0; i < fx.cap.frames.size(); ++i)
        if (fx.cap.frames[i].camera == 0 && batch.size() < 3)
            batch.push_back({&whole, fx.cap.frames[i].light, &fx.images[i], &fx.masks[i], 1.0});
    const EngineResult all = EvaluateLoss(fx.ctx, p, batch, LossKind::kL1, true);
    EngineResult sum;
    sum.grad.assign(p.size(), 0.0);
    size_t vertices = 0;
    for (int rank : {0, 1}) {
        const OneRankOfTwo comm(rank);
        EngineContext ctx = fx.ctx;
        ctx.comm = &comm;
        CameraCache part = CameraCache::Build(ctx, p, fx.cap.cameras[0], 0, 2, 7);
        vertices += part.num_vertices();
        std::vector<LossImage> mine = batch;
        for (LossImage& img : mine) img.cache = &part;
        EngineResult r = EvaluateLoss(ctx, p, mine, LossKind::kL1, true);
        sum.loss += r.loss;
        for (size_t i = 0; i < p.size(); ++i) sum.grad[i] += r.grad[i];
        ASSERT_GT(r.loss, 0.2 * all.loss) << "rank " << rank << " has too little of the image";
    }
    EXPECT_EQ(vertices, whole.num_vertices());
    EXPECT_NEAR(sum.loss, all.loss, 1e-12 * all.loss);
    double largest = 0;
    for (double g : all.grad) largest = std::max(largest, std::abs(g));
    ASSERT_GT(largest, 0);
    for (size_t i = 0; i < p.size(); ++i)
        EXPECT_NEAR(sum.grad[i], all.grad[i], 1e-10 * largest) << GroupName(p.GroupOf(i)) << " parameter " << i;
}

}  // namespace
}  // namespace groomlight::stage1

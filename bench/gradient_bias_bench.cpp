// Whether stage 1's gradient is unbiased in the cache's samples per pixel: the mean gradient of
// the L2 loss at a capture's known material (its truth.json), over many caches of a few spp
// against few caches of many, the same samples in all. An unbiased estimator has one mean
// whatever the spp; a difference larger than the standard errors is a bias that moves the fit.
// With --newton, the Hessian of the homogeneous parameters at the truth instead: how flat the
// valley between them is, along which direction, and where the frames' minimum lies from it.
//   bench_gradient_bias [--capture DIR] [--spp 2,8,32] [--samples 64] [--cameras 2] [--per-camera]
//                       [--bounces 4] [--eta X] [--sigma-scale S] [--newton]
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <string>
#include <vector>

#include <Eigen/Dense>
#include <nlohmann/json.hpp>

#include "core/base/rng.h"
#include "core/base/strings.h"
#include "core/geometry/scalp_map.h"
#include "core/scene/capture_scene.h"
#include "core/scene/frame_split.h"
#include "core/stage1/path_cache.h"

namespace gl = groomlight;

namespace {

struct Args {
    std::string capture = std::string(GROOMLIGHT_SHARED_DATA) + "/pbrt_lite";
    std::vector<int> spp{2, 8, 32};
    int samples = 64, cameras = 2, bounces = 4;
    bool per_camera = false;  ///< print each camera's mean instead of the sum
    bool newton = false;  ///< the Hessian of the 7 homogeneous parameters and the Newton step from the truth
    double eta = 0, sigma_scale = 1;  ///< away from the truth: eta (0: the truth's), sigma_a x scale
};

// The capture's truth as stage-1 parameters (homogeneous, no correctives, unit gains).
gl::stage1::Stage1Params TruthParams(const gl::capture::Capture& cap, const gl::scene::CaptureScene& scene,
                                     const Args& a) {
    std::ifstream in(cap.directory / "truth.json");
    const nlohmann::json m = nlohmann::json::parse(in).at("material");
    gl::stage1::Stage1Params p({1, 1, 1}, {1, 1, 1}, cap.lights.size(), 5);
    const auto s = m.at("sigma_a_rgb");
    p.Initialise(m.at("beta_m"), m.at("beta_n"), m.at("alpha"), a.eta > 0 ? a.eta : m.at("eta").get<double>(),
                 gl::Vec3d(s[0].get<double>(), s[1].get<double>(), s[2].get<double>()) * a.sigma_scale);
    p.SetHeadAlbedo(gl::Vec3d(gl::scene::HeadAlbedo(cap, scene)));
    return p;
}

// One row: the mean gradient of the 7 homogeneous parameters over `caches` caches of `spp`, summed
// over the cameras of `group`, with its standard error.
void PrintMeanGradient(const gl::stage1::EngineContext& ctx, const gl::capture::Capture& cap,
                       const gl::scene::FrameData& frames, const gl::stage1::Stage1Params& truth,
                       const std::vector<int>& group, int spp, int caches) {
    const gl::scene::FrameSplit split(cap);
    std::vector<std::vector<double>> g(7);
    for (int k = 0; k < caches; ++k) {
        std::vector<double> sum(7, 0.0);
        for (int cam : group) {
            auto cache = gl::stage1::CameraCache::Build(ctx, truth, cap.cameras[size_t(cam)], size_t(cam), spp,
                                                        gl::HashCombine(uint64_t(spp), uint64_t(k * 131 + cam)));
            std::vector<gl::stage1::LossImage> batch;
            for (size_t i = 0; i < cap.frames.size(); ++i)
                if (int(cap.frames[i].camera) == cam && split.IsTrain(i))
                    batch.push_back({&cache, cap.frames[i].light, &frames.images[i], &frames.masks[i], 1.0});
            const auto r = gl::stage1::EvaluateLoss(ctx, truth, batch, gl::stage1::LossKind::kL2, true);
            for (int j = 0; j < 7; ++j) sum[size_t(j)] += r.grad[size_t(j)];
        }
        for (int j = 0; j < 7; ++j) g[size_t(j)].push_back(sum[size_t(j)]);
    }
    std::printf("%6s %6d %6d", group.size() == 1 ? std::to_string(group[0]).c_str() : "all", spp, caches);
    for (const auto& v : g) {
        double m = 0, s2 = 0;
        for (double x : v) m += x / double(v.size());
        for (double x : v) s2 += (x - m) * (x - m);
        const double se = v.size() > 1 ? std::sqrt(s2 / double(v.size() - 1) / double(v.size())) : 0;
        std::printf(" %9.4f +- %6.4f", 1e3 * m, 1e3 * se);
    }
    std::printf("\n");
    std::fflush(stdout);
}

// The 7 homogeneous parameters' gradient and Hessian (central differences of the gradient on the
// same caches), averaged over caches of every training camera, and the Newton step they imply:
// where the data's minimum lies from the truth, and how flat the valley is (the eigenvalues).
int NewtonFromTruth(const gl::stage1::EngineContext& ctx, const gl::capture::Capture& cap,
                    const gl::scene::FrameData& frames, const gl::stage1::Stage1Params& truth, const Args& a) {
    const gl::scene::FrameSplit split(cap);
    const int spp = a.spp.back(), seeds = std::max(1, a.samples / spp);
    constexpr double kStep = 0.02;  // in raw units
    Eigen::Matrix<double, 7, 1> g = Eigen::Matrix<double, 7, 1>::Zero();
    Eigen::Matrix<double, 7, 7> H = Eigen::Matrix<double, 7, 7>::Zero();
    for (int k = 0; k < seeds; ++k) {
        std::vector<gl::stage1::CameraCache> caches;
        for (size_t cam = 0; cam < cap.cameras.size(); ++cam)
            caches.push_back(gl::stage1::CameraCache::Build(
                ctx, truth, cap.cameras[cam], cam, spp, gl::HashCombine(uint64_t(spp), uint64_t(k * 131 + 7 * cam))));
        std::vector<gl::stage1::LossImage> batch;
        for (size_t i = 0; i < cap.frames.size(); ++i)
            if (split.IsTrain(i))
                batch.push_back(
                    {&caches[cap.frames[i].camera], cap.frames[i].light, &frames.images[i], &frames.masks[i], 1.0});
        auto grad = [&](const gl::stage1::Stage1Params& p) {
            const auto r = gl::stage1::EvaluateLoss(ctx, p, batch, gl::stage1::LossKind::kL2, true);
            Eigen::Matrix<double, 7, 1> out;
            for (int j = 0; j < 7; ++j) out[j] = r.grad[size_t(j)];
            return out;
        };
        g += grad(truth) / double(seeds);
        for (int j = 0; j < 7; ++j) {
            gl::stage1::Stage1Params up = truth, down = truth;
            up.raw()[size_t(j)] += kStep;
            down.raw()[size_t(j)] -= kStep;
            H.col(j) += (grad(up) - grad(down)) / (2 * kStep * double(seeds));
        }
        std::fprintf(stderr, "cache set %d of %d\n", k + 1, seeds);
    }
    H = 0.5 * (H + H.transpose()).eval();
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 7, 7>> eig(H);
    const Eigen::Matrix<double, 7, 1> step = -H.ldlt().solve(g);
    std::printf("Hessian eigenvalues (raw units):");
    for (int j = 0; j < 7; ++j) std::printf(" %.3g", eig.eigenvalues()[j]);
    std::printf("\nflattest direction (beta_m beta_n alpha eta sigma RGB):");
    for (int j = 0; j < 7; ++j) std::printf(" %+.3f", eig.eigenvectors().col(0)[j]);
    gl::stage1::Stage1Params moved = truth;
    for (int j = 0; j < 7; ++j) moved.raw()[size_t(j)] += step[j];
    std::printf(
        "\nNewton step from the truth: beta_m %+.2f %%, beta_n %+.2f %%, alpha %+.3f deg, eta %+.4f, sigma_a %+.2f "
        "/ %+.2f / %+.2f %%\n",
        100 * (moved.beta_m() / truth.beta_m() - 1), 100 * (moved.beta_n() / truth.beta_n() - 1),
        moved.alpha_degrees() - truth.alpha_degrees(), moved.eta() - truth.eta(), 100 * (std::exp(step[4]) - 1),
        100 * (std::exp(step[5]) - 1), 100 * (std::exp(step[6]) - 1));
    return 0;
}

}  // namespace

int main(int argc, char** argv) {
    Args a;
    for (int i = 1; i < argc; ++i) {
        auto next = [&]() -> std::string { return i + 1 < argc ? argv[++i] : ""; };
        if (!std::strcmp(argv[i], "--capture")) a.capture = next();
        else if (!std::strcmp(argv[i], "--spp")) {
            a.spp.clear();
            for (auto piece : gl::SplitAny(next(), ",")) a.spp.push_back(std::atoi(std::string(piece).c_str()));
        } else if (!std::strcmp(argv[i], "--samples")) a.samples = std::atoi(next().c_str());
        else if (!std::strcmp(argv[i], "--cameras")) a.cameras = std::atoi(next().c_str());
        else if (!std::strcmp(argv[i], "--bounces")) a.bounces = std::atoi(next().c_str());
        else if (!std::strcmp(argv[i], "--per-camera")) a.per_camera = true;
        else if (!std::strcmp(argv[i], "--newton")) a.newton = true;
        else if (!std::strcmp(argv[i], "--eta")) a.eta = std::atof(next().c_str());
        else if (!std::strcmp(argv[i], "--sigma-scale")) a.sigma_scale = std::atof(next().c_str());
        else {
            std::fprintf(stderr,
                         "usage: bench_gradient_bias [--capture DIR] [--spp 2,8,32] [--samples N] "
                         "[--cameras N] [--bounces N]\n");
            return 2;
        }
    }
    auto cap = gl::capture::LoadCapture(a.capture);
    if (!cap.ok()) return std::fprintf(stderr, "%s\n", std::string(cap.status().message()).c_str()), 1;
    auto frames = gl::scene::ReadFrames(*cap);
    auto scene = gl::scene::LoadCaptureScene(*cap);
    if (!frames.ok() || !scene.ok()) return std::fprintf(stderr, "cannot load %s\n", a.capture.c_str()), 1;
    for (size_t i = 0; i < cap->frames.size(); ++i)
        for (float& v : frames->images[i].pixels) v *= float(cap->frames[i].exposure);
    auto map = gl::geometry::ScalpMap::Build(scene->strands, scene->head_or_null());
    gl::stage1::EngineContext ctx;
    ctx.scene = scene->scene.get();
    ctx.head_texture = scene->head_texture.get();
    ctx.lights = cap->lights;
    ctx.point_uvw = map->MapPoints(scene->strands);
    ctx.max_bounces = a.bounces;
    const gl::stage1::Stage1Params truth = TruthParams(*cap, *scene, a);
    gl::stage1::PrepareStencils(ctx, truth);
    if (a.newton) return NewtonFromTruth(ctx, *cap, *frames, truth, a);
    const char* names[] = {"beta_m", "beta_n", "alpha", "eta", "sigma R", "sigma G", "sigma B"};
    std::printf("mean d(L2)/d(raw) at the truth, x 1e3 (+- standard error over caches)\n%6s %6s %6s", "camera", "spp",
                "caches");
    for (const char* n : names) std::printf(" %18s", n);
    std::printf("\n");
    const int cameras = std::min<int>(a.cameras, int(cap->cameras.size()));
    std::vector<std::vector<int>> groups;
    for (int cam = 0; cam < cameras; ++cam)
        if (a.per_camera) groups.push_back({cam});
        else if (groups.empty()) groups.push_back({cam});
        else groups[0].push_back(cam);
    for (const std::vector<int>& group : groups)
        for (int spp : a.spp) PrintMeanGradient(ctx, *cap, *frames, truth, group, spp, std::max(1, a.samples / spp));
    return 0;
}

#include "core/render/path_tracer.h"

#include <algorithm>
#include <chrono>
#include <cmath>

#include <tbb/blocked_range.h>
#include <tbb/combinable.h>
#include <tbb/parallel_for.h>

#include "core/base/log.h"
#include "core/base/rng.h"
#include "core/base/strings.h"
#include "core/render/hair_shading.h"
#include "core/render/path_sampler.h"

namespace groomlight::render {
namespace {

float PowerHeuristic(float a, float b) { return a * a / (a * a + b * b); }

struct LocalStats {
    uint64_t camera = 0, shadow = 0, continuation = 0, nonfinite = 0;
};

// The renderer's visitor of the shared walk: next-event estimation at every vertex (each point
// light by a shadow ray, the environment by a light sample with MIS against the BSDF) and the
// environment seen by rays that leave the scene. With `per_light`, point light k goes to L[k]
// and the environment to L[number of lights]; otherwise everything goes to L[0].
class RadianceAccumulator {
public:
    RadianceAccumulator(const HairScene& scene, const Lighting& lighting, const WalkSettings& walk, bool per_light,
                        Vec3f* L, LocalStats& stats)
        : scene_(scene), lighting_(lighting), walk_(walk), per_light_(per_light),
          env_channel_(per_light ? lighting.point_lights.size() : 0), L_(L), stats_(stats) {}

    bool hit_hair() const { return hit_hair_; }

    void Ray(int depth) { ++(depth == 0 ? stats_.camera : stats_.continuation); }

    void Miss(const Vec3f& dir, const Vec3f& beta, float last_pdf) {
        const Environment* env = lighting_.environment;
        if (!env) return;
        float w = last_pdf > 0 ? PowerHeuristic(last_pdf, env->Pdf(dir)) : 1.f;
        L_[env_channel_] += Mul(beta, env->Radiance(dir)) * w;
    }

    void Vertex(const PathVertex& v, Pcg32& rng) {
        if (v.depth == 0) hit_hair_ = v.shading->hair;
        for (size_t k = 0; k < lighting_.point_lights.size(); ++k) AddPointLight(v, k);
        if (lighting_.environment) AddEnvironmentSample(v, rng);
    }

    void Step(const PathStep&) {}

private:
    void AddPointLight(const PathVertex& v, size_t k) {
        const capture::PointLight& light = lighting_.point_lights[k];
        LightPath lp = ToLight(v.origin, light.position);
        if (!lp.ok) return;
        float extra = 0;
        Vec3f F = EvalScattering(*v.shading, lp.wi, nullptr, extra);
        F += Vec3f(extra, extra, extra);
        if (F.x <= 0 && F.y <= 0 && F.z <= 0) return;
        ++stats_.shadow;
        if (scene_.Occluded(v.origin, lp.wi, 0.f, lp.d * (1 - 1e-4f), v.self)) return;
        L_[per_light_ ? k : 0] += Mul(Mul(v.beta, F), Vec3f(light.intensity)) / lp.d2;
    }

    void AddEnvironmentSample(const PathVertex& v, Pcg32& rng) {
        const Environment& env = *lighting_.environment;
        float u1 = rng.NextFloat(), u0 = rng.NextFloat();  // last to first, as earlier releases drew them
        Environment::Sample ls = env.SampleDirection(u0, u1);
        if (!(ls.pdf > 0)) return;
        float bsdf_pdf = 0, extra = 0;
        Vec3f F = EvalScattering(*v.shading, ls.direction, &bsdf_pdf, extra);
        if (!(F.x > 0 || F.y > 0 || F.z > 0 || extra > 0)) return;
        ++stats_.shadow;
        if (scene_.Occluded(v.origin, ls.direction, 0.f, INFINITY, v.self)) return;
        // On the last bounce no BSDF sample follows: the light sample takes it all.
        bool last = v.depth + 1 >= walk_.max_bounces;
        float w = last ? 1.f : PowerHeuristic(ls.pdf, bsdf_pdf);
        Vec3f Fw = F * w + Vec3f(extra, extra, extra);
        L_[env_channel_] += Mul(Mul(v.beta, Fw), ls.radiance) / ls.pdf;
    }

    const HairScene& scene_;
    const Lighting& lighting_;
    const WalkSettings& walk_;
    const bool per_light_;
    const size_t env_channel_;
    Vec3f* L_;
    LocalStats& stats_;
    bool hit_hair_ = false;
};

WalkSettings WalkOf(const RenderSettings& s) {
    return {s.max_bounces, s.rr_depth, s.shadow_epsilon, s.head_albedo, s.head_texture};
}

// The shared pixel loop: `channels` images, filled as Li's channels.
StatusOr<std::vector<capture::Image>> RenderChannels(const HairScene& scene, const HairMaterial& material,
                                                     const capture::Camera& camera, const Lighting& lighting,
                                                     const RenderSettings& settings, bool per_light, RenderStats* stats,
                                                     const RenderControl& control) {
    GROOMLIGHT_RETURN_IF_ERROR(CheckMaterial(material, scene.strands()));
    if (settings.spp < 1 || settings.max_bounces < 1)
        return absl::InvalidArgumentError("render: spp and max_bounces must be >= 1");
    if (camera.width < 1 || camera.height < 1) return absl::InvalidArgumentError("render: empty camera");
    auto start = std::chrono::steady_clock::now();
    const size_t channels = per_light ? lighting.point_lights.size() + (lighting.environment ? 1 : 0) : 1;
    std::vector<capture::Image> images(per_light ? lighting.point_lights.size() : 1,
                                       capture::Image(camera.width, camera.height, 4));
    const WalkSettings walk = WalkOf(settings);
    tbb::combinable<LocalStats> local;
    std::atomic<int> rows_done{0};
    std::atomic<bool> cancelled{false};
    Vec3f eye(camera.Position());
    tbb::parallel_for(tbb::blocked_range<int>(0, camera.height, 1), [&](const tbb::blocked_range<int>& rows) {
        LocalStats& st = local.local();
        std::vector<Vec3f> L(channels);
        std::vector<Vec3d> sum(channels);
        for (int y = rows.begin(); y < rows.end(); ++y) {
            if (control.cancel && control.cancel->load(std::memory_order_relaxed)) {
                cancelled = true;
                return;
            }
            if (!settings.rows.OwnsRow(y)) continue;  // another rank's row: stays zero
            for (int x = 0; x < camera.width; ++x) {
                std::fill(sum.begin(), sum.end(), Vec3d());
                int covered = 0;
                uint64_t pixel = uint64_t(y) * uint64_t(camera.width) + uint64_t(x);
                for (int s = 0; s < settings.spp; ++s) {
                    Pcg32 rng(HashCombine(settings.seed, pixel), uint64_t(s));
                    // Pixel centres at integer coordinates: the footprint is [x-0.5, x+0.5).
                    double px = x, py = y;
                    if (settings.jitter) {
                        px += rng.NextDouble() - 0.5;
                        py += rng.NextDouble() - 0.5;
                    }
                    Vec3f dir(camera.PixelDirection(px, py));
                    std::fill(L.begin(), L.end(), Vec3f(0, 0, 0));
                    RadianceAccumulator radiance(scene, lighting, walk, per_light, L.data(), st);
                    WalkCameraPath(scene, material, walk, eye, dir, rng, radiance);
                    for (size_t c = 0; c < channels; ++c) {
                        if (!IsFinite(L[c])) {
                            ++st.nonfinite;
                            L[c] = Vec3f(0, 0, 0);
                        }
                        sum[c] += Vec3d(L[c]);
                    }
                    covered += radiance.hit_hair();
                }
                double inv = 1.0 / settings.spp;
                for (size_t i = 0; i < images.size(); ++i) {
                    // Without per-light output, channel 0 holds everything; the environment
                    // channel of a per-light render is dropped (RenderOlat has none).
                    images[i].at(x, y, 0) = float(sum[i].x * inv);
                    images[i].at(x, y, 1) = float(sum[i].y * inv);
                    images[i].at(x, y, 2) = float(sum[i].z * inv);
                    images[i].at(x, y, 3) = float(covered * inv);
                }
            }
            int done = ++rows_done;
            if (control.progress) control.progress(done, camera.height);
        }
    });
    RenderStats total;
    local.combine_each([&](const LocalStats& s) {
        total.camera_rays += s.camera;
        total.shadow_rays += s.shadow;
        total.continuation_rays += s.continuation;
        total.nonfinite_samples += s.nonfinite;
    });
    total.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    total.cancelled = cancelled;
    if (total.nonfinite_samples) {
        GetLogger("core.render")->warn("render: {} non-finite samples were zeroed", total.nonfinite_samples);
    }
    if (stats) *stats = total;
    if (cancelled) return absl::CancelledError("render cancelled");
    return images;
}

}  // namespace

StatusOr<capture::Image> RenderImage(const HairScene& scene, const HairMaterial& material,
                                     const capture::Camera& camera, const Lighting& lighting,
                                     const RenderSettings& settings, RenderStats* stats, const RenderControl& control) {
    GROOMLIGHT_ASSIGN_OR_RETURN(auto images,
                                RenderChannels(scene, material, camera, lighting, settings, false, stats, control));
    return std::move(images[0]);
}

StatusOr<std::vector<capture::Image>> RenderOlat(const HairScene& scene, const HairMaterial& material,
                                                 const capture::Camera& camera,
                                                 const std::vector<capture::PointLight>& lights,
                                                 const RenderSettings& settings, RenderStats* stats,
                                                 const RenderControl& control) {
    if (lights.empty()) return absl::InvalidArgumentError("render: no lights for a one-light-at-a-time render");
    Lighting lighting;
    lighting.point_lights = lights;
    return RenderChannels(scene, material, camera, lighting, settings, true, stats, control);
}

}  // namespace groomlight::render

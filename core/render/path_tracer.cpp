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
#include "core/bsdf/chiang_hair.h"
#include "core/bsdf/hair_frame.h"

namespace groomlight::render {
namespace {

constexpr float kPiF = 3.14159265358979f;

float PowerHeuristic(float a, float b) { return a * a / (a * a + b * b); }

struct LocalStats {
    uint64_t camera = 0, shadow = 0, continuation = 0, nonfinite = 0;
};

// Hair shading at a hit: the BSDF in the (possibly rotated) fibre frame, plus the truth-only
// sheen strength of the strand.
struct HairShading {
    bsdf::HairFrame<double> frame;
    std::optional<bsdf::ChiangHair<double>> bsdf;
    float glint = 0;
};

HairShading ShadeHair(const SurfaceHit& hit, const HairMaterial& m) {
    HairShading s;
    Vec3d t(hit.tangent), n(hit.normal);
    s.frame = bsdf::HairFrame<double>::FromTangentNormal(t, n);
    float u = hit.u;
    Vec3f sigma = m.sigma_a;
    if (!m.point_sigma_a.empty()) sigma = m.point_sigma_a[hit.point] * (1 - u) + m.point_sigma_a[hit.point + 1] * u;
    if (!m.point_rotation.empty()) {
        Vec3f r = m.point_rotation[hit.point] * (1 - u) + m.point_rotation[hit.point + 1] * u;
        s.frame = s.frame.Rotated(Vec3d(r));
    }
    double roughness = m.strand_roughness_scale.empty() ? 1.0 : m.strand_roughness_scale[hit.strand];
    if (!m.strand_glint.empty()) s.glint = m.strand_glint[hit.strand];
    s.bsdf.emplace(double(hit.h), double(m.eta), bsdf::Rgb<double>(sigma.x, sigma.y, sigma.z),
                   double(m.beta_m) * roughness, double(m.beta_n) * roughness, double(m.alpha_degrees));
    return s;
}

// The truth-only sheen (projected, white): a Gaussian around untilted mirror reflection in
// longitudinal angle (theta_i = -theta_o) with back-scattering azimuthal weight (1 + cos phi)/2.
// Chiang's R lobe is tilted by alpha and shaped by beta_m, so no global parameter reproduces it.
float SheenProjected(const Vec3d& wo, const Vec3d& wi, float width_rad) {
    double theta_d = std::asin(std::clamp(wo.x, -1.0, 1.0)) + std::asin(std::clamp(wi.x, -1.0, 1.0));
    double phi = std::atan2(wi.z, wi.y) - std::atan2(wo.z, wo.y);
    double g = std::exp(-0.5 * theta_d * theta_d / (double(width_rad) * width_rad));
    return float(g * 0.5 * (1 + std::cos(phi)) * std::abs(wi.z));
}

Vec3f CosineHemisphere(const Vec3f& n, float u0, float u1, float& pdf) {
    float r = std::sqrt(u0), phi = 2 * kPiF * u1;
    float x = r * std::cos(phi), y = r * std::sin(phi), z = std::sqrt(std::max(0.f, 1 - u0));
    Vec3f a = std::abs(n.x) < 0.9f ? Vec3f(1, 0, 0) : Vec3f(0, 1, 0);
    Vec3f b1 = Normalize(Cross(a, n)), b2 = Cross(n, b1);
    pdf = z / kPiF;
    return b1 * x + b2 * y + n * z;
}

class Integrator {
public:
    Integrator(const HairScene& scene, const HairMaterial& material, const Lighting& lighting,
               const RenderSettings& settings)
        : scene_(scene), material_(material), lighting_(lighting), settings_(settings) {}

    // Radiance along a camera ray, added into `L`: with `per_light`, point light k goes to L[k]
    // and the environment to L[num lights]; otherwise everything goes to L[0]. `hit_hair`
    // reports whether the first hit is hair.
    void Li(Vec3f org, Vec3f dir, Pcg32& rng, LocalStats& st, bool& hit_hair, Vec3f* L, bool per_light) const {
        Vec3f beta(1, 1, 1);
        const size_t env_channel = per_light ? lighting_.point_lights.size() : 0;
        uint32_t skip = kNoStrand;
        float last_bsdf_pdf = 0;  // 0 = the previous direction was not BSDF sampled (camera)
        const Environment* env = lighting_.environment;
        hit_hair = false;
        for (int depth = 0; depth < settings_.max_bounces; ++depth) {
            SurfaceHit hit = scene_.Intersect(org, dir, 0.f, INFINITY, skip);
            if (depth == 0) ++st.camera; else ++st.continuation;
            if (hit.kind == SurfaceHit::Kind::kNone) {
                if (env) {
                    Vec3f le = env->Radiance(dir);
                    float w = last_bsdf_pdf > 0 ? PowerHeuristic(last_bsdf_pdf, env->Pdf(dir)) : 1.f;
                    L[env_channel] += Mul(beta, le) * w;
                }
                break;
            }
            if (depth == 0) hit_hair = hit.kind == SurfaceHit::Kind::kHair;
            Vec3f wo = -Normalize(dir);
            Vec3f p = hit.position;
            bool hair = hit.kind == SurfaceHit::Kind::kHair;
            HairShading shading;
            if (hair) shading = ShadeHair(hit, material_);
            uint32_t self = hair ? hit.strand : kNoStrand;
            Vec3f origin = hair ? p : p + hit.normal * settings_.shadow_epsilon;
            Vec3d wo_local = hair ? shading.frame.ToLocal(Vec3d(wo)) : Vec3d();
            // wo's share of the BSDF, once for every light and the continuation.
            bsdf::ChiangHair<double>::Outgoing outgoing{};
            if (hair) outgoing = shading.bsdf->Prepare(wo_local);

            const float glint_width = material_.glint_width_degrees * kPiF / 180.f;
            const float haze_width = material_.haze_width_degrees * kPiF / 180.f;
            // F(wo, wi) = f |cos| for hair, albedo/pi |cos| for the head; `sheen` gets the
            // truth-only sheen, which has no sampling counterpart (direct light only).
            auto eval = [&](const Vec3f& wi, float* pdf, float& sheen) -> Vec3f {
                sheen = 0;
                if (hair) {
                    Vec3d wl = shading.frame.ToLocal(Vec3d(wi));
                    if (shading.glint > 0) sheen = shading.glint * SheenProjected(wo_local, wl, glint_width);
                    if (material_.haze_strength > 0) sheen += material_.haze_strength * SheenProjected(wo_local, wl, haze_width);
                    bsdf::Rgb<double> F;
                    if (pdf) {
                        double p_bsdf = 0;
                        F = shading.bsdf->EvalProjectedWithPdf(outgoing, wl, p_bsdf);
                        *pdf = float(p_bsdf);
                    } else {
                        F = shading.bsdf->EvalProjected(outgoing, wl);
                    }
                    return Vec3f(float(F.x), float(F.y), float(F.z));
                }
                float c = std::max(0.f, Dot(wi, hit.normal));
                if (pdf) *pdf = c / kPiF;
                return settings_.head_albedo * (c / kPiF);
            };

            // Next-event estimation: every point light, one shadow ray each.
            for (size_t k = 0; k < lighting_.point_lights.size(); ++k) {
                const capture::PointLight& light = lighting_.point_lights[k];
                Vec3f to = Vec3f(light.position) - origin;
                float d2 = LengthSquared(to);
                if (!(d2 > 0)) continue;
                float d = std::sqrt(d2);
                Vec3f wi = to / d;
                float sheen = 0;
                // Two statements: the operands of + are unsequenced, and the sheen is an output of eval.
                Vec3f F = eval(wi, nullptr, sheen);
                F += Vec3f(sheen, sheen, sheen);
                if (F.x <= 0 && F.y <= 0 && F.z <= 0) continue;
                ++st.shadow;
                if (scene_.Occluded(origin, wi, 0.f, d * (1 - 1e-4f), self)) continue;
                Vec3f I(light.intensity);
                L[per_light ? k : 0] += Mul(Mul(beta, F), I) / d2;
            }
            // Environment: light sample with MIS against the BSDF.
            if (env) {
                Environment::Sample ls = env->SampleDirection(rng.NextFloat(), rng.NextFloat());
                if (ls.pdf > 0) {
                    float bsdf_pdf = 0, sheen = 0;
                    Vec3f F = eval(ls.direction, &bsdf_pdf, sheen);
                    if (F.x > 0 || F.y > 0 || F.z > 0 || sheen > 0) {
                        ++st.shadow;
                        if (!scene_.Occluded(origin, ls.direction, 0.f, INFINITY, self)) {
                            // On the last bounce no BSDF sample follows: the light sample takes it all.
                            bool last = depth + 1 >= settings_.max_bounces;
                            float w = last ? 1.f : PowerHeuristic(ls.pdf, bsdf_pdf);
                            Vec3f Fw = F * w + Vec3f(sheen, sheen, sheen);
                            L[env_channel] += Mul(Mul(beta, Fw), ls.radiance) / ls.pdf;
                        }
                    }
                }
            }
            if (depth + 1 >= settings_.max_bounces) break;

            // Continuation.
            Vec3f wi;
            Vec3f weight;
            float pdf = 0;
            if (hair) {
                auto s = shading.bsdf->Sample(outgoing, rng.NextDouble(), rng.NextDouble(), rng.NextDouble(),
                                              rng.NextDouble());
                if (!(s.pdf > 0)) break;
                wi = Vec3f(shading.frame.FromLocal(s.wi));
                double c = std::abs(s.wi.z);
                weight = Vec3f(float(s.f.x * c / s.pdf), float(s.f.y * c / s.pdf), float(s.f.z * c / s.pdf));
                pdf = float(s.pdf);
            } else {
                wi = CosineHemisphere(hit.normal, rng.NextFloat(), rng.NextFloat(), pdf);
                if (!(pdf > 0)) break;
                weight = settings_.head_albedo;
            }
            beta = Mul(beta, weight);
            if (depth + 1 >= settings_.rr_depth) {
                float q = std::min(0.95f, std::max({beta.x, beta.y, beta.z}));
                if (rng.NextFloat() >= q) break;
                beta = beta / q;
            }
            if (!(beta.x > 0 || beta.y > 0 || beta.z > 0)) break;
            org = origin;
            dir = wi;
            skip = self;
            last_bsdf_pdf = pdf;
        }
    }

private:
    const HairScene& scene_;
    const HairMaterial& material_;
    const Lighting& lighting_;
    const RenderSettings& settings_;
};


// The shared pixel loop: `channels` images, filled as Li's channels.
StatusOr<std::vector<capture::Image>> RenderChannels(const HairScene& scene, const HairMaterial& material,
                                                     const capture::Camera& camera, const Lighting& lighting,
                                                     const RenderSettings& settings, bool per_light,
                                                     RenderStats* stats, const RenderControl& control) {
    size_t np = scene.strands().num_points(), ns = scene.strands().num_strands();
    auto check_size = [](const char* name, size_t have, size_t want, const char* what) -> Status {
        if (have == 0 || have == want) return Status();
        return absl::InvalidArgumentError(StrCat("material: ", name, " has ", have, " entries for ", want, " ", what));
    };
    GROOMLIGHT_RETURN_IF_ERROR(check_size("point_sigma_a", material.point_sigma_a.size(), np, "strand points"));
    GROOMLIGHT_RETURN_IF_ERROR(check_size("point_rotation", material.point_rotation.size(), np, "strand points"));
    GROOMLIGHT_RETURN_IF_ERROR(check_size("strand_roughness_scale", material.strand_roughness_scale.size(), ns, "strands"));
    GROOMLIGHT_RETURN_IF_ERROR(check_size("strand_glint", material.strand_glint.size(), ns, "strands"));
    if (settings.spp < 1 || settings.max_bounces < 1)
        return absl::InvalidArgumentError("render: spp and max_bounces must be >= 1");
    if (camera.width < 1 || camera.height < 1) return absl::InvalidArgumentError("render: empty camera");
    auto start = std::chrono::steady_clock::now();
    const size_t channels = per_light ? lighting.point_lights.size() + (lighting.environment ? 1 : 0) : 1;
    std::vector<capture::Image> images(per_light ? lighting.point_lights.size() : 1,
                                       capture::Image(camera.width, camera.height, 4));
    Integrator integrator(scene, material, lighting, settings);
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
            for (int x = 0; x < camera.width; ++x) {
                std::fill(sum.begin(), sum.end(), Vec3d());
                int covered = 0;
                uint64_t pixel = uint64_t(y) * uint64_t(camera.width) + uint64_t(x);
                for (int s = 0; s < settings.spp; ++s) {
                    Pcg32 rng(HashCombine(settings.seed, pixel), uint64_t(s));
                    // Pixel centres at integer coordinates: the footprint is [x-0.5, x+0.5).
                    double px = x, py = y;
                    if (settings.jitter) { px += rng.NextDouble() - 0.5; py += rng.NextDouble() - 0.5; }
                    Vec3f dir(camera.PixelDirection(px, py));
                    bool hair = false;
                    std::fill(L.begin(), L.end(), Vec3f(0, 0, 0));
                    integrator.Li(eye, dir, rng, st, hair, L.data(), per_light);
                    for (size_t c = 0; c < channels; ++c) {
                        if (!IsFinite(L[c])) { ++st.nonfinite; L[c] = Vec3f(0, 0, 0); }
                        sum[c] += Vec3d(L[c]);
                    }
                    covered += hair;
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
                                     const RenderSettings& settings, RenderStats* stats,
                                     const RenderControl& control) {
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

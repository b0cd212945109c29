// Unidirectional path tracer for hair: pinhole cameras from the capture manifest (with
// distortion), point lights by next-event estimation with shadow rays, an optional lat-long
// environment sampled with MIS, BSDF-sampled continuation, a bounce limit and Russian roulette
// past a configurable depth. Hair uses the Chiang BSDF with optional per-point absorption and
// frame rotation (what stage 1 fits); the head is a Lambertian occluder.
//
// Determinism: every (pixel, sample) owns a counter-based random stream derived from the seed,
// so an image is bit-identical for a seed whatever the thread count.
#pragma once

#include <atomic>
#include <functional>
#include <optional>
#include <vector>

#include "core/base/status.h"
#include "core/base/vec.h"
#include "core/capture/camera.h"
#include "core/capture/image_io.h"
#include "core/capture/manifest.h"
#include "core/render/environment.h"
#include "core/render/hair_scene.h"

namespace groomlight::render {

/// Hair material: global Chiang parameters, optionally per-point absorption and rotation
/// correctives (Rodrigues vectors), both interpolated linearly along each segment.
struct HairMaterial {
    Vec3f sigma_a{0.5447f, 0.9061f, 1.7810f};  ///< per unit radius; eumelanin 1.3 by default
    float beta_m = 0.3f, beta_n = 0.3f, alpha_degrees = 2.f, eta = 1.55f;
    std::vector<Vec3f> point_sigma_a;   ///< empty, or one per strand point (overrides sigma_a)
    std::vector<Vec3f> point_rotation;  ///< empty, or one Rodrigues vector per strand point

    // Effects outside the fitted model, used only to render synthetic truth (synth/):
    std::vector<float> strand_roughness_scale;  ///< empty, or per strand: multiplies beta_m and beta_n
    std::vector<float> strand_glint;            ///< empty, or per strand: strength of a white sheen lobe
    float glint_width_degrees = 4.f;            ///< longitudinal width of that lobe
    /// A broad white scattering lobe on every strand, the sheen's shape made wide (as a medulla
    /// or a dusty surface scatters, which Chiang's three lobes do not). Smooth in light and view
    /// direction, so a degree-3 SH residual can learn it; the 4-degree sheen it cannot (a ring
    /// that narrow keeps little of its energy below SH band 4).
    float haze_strength = 0.f, haze_width_degrees = 90.f;
};

struct RenderSettings {
    int spp = 16;
    int max_bounces = 8;          ///< scattering events; 1 = direct lighting only
    int rr_depth = 5;             ///< Russian roulette from this bounce on (>= max_bounces: never)
    uint64_t seed = 1;
    bool jitter = true;           ///< false: every sample through the pixel centre
    Vec3f head_albedo{0.35f, 0.25f, 0.2f};
    float shadow_epsilon = 1e-5f; ///< metres, for head shading points
};

struct RenderStats {
    uint64_t camera_rays = 0, shadow_rays = 0, continuation_rays = 0;
    uint64_t nonfinite_samples = 0;  ///< NaN/Inf path contributions zeroed
    double seconds = 0;
    bool cancelled = false;
    uint64_t total_rays() const { return camera_rays + shadow_rays + continuation_rays; }
};

struct RenderControl {
    std::function<void(int rows_done, int rows_total)> progress;  ///< called from worker threads
    const std::atomic<bool>* cancel = nullptr;                    ///< checked once per row
};

struct Lighting {
    std::vector<capture::PointLight> point_lights;
    const Environment* environment = nullptr;
};

/// Renders an RGBA image (linear radiance; alpha = fraction of camera samples hitting hair).
StatusOr<capture::Image> RenderImage(const HairScene& scene, const HairMaterial& material,
                                     const capture::Camera& camera, const Lighting& lighting,
                                     const RenderSettings& settings, RenderStats* stats = nullptr,
                                     const RenderControl& control = {});

/// One-light-at-a-time rendering: camera paths are traced once and every vertex connects to
/// every light, giving one RGBA image per light. Image k equals RenderImage with lights[k] alone
/// (same seed), since path sampling never depends on the lights; the cost is one set of paths
/// plus one shadow ray per vertex and light.
StatusOr<std::vector<capture::Image>> RenderOlat(const HairScene& scene, const HairMaterial& material,
                                                 const capture::Camera& camera,
                                                 const std::vector<capture::PointLight>& lights,
                                                 const RenderSettings& settings, RenderStats* stats = nullptr,
                                                 const RenderControl& control = {});

}  // namespace groomlight::render

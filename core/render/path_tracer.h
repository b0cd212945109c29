// Unidirectional path tracer for hair: pinhole cameras from the capture manifest (with
// distortion), point lights by next-event estimation with shadow rays, an optional lat-long
// environment sampled with MIS, BSDF-sampled continuation, a bounce limit and Russian roulette
// past a configurable depth. Hair uses the Chiang BSDF with optional per-point absorption and
// frame rotation (what stage 1 fits); the head is a Lambertian occluder. Paths come from the
// one walk of path_sampler.h, which the stage-1 path cache records.
//
// Determinism: every (pixel, sample) owns a counter-based random stream derived from the seed,
// so an image is bit-identical for a seed whatever the thread count.
#pragma once

#include <atomic>
#include <functional>
#include <optional>
#include <vector>

#include "core/base/pixel_share.h"
#include "core/base/status.h"
#include "core/base/vec.h"
#include "core/capture/camera.h"
#include "core/capture/image_io.h"
#include "core/capture/manifest.h"
#include "core/render/environment.h"
#include "core/render/hair_scene.h"
#include "core/render/hair_material.h"
#include "core/render/walk_settings.h"

namespace groomlight::render {

struct RenderSettings {
    int spp = 16;
    int max_bounces = 8;  ///< scattering events; 1 = direct lighting only
    int rr_depth = 5;  ///< Russian roulette from this bounce on (>= max_bounces: never)
    uint64_t seed = 1;
    bool jitter = true;  ///< false: every sample through the pixel centre
    Vec3f head_albedo = DefaultHeadAlbedo();  ///< linear Lambertian
    const HeadTexture* head_texture = nullptr;  ///< set: the head's albedo over its UVs instead
    float shadow_epsilon = 1e-5f;  ///< metres, for head shading points
    /// The rows this process renders (a rank of a data-parallel fit); the others stay zero.
    PixelShare rows;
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
    const std::atomic<bool>* cancel = nullptr;  ///< checked once per row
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

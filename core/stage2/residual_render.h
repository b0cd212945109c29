// The residual image of a fitted model for any camera and lighting: the model's Gaussians built
// on `strands` (the capture's groom, metres), composited with the camera's weights, each
// Gaussian coloured by its response to every point light plus the environment's light-SH
// projection. Final image = stage-1 path-traced image + this (DESIGN.md 4.4).
#pragma once

#include <array>
#include <vector>

#include "core/base/status.h"
#include "core/capture/camera.h"
#include "core/capture/image_io.h"
#include "core/capture/manifest.h"
#include "core/geometry/strands.h"
#include "core/render/environment.h"
#include "core/render/hair_scene.h"
#include "core/splat/sh.h"
#include "core/stage2/residual_model.h"

namespace groomlight::stage2 {

struct ResidualLighting {
    std::vector<capture::PointLight> point_lights;
    const render::Environment* environment = nullptr;
};

/// RGB residual (linear radiance). With `scene` (the groom's path-tracing scene) the irradiance
/// at each Gaussian is shadowed as in the fit; null renders unshadowed. Fails when the groom's
/// strand subset does not match the model's strand count.
StatusOr<capture::Image> RenderResidual(const ResidualModel& model, const geometry::StrandSet& strands, double radius,
                                        const capture::Camera& camera, const ResidualLighting& lighting,
                                        const render::HairScene* scene = nullptr);

/// image += residual in RGB, clipped at zero (radiance is never negative; alpha untouched).
void AddResidual(capture::Image& image, const capture::Image& residual);

}  // namespace groomlight::stage2

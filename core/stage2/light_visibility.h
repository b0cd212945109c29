// How much of a point light each Gaussian sees: the fraction of shadow rays from points along
// its segment that reach the light (hair fibres and the head are opaque to shadow rays; the
// Gaussian's own strand is skipped). The residual's colour is per unit irradiance *at the
// Gaussian*, so a shadowed Gaussian gets none: without it, a residual fitted under some lights
// brightens hair that a new light leaves in shadow.
#pragma once

#include <vector>

#include "core/base/vec.h"
#include "core/render/environment.h"
#include "core/render/hair_scene.h"
#include "core/splat/strand_gaussians.h"

namespace groomlight::stage2 {

inline constexpr int kVisibilityRays = 4;

/// One value in [0, 1] per Gaussian; deterministic (fixed points along each segment).
std::vector<float> PointLightVisibility(const render::HairScene& scene, const splat::StrandGaussians& gaussians,
                                        const Vec3d& light_position);

/// Under an environment: the fraction of `samples` shadow rays, drawn in proportion to the map's
/// radiance (a fixed sequence, so deterministic), that escape from each Gaussian's centre. The
/// residual scales the map's exact SH projection by it, which for a single bright direction is
/// the point-light visibility again.
std::vector<float> EnvironmentVisibility(const render::HairScene& scene, const splat::StrandGaussians& gaussians,
                                         const render::Environment& environment, int samples = 64);

}  // namespace groomlight::stage2

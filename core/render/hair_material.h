// The hair material a render or a fit shades with: global Chiang parameters, per-point
// absorption and rotation, and the one extension point for effects outside the fitted model.
#pragma once

#include <cstdint>
#include <vector>

#include "core/base/status.h"
#include "core/base/vec.h"
#include "core/geometry/strands.h"

namespace groomlight::render {

/// Hair shading beyond the material's Chiang lobes: a per-strand roughness scale and a white
/// projected lobe seen by direct light only (it has no sampling counterpart).
class HairShadingHook {
public:
    virtual ~HairShadingHook() = default;
    /// Multiplies beta_m and beta_n on `strand`.
    virtual double RoughnessScale(uint32_t strand) const = 0;
    /// The extra lobe's f |cos theta_i| for directions in the fibre frame.
    virtual float ExtraProjected(uint32_t strand, const Vec3d& wo_local, const Vec3d& wi_local) const = 0;
    /// OK when the hook's per-strand data fits a scene of `num_strands`.
    virtual Status CheckStrandCount(size_t num_strands) const = 0;
};

/// Hair material: global Chiang parameters, optionally per-point absorption and rotation
/// correctives (Rodrigues vectors), both interpolated linearly along each segment.
struct HairMaterial {
    Vec3f sigma_a{0.5447f, 0.9061f, 1.7810f};  ///< per unit radius; eumelanin 1.3 by default
    float beta_m = 0.3f, beta_n = 0.3f, alpha_degrees = 2.f, eta = 1.55f;
    std::vector<Vec3f> point_sigma_a;  ///< empty, or one per strand point (overrides sigma_a)
    std::vector<Vec3f> point_rotation;  ///< empty, or one Rodrigues vector per strand point
    const HairShadingHook* hook = nullptr;  ///< not owned; null for the fitted model alone
};

/// A per-point or per-strand array of a material is empty (not used) or has one entry per
/// `what` ("strand points", "strands"); the error names the array.
Status CheckOptionalArray(const char* name, size_t have, size_t want, const char* what);

/// Checks the material's per-point arrays against the scene's strands.
Status CheckMaterial(const HairMaterial& material, const geometry::StrandSet& strands);

}  // namespace groomlight::render

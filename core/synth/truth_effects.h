// The synthetic truth's effects outside the fitted model, attached to the renderer's hair
// shading through its one hook: per-strand roughness variation, a narrow per-strand sheen and a
// broad scattering lobe on every strand. The fits never see them; they are what a plain Chiang
// BSDF cannot explain.
#pragma once

#include <cstdint>
#include <vector>

#include "core/render/hair_material.h"

namespace groomlight::synth {

class TruthEffects : public render::HairShadingHook {
public:
    std::vector<float> strand_roughness_scale;  ///< empty, or per strand: multiplies beta_m and beta_n
    std::vector<float> strand_glint;  ///< empty, or per strand: strength of a white sheen lobe
    float glint_width_degrees = 4.f;  ///< longitudinal width of that lobe
    /// A broad white scattering lobe on every strand, the sheen's shape made wide (as a medulla
    /// or a dusty surface scatters, which Chiang's three lobes do not). Smooth in light and view
    /// direction, so a degree-3 SH residual can learn it; the 4-degree sheen it cannot (a ring
    /// that narrow keeps little of its energy below SH band 4).
    float haze_strength = 0.f, haze_width_degrees = 90.f;

    double RoughnessScale(uint32_t strand) const override;
    float ExtraProjected(uint32_t strand, const Vec3d& wo_local, const Vec3d& wi_local) const override;
    Status CheckStrandCount(size_t num_strands) const override;
};

}  // namespace groomlight::synth

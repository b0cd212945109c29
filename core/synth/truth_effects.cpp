#include "core/synth/truth_effects.h"

#include <algorithm>
#include <cmath>

namespace groomlight::synth {
namespace {

constexpr float kPiF = 3.14159265358979f;

// The sheen (projected, white): a Gaussian around untilted mirror reflection in longitudinal
// angle (theta_i = -theta_o) with back-scattering azimuthal weight (1 + cos phi) / 2. Chiang's
// R lobe is tilted by alpha and shaped by beta_m, so no global parameter reproduces it.
float SheenProjected(const Vec3d& wo, const Vec3d& wi, float width_rad) {
    double theta_d = std::asin(std::clamp(wo.x, -1.0, 1.0)) + std::asin(std::clamp(wi.x, -1.0, 1.0));
    double phi = std::atan2(wi.z, wi.y) - std::atan2(wo.z, wo.y);
    double g = std::exp(-0.5 * theta_d * theta_d / (double(width_rad) * width_rad));
    return float(g * 0.5 * (1 + std::cos(phi)) * std::abs(wi.z));
}

}  // namespace

double TruthEffects::RoughnessScale(uint32_t strand) const {
    return strand_roughness_scale.empty() ? 1.0 : strand_roughness_scale[strand];
}

float TruthEffects::ExtraProjected(uint32_t strand, const Vec3d& wo_local, const Vec3d& wi_local) const {
    const float glint = strand_glint.empty() ? 0.f : strand_glint[strand];
    float sheen = 0;
    if (glint > 0) sheen = glint * SheenProjected(wo_local, wi_local, glint_width_degrees * kPiF / 180.f);
    if (haze_strength > 0)
        sheen += haze_strength * SheenProjected(wo_local, wi_local, haze_width_degrees * kPiF / 180.f);
    return sheen;
}

Status TruthEffects::CheckStrandCount(size_t num_strands) const {
    GROOMLIGHT_RETURN_IF_ERROR(
        render::CheckOptionalArray("strand_roughness_scale", strand_roughness_scale.size(), num_strands, "strands"));
    return render::CheckOptionalArray("strand_glint", strand_glint.size(), num_strands, "strands");
}

}  // namespace groomlight::synth

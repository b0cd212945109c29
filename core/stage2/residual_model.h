// Stage 2's light-aware residual (GroomLight section 3.3, dual-level SH): each carrying strand
// has k anchors along it; an anchor holds, per channel, a view-SH of degree l_v whose
// coefficients are light-SH of degree l_l (an n_v x n_l matrix C). A Gaussian interpolates the
// two anchors nearest its on-strand coordinate, and its colour under a point light is
//   E(mu) x sum_a lambda_a Y_v(d_view)^T C_a Y_l(d_light)        (signed, no clamp, no offset)
// with E = I / d^2 the light's irradiance at the Gaussian: the response is per unit irradiance,
// so under an environment the light-SH contracts exactly with the map's projection.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "core/base/status.h"
#include "core/base/vec.h"
#include "core/capture/manifest.h"
#include "core/splat/sh.h"
#include "core/splat/strand_gaussians.h"

namespace groomlight::stage2 {

struct ResidualConfig {
    int view_degree = 3, light_degree = 3;  ///< l_v, l_l in 0..3
    int anchors = 8;  ///< k per strand
    double strand_fraction = 1.0;  ///< of the strands, carrying Gaussians
    int segments = 8;  ///< Gaussians per carrying strand
    uint64_t seed = 1;  ///< strand subset

    int nv() const { return splat::ShCount(view_degree); }
    int nl() const { return splat::ShCount(light_degree); }
    size_t per_anchor() const { return size_t(3) * size_t(nv()) * size_t(nl()); }
    /// Coefficients of one carrying strand: consecutive, from CoefficientOffset(c, strand, 0, 0).
    size_t per_strand() const { return size_t(anchors) * per_anchor(); }
    splat::StrandGaussianOptions gaussian_options() const { return {strand_fraction, segments, seed}; }
    std::string ToString() const;
};

/// First coefficient of (strand, anchor, channel): an nv x nl row-major matrix.
inline size_t CoefficientOffset(const ResidualConfig& c, size_t strand, uint32_t anchor, int channel) {
    return ((strand * size_t(c.anchors) + anchor) * 3 + size_t(channel)) * size_t(c.nv()) * size_t(c.nl());
}

/// Coefficient count of the paper's configuration for `strands` strands (k = 8, l_v = l_l = 3).
inline size_t PaperCoefficients(size_t strands) { return strands * 8 * 16 * 16 * 3; }

/// Irradiance onto a fibre segment from a unit-intensity point light: cos(theta_i) / d^2 with
/// theta_i the longitudinal angle (the light's angle to the fibre's normal plane), as in the hair
/// measurement equation; `to_light` receives the unit direction to the light.
double FibreIrradiance(const splat::Gaussian3D& g, const Vec3d& light_position, Vec3d& to_light);

/// The light-SH projection of an environment as one fibre sees it, integral of L(w) cos(theta_i)
/// Y_k(w) dw with theta_i taken against the fibre's `axis`, summed over the map's coarse cells.
std::array<Vec3d, splat::kMaxShCount> FibreEnvironmentSh(const std::vector<splat::ShCell>& cells, const Vec3f& axis);

/// The two anchors around on-strand coordinate s and their linear weights (k = 1: one anchor).
struct AnchorPair {
    uint32_t a0 = 0, a1 = 0;
    float w0 = 1, w1 = 0;
};
AnchorPair AnchorsAt(int anchors, float s);

class ResidualModel {
public:
    ResidualModel() = default;
    ResidualModel(const ResidualConfig& config, size_t strands)
        : config_(config), strands_(strands), coeffs_(strands * config.per_strand(), 0.0) {}

    const ResidualConfig& config() const { return config_; }
    size_t num_strands() const { return strands_; }
    std::vector<double>& coeffs() { return coeffs_; }
    const std::vector<double>& coeffs() const { return coeffs_; }
    size_t Offset(size_t strand, uint32_t anchor, int channel) const {
        return CoefficientOffset(config_, strand, anchor, channel);
    }

    /// Colour of Gaussian g seen from `eye` under a point light (linear radiance).
    Vec3d PointLightColor(const splat::Gaussian3D& g, const Vec3d& eye, const capture::PointLight& light) const;
    /// Colour under a distant environment given by its light-SH projection E_k (per channel) as
    /// seen by this Gaussian's fibre (FibreEnvironmentSh of its axis).
    Vec3d EnvironmentColor(const splat::Gaussian3D& g, const Vec3d& eye,
                           const std::array<Vec3d, splat::kMaxShCount>& env) const;

private:
    // sum_a lambda_a Y_v^T C_{a,c} L_c with L_c a light-SH vector per channel.
    Vec3d Contract(const splat::Gaussian3D& g, const Vec3d& eye, const double* light_sh[3]) const;

    ResidualConfig config_;
    size_t strands_ = 0;
    std::vector<double> coeffs_;
};

/// residual.bin: magic, version, the config, strand count, then the coefficients as float32.
Status WriteResidual(const std::filesystem::path& path, const ResidualModel& model);
StatusOr<ResidualModel> ReadResidual(const std::filesystem::path& path);

}  // namespace groomlight::stage2

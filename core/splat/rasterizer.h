// CPU rasteriser of 3D Gaussians (3DGS rules, reference/gaussians_diffrender.md section 2): EWA
// projection with the 0.3 px low-pass dilation and the antialiased opacity compensation, 16x16
// tiles, per-tile depth sort of the centres, front-to-back compositing with alpha <= 0.99, skip
// below 1/255, stop at T < 1e-4. With geometry and opacity fixed the compositing weights
// w(pixel, gaussian) = alpha T are constants of a camera: computed once, reused for every light
// and solver iteration (the residual image is then a sparse matrix times per-Gaussian colours).
#pragma once

#include <cstdint>
#include <vector>

#include "core/base/vec.h"
#include "core/capture/camera.h"
#include "core/capture/image_io.h"
#include "core/splat/strand_gaussians.h"

namespace groomlight::splat {

inline constexpr int kTileSize = 16;
inline constexpr float kMaxAlpha = 0.99f, kMinAlpha = 1.f / 255.f, kMinTransmittance = 1e-4f;
inline constexpr float kDilation = 0.3f;

struct ProjectedGaussian {
    bool visible = false;
    float x = 0, y = 0;  ///< mean in pixel coordinates (pixel centres at integers)
    float conic[3] = {0, 0, 0};  ///< inverse 2D covariance (a, b, c): a dx^2 + 2 b dx dy + c dy^2
    float opacity = 0;  ///< after the antialiasing compensation
    float depth = 0;  ///< camera-space z
    int x0 = 0, y0 = 0, x1 = -1, y1 = -1;  ///< inclusive pixel bounds where alpha can reach 1/255
};

/// Projects every Gaussian (pinhole Jacobian; the mean goes through the camera's full model).
std::vector<ProjectedGaussian> ProjectGaussians(const StrandGaussians& gaussians, const capture::Camera& camera);

/// alpha of a projected Gaussian at pixel (px, py) before the thresholds (0 when the exponent is
/// positive, which only rounding can cause).
inline float GaussianAlpha(const ProjectedGaussian& g, float px, float py) {
    float dx = g.x - px, dy = g.y - py;
    float power = -0.5f * (g.conic[0] * dx * dx + g.conic[2] * dy * dy) - g.conic[1] * dx * dy;
    if (power > 0) return 0;
    return std::min(kMaxAlpha, g.opacity * std::exp(power));
}

/// Sparse compositing weights of one camera: pixel p's contributors are
/// gaussian[pixel_begin[p] .. pixel_begin[p+1]) front to back with weight alpha T.
struct CompositingWeights {
    int width = 0, height = 0;
    std::vector<uint32_t> pixel_begin{0};
    std::vector<uint32_t> gaussian;
    std::vector<float> weight;
    std::vector<float> transmittance;  ///< T after the last contributor, per pixel
    size_t bytes() const;
};

CompositingWeights ComputeCompositingWeights(const StrandGaussians& gaussians, const capture::Camera& camera);

/// Sum over contributors of weight x colour, RGB (zero background).
capture::Image Composite(const CompositingWeights& weights, const std::vector<Vec3f>& colors);

}  // namespace groomlight::splat

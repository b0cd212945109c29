// Stage 2 as a linear operator (reference/gaussians_diffrender.md section 3): with geometry
// fixed, the residual at masked pixel p of frame n = (camera v, light l) is
//   sum_i w_v(p, i) x exposure x E_l(mu_i) x sum_a lambda_ia Y_v(d_vi)^T C_a Y_l(d_li),
// linear in the coefficients x. A x evaluates per-Gaussian colours and then the camera's cached
// compositing weights; A^T r runs the weights backwards and adds rank-1 updates per anchor.
// Both are deterministic whatever the thread count: A writes each (frame, Gaussian) entry once,
// A^T writes each strand's anchors from one task. Not for concurrent calls on one operator.
#pragma once

#include <memory>
#include <vector>

#include "core/capture/camera.h"
#include "core/capture/manifest.h"
#include "core/splat/rasterizer.h"
#include "core/splat/strand_gaussians.h"
#include "core/stage2/residual_model.h"

namespace groomlight::stage2 {

/// A camera's compositing weights over the Gaussians it sees (local indices).
struct SplatCamera {
    capture::Camera camera;
    splat::CompositingWeights weights;  ///< gaussian[] holds local indices
    std::vector<uint32_t> local_gaussians;  ///< local -> global Gaussian id
    std::vector<int32_t> local_of;  ///< global -> local, -1 when unseen
};
std::vector<SplatCamera> BuildSplatCameras(const splat::StrandGaussians& gaussians,
                                           const std::vector<capture::Camera>& cameras);

struct ResidualFrame {
    size_t camera = 0;  ///< into the SplatCamera list
    capture::PointLight light;  ///< intensity with the fitted gain applied
    double exposure = 1;
    std::vector<uint32_t> pixels;  ///< rows: masked pixel indices (y x width + x)
    /// Per global Gaussian, the fraction of the light it sees (null: unshadowed).
    std::shared_ptr<const std::vector<float>> visibility;
};

class ResidualOperator {
public:
    ResidualOperator(const ResidualConfig& config, const splat::StrandGaussians& gaussians,
                     const std::vector<SplatCamera>& cameras, std::vector<ResidualFrame> frames);

    /// Rows: frame after frame, masked pixel after pixel, RGB.
    size_t rows() const { return row_offset_.back(); }
    size_t cols() const { return cols_; }
    const std::vector<ResidualFrame>& frames() const { return frames_; }
    size_t row_offset(size_t frame) const { return row_offset_[frame]; }

    void Apply(const std::vector<double>& x, std::vector<double>& y) const;
    void ApplyAdjoint(const std::vector<double>& y, std::vector<double>& x) const;
    /// diag(A^T A) without the cross terms of Gaussians sharing a pixel (the cheap Jacobi form).
    std::vector<double> ApproxDiagonal() const;
    /// The same approximation of A^T A's diagonal blocks, one per (strand, anchor, channel) over
    /// its nv x nl coefficients (row-major, block_size()^2 each): the coupling of the SH bands,
    /// which the diagonal leaves to the solver, is most of what slows it.
    size_t block_size() const { return size_t(config_.nv() * config_.nl()); }
    std::vector<double> ApproxBlockDiagonal() const;

private:
    // Per-Gaussian pass shared by A and A^T: for each camera seeing Gaussian i, Y_v and, for each
    // of that camera's frames, exposure x E_l(mu_i) x Y_l(d_li) (per channel).
    template <typename PerCamera>
    void ForEachGaussianView(size_t strand, PerCamera&& fn) const;

    std::vector<std::vector<double>> SquaredWeights() const;  ///< per frame, sum of w^2 per local Gaussian

    ResidualConfig config_;
    const splat::StrandGaussians* gaussians_;
    const std::vector<SplatCamera>* cameras_;
    std::vector<ResidualFrame> frames_;
    std::vector<std::vector<size_t>> frames_of_camera_;
    std::vector<size_t> row_offset_{0};
    size_t cols_ = 0;
    // A light's terms at a Gaussian do not depend on the camera, iterate or pass: computed once
    // per (light, Gaussian), not once per (frame, Gaussian) in every pass (which was most of a
    // pass). Per distinct light of the frames: [irradiance x visibility, Y_l...] per Gaussian.
    std::vector<uint32_t> light_slot_;  ///< per frame
    std::vector<double> light_terms_;
    size_t light_stride_ = 0;
    // Per-frame colours (A) and colour gradients (A^T) of the seen Gaussians, kept between
    // calls: allocating them afresh each pass was a twentieth of a solve, in page faults. So one
    // operator serves one caller at a time.
    mutable std::vector<std::vector<float>> colors_;
    mutable std::vector<std::vector<double>> grads_;
    /// A frame's light at a Gaussian from the cached terms: fills e with exposure x irradiance
    /// (per channel, shadowed) and returns its light-SH Y_l.
    const double* LightAt(size_t frame, uint32_t gaussian, double e[3]) const;
};

}  // namespace groomlight::stage2

// Stage 2's fixed geometry: anisotropic 3D Gaussians chained along a deterministic subset of the
// strands, one per resampled segment, long axis along the segment. Mean, covariance and opacity
// come from the geometry alone (never fitted), so a camera's compositing weights are constants.
#pragma once

#include <cstdint>
#include <vector>

#include "core/base/vec.h"
#include "core/geometry/strands.h"

namespace groomlight::splat {

struct StrandGaussianOptions {
    double strand_fraction = 1.0;  ///< fraction of the strands that carry Gaussians, (0, 1]
    int segments = 8;  ///< Gaussians per strand (equal arc-length pieces)
    uint64_t seed = 1;  ///< picks the strand subset
};

struct Gaussian3D {
    Vec3f mean;
    Vec3f axis;  ///< unit segment direction
    float sigma_long = 0;  ///< standard deviation along the axis (half the segment: chains overlap evenly)
    float sigma_radial = 0;
    float opacity = 0.99f;
    uint32_t strand = 0;  ///< index among the carrying strands (0..num_strands-1)
    float s = 0;  ///< on-strand coordinate of the centre, 0 at the root, 1 at the tip
};

struct StrandGaussians {
    std::vector<Gaussian3D> gaussians;  ///< strand after strand, root first
    std::vector<uint32_t> strand_begin{0};  ///< prefix sum over carrying strands
    std::vector<uint32_t> source_strand;  ///< index of each carrying strand in the groom
    size_t num_strands() const { return source_strand.size(); }
};

/// `strands` in metres; `radius` the fibre radius (metres) where the file has none. The radial
/// spread is chosen so that one Gaussian's opacity integrated across the strand equals the
/// fibre's width (sqrt(2 pi) sigma = 2 r), widened by 1 / strand_fraction so that a subset
/// covers as much as the whole groom.
StrandGaussians BuildStrandGaussians(const geometry::StrandSet& strands, double radius,
                                     const StrandGaussianOptions& options);

}  // namespace groomlight::splat

// A set of hair strands in structure-of-arrays form (formats.md section 1.8): strand i owns
// points [offsets[i], offsets[i+1]). Optional per-point radius and colour, optional per-strand
// UV. Units are carried explicitly in `scale_to_meters`, never assumed.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "core/base/status.h"
#include "core/base/vec.h"

namespace groomlight::geometry {

struct StrandSet {
    std::vector<uint32_t> offsets{0};  ///< prefix sum, size num_strands() + 1
    std::vector<Vec3f> points;  ///< all control points, strand after strand, root first
    std::vector<float> radius;  ///< per point, in file units; empty = not given
    std::vector<Vec3f> color;  ///< per point linear RGB; empty = not given
    std::vector<Vec2f> strand_uv;  ///< per strand; empty = not given
    double scale_to_meters = 1.0;  ///< multiply points (and radii) by this to get metres

    size_t num_strands() const { return offsets.size() - 1; }
    size_t num_points() const { return points.size(); }
    uint32_t strand_begin(size_t i) const { return offsets[i]; }
    uint32_t strand_size(size_t i) const { return offsets[i + 1] - offsets[i]; }
    const Vec3f& root(size_t i) const { return points[offsets[i]]; }

    /// Appends one strand; `radius`/`color` must be given for all strands or for none.
    void AddStrand(const std::vector<Vec3f>& pts, const std::vector<float>* radii = nullptr,
                   const std::vector<Vec3f>* colors = nullptr);

    /// Checks the invariants (offsets monotone, sizes consistent, >= 2 points per strand,
    /// finite values). Readers call it before returning.
    Status Validate(std::string_view label) const;
};

struct StrandStats {
    size_t strands = 0, points = 0;
    uint32_t min_points = 0, max_points = 0;
    Vec3f bbox_min, bbox_max;
    double mean_length = 0;  ///< polyline length, in the set's units
};

StrandStats ComputeStats(const StrandSet& set);

/// Polyline length of strand i.
double StrandLength(const StrandSet& set, size_t i);

/// Multiplies points and radii by `factor` and divides `scale_to_meters` by it, so that the
/// physical size is unchanged (ConvertToMeters uses factor = scale_to_meters).
void ScaleStrands(StrandSet& set, double factor);
inline void ConvertToMeters(StrandSet& set) { ScaleStrands(set, set.scale_to_meters); }

/// Resamples every strand to exactly `n` points equally spaced in arc length (n >= 2); radius and
/// colour are interpolated linearly. The first and last points are kept exactly.
StatusOr<StrandSet> ResampleStrands(const StrandSet& set, uint32_t n);

/// Picks `count` strands (all when count >= num_strands) uniformly at random from `seed`,
/// keeping their original order; the same seed always gives the same subset.
StrandSet SubsampleStrands(const StrandSet& set, size_t count, uint64_t seed, std::vector<uint32_t>* chosen = nullptr);

/// Normalised arc length w in [0,1] of every point of every strand (0 at the root).
std::vector<float> NormalizedArcLength(const StrandSet& set);

}  // namespace groomlight::geometry
